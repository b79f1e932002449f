"""The one controller resolver: a controller name and gain set -> a FlightController.

``qrbp fly``, ``qrbp simulate`` (:mod:`flight.simulate`), the ground station and the bench all come
here. ``"cascaded"`` is the simulator's plain cascaded controller (:mod:`flight.sim.baseline`, no
thrust maps); ``"mrac"`` is the thesis's adaptive controller and ``"baseline"`` the same without
adaptation (:func:`flight.control.build_controller`), both flying a calibration's thrust maps.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from flight.control.gains import GainSet
from flight.control.thrust_maps import Calibration
from flight.types import FlightController

SIM_CONTROLLER = "cascaded"
"""Name of the simulator's own plain controller (:mod:`flight.sim.baseline`)."""
DEFAULT_CONTROLLER = "mrac"
"""Controller used when none is named: the thesis's MRAC."""
DEFAULT_GAIN_SET = "hover"
SIM_RATE_RANGE_HZ = (1.0, 1000.0)
"""DEFAULT: the cascaded controller runs at any rate the 1 kHz simulator can step (one tick per step
at most)."""


def controller_names() -> tuple[str, ...]:
    """Every name :func:`resolve_controller` accepts."""
    from flight.control import CONTROLLER_NAMES

    return (*CONTROLLER_NAMES, SIM_CONTROLLER)


def rate_range_hz(name: str | None) -> tuple[float, float]:
    """The loop rates (Hz, inclusive) the controller ``name`` runs at."""
    if (name or DEFAULT_CONTROLLER) == SIM_CONTROLLER:
        return SIM_RATE_RANGE_HZ
    from flight.control import RATE_RANGE_HZ

    return RATE_RANGE_HZ


def uses_calibration(name: str | None) -> bool:
    """Whether the controller ``name`` flies a calibration's thrust maps."""
    return (name or DEFAULT_CONTROLLER) != SIM_CONTROLLER


def resolve_controller(
    name: str | None,
    rate_hz: float,
    vehicle: Any = None,
    *,
    gain_set: str | Path | GainSet | None = None,
    adaptation: bool = True,
    calibration: Calibration | str | Path | None = None,
    **options: Any,
) -> FlightController:
    """The controller ``name`` (default :data:`DEFAULT_CONTROLLER`) at ``rate_hz``.

    ``vehicle`` is the controller's model of the vehicle (default the nominal one); ``gain_set``,
    ``adaptation``, ``calibration`` and ``options`` (e.g. ``robust``) go to the thesis's
    controllers and are not used by ``"cascaded"``.
    """
    name = name or DEFAULT_CONTROLLER
    if vehicle is None:
        from flight.model.params import load_vehicle

        vehicle = load_vehicle()
    if name == SIM_CONTROLLER:
        from flight.sim.baseline import build_baseline

        return build_baseline(rate_hz=rate_hz, params=vehicle)
    from flight.control import build_controller

    return build_controller(
        name=name,
        gain_set=gain_set or DEFAULT_GAIN_SET,
        rate_hz=rate_hz,
        adaptation=adaptation,
        calibration=calibration,
        vehicle=vehicle,
        **options,
    )
