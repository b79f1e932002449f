"""The stand -> flight loop: the file the stand writes flies in ``qrbp simulate`` and ``qrbp fly``,
and each log records that file (content and SHA-256), which ``qrbp log info`` shows."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from flight.log import read_log

from .conftest import ENV, qrbp

pytestmark = pytest.mark.slow


def _popen(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "qrbp", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
    )


def test_stand_calibration_flies_and_is_logged(stand_calibration: Path, tmp_path: Path) -> None:
    cal = stand_calibration
    data = cal.read_bytes()
    digest = hashlib.sha256(data).hexdigest()
    sim_log, fly_log = tmp_path / "sim.mcap", tmp_path / "fly.mcap"
    # both at once: a simulation and a lockstep flight on the in-process simulated vehicle
    sim = _popen("simulate", "--calibration", str(cal), "--out", str(sim_log), "--json")
    fly = _popen(
        "fly", "--connect", "sim:", "--arm", "--lockstep", "--calibration", str(cal),
        "--out", str(fly_log), "--json",
    )  # fmt: skip
    for proc in (sim, fly):
        out, err = proc.communicate(timeout=180)
        assert proc.returncode == 0, err[-2000:]
        assert json.loads(out)["status"] == "completed"
    for path, kind in ((sim_log, "simulation"), (fly_log, "flight")):
        log = read_log(path)
        assert log.metadata["qrbp"]["kind"] == kind
        meta = log.metadata["calibration"]
        assert meta["sha256"] == digest and meta["file"] == str(cal)
        # the file's text, decoded by the reader (the exact bytes are an attachment, below)
        assert meta["rig"] == "sim-4cell" and meta["content"] == json.loads(data)
        info = qrbp("log", "info", str(path), "--json")
        assert info.returncode == 0, info.stderr
        shown = json.loads(info.stdout)["calibration"]
        assert shown == {
            "file": str(cal),
            "sha256": digest,
            "rig": "sim-4cell",
            "created_utc": json.loads(data)["created_utc"],
        }
        human = qrbp("log", "info", str(path))
        assert f"calibration: {cal} (rig sim-4cell" in human.stdout and digest in human.stdout
    # the flight log carries the file's exact bytes as an attachment
    from mcap.reader import make_reader

    with fly_log.open("rb") as fh:
        attachments = {a.name: a.data for a in make_reader(fh).iter_attachments()}
    assert attachments["calibration.json"] == data


def test_default_calibration_is_logged_when_none_is_named(tmp_path: Path) -> None:
    from flight.control.calibration_file import default_calibration_path

    out = tmp_path / "sim.mcap"
    r = qrbp("simulate", "--profile", "hover", "--out", str(out), "--json")
    assert r.returncode == 0, r.stderr[-2000:]
    meta = read_log(out).metadata["calibration"]
    data = default_calibration_path().read_bytes()
    assert meta["sha256"] == hashlib.sha256(data).hexdigest()
    assert meta["file"] == str(default_calibration_path())
