"""Octree partition of the voxel map (Alg. 2.2.1) and goal selection (Sec. 2.2.1).

A bin is a box of voxels ``[lo, hi)``. Dividing puts a corner of each child at the parent's
barycenter; along an axis one voxel long there is nothing to split, so such a bin has fewer than
eight children (the leaves still partition the map exactly). Counts come from summed-area tables,
so one bin costs eight look-ups whatever its size, and each octree level is one vectorised step.

Decision (docs/guidance.md): the root is always divided (Alg. 2.2.1 calls DIVIDE on
:math:`\\hat P_0`); children are divided when

    n_explored / n < mu1  and  l_min / 2 >= mu2  and  (n_explored >= mu3 or n_occupied / n >= mu4)

with ``l_min`` in metres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from flight.guidance.voxmap import GuidanceError, VoxelMap

Int2 = NDArray[np.int64]


@dataclass(frozen=True)
class OctreeParams:
    """mu1..mu4 of Alg. 2.2.1 (defaults in the middle of the thesis's ranges)."""

    mu1: float = 0.6
    mu2: float = 0.4
    mu3: float = 20.0
    mu4: float = 0.1

    def __post_init__(self) -> None:
        if not (0 < self.mu1 <= 1 and self.mu2 > 0 and self.mu3 >= 0 and 0 <= self.mu4 <= 1):
            raise GuidanceError(f"octree parameters {self} out of range (mu1 in (0, 1], mu2 > 0)")


@dataclass(frozen=True)
class Bins:
    """Leaves of the partition: bounds (n, 3) and voxel counts (n,)."""

    lo: Int2
    hi: Int2
    n: NDArray[np.int64]
    n_explored: NDArray[np.int64]
    n_occupied: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.n)

    def barycenters_m(self, voxel_m: float) -> NDArray[np.float64]:
        return np.asarray((self.lo + self.hi) * (voxel_m / 2.0), dtype=np.float64)


def summed_area(a: NDArray[np.bool_]) -> NDArray[np.int32]:
    """Zero-padded 3-D summed-area table: ``S[i, j, k]`` = count in ``a[:i, :j, :k]``."""
    s = np.zeros(tuple(n + 1 for n in a.shape), np.int32)
    _summed_area(a.view(np.uint8), s)
    return s


@njit(cache=True)
def _summed_area(a, s):  # type: ignore[no-untyped-def]
    nx, ny, nz = a.shape
    for i in range(nx):
        for j in range(ny):
            row = 0
            for k in range(nz):
                row += a[i, j, k]
                s[i + 1, j + 1, k + 1] = (
                    row + s[i, j + 1, k + 1] + s[i + 1, j, k + 1] - s[i, j, k + 1]
                )


def box_counts(s: NDArray[np.int32], lo: Int2, hi: Int2) -> NDArray[np.int64]:
    """Counts in boxes ``[lo, hi)`` (n, 3) by inclusion-exclusion on a summed-area table."""
    x0, y0, z0 = lo.T
    x1, y1, z1 = hi.T
    return (
        s[x1, y1, z1].astype(np.int64)
        - s[x0, y1, z1] - s[x1, y0, z1] - s[x1, y1, z0]
        + s[x0, y0, z1] + s[x0, y1, z0] + s[x1, y0, z0]
        - s[x0, y0, z0]
    )  # fmt: skip


@njit(cache=True, inline="always")
def _count(s, x0, y0, z0, x1, y1, z1):  # type: ignore[no-untyped-def]
    return (
        s[x1, y1, z1] - s[x0, y1, z1] - s[x1, y0, z1] - s[x1, y1, z0]
        + s[x0, y0, z1] + s[x0, y1, z0] + s[x1, y0, z0] - s[x0, y0, z0]
    )  # fmt: skip


