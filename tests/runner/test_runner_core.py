"""ControllerRunner logic: every exit path ends with zero outputs and a disarmed vehicle.

These use the small in-process vehicle of ``fakes.py`` where the real simulated vehicle cannot
provoke the case on demand; ``test_fly_sim.py`` flies the real one over MAVLink.
"""

from __future__ import annotations

import time

import pytest
from mcap.reader import make_reader

from flight.errors import SafetyError
from flight.log.recorder import Recorder
from flight.runner import (
    ControllerRunner,
    LandingConfig,
    RunnerState,
    StartConfig,
    Termination,
    WatchdogConfig,
)
from flight.trajectory.profiles import hover_profile
from flight.types import ActuatorInputs

from .fakes import AltitudeController, FakeVehicle

# Timing is not the subject here (the watchdog's own tests are pure): tolerate a loaded CI box.
TOLERANT = WatchdogConfig(overrun_periods=10.0, overrun_abort_count=20, hang_abort_s=0.4)
FAST = dict(landing=LandingConfig(ramp_s=0.3), start=StartConfig(preroll_s=0.1), watchdog=TOLERANT)


@pytest.fixture
def vehicle():
    v = FakeVehicle()
    time.sleep(0.05)  # first telemetry
    yield v
    v.close()


def make(vehicle, controller=None, traj=None, **kw):
    traj = traj or hover_profile(altitude_m=0.5, climb_rate_m_s=1.0, hold_s=0.5)
    return ControllerRunner(vehicle, controller or AltitudeController(), traj, **{**FAST, **kw})


def fly(runner, timeout_s=10.0):
    runner.check()
    runner.arm()
    runner.start()
    result = runner.wait(timeout_s)
    assert result is not None, "runner did not finish"
    return result


def assert_safe(vehicle, result):
    assert vehicle.last_command == ActuatorInputs.zero()
    assert not vehicle.armed and vehicle.disarm_calls
    assert result.outputs_zeroed and result.disarmed
    assert result.state.final


def test_hover_completes_lands_and_disarms(vehicle):
    runner = make(vehicle)
    result = fly(runner)
    assert result.termination is Termination.COMPLETED, result.reason
    assert result.state is RunnerState.DISARMED and result.success
    assert_safe(vehicle, result)
    flying = [t for t in result.ticks if t.state == "RUNNING"]
    # it climbed: the fake plant reached most of the 0.5 m reference
    assert min(t.est.pos_ned_m[2] for t in flying) < -0.3
    # pre-offboard stream: zero commands only, before any non-zero one
    first_nonzero = next(i for i, (_, u) in enumerate(vehicle.commands) if u.u1 > 0)
    assert first_nonzero >= 10
    # the landing ramp ends at (almost) zero thrust before the final zero
    ramp = [t.command.u1 for t in result.ticks if t.state == "LANDING"]
    assert ramp and ramp[-1] < 0.1 * max(ramp)
    assert vehicle.disarm_calls[-1] is False  # graceful end: normal disarm


def test_start_without_arm_is_refused_with_a_hint(vehicle):
    runner = make(vehicle)
    runner.check()
    with pytest.raises(SafetyError, match="arm first"):
        runner.start()
    assert not vehicle.armed and not vehicle.commands


def test_stop_mid_flight_zeroes_and_force_disarms(vehicle):
    runner = make(vehicle, traj=hover_profile(altitude_m=0.5, climb_rate_m_s=1.0, hold_s=5.0))
    runner.check()
    runner.arm()
    runner.start()
    _wait_state(runner, RunnerState.RUNNING)
    time.sleep(0.3)
    runner.stop("test stop")
    result = runner.wait(5.0)
    assert result is not None and result.termination is Termination.STOPPED
    assert result.state is RunnerState.ABORTED and "test stop" in result.reason
    assert_safe(vehicle, result)
    assert vehicle.disarm_calls[-1] is True


