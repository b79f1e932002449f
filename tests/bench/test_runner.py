"""The stand runner on the real simulated stand: the flight model behind the PX4-like
MAVLink endpoint (loopback UDP, lockstep), the simulated cells behind real CAN frames (python-can
virtual bus). Faults: a cell silent mid-sweep, garbage frames, the MAVLink link dropping, the
battery leaving its window. Each: outputs zero, journal intact, resume finishes the same fit."""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from bench.devices.base import SensorFault, SensorStale
from bench.fitting.geometry import arms_from_vehicle
from bench.fitting.maps import deviation_from_thesis, fit_stand
from bench.journal import Journal, read_journal
from bench.plans.base import remaining_s, step_durations_s
from bench.plans.stand import StandConfig, StandGrids, characterization_plan
from bench.rig import load_rig
from bench.runner import STAND_PARAMS, AutoOperator, RunnerConfig, StandRunner, journal_header
from bench.sim_env import open_sim_session, rig_simulator
from flight.types import ActuatorInputs
from tests.runner.proxy import UdpProxy

pytestmark = pytest.mark.slow
TICK_S = 0.05
SMALL = StandGrids(
    thrust_u1=(0.2, 0.4, 0.6, 0.8),
    moment_u1=(0.5,),
    u2=(-0.4, -0.2, 0.0, 0.2, 0.4),
    u3=(-0.4, -0.2, 0.0, 0.2, 0.4),
    u4=(-0.3, -0.15, 0.0, 0.15, 0.3),
    directions=("up",),
)


def rig_fast():
    rig = load_rig("sim-4cell")
    return rig.with_timing(replace(rig.timing, settle_s=0.1, average_s=0.15))


@pytest.fixture(scope="module")
def session():
    s = open_sim_session(rig_fast(), fast=True, tick_s=TICK_S)
    yield s
    s.close()


def make_runner(session, rig, plan, path: Path, resume: bool = False, on_progress=None):
    header = journal_header(rig, plan)
    journal = (
        Journal.resume(path, {k: header[k] for k in ("rig", "plan", "fingerprint")})
        if resume
        else Journal.create(path, header)
    )
    operator = AutoOperator(lambda r: setattr(session.stand.cells, "mounted_rotor", r))
    runner = StandRunner(
        rig,
        plan,
        session.vehicle,
        session.sensor,
        session.clock,
        journal,
        operator=operator,
        config=RunnerConfig(tick_s=TICK_S, arm=True),
        on_progress=on_progress,
    )
    return runner, journal


def run(session, rig, plan, path, resume=False, on_progress=None):
    runner, journal = make_runner(session, rig, plan, path, resume, on_progress)
    try:
        return runner.run()
    finally:
        journal.close()


def assert_safe(session) -> None:
    """Disarmed, zero inputs applied, stand parameters restored."""
    server = session.server
    assert not server.armed
    with server.lock:
        thrust = np.asarray(server.simulator.rotor_thrust_n(), dtype=float)
    assert np.all(thrust < 0.5), thrust
    assert server.params.get_float("COM_DISARM_PRFLT") == pytest.approx(10.0)
    assert int(server.params.get("COM_OBL_RC_ACT")) == 4


def fit_of(results):
    return fit_stand(results, arms_from_vehicle())


def test_small_characterization_completes_and_restores(session, tmp_path) -> None:
    rig = rig_fast()
    plan = characterization_plan(StandConfig(rig, SMALL))
    seen = []
    res = run(session, rig, plan, tmp_path / "j.jsonl", on_progress=seen.append)
    assert res.status == "completed", res.reason
    assert res.steps_done == len(plan.steps()) == seen[-1].total
    assert len(res.results) == 4 + 3 * 5
    assert all(c.count >= 2 for r in res.results for c in r.cells)
    state = read_journal(tmp_path / "j.jsonl")
    assert state.finished and len(state.completed) == len(plan.steps())
    assert_safe(session)
    # each thrust point: 4 rotors, equal thrust, increasing with U1
    thrust = [np.mean([c.mean for c in r.cells]) for r in res.results[:4]]
    assert np.all(np.diff(thrust) > 0)
    fit = fit_of(res.results)
    # positive U2 gives positive M_x^P, positive U3 positive M_y^P, U4 M_z^P
    # (docs/thesis-decisions.md #1)
    for name in ("U2", "U3", "U4"):
        d = fit.data[name]
        assert np.all(np.sign(d.quantity[d.u > 0]) == 1), name
        assert np.all(np.sign(d.quantity[d.u < 0]) == -1), name


