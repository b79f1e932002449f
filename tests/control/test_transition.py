"""The transition profile on the uncertain vehicle: out to wing-borne flight and back to hover.

Also the pieces the back-transition needs: the speed gate of the mode switch and the wing-borne
braking pitch (flight.control.controller._brake_pitch).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from flight.control.controller import BIPLANE_THRUST_FLOOR, _brake_pitch
from flight.control.gains import load_gain_set
from flight.control.mode_switch import BIPLANE, QUAD, ModeState, next_mode
from flight.control.studies import DEFAULT_UNCERTAINTY
from flight.simulate import run_simulation
from flight.trajectory.profiles import get_profile


def _longest_run_s(flags: np.ndarray, dt_s: float) -> float:
    best = run = 0
    for flag in flags:
        run = run + 1 if flag else 0
        best = max(best, run)
    return best * dt_s


@pytest.mark.slow
def test_transition_goes_wing_borne_and_returns_to_hover() -> None:
    r = run_simulation("transition", controller="mrac", **DEFAULT_UNCERTAINTY.as_dict())
    assert r.status.value == "completed", r.reason
    modes = np.array([float(m) for m in r.modes])
    dt_s = float(r.t_s[1] - r.t_s[0])
    biplane = modes == BIPLANE
    assert _longest_run_s(biplane, dt_s) >= 10.0  # one uninterrupted wing-borne phase
    assert r.switches() >= 2 and modes[-1] == QUAD  # out and back
    speed = np.linalg.norm(r.vel_ned_m_s, axis=1)
    assert speed[biplane].max() < 20.0  # no speed run-away wing-borne (16 m/s commanded)
    # back in quadcopter hover for the hold (a lateral oscillation of about +-1.5 m remains:
    # measured 2.0 m largest y error, 0.1 m in z), then landed near the landing point
    tr = get_profile("transition")
    hold_t0 = tr.wing_borne_window_s[1] + tr.accel_s + 1.0
    hold = (r.t_s > hold_t0) & (r.t_s < hold_t0 + tr.hold_s - 1.0)
    err = np.abs(r.pos_ned_m - r.pos_sp_ned_m)
    assert np.all(modes[hold] == QUAD)
    assert err[hold, 2].max() < 0.3 and err[hold, :2].max() < 2.5
    assert speed[hold].max() < 5.0
    assert np.linalg.norm(err[-1]) < 2.0


def test_brake_pitch_is_off_by_default_and_bounded() -> None:
    hover = load_gain_set("hover").limits
    tr = load_gain_set("transition").limits
    weight = 23.5
    assert _brake_pitch(hover, -10.0, weight) == 0.0
    floor = BIPLANE_THRUST_FLOOR * weight
    assert _brake_pitch(tr, floor + 1.0, weight) == 0.0  # thrust can do it: no brake
    small, large = _brake_pitch(tr, floor - 1.0, weight), _brake_pitch(tr, -100.0, weight)
    assert 0.0 < small < large == pytest.approx(tr.biplane_brake_pitch_max_rad)
    assert small == pytest.approx(tr.biplane_brake_pitch_rad / weight)


def test_mode_switch_enters_biplane_only_at_speed() -> None:
    gs = replace(load_gain_set("transition").mode_switch, to_biplane_min_speed_m_s=10.0)
    low = gs.to_biplane_below_rad - 0.05
    assert next_mode(gs, ModeState(), low, 0.01, 9.0).mode == QUAD
    assert next_mode(gs, ModeState(), low, 0.01, 11.0).mode == BIPLANE
    assert next_mode(gs, ModeState(), low, 0.01).mode == BIPLANE  # no speed given: pitch only
    back = next_mode(gs, ModeState(BIPLANE), gs.to_quad_above_rad + 0.05, 0.01, 5.0)
    assert back.mode == QUAD  # leaving biplane mode is never speed-gated
