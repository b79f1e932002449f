"""flight/control: the thesis's adaptive controllers (Ch. 3), mixers and thrust maps.

``build_controller(name="mrac", gain_set="hover", rate_hz=100, adaptation=True, ...)`` returns a
:class:`flight.types.FlightController`; ``"baseline"`` is the same controller with adaptation off.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from flight.control.adaptive import NO_ROBUST, RobustOptions
from flight.control.controller import (
    ControllerParams,
    ControllerState,
    design,
    initial_controller_state,
    step,
)
from flight.control.gains import GainSet, load_gain_set
from flight.control.mixer import MixerGeometry
from flight.control.serialization import from_dict, to_dict
from flight.control.thrust_maps import Calibration
from flight.errors import ConfigError
from flight.types import ControllerOutput, Setpoint, StateEstimate

CONTROLLER_NAMES = ("mrac", "baseline")
RATE_RANGE_HZ = (50.0, 400.0)

__all__ = [
    "CONTROLLER_NAMES",
    "MracController",
    "RobustOptions",
    "build_controller",
    "load_gain_set",
]


class MracController:
    """:class:`flight.types.FlightController` around the pure :func:`step`.

    Holds only the current :class:`ControllerState` between ticks; ``dt`` is ``1 / rate_hz``.
    """

    def __init__(self, params: ControllerParams, name: str = "mrac") -> None:
        self.params = params
        self.name = name
        self._state: ControllerState | None = None
        self.last_diagnostics: dict[str, float] = {}

    @property
    def rate_hz(self) -> float:
        return self.params.rate_hz

    @property
    def state(self) -> ControllerState | None:
        return self._state

    def reset(self, est: StateEstimate, sp: Setpoint | None = None) -> None:
        ref = sp or Setpoint(t_s=est.t_s, pos_ned_m=est.pos_ned_m.copy())
        self._state = initial_controller_state(self.params, est, ref)

    def update(self, est: StateEstimate, sp: Setpoint) -> ControllerOutput:
        if self._state is None:
            self.reset(est, sp)
        assert self._state is not None
        self._state, out, diag = step(self.params, self._state, est, sp, 1.0 / self.rate_hz)
        self.last_diagnostics = diag
        return ControllerOutput(out.inputs, out.saturated, diag)

    def state_dict(self) -> dict[str, Any]:
        if self._state is None:
            raise ConfigError("controller has no state yet: call reset() first")
        return to_dict(self._state)

    def load_state_dict(self, data: dict[str, Any]) -> None:
        self._state = from_dict(ControllerState, data)


def build_controller(
    name: str = "mrac",
    gain_set: str | Path | GainSet = "hover",
    rate_hz: float = 100.0,
    adaptation: bool = True,
    robust: RobustOptions | None = None,
    calibration: Calibration | str | Path | None = None,
    vehicle: Any = None,
    fast: bool = False,
) -> MracController:
    """Build a controller.

    Parameters
    ----------
    name : "mrac" (adaptive) or "baseline" (the same with adaptation off).
    gain_set : name in ``flight/control/gains`` (hover, forward, pendulum), a TOML path or a
        loaded :class:`GainSet`.
    rate_hz : controller rate, 50-400 Hz.
    adaptation : False turns every adaptive law off (also implied by ``name="baseline"``).
    robust : projection / dead-zone / e-modification (all off by default).
    calibration : thrust maps (default ``calib_data/default.json``).
    vehicle : the controller's *model* of the vehicle (``VehicleParams``; default the nominal
        ``flight.model.params.load_vehicle()``): mass, inertia, wing and rotor geometry.
    fast : the same controller with its tick compiled (:mod:`flight.control.fast`, held to this
        reference tick by tick by the tests); False gives the readable reference.
    """
    if name not in CONTROLLER_NAMES:
        raise ConfigError(f"unknown controller {name!r}; expected one of {CONTROLLER_NAMES}")
    if not (math.isfinite(rate_hz) and RATE_RANGE_HZ[0] <= rate_hz <= RATE_RANGE_HZ[1]):
        raise ConfigError(f"controller rate_hz {rate_hz}: expected 50..400 Hz")
    gains = gain_set if isinstance(gain_set, GainSet) else load_gain_set(gain_set)
    if isinstance(calibration, Calibration):
        cal = calibration
    else:
        from flight.control.calibration_file import load_calibration

        cal = load_calibration(calibration)
    if vehicle is None:
        from flight.model.params import load_vehicle

        vehicle = load_vehicle()
    params = design(
        gains,
        mass_kg=float(vehicle.mass_kg),
        inertia_kgm2=vehicle.inertia_kgm2,
        air_density_kg_m3=float(vehicle.aero.air_density_kg_m3),
        wing_area_m2=float(vehicle.wings.area_m2),
        chord_m=float(vehicle.wings.chord_m),
        rotor_thrust_max_n=float(vehicle.rotor_model.thrust_max_n),
        geometry=MixerGeometry.from_vehicle(vehicle),
        calibration=cal,
        adaptation=adaptation and name == "mrac",
        robust=robust or NO_ROBUST,
        rate_hz=float(rate_hz),
    )
    if fast:
        from flight.control.fast import FastMracController, NotCompilable

        try:
            return FastMracController(params, name)
        except NotCompilable:  # same outputs from the reference, only slower
            pass
    return MracController(params, name)
