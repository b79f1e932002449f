"""``qrbp bench ...`` as a user runs it: subprocesses, JSON on stdout, SIGINT, resume, and the
simulated vehicle in another process (``qrbp sim --stand thrust --can``) as with hardware."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from bench.calib_file import read_calibration_maps

GRID = [
    "--settle", "0.1", "--average", "0.1", "--directions", "up",
    "--thrust-u1", "0.2,0.4,0.6,0.8", "--moment-u1", "0.5",
    "--u2=-0.4,-0.2,0,0.2,0.4", "--u3=-0.4,-0.2,0,0.2,0.4", "--u4=-0.3,-0.15,0,0.15,0.3",
]  # fmt: skip
ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}


def qrbp(*args: str, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "qrbp", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
    )


@pytest.fixture(scope="module")
def fast_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("fast") / "run"
    r = qrbp(
        "bench", "characterize", "--connect", "sim:", "--fast", "--out", str(out), "--json", *GRID
    )
    assert r.returncode == 0, r.stderr[-2000:]
    return out, json.loads(r.stdout)


@pytest.mark.slow
def test_characterize_sim_fast_json(fast_run) -> None:
    out, doc = fast_run
    assert doc["status"] == "completed" and doc["steps"] == doc["steps_done"] == 65
    calib = Path(doc["calib_file"])
    assert calib.parent == out / "calib_data" / "sim-4cell" and calib.suffix == ".json"
    raw = json.loads(calib.read_text())
    assert raw["schema_version"] == 1 and len(raw["source_log"]["sha256"]) == 64
    for name, inp in (("U1", "thrust_n"), ("U2", "moment_x_nm"), ("U3", "moment_y_nm"),
                      ("U4", "moment_z_nm")):  # fmt: skip
        m = raw["maps"][name]
        assert m["input"] == inp
        assert len(m["coefficients"]) == (3 if name == "U1" else 4)
        assert m["valid_range"][0] < m["valid_range"][1]
    from flight.control.thrust_maps import load_calibration

    assert load_calibration(calib).rig == "sim-4cell"
    # run log: MCAP read back by the mcap library, CSV with Name (unit) columns, plots
    with (out / "run.mcap").open("rb") as fh:
        topics = {c.topic for c in make_reader(fh).get_summary().channels.values()}
    assert {"/command", "/bench/step", "/bench/loadcell", "/events"} <= topics
    header = (out / "samples.csv").read_text().splitlines()[0]
    assert header.startswith("Time (s),Experiment ()") and "Rotor 4 mean (N or N m)" in header
    assert len((out / "samples.csv").read_text().splitlines()) == 1 + 19
    assert (out / "maps.png").stat().st_size > 10_000


@pytest.mark.slow
def test_fit_from_log_reproduces(fast_run, tmp_path) -> None:
    out, doc = fast_run
    r = qrbp("bench", "fit", str(out / "run.mcap"), "--calib-root", str(tmp_path), "--json",
             "--out", str(tmp_path))  # fmt: skip
    assert r.returncode == 0, r.stderr
    refit = json.loads(r.stdout)
    assert refit["points"] == 19
    a = read_calibration_maps(Path(doc["calib_file"]))
    b = read_calibration_maps(Path(refit["calib_file"]))
    for k in a:
        assert np.allclose(a[k].coefficients, b[k].coefficients)


def test_dry_run_and_errors() -> None:
    r = qrbp("bench", "dry-run", "characterize", "--rig", "thesis-lever", "--json")
    doc = json.loads(r.stdout)
    assert doc["steps"] == 4752 and doc["counts"]["Prompt"] == 16
    r = qrbp("bench", "dry-run", "--rig", "nosuchrig")
    assert r.returncode == 2 and "nosuchrig" in r.stderr and "Traceback" not in r.stderr
    r = qrbp("bench", "thrust", "--fast", "--out", "x")
    assert r.returncode == 2 and "--fast needs --connect sim:" in r.stderr


@pytest.mark.slow
def test_sigint_zeroes_and_resume_finishes_same_fit(fast_run, tmp_path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "qrbp", "bench", "characterize", "--sim", "--out", str(out),
         "--json", *GRID],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )  # fmt: skip
    journal = out / "journal.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if journal.exists() and journal.read_text().count('"type":"step"') >= 25:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr[-2000:]
    # the retired spelling still works, with one note
    assert stderr.count("qrbp: note: --sim is deprecated; use --connect sim:") == 1
    doc = json.loads(stdout)
    assert doc["status"] == "interrupted"
    assert doc["zero_latency_s"] is not None and doc["zero_latency_s"] <= 0.25
    lines = journal.read_text().splitlines()
    assert all(json.loads(x) for x in lines)  # intact: every line complete
    done = [json.loads(x) for x in lines if '"type":"step"' in x]
    assert 25 <= len(done) < 65
    with (out / "run.mcap").open("rb") as fh:
        last = None
        for _s, _c, msg in make_reader(fh).iter_messages(topics=["/command"]):
            last = json.loads(msg.data)
    assert last is not None and last["u"] == [0.0, 0.0, 0.0, 0.0]
    r = qrbp("bench", "characterize", "--connect", "sim:", "--fast", "--resume", "--out", str(out), "--json",
             *GRID)  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    resumed = json.loads(r.stdout)
    assert resumed["status"] == "completed" and resumed["points"] == 19
    a = read_calibration_maps(Path(fast_run[1]["calib_file"]))
    b = read_calibration_maps(Path(resumed["calib_file"]))
    for name in ("U1", "U2", "U3", "U4"):
        lo, hi = a[name].valid_range
        x = np.linspace(lo, hi, 50)
        assert np.max(np.abs(a[name](x) - b[name](x))) < 0.01, name


@pytest.mark.slow
def test_two_processes_like_hardware(tmp_path) -> None:
    sim = subprocess.Popen(
        [sys.executable, "-m", "qrbp", "sim", "--stand", "thrust", "--connect", "udpin:127.0.0.1:0",
         "--can", "socketcand:127.0.0.1:0", "--json", "--duration", "120"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV,
    )  # fmt: skip
    try:
        desc = json.loads(sim.stdout.readline())
        can_url = None
        deadline = time.monotonic() + 60
        while can_url is None and time.monotonic() < deadline:
            line = sim.stderr.readline()
            if "load cells of rig" in line:
                can_url = line.strip().rsplit(" ", 1)[-1]
        assert can_url and can_url.startswith("socketcand:127.0.0.1:")
        r = qrbp(
            "bench", "thrust", "--connect", f"udpout:127.0.0.1:{desc['ports'][0]}",
            "--can", can_url, "--arm", "--settle", "0.2", "--average", "0.2",
            "--directions", "up", "--thrust-u1", "0.2,0.4,0.6,0.8", "--out", str(tmp_path / "r"),
            "--json", "--no-plots", timeout=120,
        )  # fmt: skip
        assert r.returncode == 0, r.stderr[-2000:]
        doc = json.loads(r.stdout)
        assert doc["status"] == "completed" and doc["points"] == 4
        m = doc["maps"]["U1"]
        assert 0.0 < m["valid_range"][0] < m["valid_range"][1] < 71.0
    finally:
        sim.send_signal(signal.SIGINT)
        sim.communicate(timeout=30)
