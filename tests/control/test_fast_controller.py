"""The compiled controller (flight.control.fast) against the readable reference, tick by tick.

Both controllers see the same estimate and set point every tick of a closed-loop flight (the
simulator is flown by the reference's output), and must agree on U1..U4, the saturation names and
every diagnostic to 1e-9 relative, on every profile with its gain set, with adaptation off, with
the robust options on, and across a state saved and loaded.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from flight.control import RobustOptions, build_controller
from flight.control.fast import DIAGNOSTICS, FastMracController
from flight.control.studies import DEFAULT_UNCERTAINTY, gain_set_for_profile
from flight.simulate import run_simulation
from flight.types import ControllerOutput, Setpoint, StateEstimate

REL_TOL = 1e-9


def _close(a: float, b: float) -> bool:
    return a == b or abs(a - b) <= REL_TOL * max(1.0, abs(a), abs(b))


class Lockstep:
    """Flies the reference; runs the compiled controller on the same inputs and records the
    first disagreement."""

    def __init__(self, **kwargs: Any) -> None:
        self.ref = build_controller(**kwargs)
        self.fast = build_controller(fast=True, **kwargs)
        assert isinstance(self.fast, FastMracController)
        assert not isinstance(self.ref, FastMracController)
        self.ticks = 0
        self.mismatch: str | None = None
        self.modes: set[float] = set()
        self.saturations: set[str] = set()

    @property
    def rate_hz(self) -> float:
        return self.ref.rate_hz

    def reset(self, est: StateEstimate, sp: Setpoint | None = None) -> None:
        self.ref.reset(est, sp)
        self.fast.reset(est, sp)

    def update(self, est: StateEstimate, sp: Setpoint) -> ControllerOutput:
        a = self.ref.update(est, sp)
        b = self.fast.update(est, sp)
        self.ticks += 1
        self.modes.add(a.diagnostics["mode"])
        self.saturations.update(a.saturated)
        if self.mismatch is None:
            self.mismatch = _difference(a, b, self.ticks)
        return a


def _difference(a: ControllerOutput, b: ControllerOutput, tick: int) -> str | None:
    ua, ub = a.inputs.as_array(), b.inputs.as_array()
    for i in range(4):
        if not _close(float(ua[i]), float(ub[i])):
            return f"tick {tick}: u{i + 1} {ua[i]!r} vs {ub[i]!r}"
    if a.saturated != b.saturated:
        return f"tick {tick}: saturated {a.saturated} vs {b.saturated}"
    if tuple(a.diagnostics) != DIAGNOSTICS or tuple(b.diagnostics) != DIAGNOSTICS:
        return f"tick {tick}: diagnostics keys {tuple(a.diagnostics)} vs {tuple(b.diagnostics)}"
    for key, va in a.diagnostics.items():
        vb = b.diagnostics[key]
        if not (math.isnan(va) and math.isnan(vb)) and not _close(va, vb):
            return f"tick {tick}: {key} {va!r} vs {vb!r}"
    return None


def _fly(profile: str, stand: str = "free", **kwargs: Any) -> Lockstep:
    lock = Lockstep(gain_set=gain_set_for_profile(profile), **kwargs)
    u = DEFAULT_UNCERTAINTY
    run_simulation(
        profile,
        controller=lock,
        stand=stand,
        seed=1,
        mass_scale=u.mass_scale,
        inertia_scale=u.inertia_scale,
        aero_scale=u.aero_scale,
    )
    return lock


@pytest.mark.parametrize(
    ("profile", "stand"),
    [
        ("hover", "free"),
        ("forward", "free"),
        ("transition", "free"),
        ("pendulum-balance", "pendulum"),
        ("pendulum-sine", "pendulum"),
    ],
)
def test_fast_and_reference_agree_tick_by_tick(profile: str, stand: str) -> None:
    lock = _fly(profile, stand)
    assert lock.ticks > 100
    assert lock.mismatch is None, f"{profile}: {lock.mismatch}"
    if profile == "transition":  # the biplane branches were flown, not only hover
        assert lock.modes == {1.0, 2.0}


def test_agree_without_adaptation_and_with_every_robust_option() -> None:
    baseline = _fly("hover", name="baseline")
    assert baseline.mismatch is None, baseline.mismatch
    robust = RobustOptions(
        projection=True,
        projection_bound=0.05,  # small: the projection acts during the flight
        dead_zone=True,
        dead_zone_e0=0.01,
        e_modification=True,
        e_mod_sigma=0.3,
    )
    lock = _fly("forward", robust=robust)
    assert lock.mismatch is None, lock.mismatch
    # the projection held the gains: each column of K_dyn within the bound
    k_dyn = lock.ref.state.k_dyn if lock.ref.state is not None else None
    assert k_dyn is not None
    assert np.all(np.linalg.norm(k_dyn, axis=0) <= 0.05 + 1e-12)


def test_a_difference_is_detected() -> None:
    """The comparison can fail: a compiled controller with a changed gain disagrees."""
    lock = Lockstep(gain_set="hover")
    lock.fast._p[0] *= 1.001  # the compiled controller's mass
    run_simulation("hover", controller=lock, seed=1)
    assert lock.mismatch is not None


def test_state_round_trips_through_the_reference_state() -> None:
    lock = _fly("hover")
    ref_state = lock.ref.state_dict()
    fast_state = lock.fast.state_dict()
    assert ref_state.keys() == fast_state.keys()
    fresh = build_controller(fast=True)
    fresh.load_state_dict(ref_state)
    again = fresh.state_dict()
    assert again["lat_k"] == ref_state["lat_k"]
    assert again["longitudinal"]["k_tilde"] == ref_state["longitudinal"]["k_tilde"]
    assert again["mode"] == ref_state["mode"]


def test_simulate_flies_the_compiled_controller_by_default(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    calls = []
    update = FastMracController.update

    def counted(self: FastMracController, est: StateEstimate, sp: Setpoint) -> ControllerOutput:
        calls.append(1)
        return update(self, est, sp)

    monkeypatch.setattr(FastMracController, "update", counted)
    fast = run_simulation("hover", seed=2)
    assert len(calls) == len(fast.t_s)
    ref = run_simulation("hover", seed=2, fast_controller=False)
    assert len(calls) == len(fast.t_s)  # the reference flew the second run
    assert fast.status == ref.status
    np.testing.assert_allclose(fast.inputs_u, ref.inputs_u, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast.pos_ned_m, ref.pos_ned_m, rtol=1e-9, atol=1e-12)
    assert fast.diagnostics.keys() == ref.diagnostics.keys()


def test_parameters_the_kernel_cannot_hold_give_the_reference() -> None:
    import dataclasses

    from flight.control.calibration_file import load_calibration

    cal = load_calibration()
    m = cal.maps["U1"]
    long_map = dataclasses.replace(m, coefficients=(*m.coefficients, *([0.0] * 9)))
    wide = dataclasses.replace(cal, maps={**cal.maps, "U1": long_map})
    ctl = build_controller(fast=True, calibration=wide)
    assert type(ctl).__name__ == "MracController"
    assert isinstance(build_controller(fast=True), FastMracController)
