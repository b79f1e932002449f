"""``qrbp sim`` as a user runs it: a real subprocess on loopback, Ctrl-C, bad input."""

from __future__ import annotations

import json
import signal
import subprocess
import sys

import pytest

from flight.connect import open_vehicle

QRBP = [sys.executable, "-m", "qrbp"]


@pytest.mark.slow
def test_qrbp_sim_serves_a_vehicle_and_stops_cleanly_on_ctrl_c() -> None:
    proc = subprocess.Popen(
        [*QRBP, "sim", "--connect", "udpin:127.0.0.1:0", "--sim-speed", "2", "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        info = json.loads(proc.stdout.readline())  # printed once the links are open
        assert info["stand"] == "free" and info["speed"] == 2.0
        port = info["ports"][0]
        vehicle = open_vehicle(f"udpout:127.0.0.1:{port}")
        vehicle.connect(timeout_s=10)
        assert vehicle.health().heartbeat_age_s < 2.0
        assert vehicle.get_param("COM_DISARM_PRFLT") == 10.0
        vehicle.close()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    assert "stopped" in err and "Traceback" not in err
    assert out == ""  # --json printed exactly one object (read above)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--connect", "udp:1.2.3.4:5"], "unknown scheme"),
        (["--signing-key", "1234"], "signing key"),
        (["--sim-speed", "0"], "--sim-speed"),
        (["--can", "socketcand:127.0.0.1:1"], "--stand thrust"),
    ],
)
def test_qrbp_sim_bad_input_is_one_line(args: list[str], message: str) -> None:
    result = subprocess.run(
        [*QRBP, "sim", "--duration", "0.1", "--connect", "udpin:127.0.0.1:0", *args],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert message in result.stderr
    assert "Traceback" not in result.stderr
