"""The adaptive laws adapt: closed-loop margins over the baseline on the uncertainty suite's
faults, bounded adaptive gains over a long flight, and the rate-loop law running wing-borne."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight.control import build_controller
from flight.control.mode_switch import QUAD
from flight.simulate import SimStatus, run_simulation
from flight.trajectory.profiles import hover_profile
from flight.types import Setpoint, StateEstimate
from flight.uncertainty_suite import SCENARIOS, worst_axis_rms_m

MARGIN = 0.25  # the MRAC's worst-axis RMS at least 25 % below the baseline's


def _pair(case: str) -> tuple[float, float]:
    err = SCENARIOS[case].error
    base = run_simulation("hover", "baseline", seed=0, model_error=err)
    mrac = run_simulation("hover", "mrac", seed=0, model_error=err)
    assert base.status is SimStatus.COMPLETED, base.reason
    assert mrac.status is SimStatus.COMPLETED, mrac.reason
    return worst_axis_rms_m(base), worst_axis_rms_m(mrac)


@pytest.mark.parametrize("case", ["rotor1-75", "cg-z-3cm", "cg-y-2cm"])
def test_mrac_beats_the_baseline_by_the_margin(case: str) -> None:
    base, mrac = _pair(case)
    assert mrac <= (1.0 - MARGIN) * base, f"{case}: MRAC {mrac:.3f} m vs baseline {base:.3f} m"


def test_mrac_survives_the_70_percent_rotor() -> None:
    base, mrac = _pair("rotor1-70")
    assert mrac < base


@pytest.mark.slow
def test_adaptive_gain_norms_stay_bounded_over_120_s() -> None:
    """A 120 s hover with a rotor at 80 %: the gains settle (the last minute's largest norm is
    within 10 % of the first minute's) and the rate loop's stays inside its projection ball."""
    traj = hover_profile(hold_s=116.0)
    err = SCENARIOS["rotor1-80"].error
    r = run_simulation(traj, "mrac", seed=0, model_error=err)
    assert r.status is SimStatus.COMPLETED, r.reason
    assert r.sim_s == pytest.approx(120.0)
    half = len(r.t_s) // 2
    for key in ("k_long_norm", "k_lat_norm", "k_dyn_norm"):
        k = r.diagnostics[key]
        assert np.all(np.isfinite(k)), key
        assert np.max(k[half:]) <= 1.1 * np.max(k[:half]) + 1e-6, key
    bound = 1.5 * math.sqrt(2.0)  # two columns, each within dyn_projection_nm = 1.5
    assert np.max(r.diagnostics["k_dyn_norm"]) <= bound + 1e-6
    assert np.max(r.diagnostics["k_dyn_norm"]) > 0.1  # and it did adapt


def test_rate_loop_adapts_and_acts_in_biplane_mode() -> None:
    """Wing-borne (nose forward, biplane mode) with a roll-rate error: K_dyn moves and its
    moment is applied (eq. 3.86-3.87 with the common P of eq. 3.88)."""
    ctrl = build_controller("mrac", gain_set="hover")  # dyn_biplane_regressor "full"
    # pitch the hover quaternion's thrust axis down to horizontal: body x along north
    q_nose_fwd = np.array([1.0, 0.0, 0.0, 0.0])
    est = StateEstimate(
        t_s=0.0,
        pos_ned_m=np.array([0.0, 0.0, -30.0]),
        vel_ned_m_s=np.array([16.0, 0.0, 0.0]),
        q_wxyz=q_nose_fwd,
        omega_frd_rad_s=np.array([0.4, 0.0, -0.3]),
    )
    sp = Setpoint(
        t_s=0.0, pos_ned_m=np.array([0.0, 0.0, -30.0]), vel_ned_m_s=np.array([16, 0, 0.0])
    )
    ctrl.reset(est, sp)
    assert ctrl.state is not None and ctrl.state.mode.mode != QUAD
    k0 = ctrl.state.k_dyn.copy()
    diags = [ctrl.update(est, sp).diagnostics for _ in range(20)]
    assert ctrl.state.mode.mode != QUAD
    assert np.linalg.norm(ctrl.state.k_dyn - k0) > 1e-4
    assert abs(diags[-1]["moment_x_ad_nm"]) + abs(diags[-1]["moment_z_ad_nm"]) > 1e-4


def test_baseline_does_not_adapt() -> None:
    r = run_simulation("hover", "baseline", seed=0, model_error=SCENARIOS["rotor1-80"].error)
    for key in ("k_long_norm", "k_lat_norm", "k_dyn_norm"):
        assert np.max(r.diagnostics[key]) == 0.0
