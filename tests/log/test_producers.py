"""Files written through the Recorder by other parts (qrbp simulate, qrbp bench, qrbp fly) pass
the independent npm @mcap/core reader and read back into the same LogTable model."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flight.log import read_log
from flight.log.metrics import summary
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
    info = summary(read_log(out))  # what `qrbp log info --json` prints (CLI tested in test_cli)
    assert info["format"] == "qrbp-mcap" and info["recording"]["kind"] == "simulation"
    for axis in "xyz":  # the log gives the tracking RMS the simulator reported
        assert info["tracking_rms_m"][axis] == pytest.approx(sim["rms_m"][axis], abs=1e-5)


@pytest.mark.slow
def test_bench_run_log(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = qrbp(
        "bench",
        "thrust",
        "--connect",
        "sim:",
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


@pytest.mark.slow
def test_fly_lockstep_log(tmp_path: Path) -> None:
    out = tmp_path / "fly.mcap"
    proc = qrbp("fly", "--arm", "--lockstep", "--out", out, "--json")
    assert proc.returncode == 0, proc.stderr
    flown = json.loads(proc.stdout)
    counts = _agree(out)
    assert counts["/state"] == counts["/reference"] == counts["/pose"] > 1000
    log = read_log(out)
    assert (
        log.metadata["qrbp"]["kind"] == "flight"
        and "calibration.json" in log.metadata["attachments"]
    )
    rms = summary(log)["tracking_rms_m"]
    for axis in "xyz":  # same flight, the log's window (whole run) vs the runner's own figure
        assert rms[axis] == pytest.approx(flown["rms_m"][axis], abs=0.005)


@pytest.mark.slow
def test_fly_killed_with_sigkill_is_read_back(tmp_path: Path) -> None:
    """A real-time ``qrbp fly`` SIGKILLed mid-flight: everything but the chunk in memory is back."""
    import time

    out = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-m", "qrbp", "fly", "--arm", "--out", str(out)],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        first_size = None
        while time.monotonic() < deadline and proc.poll() is None:
            size = out.stat().st_size if out.exists() else 0
            if first_size is None and size > 0:
                first_size = size
            if first_size is not None and size > first_size + 60_000:  # a few chunks of flight
                break
            time.sleep(0.1)
        assert proc.poll() is None, "the flight ended before it could be killed"
    finally:
        proc.kill()  # SIGKILL
        proc.wait(timeout=10)
    log = read_log(out)
    assert not log.recovery.complete
    # what is on disk is complete chunks (+ at most a partial last write): all of it is read
    assert log.recovery.bytes_total - log.recovery.bytes_used < 128 * 1024
    report = node_check(out)
    assert report["ok"] and not report["complete"]
    assert {t: len(log.topics[t]) for t in log.topics} == report["topics"]
    assert "RUNNING" in set(log.topics["/runner"]["state"])  # killed mid-flight, not before
    t = log.topics["/state"].index.to_numpy()
    assert len(t) > 100 and np.all(np.diff(t) > 0) and np.max(np.diff(t)) < 0.5  # no holes


@pytest.mark.slow
def test_fixture_run_log(tmp_path: Path) -> None:
    out = tmp_path / "fixture"
    proc = qrbp("bench", "fixture", "pendulum-balance", "--connect", "sim:", "--out", out, "--json")
    assert proc.returncode == 0, proc.stderr
    counts = _agree(out / "run.mcap")
    assert counts["/state"] == counts["/fixture/tick"] > 1000
    log = read_log(out / "run.mcap")
    att = log.normalized("attitude")
    assert att is not None and len(att) == counts["/state"]
