"""Thrust and moment maps: forces/moments in frame P -> normalized Pixhawk inputs U1..U4.

The four inverse maps of one calibration (eq. 4.3-4.6). Decision (docs/thesis-decisions.md #3):
each is a :class:`PolyMap` evaluated only on its domain (``valid_range`` intersected with ``monotonic_range``); outside it the input is clamped
to the nearest edge and the map is reported as out of range (``ControllerOutput.saturated`` in the
controllers). Nothing is ever extrapolated. The file format (reading, validating, writing) is
:mod:`flight.control.calibration_file`; the default ``calib_data/default.json`` holds the thesis's maps. For
eq. 4.4 the domain ends where the cubic peaks near 1 N m (U2 = 0.5, the edge of the sweep); for
eq. 4.6 where U4 reaches the sweep's +-0.4 (about +-0.26 N m), not the printed +-0.6 N m at which
the cubic gives U4 = 0.83. Eq. 4.6's printed "6.7110^-3" is 6.71e-3 (docs/thesis-decisions.md #4).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from flight.control.polymap import MapValue, PolyMap
from flight.types import ActuatorInputs

__all__ = ["MAP_INPUTS", "MAP_NAMES", "Calibration", "MapValue", "PolyMap"]

MAP_NAMES = ("U1", "U2", "U3", "U4")
#: input quantity expected for each map (frame P, eq. 4.1)
MAP_INPUTS = {"U1": "thrust_n", "U2": "moment_x_nm", "U3": "moment_y_nm", "U4": "moment_z_nm"}


@dataclass(frozen=True)
class Calibration:
    """The four maps of one calibration file and where they came from."""

    maps: Mapping[str, PolyMap]
    rig: str
    created_utc: str
    source_path: str

    def u_from_wrench(
        self, thrust_n: float, m_x_p_nm: float, m_y_p_nm: float, m_z_p_nm: float
    ) -> tuple[ActuatorInputs, tuple[str, ...]]:
        """Eq. 4.3-4.6: ``[T, M_x^P, M_y^P, M_z^P] -> U1..U4``; names of out-of-range maps."""
        values = [
            self.maps[name].evaluate(x)
            for name, x in zip(MAP_NAMES, (thrust_n, m_x_p_nm, m_y_p_nm, m_z_p_nm))
        ]
        out = tuple(f"{name}_map" for name, v in zip(MAP_NAMES, values) if v.clamped)
        return ActuatorInputs(*(v.u for v in values)), out

    def wrench_from_u(self, inputs: ActuatorInputs) -> tuple[float, float, float, float]:
        """Inverse of :meth:`u_from_wrench` on the maps' domains."""
        us = inputs.as_array()
        t, mx, my, mz = (self.maps[n].inverse(float(u)) for n, u in zip(MAP_NAMES, us))
        return t, mx, my, mz
