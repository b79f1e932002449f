"""``qrbp log info`` from the recorder's close-time index equals the full scan of the same file."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader

from flight.log import read_log
from flight.log.info_summary import INDEX_RECORD, indexed_summary
from flight.log.metrics import summary
from flight.log.recorder import Recorder

N_TICKS = 3000


def qrbp(*args: str | Path) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "qrbp", "log", *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def _record(path: Path, *, odd_layout: bool = False) -> None:
    """A runner-like flight: 100 Hz channels, a 0.5 s dropout, mode changes, NaN positions."""
    calibration = {"file": "rig.toml", "sha256": "ab" * 32, "rig": "R1", "created_utc": "2026"}
    with Recorder(path, "flight", {"calibration": calibration}, {"gains.toml": b"k = 1\n"}) as rec:
        for i in range(N_TICKS):
            if 1000 <= i < 1050:  # dropout: no tick written for 0.5 s
                continue
            t = i * 0.01
            pos = [math.sin(t), math.cos(t), -1.0 - 0.01 * t]
            if i == 7:
                pos[1] = math.nan
            q = [1.0, 0.0, 0.0, 0.0]
            rec.write("/state", t, {"pos_ned_m": pos, "vel_ned_m_s": [0.0] * 3, "q_wxyz": q,
                                    "omega_frd_rad_s": [0.1, 0.0, -0.1]})  # fmt: skip
            ref = [math.sin(t) + 0.02, math.cos(t) - 0.01, -1.0]
            rec.write("/reference", t, {"pos_ned_m": ref, "yaw_rad": 0.0})
            rec.write("/command", t, {"u": [0.5, 0.0, 0.0, 0.0]})
            rec.write("/timing", t, {"dt_s": 0.01, "compute_s": 0.0004, "late": i % 97 == 0})
            rec.write_pose(t, pos if i != 7 else [0.0, 0.0, 0.0], q)
            if i % 700 == 0:
                rec.write("/mode", t, {"mode": ("hover", "track")[(i // 700) % 2]})
                rec.write("/runner", t, {"state": "RUN", "verdict": "ok", "reason": ""})
        if odd_layout:  # a record of another layout: the reader's general path, no index
            rec.write("/command", N_TICKS * 0.01, {"u": [0.5, 0.0]})


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("index") / "flight.mcap"
    _record(path)
    return path


def _same(a: object, b: object) -> bool:
    """Equal, NaN equal to NaN (floats compared exactly otherwise)."""
    return json.dumps(a, sort_keys=False) == json.dumps(b, sort_keys=False)


def test_index_equals_scan_in_process(flight: Path) -> None:
    fast = indexed_summary(flight)
    assert fast is not None
    scan = summary(read_log(flight))
    assert _same(fast, scan), (fast, scan)
    assert list(fast) == list(scan)  # the same key order, so --json prints the same bytes
    assert fast["gaps"]["/state"]["count"] == 1
    assert fast["gaps"]["/state"]["longest_s"] == pytest.approx(0.51)
    assert [m["value"] for m in fast["modes"]][:3] == ["hover", "track", "hover"]
    assert fast["tracking_rms_m"]["x"] == pytest.approx(0.02, abs=1e-9)
    assert fast["calibration"]["rig"] == "R1"


def test_cli_fast_and_scan_print_the_same(flight: Path) -> None:
    for extra in ((), ("--json",)):
        fast, scan = qrbp("info", flight, *extra), qrbp("info", flight, "--scan", *extra)
        assert fast.returncode == 0 and scan.returncode == 0, (fast.stderr, scan.stderr)
        assert fast.stdout == scan.stdout
        assert "/pose" in fast.stdout and "tracking" in fast.stdout.lower()


def test_reader_hides_the_index_record(flight: Path) -> None:
    with flight.open("rb") as fh:
        names = [m.name for m in make_reader(fh).iter_metadata()]
    assert INDEX_RECORD in names
    assert INDEX_RECORD not in read_log(flight).metadata


def test_cut_file_is_scanned(flight: Path, tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(flight.read_bytes()[: flight.stat().st_size // 2])
    assert indexed_summary(cut) is None
    proc = qrbp("info", cut, "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["recovery"]["complete"] is False and info["message_counts"]["/state"] > 0


def test_corrupted_file_is_not_answered_from_the_index(flight: Path, tmp_path: Path) -> None:
    data = bytearray(flight.read_bytes())
    data[len(data) // 3] ^= 0x5A
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    assert indexed_summary(bad) is None


def test_file_without_index_still_works(tmp_path: Path) -> None:
    odd = tmp_path / "odd.mcap"
    _record(odd, odd_layout=True)  # the recorder writes no index for it
    with odd.open("rb") as fh:
        assert INDEX_RECORD not in [m.name for m in make_reader(fh).iter_metadata()]
    assert indexed_summary(odd) is None
    proc = qrbp("info", odd, "--json")
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert info["message_counts"]["/command"] == N_TICKS - 50 + 1
    assert info["tracking_rms_m"]["x"] == pytest.approx(0.02, abs=1e-9)
