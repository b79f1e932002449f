"""Fit the thesis's maps from a stand run: eq. 4.3 (quadratic U1(T)) and eq. 4.4-4.6 (cubic
U2(M_x^P), U3(M_y^P), U4(M_z^P)), plus the forward maps T(U1), M(U)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bench.fitting.geometry import MomentArms
from bench.fitting.polymap import PolyMap, fit_polymap
from bench.fitting.reduce import MapData, PointResult, reduce_moment, reduce_thrust
from bench.plans.stand import Experiment

DEGREE = {"U1": 2, "U2": 3, "U3": 3, "U4": 3}
"""eq. 4.3 is quadratic, eq. 4.4-4.6 cubic."""


@dataclass(frozen=True, slots=True)
class StandFit:
    """Inverse maps U(quantity) (what the controllers use), forward maps quantity(U), the reduced
    data and the hysteresis (mean |up - down| in the map's quantity) per map."""

    inverse: dict[str, PolyMap]
    forward: dict[str, PolyMap]
    data: dict[str, MapData]

    def hysteresis(self) -> dict[str, float]:
        return {k: d.hysteresis for k, d in self.data.items()}


DEADBAND_FRACTION = 0.01
"""U1 points with total thrust below this fraction of the largest are in the ESC deadband."""


def invertible_mask(data: MapData) -> np.ndarray:
    """Points on which the inverse map U(quantity) is single-valued.

    Decision: the thesis fitted all its points; here two kinds are left out of the inverse fit
    (kept in the data and the forward fit): U1 points in the deadband (rotors idle, T ~ 0 for
    several U1, so U1(T) is not a function there) and saturated points beyond the input at which
    the quantity peaks (e.g. U1 near 1, where eq. 4.3 itself has no inverse: its maximum is
    U1 = 0.955 at T = 88 N).
    """
    u, q = data.u, data.quantity
    keep = np.ones(u.size, dtype=bool)
    if data.name == "U1":
        keep &= q >= DEADBAND_FRACTION * np.max(q)
    keep &= u <= u[np.argmax(q)]
    keep &= u >= u[np.argmin(q)]
    return keep


def fit_map(data: MapData) -> tuple[PolyMap, PolyMap]:
    """(inverse, forward) polynomial maps of one reduced data set."""
    deg = DEGREE[data.name]
    out = data.name.lower()
    keep = invertible_mask(data)
    inverse = fit_polymap(data.quantity[keep], data.u[keep], deg, data.quantity_name, out)
    forward = fit_polymap(data.u, data.quantity, deg, out, data.quantity_name)
    return inverse, forward


def fit_stand(
    results: Sequence[PointResult],
    arms: MomentArms,
    experiments: Sequence[Experiment] = ("thrust", "mx", "my", "mz"),
) -> StandFit:
    """Reduce the samples of each experiment present and fit its maps."""
    rs = list(results)
    present = {r.point.experiment for r in rs}
    data: dict[str, MapData] = {}
    for exp in experiments:
        if exp not in present:
            continue
        d = reduce_thrust(rs, arms.rotors) if exp == "thrust" else reduce_moment(rs, exp, arms)
        data[d.name] = d
    inverse, forward = {}, {}
    for name, d in data.items():
        inverse[name], forward[name] = fit_map(d)
    return StandFit(inverse, forward, data)


def max_deviation_u(fitted: PolyMap, reference: PolyMap, n: int = 201) -> float:
    """Largest |U_fitted - U_reference| where both maps are valid (acceptance check).

    The swept range is the fitted map's valid range; the thesis's maps are only stated on their
    own domains (eq. 4.3: T in [0, 71] N), so the comparison runs on the intersection.
    """
    lo = max(fitted.valid_range[0], reference.valid_range[0])
    hi = min(fitted.valid_range[1], reference.valid_range[1])
    x = np.linspace(lo, hi, n)
    return float(np.max(np.abs(fitted(x) - reference(x))))