def test_hold_then_land(vehicle):
    runner = make(vehicle, traj=hover_profile(altitude_m=0.5, climb_rate_m_s=1.0, hold_s=20.0))
    runner.check()
    runner.arm()
    runner.start()
    _wait_state(runner, RunnerState.RUNNING)
    time.sleep(0.8)
    runner.hold()
    _wait_state(runner, RunnerState.HOLDING)
    time.sleep(0.3)
    runner.land()
    result = runner.wait(10.0)
    assert result is not None and result.termination is Termination.LANDED_ON_REQUEST
    assert_safe(vehicle, result)
    states = [t.state for t in result.ticks]
    assert states.index("HOLDING") < states.index("LANDING")
    held = [t for t in result.ticks if t.state == "HOLDING"]
    assert len({tuple(t.setpoint.pos_ned_m) for t in held}) == 1  # one fixed hold point


def test_telemetry_loss_aborts_by_watchdog(vehicle):
    runner = make(vehicle, traj=hover_profile(altitude_m=0.5, climb_rate_m_s=1.0, hold_s=5.0))
    runner.check()
    runner.arm()
    runner.start()
    _wait_state(runner, RunnerState.RUNNING)
    time.sleep(0.3)
    vehicle.send_telemetry = False
    result = runner.wait(5.0)
    assert result is not None and result.termination is Termination.WATCHDOG
    assert "telemetry lost" in result.reason
    assert_safe(vehicle, result)
    assert "HOLD" in {t.verdict for t in result.ticks}  # stale first held, then aborted


def test_nan_telemetry_aborts(vehicle):
    vehicle.nan_from_t_s = 1.0
    runner = make(vehicle, traj=hover_profile(altitude_m=0.5, climb_rate_m_s=1.0, hold_s=5.0))
    result = fly(runner)
    assert result.termination is Termination.WATCHDOG and "not finite" in result.reason
    assert_safe(vehicle, result)


def test_hung_controller_is_caught_by_the_guard(vehicle):
    ctrl = AltitudeController(hang_at_s=0.5)
    runner = make(vehicle, controller=ctrl, traj=hover_profile(0.5, 1.0, 5.0))
    runner.check()
    runner.arm()
    runner.start()
    _wait_state(runner, RunnerState.RUNNING)
    deadline = time.monotonic() + 3.0
    while vehicle.armed and time.monotonic() < deadline:
        time.sleep(0.02)
    # the loop is still stuck in update(), yet the vehicle is safe
    assert not vehicle.armed and vehicle.last_command == ActuatorInputs.zero()
    assert runner.state is not RunnerState.DISARMED
    ctrl.release.set()
    result = runner.wait(5.0)
    assert result is not None and result.termination is Termination.WATCHDOG
    assert "hung" in result.reason
    assert_safe(vehicle, result)
    # no non-zero command got out after the guard fired
    assert all(u == ActuatorInputs.zero() for _, u in vehicle.commands[-3:])


def test_offboard_refused_ends_disarmed():
    v = FakeVehicle(refuse_offboard=True)
    try:
        time.sleep(0.05)
        result = fly(make(v))
        assert result.termination is Termination.VEHICLE_REFUSED and "OFFBOARD" in result.reason
        assert_safe(v, result)
    finally:
        v.close()


def test_stop_before_start_disarms(vehicle):
    runner = make(vehicle)
    runner.check()
    runner.arm()
    runner.stop()
    result = runner.wait(1.0)
    assert result is not None and result.termination is Termination.STOPPED
    assert_safe(vehicle, result)


def test_status_and_subscribers(vehicle):
    runner = make(vehicle)
    seen = []
    runner.subscribe(seen.append)
    runner.subscribe(lambda rec: 1 / 0)  # a broken UI callback is dropped, the flight goes on
    result = fly(runner)
    assert result.termination is Termination.COMPLETED
    assert len(seen) == len(result.ticks)
    st = runner.status()
    assert st.state is RunnerState.DISARMED and st.termination is Termination.COMPLETED
    assert st.n_ticks == len(result.ticks)