@njit(cache=True)
def _divide(s_exp, s_occ, shape, mu1, mu2, mu3, mu4, voxel_m):  # type: ignore[no-untyped-def]
    """DIVIDE of Alg. 2.2.1 with an explicit stack; returns the leaves (n, 8): bounds, counts."""
    cap = 1024
    leaves = np.empty((cap, 8), np.int64)
    n_leaves = 0
    stack = np.empty((8 * 64, 6), np.int64)  # depth <= log2(max side) + 1 levels of 8
    stack[0, :3] = 0
    stack[0, 3:] = shape
    top = 1
    root = True
    while top > 0:
        top -= 1
        b = stack[top].copy()
        x0, y0, z0, x1, y1, z1 = b[0], b[1], b[2], b[3], b[4], b[5]
        n = (x1 - x0) * (y1 - y0) * (z1 - z0)
        split = root
        root = False
        n_exp = _count(s_exp, x0, y0, z0, x1, y1, z1)
        n_occ = _count(s_occ, x0, y0, z0, x1, y1, z1)
        if not split and n > 1:
            l_min = min(x1 - x0, min(y1 - y0, z1 - z0)) * voxel_m
            split = n_exp / n < mu1 and l_min / 2 >= mu2 and (n_exp >= mu3 or n_occ / n >= mu4)
        if not split:
            if n_leaves == cap:
                grown = np.empty((2 * cap, 8), np.int64)
                grown[:cap] = leaves
                leaves = grown
                cap *= 2
            leaves[n_leaves, :6] = b
            leaves[n_leaves, 6] = n_exp
            leaves[n_leaves, 7] = n_occ
            n_leaves += 1
            continue
        mx, my, mz = (x0 + x1) // 2, (y0 + y1) // 2, (z0 + z1) // 2
        for c in range(8):  # children with a corner at the barycenter; empty ones dropped
            cx0, cx1 = (mx, x1) if c & 1 else (x0, mx)
            cy0, cy1 = (my, y1) if c & 2 else (y0, my)
            cz0, cz1 = (mz, z1) if c & 4 else (z0, mz)
            if cx1 > cx0 and cy1 > cy0 and cz1 > cz0:
                stack[top, 0], stack[top, 1], stack[top, 2] = cx0, cy0, cz0
                stack[top, 3], stack[top, 4], stack[top, 5] = cx1, cy1, cz1
                top += 1
    return leaves[:n_leaves]


def partition(m: VoxelMap, params: OctreeParams) -> Bins:
    """Alg. 2.2.1: the leaves of the octree of ``m``."""
    s_exp = summed_area(m.explored)
    s_occ = summed_area(m.occupied)
    shape = np.asarray(m.shape, np.int64)
    p = params
    b = _divide(s_exp, s_occ, shape, p.mu1, p.mu2, p.mu3, p.mu4, m.voxel_m)
    lo, hi = b[:, :3], b[:, 3:6]
    return Bins(lo, hi, np.prod(hi - lo, axis=1), b[:, 6], b[:, 7])


GOAL_BEHAVIOURS = ("systematic", "greedy")


def rank_bins(
    bins: Bins,
    vehicle_m: NDArray[np.float64],
    voxel_m: float,
    behaviour: str,
    min_unexplored: int = 8,
) -> NDArray[np.int64]:
    """Candidate bins best first.

    ``systematic``: the most unexplored voxels first (the reckless choice of Sec. 2.2.1);
    ``greedy``: the nearest bin (barycenter to vehicle) that is mostly unexplored first, so the
    vehicle moves on to adjacent bins (the tactical choice). Ties go to the lower bin index.
    """
    unexplored = bins.n - bins.n_explored
    ok = unexplored >= min_unexplored
    if behaviour == "systematic":
        score = -unexplored.astype(float)
    elif behaviour == "greedy":
        ok &= unexplored >= 0.5 * bins.n
        score = np.linalg.norm(bins.barycenters_m(voxel_m) - vehicle_m, axis=1)
    else:
        raise GuidanceError(f"goal behaviour {behaviour!r}; expected one of {GOAL_BEHAVIOURS}")
    idx = np.nonzero(ok)[0]
    return idx[np.argsort(score[idx], kind="stable")]


def goal_in_bin(
    bins: Bins,
    b: int,
    traversable: NDArray[np.bool_],
    avoid: NDArray[np.int64] | None = None,
    avoid_vox: int = 3,
) -> tuple[int, int, int] | None:
    """The traversable voxel of bin ``b`` nearest its barycenter, or None if it has none.

    Voxels within ``avoid_vox`` (Chebyshev) of an ``avoid`` voxel (goals already reached or
    found unreachable) are passed over, so a bin that still has unseen voxels offers another goal.
    """
    lo, hi = bins.lo[b], bins.hi[b]
    sub = traversable[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
    cand = np.argwhere(sub)
    if avoid is not None and len(avoid) and len(cand):
        near = np.abs((cand + lo)[:, None, :] - avoid[None, :, :]).max(axis=2) <= avoid_vox
        cand = cand[~near.any(axis=1)]
    if not len(cand):
        return None
    centre = (hi - lo - 1) / 2.0
    best = cand[np.argmin(np.sum((cand - centre) ** 2, axis=1))] + lo
    return (int(best[0]), int(best[1]), int(best[2]))
