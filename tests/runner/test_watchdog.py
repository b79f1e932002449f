"""Pure watchdog and state-machine tests: each check trips on its own input and names its cause."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from flight.errors import ConfigError, SafetyError
from flight.runner.states import RunnerState, Termination, can_transition, transition
from flight.runner.watchdog import (
    TickObservation,
    Verdict,
    WatchdogConfig,
    WatchdogState,
    assess,
    quat_angle_rad,
)
from flight.types import StateEstimate

CFG = WatchdogConfig()
PERIOD = 0.01


def est(t_s=0.0, pos=(0.0, 0.0, -1.0), vel=(0.0, 0.0, 0.0), q=(1.0, 0.0, 0.0, 0.0), w=(0, 0, 0)):
    return StateEstimate(
        t_s=t_s,
        pos_ned_m=np.array(pos, dtype=float),
        vel_ned_m_s=np.array(vel, dtype=float),
        q_wxyz=np.array(q, dtype=float),
        omega_frd_rad_s=np.array(w, dtype=float),
    )


def obs(e, now=10.0, age=0.001, lateness=0.0):
    return TickObservation(
        now_s=now, period_s=PERIOD, lateness_s=lateness, est=e, received_s=now - age
    )


def run(samples, cfg=CFG):
    """Feed (estimate, age, lateness) triples; return the decisions."""
    state = WatchdogState()
    out = []
    for k, (e, age, late) in enumerate(samples):
        state, d = assess(cfg, state, obs(e, now=10.0 + k * PERIOD, age=age, lateness=late))
        out.append(d)
    return out


def test_fresh_valid_telemetry_is_ok_and_usable():
    (d,) = run([(est(), 0.001, 0.0)])
    assert d.verdict is Verdict.OK and d.use_sample and d.reason == ""


def test_no_telemetry_aborts():
    state, d = assess(CFG, WatchdogState(), obs(None))
    assert d.verdict is Verdict.ABORT and "no telemetry" in d.reason


@pytest.mark.parametrize(
    ("age", "verdict", "word"),
    [(0.02, Verdict.OK, ""), (0.1, Verdict.HOLD, "stale"), (0.6, Verdict.ABORT, "lost")],
)
def test_age_holds_then_aborts(age, verdict, word):
    (d,) = run([(est(), age, 0.0)])
    assert d.verdict is verdict
    assert word in d.reason
    assert d.use_sample is (verdict is Verdict.OK)


@pytest.mark.parametrize(
    ("field", "kwargs"),
    [
        ("pos_ned_m", {"pos": (0.0, math.nan, -1.0)}),
        ("vel_ned_m_s", {"vel": (math.inf, 0.0, 0.0)}),
        ("q_wxyz", {"q": (math.nan, 0.0, 0.0, 0.0)}),
        ("omega_frd_rad_s", {"w": (0.0, 0.0, -math.inf)}),
        ("t_s", {"t_s": math.nan}),
    ],
)
def test_non_finite_telemetry_aborts_naming_the_field(field, kwargs):
    (d,) = run([(est(**kwargs), 0.001, 0.0)])
    assert d.verdict is Verdict.ABORT
    assert field in d.reason and "not finite" in d.reason


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"q": (0.5, 0.0, 0.0, 0.0)}, "|q_wxyz|"),
        ({"vel": (0.0, 0.0, 50.0)}, "speed"),
        ({"w": (0.0, 80.0, 0.0)}, "body rate"),
    ],
)
def test_unphysical_values_abort(kwargs, word):
    (d,) = run([(est(**kwargs), 0.001, 0.0)])
    assert d.verdict is Verdict.ABORT and word in d.reason


def test_position_jump_is_rejected_then_aborts_when_it_persists():
    good = [(est(t_s=k * PERIOD), 0.001, 0.0) for k in range(3)]
    jumped = [(est(t_s=(3 + k) * PERIOD, pos=(5.0, 0.0, -1.0)), 0.001, 0.0) for k in range(5)]
    decisions = run(good + jumped)
    assert all(d.verdict is Verdict.OK for d in decisions[:3])
    assert [d.verdict for d in decisions[3:7]] == [Verdict.HOLD] * 4
    assert not any(d.use_sample for d in decisions[3:])
    assert decisions[7].verdict is Verdict.ABORT and "position moved" in decisions[7].reason


def test_single_position_glitch_recovers():
    samples = [(est(t_s=0.0), 0.001, 0.0), (est(t_s=0.01, pos=(3.0, 0, -1)), 0.001, 0.0)]
    samples += [(est(t_s=0.02), 0.001, 0.0)]
    decisions = run(samples)
    assert [d.verdict for d in decisions] == [Verdict.OK, Verdict.HOLD, Verdict.OK]


def test_attitude_jump_is_rejected():
    flip = (0.0, 1.0, 0.0, 0.0)  # 180 deg about x in 10 ms
    decisions = run([(est(t_s=0.0), 0.001, 0.0), (est(t_s=0.01, q=flip), 0.001, 0.0)])
    assert decisions[1].verdict is Verdict.HOLD and "attitude turned" in decisions[1].reason


def test_fast_but_physical_motion_is_not_a_jump():
    # 10 m/s for 10 ms and a 20 rad/s roll: allowed
    a = np.radians(20 * 0.01 * 180 / np.pi)
    q = (np.cos(a / 2), np.sin(a / 2), 0.0, 0.0)
    decisions = run(
        [
            (est(t_s=0.0), 0.001, 0.0),
            (est(t_s=0.01, pos=(0.1, 0, -1), vel=(10, 0, 0), q=q), 0.001, 0.0),
        ]
    )
    assert [d.verdict for d in decisions] == [Verdict.OK, Verdict.OK]


def test_time_going_back_is_a_jump():
    decisions = run([(est(t_s=1.0), 0.001, 0.0), (est(t_s=0.5), 0.001, 0.0)])
    assert decisions[1].verdict is Verdict.HOLD and "time went back" in decisions[1].reason


OVERRUN = WatchdogConfig(overrun_periods=2.0, overrun_abort_count=3)


def test_overruns_hold_then_abort_after_n_in_a_row():
    late = 3 * PERIOD  # beyond 2 periods
    samples = [(est(t_s=k * PERIOD), 0.001, late) for k in range(3)]
    decisions = run(samples, OVERRUN)
    assert [d.verdict for d in decisions] == [Verdict.HOLD, Verdict.HOLD, Verdict.ABORT]
    assert "overrun 3 ticks in a row" in decisions[2].reason


def test_overrun_counter_resets_on_a_punctual_tick():
    late = 3 * PERIOD
    pattern = [late, late, 0.0, late, late, 0.0]
    decisions = run([(est(t_s=k * PERIOD), 0.001, x) for k, x in enumerate(pattern)], OVERRUN)
    assert Verdict.ABORT not in [d.verdict for d in decisions]


def test_a_stall_aborts_at_once():
    (d,) = run([(est(), 0.001, CFG.hang_abort_s + 0.1)])
    assert d.verdict is Verdict.ABORT and "stalled" in d.reason


def test_most_severe_verdict_wins():
    # late by one overrun (HOLD) and NaN telemetry (ABORT)
    (d,) = run([(est(pos=(math.nan, 0, 0)), 0.001, 4 * PERIOD)])
    assert d.verdict is Verdict.ABORT and "not finite" in d.reason


@given(
    age=st.floats(0, 2),
    late=st.floats(0, 1),
    x=st.one_of(st.floats(-1e6, 1e6), st.sampled_from([math.nan, math.inf, -math.inf])),
)
def test_never_ok_when_anything_is_out_of_bounds(age, late, x):
    (d,) = run([(est(pos=(x, 0.0, 0.0)), age, late)])
    seen_age = 10.0 - (10.0 - age)  # the age as the watchdog computes it (float rounding)
    bad = seen_age > CFG.stale_hold_s or late > CFG.overrun_periods * PERIOD
    bad = bad or not math.isfinite(x)
    if bad:
        assert d.verdict is not Verdict.OK and d.reason
    else:
        assert d.verdict is Verdict.OK


def test_config_is_validated():
    with pytest.raises(ConfigError, match="stale_abort_s"):
        WatchdogConfig(stale_hold_s=1.0, stale_abort_s=0.5)
    with pytest.raises(ConfigError, match="max_speed_m_s"):
        WatchdogConfig(max_speed_m_s=math.nan)


def test_quat_angle_ignores_sign():
    q = np.array([0.0, 1.0, 0.0, 0.0])
    assert quat_angle_rad(q, -q) == pytest.approx(0.0, abs=1e-7)
    assert quat_angle_rad(np.array([1.0, 0, 0, 0]), q) == pytest.approx(math.pi)


def test_state_machine_paths():
    s = RunnerState.IDLE
    for nxt in (
        RunnerState.CHECKED,
        RunnerState.ARMED,
        RunnerState.STARTING,
        RunnerState.RUNNING,
        RunnerState.HOLDING,
        RunnerState.LANDING,
        RunnerState.DISARMED,
    ):
        s = transition(s, nxt)
    assert s.final
    with pytest.raises(SafetyError, match="IDLE to ARMED"):
        transition(RunnerState.IDLE, RunnerState.ARMED)  # arming needs the checks first
    assert not can_transition(RunnerState.CHECKED, RunnerState.STARTING)  # no start unarmed
    assert all(can_transition(x, RunnerState.ABORTED) for x in RunnerState if not x.final)
    assert not can_transition(RunnerState.DISARMED, RunnerState.ABORTED)
    assert Termination.COMPLETED.success and not Termination.WATCHDOG.success
