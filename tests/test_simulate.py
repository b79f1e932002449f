"""Closed-loop simulation and the ``qrbp simulate`` command."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flight.errors import ConfigError
from flight.simulate import SimStatus, run_simulation
from flight.types import ActuatorInputs, ControllerOutput

KEYS = {
    "sim_s",
    "wall_s",
    "status",
    "rms_m",
    "max_abs_pitch_deg",
    "final_pos_m",
    "controller_tick_us",
}


def test_cascaded_flies_the_hover_profile() -> None:
    r = run_simulation("hover", controller="cascaded", seed=1)
    assert r.status is SimStatus.COMPLETED, r.reason
    s = r.summary()
    assert s["sim_s"] == pytest.approx(14.0)
    assert s["rms_m"]["z"] < 0.06 and s["rms_m"]["x"] < 0.02 and s["rms_m"]["y"] < 0.02
    assert s["max_abs_pitch_deg"] < 2.0
    # at the hold the vehicle is at 1 m; at the end back near the start point
    hold = (r.t_s > 4.0) & (r.t_s < 10.0)
    assert np.mean(r.pos_ned_m[hold, 2]) == pytest.approx(-1.0, abs=0.02)
    assert np.linalg.norm(r.pos_ned_m[-1]) < 0.05


@pytest.mark.slow
def test_cascaded_flies_the_forward_profile() -> None:
    r = run_simulation("forward", controller="cascaded")
    assert r.status is SimStatus.COMPLETED, r.reason
    assert r.pos_ned_m[-1, 0] == pytest.approx(6.0, abs=0.3)
    assert 10.0 < r.summary()["max_abs_pitch_deg"] < 60.0  # it tilts to go forward


def test_uncertain_mass_still_completes_and_seed_is_deterministic() -> None:
    a = run_simulation("hover", controller="cascaded", seed=5, mass_scale=1.14)
    b = run_simulation("hover", controller="cascaded", seed=5, mass_scale=1.14)
    assert a.status is SimStatus.COMPLETED
    np.testing.assert_array_equal(a.pos_ned_m, b.pos_ned_m)


class _Broken:
    rate_hz = 100.0

    def reset(self, est) -> None:
        pass

    def update(self, est, sp) -> ControllerOutput:
        if est.t_s > 0.5:
            raise RuntimeError("boom")
        return ControllerOutput(ActuatorInputs(0.6, 0.0, 0.0, 0.0))


class _Flipper(_Broken):
    def update(self, est, sp) -> ControllerOutput:
        return ControllerOutput(ActuatorInputs(0.8, 0.0, 0.5, 0.0))


def test_status_reports_controller_errors_and_crashes() -> None:
    r = run_simulation("hover", controller=_Broken())
    assert r.status is SimStatus.CONTROLLER_ERROR and "boom" in r.reason
    c = run_simulation("hover", controller=_Flipper())
    assert c.status in (SimStatus.CRASHED, SimStatus.DIVERGED), c.reason
    assert "t =" in c.reason


def test_bad_arguments_are_config_errors() -> None:
    with pytest.raises(ConfigError, match="stand"):
        run_simulation("hover", stand="table")
    with pytest.raises(ConfigError, match="profile"):
        run_simulation("nope")
    with pytest.raises(ConfigError, match="controller rate"):
        run_simulation("hover", controller_rate_hz=0.0)
    with pytest.raises(ConfigError, match="must divide the physics rate"):
        run_simulation("hover", controller_rate_hz=400.0)  # 1000 / 400 is not whole


def _qrbp(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "qrbp", "simulate", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_cli_hover_json(tmp_path: Path) -> None:
    out = tmp_path / "run.csv"
    p = _qrbp("--profile", "hover", "--json", "--out", str(out))
    assert p.returncode == 0, p.stderr
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 1
    s = json.loads(lines[0])
    assert set(s) >= KEYS
    assert s["status"] == "completed"
    assert set(s["rms_m"]) == {"x", "y", "z"} and set(s["final_pos_m"]) == {"x", "y", "z"}
    assert set(s["controller_tick_us"]) == {"p50", "p99"}
    assert s["rms_m"]["z"] < 0.06
    with out.open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 1401
    assert float(rows[-1]["t_s"]) == pytest.approx(14.0)
    assert min(float(r["z_m"]) for r in rows) == pytest.approx(-1.0, abs=0.15)


def test_cli_refuses_bad_input_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    from qrbp.cli import main

    assert main(["simulate", "--out", "x.txt"]) == 2
    err = capsys.readouterr().err
    assert err.strip().count("\n") == 0 and "x.txt" in err and "Traceback" not in err
    assert main(["simulate", "--profile", "loop-the-loop", "--controller", "cascaded"]) == 2
    err = capsys.readouterr().err
    assert "loop-the-loop" in err and "Traceback" not in err
    assert err.startswith("qrbp simulate: error: --profile loop-the-loop: expected one of")


@pytest.mark.slow
def test_controls_mrac_flies_hover_through_the_one_selection_point() -> None:
    r = run_simulation("hover", controller="mrac")
    assert r.controller == "mrac"
    assert r.status is SimStatus.COMPLETED, r.reason
    assert r.summary()["rms_m"]["z"] < 0.1


def test_time_history_as_mcap_read_back_by_the_mcap_library(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    from flight.log.simulation import write_mcap

    r = run_simulation("hover", seed=2)
    path = tmp_path / "run.mcap"
    write_mcap(r, path)
    counts: dict[str, int] = {}
    last = None
    with path.open("rb") as fh:
        reader = make_reader(fh)
        for _schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            if channel.topic == "/truth":
                last = json.loads(message.data)
    n = len(r.t_s)
    assert counts["/truth"] == n and counts["/command"] == n and counts["/pose"] == n
    assert last is not None
    np.testing.assert_allclose(last["pos_ned_m"], r.pos_ned_m[-1], atol=1e-9)


def test_a_toppled_stand_run_is_failed_with_a_reason() -> None:
    """Flight gains on the wooden pendulum topple onto its hard stop: "failed", not completed."""
    r = run_simulation(
        "pendulum-balance", "mrac", stand="pendulum-wood", controller_options={"gain_set": "hover"}
    )
    assert r.status is SimStatus.FAILED
    assert "hard stop" in r.reason and "pendulum-wood" in r.reason
    assert r.summary()["status"] == "failed"
    steel = run_simulation(
        "pendulum-balance", "mrac", stand="pendulum", controller_options={"gain_set": "hover"}
    )
    assert steel.status is SimStatus.COMPLETED, (
        steel.reason
    )  # the flight gains hold the steel stand
