"""Files written through the Recorder by other parts (qrbp simulate, qrbp bench, qrbp fly) pass
the independent npm @mcap/core reader and read back into the same LogTable model."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from flight.log import read_log
from tests.log._node import node_check

ROOT = Path(__file__).resolve().parents[2]


def qrbp(*args: str | Path, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "qrbp", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def _agree(path: Path) -> dict[str, int]:
    report = node_check(path)
    assert report["ok"] and report["complete"], report
    assert (
        report["message_count"]
        == report["indexed_message_count"]
        == report["statistics_message_count"]
    )
    log = read_log(path)
    counts = {t: len(log.topics[t]) for t in log.topics}
    assert counts == report["topics"]
    return counts


@pytest.mark.slow
def test_simulate_out_mcap(tmp_path: Path) -> None:
    out = tmp_path / "sim.mcap"
    proc = qrbp("simulate", "--out", out, "--json")
    assert proc.returncode == 0, proc.stderr
    sim = json.loads(proc.stdout)
    counts = _agree(out)
    assert counts["/truth"] == counts["/reference"] > 1000
    info = json.loads(qrbp("log", "info", out, "--json").stdout)
    assert info["format"] == "qrbp-mcap" and info["recording"]["kind"] == "simulation"
    for axis in "xyz":  # the log gives the tracking RMS the simulator reported
        assert info["tracking_rms_m"][axis] == pytest.approx(sim["rms_m"][axis], abs=1e-5)


@pytest.mark.slow
def test_bench_run_log(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = qrbp(
        "bench",
        "thrust",
        "--sim",
        "--fast",
        "--thrust-u1",
        "0.2,0.4",
        "--settle",
        "0.2",
        "--average",
        "0.2",
        "--no-plots",
        "--out",
        out,
        "--json",
    )
    assert proc.returncode == 0, proc.stderr
    counts = _agree(out / "run.mcap")
    assert counts["/bench/step"] == json.loads(proc.stdout)["points"]
