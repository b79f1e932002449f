"""Fit the thesis's maps from a stand run: eq. 4.3 (quadratic U1(T)) and eq. 4.4-4.6 (cubic
U2(M_x^P), U3(M_y^P), U4(M_z^P)), plus the forward maps T(U1), M(U)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bench.fitting.geometry import MomentArms
from bench.fitting.polymap import THESIS_MAPS, PolyMap, anchored_at_origin, fit_polymap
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


FLAT_RATIO = 0.7
"""An end segment whose slope dq/du is below this fraction of its neighbour's is flat."""


def invertible_mask(data: MapData) -> np.ndarray:
    """Points on which the inverse map U(quantity) is single-valued.

    Decision: the thesis fitted all its points; here the flat ends are left out of the inverse
    fit (kept in the data and the forward fit): the ESC dead band at low U1 (rotors idle, T ~ 0
    for several U1) and saturation at the top (the ESC at full power above U1 ~ 0.92, where eq. 4.3
    itself has no inverse: its maximum is U1 = 0.955 at T = 88 N). An end point is flat when the
    slope dq/du of its segment (both sweep directions averaged) is below ``FLAT_RATIO`` times the
    slope of the next segment inwards; such points are dropped from that end until one is not.
    """
    levels = np.unique(np.round(data.u, 9))
    keep_levels = np.ones(levels.size, dtype=bool)
    if levels.size >= 4:
        q = np.array([data.quantity[np.round(data.u, 9) == v].mean() for v in levels])
        slope = np.diff(q) / np.diff(levels)
        lo, hi = 0, levels.size - 1
        while hi - lo >= 3 and abs(slope[hi - 1]) < FLAT_RATIO * abs(slope[hi - 2]):
            keep_levels[hi] = False
            hi -= 1
        while hi - lo >= 3 and abs(slope[lo]) < FLAT_RATIO * abs(slope[lo + 1]):
            keep_levels[lo] = False
            lo += 1
    kept = set(levels[keep_levels].tolist())
    return np.array([round(float(u), 9) in kept for u in data.u])


def fit_map(data: MapData) -> tuple[PolyMap, PolyMap]:
    """(inverse, forward) polynomial maps of one reduced data set."""
    deg = DEGREE[data.name]
    out = data.name.lower()
    keep = invertible_mask(data)
    inverse = fit_polymap(
        data.quantity[keep], data.u[keep], deg, data.quantity_name, out, name=data.name
    )
    forward = fit_polymap(data.u, data.quantity, deg, out, data.quantity_name, name=data.name)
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


def deviation_from_thesis(fitted: PolyMap, name: str) -> dict[str, float]:
    """``raw``: max |U_fit - U_thesis| on the common range; ``anchored``: the same against the
    thesis map shifted to pass through the origin (U2..U4, see ``anchored_at_origin``); for U1
    both are the raw value (eq. 4.3 is absolute: T = 0 at no thrust)."""
    ref = THESIS_MAPS[name]
    raw = max_deviation_u(fitted, ref)
    anchored = raw if name == "U1" else max_deviation_u(fitted, anchored_at_origin(ref))
    return {"raw": raw, "anchored": anchored}
