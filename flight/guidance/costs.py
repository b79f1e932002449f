"""Arc costs and heuristic of the path planners, reckless to tactical (Sec. 2.3; docs/guidance.md).

The thesis leaves the tactical cost to the reader; the decision here (docs/guidance.md):

- moving to one of the 26 neighbours costs ``STEP_COST[n]`` for ``n`` changed axes: 10, 14, 17,
  integer stand-ins for 10, 10 sqrt 2 and 10 sqrt 3, so ties are exact and LPA* cannot loop on
  round-off;
- entering voxel ``N'`` adds the *coasting* penalty ``w_tactical * floor(min(d(N'), d_cap))``, ``d`` the
  distance in voxels from ``N'`` to the nearest occupied voxel: a tactical path hugs obstacles
  (shelter), a reckless one (``w_tactical = 0``) is the shortest;
- voxels closer than ``clearance_vox`` to an obstacle are blocked (the vehicle's size);
- the heuristic is the exact obstacle-free step distance plus the least entry penalty per step
  (:func:`octile`, :func:`min_entry_cost`), admissible and consistent: A* and LPA* both return minimum-cost paths, so their
  costs must agree.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import distance_transform_edt

STEP_COST = (0, 10, 14, 17)
BLOCKED = -1
"""Entry-cost value of a voxel that cannot be entered."""


@dataclass(frozen=True)
class Behaviour:
    """Parameters of the reckless/tactical spectrum of the path planner."""

    w_tactical: int = 0
    d_cap_vox: int = 10
    clearance_vox: float = 2.0

    def __post_init__(self) -> None:
        if self.w_tactical < 0 or self.d_cap_vox < 1 or self.clearance_vox < 1.0:
            raise ValueError(f"bad behaviour {self}: need w >= 0, d_cap >= 1, clearance >= 1")


RECKLESS = Behaviour(w_tactical=0)
TACTICAL = Behaviour(w_tactical=4)
BEHAVIOURS = {"reckless": RECKLESS, "tactical": TACTICAL}


def obstacle_distance_vox(occupied: NDArray[np.bool_]) -> NDArray[np.float64]:
    """Euclidean distance in voxels from every voxel to the nearest occupied one (0 inside).

    The map's outside counts as free; with no obstacle at all every distance is infinite.
    """
    if not occupied.any():
        return np.full(occupied.shape, np.inf)
    return np.asarray(distance_transform_edt(~occupied), dtype=float)


def entry_costs(distance_vox: NDArray[np.float64], behaviour: Behaviour) -> NDArray[np.int32]:
    """Penalty (int32) for entering each voxel; :data:`BLOCKED` where it may not be entered."""
    d = np.minimum(distance_vox, behaviour.d_cap_vox)
    pen = (behaviour.w_tactical * np.floor(d)).astype(np.int32)
    pen[distance_vox < behaviour.clearance_vox] = BLOCKED
    return pen


def update_entry_costs(
    pen: NDArray[np.int32],
    occupied: NDArray[np.bool_],
    changed: NDArray[np.bool_],
    behaviour: Behaviour,
) -> NDArray[np.int64]:
    """Recompute ``pen`` in place near the voxels whose occupancy ``changed``; return the flat
    indices whose entry cost changed.

    Distances are capped at ``r = max(d_cap, clearance)``, so only voxels within ``r`` of a change
    can change, and they see every obstacle within ``r`` in a window grown by ``2 r``: the local
    distance transform is exact there.
    """
    if not changed.any():
        return np.zeros(0, dtype=np.int64)
    r = int(np.ceil(max(behaviour.d_cap_vox, behaviour.clearance_vox))) + 1
    nz = np.nonzero(changed)
    lo = np.array([int(a.min()) for a in nz])
    hi = np.array([int(a.max()) + 1 for a in nz])
    shape = np.asarray(occupied.shape)
    win_lo, win_hi = np.maximum(lo - 2 * r, 0), np.minimum(hi + 2 * r, shape)
    in_lo, in_hi = np.maximum(lo - r, 0), np.minimum(hi + r, shape)
    win = tuple(slice(a, b) for a, b in zip(win_lo, win_hi))
    local = obstacle_distance_vox(occupied[win])
    # voxels whose nearest obstacle is outside the window are farther than r: cap them
    local = np.minimum(local, float(r))
    inner = tuple(slice(a - w, b - w) for a, b, w in zip(in_lo, in_hi, win_lo))
    new = entry_costs(local[inner], behaviour)
    region = tuple(slice(a, b) for a, b in zip(in_lo, in_hi))
    old = pen[region]
    diff = np.nonzero(old != new)
    pen[region] = new
    idx = [d + a for d, a in zip(diff, in_lo)]
    return np.ravel_multi_index(idx, occupied.shape).astype(np.int64)


def min_entry_cost(behaviour: Behaviour) -> int:
    """Lower bound of every unblocked entry cost: unblocked voxels have d >= clearance.

    Added to the heuristic once per step (at least Chebyshev-distance steps remain), it stays
    admissible and consistent and prunes the tactical search; it depends on the behaviour only,
    so LPA*'s keys stay valid when the map changes.
    """
    return int(behaviour.w_tactical * np.floor(min(behaviour.clearance_vox, behaviour.d_cap_vox)))


def octile(a: tuple[int, int, int], b: tuple[int, int, int], pmin: int = 0) -> int:
    """The heuristic: cheapest obstacle-free step cost from ``a`` to ``b`` plus ``pmin`` a step."""
    d = sorted((abs(a[0] - b[0]), abs(a[1] - b[1]), abs(a[2] - b[2])), reverse=True)
    steps = STEP_COST[3] * d[2] + STEP_COST[2] * (d[1] - d[2]) + STEP_COST[1] * (d[0] - d[1])
    return steps + pmin * d[0]


def neighbour_offsets() -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """The 26 offsets (26, 3) and their step costs (26,)."""
    offs = [
        (di, dj, dk)
        for di in (-1, 0, 1)
        for dj in (-1, 0, 1)
        for dk in (-1, 0, 1)
        if (di, dj, dk) != (0, 0, 0)
    ]
    arr = np.array(offs, dtype=np.int64)
    cost = np.array([STEP_COST[int(np.abs(o).sum())] for o in arr], dtype=np.int64)
    return arr, cost
