"""``qrbp gcs`` as a user runs it: help, refusals with one line, the JSON line with the real port."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from flight.errors import ConfigError
from groundstation.services.access import check_bind


def qrbp(*args: str, timeout_s: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "qrbp", "gcs", *args],
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def test_help_teaches_with_examples() -> None:
    out = qrbp("--help")
    assert out.returncode == 0
    assert "qrbp gcs --connect udpin:0.0.0.0:14540" in out.stdout
    assert "--token" in out.stdout and "EMERGENCY STOP" in out.stdout


def test_lan_bind_without_token_is_refused_in_one_line() -> None:
    out = qrbp("--host", "0.0.0.0", "--no-vehicle")
    assert out.returncode == 2
    assert out.stderr.strip().splitlines() == [
        "qrbp: error: --host 0.0.0.0: binding beyond loopback needs --token TOKEN (browsers must enter it)"
    ]
    with pytest.raises(ConfigError, match="at least 8 characters"):
        check_bind("0.0.0.0", "short")
    check_bind("127.0.0.1", None)
    check_bind("0.0.0.0", "long-enough-token")


def test_json_reports_the_port_actually_bound() -> None:
    out = qrbp("--no-vehicle", "--port", "0", "--exit-after", "0.5", "--json")
    assert out.returncode == 0, out.stderr
    lines = out.stdout.strip().splitlines()
    assert len(lines) == 1  # exactly one JSON object on stdout (viser's banner goes to stderr)
    info = json.loads(lines[0])
    assert info["host"] == "127.0.0.1" and info["port"] > 0
    assert info["url"] == f"http://127.0.0.1:{info['port']}"


def test_realtime_priority_out_of_range_is_refused_in_one_line() -> None:
    out = qrbp("--no-vehicle", "--realtime-priority", "150")
    assert out.returncode == 2
    assert out.stderr.strip().splitlines()[-1] == (
        "qrbp gcs: error: --realtime-priority 150: expected an integer 1..99"
    )
    assert "Traceback" not in out.stderr


def test_absent_vehicle_at_start_serves_the_page_without_one() -> None:
    """The ground station is often up before the vehicle: no refusal, a clear line, the page."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # free: nobody will send a heartbeat there
    out = qrbp(
        "--connect", f"udpin:127.0.0.1:{port}", "--port", "0", "--exit-after", "0.5", "--json"
    )
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1])["vehicle"] == "no vehicle"
    assert (
        f"qrbp gcs: udpin:127.0.0.1:{port}: no autopilot heartbeat within 10 s; starting "
        "without a vehicle" in out.stderr
    )