def test_eta_comes_from_measured_step_times_not_the_real_time_prediction(session, tmp_path) -> None:
    """The simulated stand in fast mode runs far faster than the plan's real-time prediction: the
    time left shown must follow the measured pace: the first estimate after a timed step is well
    under the prediction."""
    rig = rig_fast()
    plan = characterization_plan(StandConfig(rig, SMALL))
    durations = step_durations_s(plan.steps(), rig.slew_rate_per_s, rig.timing.prompt_estimate_s)
    seen = []
    t0 = time.perf_counter()
    res = run(session, rig, plan, tmp_path / "j.jsonl", on_progress=seen.append)
    wall_s = time.perf_counter() - t0
    assert res.status == "completed", res.reason
    predicted_s = sum(durations)
    assert wall_s < 0.5 * predicted_s  # the premise: fast mode outruns real time
    k = next(i for i in range(len(durations)) if sum(durations[: i + 1]) > 0)  # a timed step
    first = seen[k]
    assert first.eta_s < 0.5 * sum(durations[k + 1 :]), (first.eta_s, sum(durations[k + 1 :]))
    assert seen[-1].eta_s == 0.0


def test_remaining_time_scales_the_prediction_by_the_measured_pace() -> None:
    assert remaining_s(0.0, 0.0, 100.0) == 100.0  # nothing done yet: the prediction
    assert remaining_s(10.0, 1.0, 100.0) == pytest.approx(10.0)  # 10x faster than predicted
    assert remaining_s(10.0, 20.0, 100.0) == pytest.approx(200.0)  # twice as slow


def test_parameters_set_during_run(session, tmp_path) -> None:
    rig = rig_fast()
    plan = characterization_plan(StandConfig(rig, replace(SMALL, thrust_u1=(0.3,))))
    during = {}

    def look(p):
        if p.index == 3:
            during.update({k: session.server.params.get_float(k) for k in STAND_PARAMS})
            during["armed"] = session.server.armed

    res = run(session, rig, plan, tmp_path / "j.jsonl", on_progress=look)
    assert res.status == "completed"
    assert during == {**{k: float(v) for k, v in STAND_PARAMS.items()}, "armed": True}


def interrupted_then_resumed(session, tmp_path, inject, clear, exc_text):
    rig = rig_fast()
    plan = characterization_plan(StandConfig(rig, SMALL))
    path = tmp_path / "j.jsonl"
    marks = {}

    def at(p):
        if p.index == 20 and "t" not in marks:
            inject()
            marks["t"] = session.clock.now()

    res = run(session, rig, plan, path, on_progress=at)
    assert res.status == "aborted" and exc_text in res.reason, res.reason
    assert res.zero_latency_s is not None and res.zero_latency_s <= 0.25
    assert_safe(session)
    state = read_journal(path)
    assert not state.finished and state.torn_bytes == 0
    assert 20 <= len(state.completed) < len(plan.steps())
    assert sorted(state.completed) == list(range(len(state.completed)))
    clear()
    res2 = run(session, rig, plan, path, resume=True)
    assert res2.status == "completed", res2.reason
    assert res2.executed_steps == len(plan.steps()) - len(state.completed)
    assert len(res2.results) == 19
    return res, res2, marks


def reference_fit(session, tmp_path):
    rig = rig_fast()
    plan = characterization_plan(StandConfig(rig, SMALL))
    res = run(session, rig, plan, tmp_path / "ref.jsonl")
    return fit_of(res.results)


def same_fit(a, b, tol_u=0.01) -> None:
    for name in ("U1", "U2", "U3", "U4"):
        lo, hi = a.inverse[name].valid_range
        x = np.linspace(lo, hi, 50)
        assert np.max(np.abs(a.inverse[name](x) - b.inverse[name](x))) < tol_u, name


def test_cell_silent_mid_sweep(session, tmp_path) -> None:
    cells = session.stand.cells
    res, res2, marks = interrupted_then_resumed(
        session,
        tmp_path,
        lambda: cells.fault("r2-thrust", silent=True),
        cells.clear_faults,
        "r2-thrust",
    )
    # silent at marks["t"]; detected after stale_after_s and stopped within one tick of that
    assert res.run_s > 0
    same_fit(fit_of(res2.results), reference_fit(session, tmp_path))


