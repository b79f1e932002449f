"""``qrbp simulate`` says "completed" only when the run did what it was for: it left the ground when
asked to climb, tracked within the stated bound, and followed the commanded attitude on a stand;
otherwise "failed" with the reason and exit 1."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from flight.simulate import (
    ATTITUDE_BOUND_DEG,
    TRACKING_BOUND_M,
    SimStatus,
    outcome,
    run_simulation,
    tracking_bound_m,
)
from flight.trajectory.profiles import get_profile
from flight.types import ActuatorInputs, ControllerOutput
from qrbp.cli import main as qrbp_main


class Idle:
    """A controller that never spins the rotors."""

    rate_hz = 100.0

    def reset(self, est: object) -> None:
        pass

    def update(self, est: object, sp: object) -> ControllerOutput:
        return ControllerOutput(ActuatorInputs.zero())


def test_pendulum_sine_on_the_free_stand_fails_with_the_reason(capsys) -> None:
    code = qrbp_main(["simulate", "--profile", "pendulum-sine", "--json"])
    summary = json.loads(capsys.readouterr().out)
    assert code == 1
    assert summary["status"] == "failed" and summary["stand"] == "free"
    assert summary["rms_deg"]["roll"] > 40.0  # sitting on the ground, it cannot roll 60 deg
    assert f"roll RMS {summary['rms_deg']['roll']:.1f} deg exceeds the bound" in summary["reason"]


def test_pendulum_sine_on_the_pendulum_completes() -> None:
    r = run_simulation(get_profile("pendulum-sine", duration_s=10.0), "mrac", stand="pendulum")
    assert r.status is SimStatus.COMPLETED, r.reason
    assert max(r.rms_deg().values()) < ATTITUDE_BOUND_DEG


def test_a_run_that_never_leaves_the_ground_fails() -> None:
    r = run_simulation(get_profile("hover", hold_s=1.0), Idle())
    assert r.status is SimStatus.FAILED
    assert r.reason.startswith("never left the ground: reached 0.00 m of the commanded 1.00 m")


def test_hover_completes_within_its_bound_and_outside_it_fails() -> None:
    r = run_simulation(get_profile("hover", hold_s=1.0), "mrac")
    assert r.status is SimStatus.COMPLETED, r.reason
    assert max(r.rms_m().values()) < TRACKING_BOUND_M["hover"]
    off = r.pos_ned_m + np.array([1.2, 0.0, 0.0])  # the same flight 1.2 m north of the command
    reason = outcome(replace(r, pos_ned_m=off))
    assert reason is not None and reason.startswith("tracked outside the bound: x RMS 1.19")
    assert reason.endswith("exceeds 1 m")


def test_the_bound_of_a_trajectory_file_follows_its_extent(data_dir) -> None:
    from flight.trajectory.files import load_trajectory

    traj = load_trajectory(data_dir / "acsl_trajectories" / "bean_trajectory.json")
    t = np.linspace(0.0, traj.duration_s, 200)
    pos = np.array([traj.sample(float(x)).pos_ned_m for x in t])
    extent = float(np.max(np.linalg.norm(pos, axis=1)))
    assert tracking_bound_m("bean_trajectory.json", pos) == pytest.approx(0.4 * extent)
    assert tracking_bound_m("hover", pos) == TRACKING_BOUND_M["hover"]


def test_qrbp_fly_judges_a_landed_flight_by_the_same_rule() -> None:
    """The runner's ticks of a flight that landed without climbing: ``failed``, as simulate."""
    from types import SimpleNamespace

    from flight.runner.summary import flight_outcome

    origin = np.array([1.0, 2.0, -0.1])  # where OFFBOARD began; setpoints are offset by it
    traj = get_profile("hover", hold_s=1.0)
    ticks = [
        SimpleNamespace(
            state="RUNNING",
            est=SimpleNamespace(pos_ned_m=origin.copy()),  # stayed on the ground
            setpoint=SimpleNamespace(pos_ned_m=traj.sample(t).pos_ned_m + origin),
        )
        for t in np.arange(0.0, traj.duration_s, 0.1)
    ]
    reason = flight_outcome(ticks, origin, "hover")
    assert reason is not None and reason.startswith("never left the ground: reached 0.00 m")
    # only the newest ticks kept: the climb is not judged, the tracking still is (z RMS < 1 m)
    assert flight_outcome(ticks, origin, "hover", all_ticks=False) is None
    for tick in ticks:  # flown as commanded
        tick.est.pos_ned_m = tick.setpoint.pos_ned_m
    assert flight_outcome(ticks, origin, "hover") is None