def test_every_tick_is_logged_to_mcap(vehicle, tmp_path):
    path = tmp_path / "flight.mcap"
    with Recorder(path, "flight", {"config": {"rate_hz": 100}}) as rec:
        result = fly(make(vehicle, recorder=rec))
    assert result.termination is Termination.COMPLETED
    counts: dict[str, int] = {}
    with open(path, "rb") as f:
        for _, channel, _ in make_reader(f).iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    n = len(result.ticks)
    for topic in ("/state", "/reference", "/command", "/timing", "/pose"):
        assert counts[topic] == n, topic
    assert counts["/controller"] == sum(1 for t in result.ticks if t.diagnostics)
    assert counts["/events"] >= 5  # CHECKED, ARMED, STARTING, RUNNING, LANDING, final


def _wait_state(runner, state, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while runner.state is not state:
        assert time.monotonic() < deadline, f"runner stuck in {runner.state}"
        assert not runner.state.final, runner.status().reason
        time.sleep(0.01)


class _AttitudeTrajectory:
    """A fixture-like reference: position fixed, attitude commanded (thesis eq. 4.7)."""

    duration_s = 1.0

    def sample(self, t_s):
        import numpy as np

        from flight.types import Setpoint

        return Setpoint(t_s=t_s, pos_ned_m=np.zeros(3), attitude_cmd_rad=(0.0, 1.5708, 0.0))


def test_attitude_command_is_kept_through_hold_and_landing(vehicle):
    runner = make(vehicle, traj=_AttitudeTrajectory())
    result = fly(runner)
    assert result.termination is Termination.COMPLETED
    landing = [t for t in result.ticks if t.state == "LANDING"]
    assert landing and all(t.setpoint.attitude_cmd_rad == (0.0, 1.5708, 0.0) for t in landing)


class _FullThrust(AltitudeController):
    def update(self, est, sp):
        from flight.types import ControllerOutput

        return ControllerOutput(ActuatorInputs(1.0, 0.0, 0.0, 0.0))


def test_leaving_the_flight_area_aborts(vehicle):
    result = fly(make(vehicle, controller=_FullThrust(), traj=hover_profile(0.5, 1.0, 10.0)))
    assert result.termination is Termination.WATCHDOG and "left the flight area" in result.reason
    assert_safe(vehicle, result)
    # it stopped near the fence top (0.5 m + 3 m margin), not far beyond it
    top = min(t.est.pos_ned_m[2] for t in result.ticks if t.est is not None)
    assert -4.5 < top < -3.0


def test_tick_history_is_bounded_but_statistics_cover_every_tick(vehicle):
    """An hour-long run must not hold every tick in memory; the figures still cover the run."""
    runner = make(vehicle, max_history_ticks=50)
    result = fly(runner)
    assert result.termination is Termination.COMPLETED, result.reason
    assert len(result.ticks) == 50 and len(runner.history()) == 50
    assert result.n_ticks > 100 and result.ticks_dropped == result.n_ticks - 50
    assert runner.status().n_ticks == result.n_ticks
    assert result.timing.n_ticks == result.n_ticks  # lateness of every tick, not the kept 50
    assert result.ticks[-1].state in ("LANDING", "DISARMED")  # the newest are kept
    # wall time from the first tick of the run, not of the kept window
    assert result.wall_s > result.ticks[-1].wall_s - result.ticks[0].wall_s
    with pytest.raises(SafetyError, match="max_history_ticks"):
        make(vehicle, max_history_ticks=0)


def test_refused_realtime_priority_is_reported_and_the_flight_goes_on(vehicle):
    runner = make(vehicle, realtime_priority=150)  # outside 1..99: the kernel refuses it
    result = fly(runner)
    assert result.termination is Termination.COMPLETED, result.reason
    assert runner.realtime_refused is not None
    assert runner.realtime_refused.startswith("real-time priority 150 refused")
    assert make(vehicle).realtime_refused is None