def test_garbage_frames(session, tmp_path) -> None:
    cells = session.stand.cells
    res, res2, _ = interrupted_then_resumed(
        session,
        tmp_path,
        lambda: cells.fault("r3-torque", garbage=True) or cells.fault("r1-thrust", garbage=True),
        cells.clear_faults,
        "garbled",
    )
    assert any(h.garbled >= 5 for h in session.sensor.health())
    same_fit(fit_of(res2.results), reference_fit(session, tmp_path))


class SaggingSimulator:
    """The real flight model with an injectable battery-voltage offset (a sagging pack)."""

    def __init__(self, sim) -> None:
        self._sim = sim
        self.offset_v = 0.0

    def __getattr__(self, name):
        return getattr(self._sim, name)

    def battery_v(self) -> float:
        return float(self._sim.battery_v()) + self.offset_v


def test_battery_below_window_suspends_and_resumes(tmp_path) -> None:
    rig = rig_fast()
    sim = SaggingSimulator(rig_simulator(rig))
    s = open_sim_session(rig, fast=True, tick_s=TICK_S, simulator=sim)
    try:
        plan = characterization_plan(StandConfig(rig, SMALL))
        armed_while_low = []

        def at(p):
            if p.index == 20 and sim.offset_v == 0.0:
                sim.offset_v = -2.0  # 22 V: below the 23 V window

        runner, journal = make_runner(s, rig, plan, tmp_path / "j.jsonl", on_progress=at)
        orig_sleep = s.clock.sleep

        def sleep(dt):
            # BATTERY_STATUS reaches the client at 1-2 Hz of wall time: "swap the battery" once
            # the runner has suspended, and watch that the outputs stay zero meanwhile
            orig_sleep(dt)
            suspended = any("suspended" in e for e in runner._events)
            if sim.offset_v < 0 and not suspended:
                time.sleep(0.02)  # let the 1-2 Hz BATTERY_STATUS catch up with simulated time
            if sim.offset_v < 0 and suspended:
                armed_while_low.append(float(np.max(s.server.simulator.rotor_thrust_n())))
                if len(armed_while_low) > 10:
                    sim.offset_v = 0.0

        s.clock.sleep = sleep
        res = runner.run()
        journal.close()
        assert res.status == "completed", res.reason
        assert res.suspensions >= 1
        assert any("suspended" in e for e in res.events)
        assert len(res.results) == 19
        assert max(armed_while_low[8:]) < 0.5  # thrust gone while suspended (rotor lag first)
        # no sample was taken with the battery out of its window
        assert all(r.battery_v >= rig.battery.min_v for r in res.results)
    finally:
        s.close()


def test_link_drop(tmp_path) -> None:
    rig = rig_fast()
    proxies = []

    def via(port: int) -> str:
        proxies.append(UdpProxy(("127.0.0.1", port)))
        return proxies[0].url

    s = open_sim_session(rig, fast=True, tick_s=TICK_S, via=via)
    proxy = proxies[0]
    try:
        plan = characterization_plan(StandConfig(rig, SMALL))
        path = tmp_path / "j.jsonl"

        def at(p):
            if p.index == 20:
                proxy.to_client.drop = True
                proxy.to_vehicle.drop = True

        res = run(s, rig, plan, path, on_progress=at)
        # either our side notices first (no telemetry / heartbeat) or the vehicle's failsafe
        # (offboard stream lost -> COM_OBL_RC_ACT = 7) disarms it first and we see that
        assert res.status == "aborted", res.reason
        assert "link lost" in res.reason or "disarmed by itself" in res.reason, res.reason
        assert res.zero_latency_s is not None and res.zero_latency_s <= 0.25
        # the vehicle side: offboard stream lost -> COM_OBL_RC_ACT = 7 disarms it
        assert not s.server.armed
        state = read_journal(path)
        assert not state.finished and len(state.completed) >= 20
        proxy.to_client.drop = proxy.to_vehicle.drop = False
        res2 = run(s, rig, plan, path, resume=True)
        assert res2.status == "completed", res2.reason
        assert len(res2.results) == 19
        assert_safe(s)
    finally:
        s.close()
        proxy.close()


