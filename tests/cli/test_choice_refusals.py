"""A controller, gain set, rate or port that cannot be flown as asked is refused before anything
starts, on ``qrbp gcs`` and ``qrbp fly``: exit 2, one short line naming the option and the value,
no traceback, no hang."""

from __future__ import annotations

import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

#: every run must end within this (a hang fails the test with TimeoutExpired)
TIMEOUT_S = 90.0
#: what keeps an accepting ``qrbp gcs`` short: no vehicle, stop after 1 s
GCS_SHORT = ("--no-vehicle", "--exit-after", "1")


def qrbp(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "qrbp", *args], capture_output=True, text=True, timeout=TIMEOUT_S
    )


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("gains")
    (d / "broken.toml").write_text("x = [1\n")
    (d / "binary.toml").write_bytes(b"\xff\xfe\x00\x81")
    (d / "unknown_field.toml").write_text("gain = 1\n")
    (d / "folder.toml").mkdir()
    return d


#: (option and value, what the one line must name)
BAD_CHOICES = [
    (("--gain-set", "nosuch"), "--gain-set 'nosuch'"),
    (("--gain-set", "hoverr"), "--gain-set 'hoverr'"),
    (("--gain-set", "{d}/missing.toml"), "--gain-set '{d}/missing.toml'"),
    (("--gain-set", "{d}/broken.toml"), "not valid TOML"),
    (("--gain-set", "{d}/binary.toml"), "not a UTF-8 text file"),
    (("--gain-set", "{d}/unknown_field.toml"), "unknown field"),
    (("--gain-set", "{d}/folder.toml"), "--gain-set '{d}/folder.toml'"),
    (("--controller", "nosuch"), "--controller 'nosuch'"),
    (("--rate-hz", "0"), "--rate-hz 0: expected"),
    (("--rate-hz", "nan"), "--rate-hz nan: expected"),
    (("--rate-hz", "inf"), "--rate-hz inf: expected"),
    (("--rate-hz", "-100"), "--rate-hz -100: expected"),
    (("--rate-hz", "5000"), "--rate-hz 5000: expected"),
]


def _assert_refused(r: subprocess.CompletedProcess[str], names: str) -> None:
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
    assert 1 <= len(lines) <= 3, r.stderr
    assert names in lines[-1], lines


@pytest.mark.parametrize(("option", "names"), BAD_CHOICES, ids=lambda v: str(v))
@pytest.mark.parametrize("command", ["gcs", "fly"])
def test_bad_choice_is_refused_in_one_line(
    command: str, option: tuple[str, str], names: str, bad_files: Path
) -> None:
    flag, value = option
    value = value.format(d=bad_files)
    extra = GCS_SHORT if command == "gcs" else ()
    r = qrbp(command, flag, value, *extra)
    _assert_refused(r, names.format(d=bad_files))
    assert "qrbp gcs: connecting" not in r.stderr  # refused before any vehicle or server
    if command == "gcs":
        assert r.stdout == ""


@pytest.fixture
def busy_port() -> Iterator[int]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


@pytest.mark.parametrize("port", ["99999", "-1", "65536"])
def test_gcs_port_out_of_range_is_refused(port: str) -> None:
    _assert_refused(qrbp("gcs", "--port", port, *GCS_SHORT), f"--port {port}: expected 1..65535")


def test_gcs_port_in_use_is_refused(busy_port: int) -> None:
    r = qrbp("gcs", "--port", str(busy_port), *GCS_SHORT)
    _assert_refused(r, f"--port {busy_port}: cannot serve on 127.0.0.1:{busy_port}")


def test_cascaded_controller_has_no_gain_set_to_give() -> None:
    r = qrbp("fly", "--controller", "cascaded", "--gain-set", "forward")
    _assert_refused(r, "--gain-set 'forward': controller 'cascaded' has no gain sets")