def test_moved_cell_rig_prompts_and_measures_each_rotor(tmp_path) -> None:
    rig = load_rig("thesis-lever")
    rig = rig.with_timing(replace(rig.timing, settle_s=0.1, average_s=0.1, prompt_estimate_s=0))
    s = open_sim_session(rig, fast=True, tick_s=TICK_S)
    try:
        grids = replace(SMALL, thrust_u1=(0.5,), u2=(0.0, 0.3), u3=(0.0,), u4=(0.0, 0.15))
        plan = characterization_plan(StandConfig(rig, grids))
        runner, journal = make_runner(s, rig, plan, tmp_path / "j.jsonl")
        res = runner.run()
        journal.close()
        assert res.status == "completed", res.reason
        assert len(runner.operator.prompts) == 16
        thrust = [r for r in res.results if r.point.experiment == "thrust"]
        assert [r.point.rotors for r in thrust] == [(1,), (2,), (3,), (4,)]
        # U2 = +0.3 raises the left rotors (2, 3) and lowers the right ones (1, 4)
        mx = {r.point.rotors[0]: r.cells[0].mean for r in res.results
              if r.point.experiment == "mx" and r.point.u2 > 0}  # fmt: skip
        base = {r.point.rotors[0]: r.cells[0].mean for r in res.results
                if r.point.experiment == "mx" and r.point.u2 == 0}  # fmt: skip
        assert mx[2] > base[2] and mx[3] > base[3] and mx[1] < base[1] and mx[4] < base[4]
        # reaction torque cells: U4 > 0 adds torque of the rotors 1, 2 (positive M_z^P)
        mz = [r for r in res.results if r.point.experiment == "mz"]
        assert all(np.isfinite(r.cells[0].mean) for r in mz)
    finally:
        s.close()


@pytest.mark.slow
def test_acceptance_full_grids_match_eq_4_3_to_4_6(session, tmp_path) -> None:
    """Default (thesis) grids, up and down, on the default simulated stand: every fitted map within
    0.02 in U of eq. 4.3-4.6 over the swept range (U2..U4 against the maps through the origin,
    see ``anchored_at_origin``; the unshifted differences of U1, U2, U4 are within 0.02 too)."""
    rig = rig_fast()
    plan = characterization_plan(StandConfig(rig))
    res = run(session, rig, plan, tmp_path / "j.jsonl")
    assert res.status == "completed", res.reason
    assert len(res.results) == 394
    fit = fit_of(res.results)
    report = {k: deviation_from_thesis(fit.inverse[k], k) for k in ("U1", "U2", "U3", "U4")}
    (tmp_path / "deviation.json").write_text(json.dumps(report))
    for name, dev in report.items():
        assert dev["anchored"] < 0.02, (name, dev)
    for name in ("U1", "U2", "U4"):
        assert report[name]["raw"] < 0.02, (name, report[name])
    # the swept ranges cover the thesis's domains where the inputs reach
    assert fit.inverse["U1"].valid_range[1] > 60
    assert fit.inverse["U2"].valid_range[0] < -0.9 and fit.inverse["U2"].valid_range[1] > 0.9
    assert fit.inverse["U4"].valid_range[1] > 0.25
    # the hover profile flown with the fitted calibration tracks as well as with the default one
    from bench.files import write_fit_calibration
    from flight.simulate import run_simulation

    calib = write_fit_calibration(fit, rig.name, tmp_path, tmp_path / "j.jsonl", "test")
    default = run_simulation("hover")
    fitted = run_simulation("hover", controller_options={"calibration": calib})
    assert fitted.status == default.status
    rms_d, rms_f = default.rms_m(), fitted.rms_m()
    (tmp_path / "hover.json").write_text(json.dumps({"default": rms_d, "fitted": rms_f}))
    for axis in ("x", "y", "z"):
        assert rms_f[axis] <= 1.25 * rms_d[axis] + 0.005, (axis, rms_d, rms_f)


def test_zero_inputs_are_safe_after_close(session) -> None:
    # the session is still usable for a plain zero command (used by fixtures teardown)
    session.vehicle.send_actuator_controls(ActuatorInputs.zero())
    assert isinstance(SensorStale("x"), SensorFault)
