"""A* (Alg. 2.3.1) and LPA* (Alg. 2.3.2) on the 26-connected voxel grid, compiled with numba.

Both search ``pen`` (entry costs of :mod:`costs`) between voxel indices and return the minimum
cost, the path (voxel indices, start first) and how much work it took. :class:`LPAStar` keeps its
search state and repairs it after entry costs change. A fresh search is an A* search whose result
seeds LPA*'s state (:func:`_kernels.lpa_seed`); when a repair's work passes ``margin`` times the
work of a fresh search it gives up and searches afresh, so a large change costs at most about
``1 + margin`` A* searches. Work is counted in neighbour scans: an A* expansion scans 26
neighbours, an LPA* pop updates 27 vertices of 26 neighbours each. :mod:`paths_ref` holds the readable reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit
from numpy.typing import NDArray

from flight.guidance import _kernels as K
from flight.guidance.costs import BLOCKED, neighbour_offsets
from flight.guidance.voxmap import GuidanceError

Index = tuple[int, int, int]
_OFFS, _STEPS = neighbour_offsets()
LPA_POP_WORK = 27
"""Neighbour scans of one LPA* pop (27 UpdateVertex of 26) over those of one A* expansion (26)."""


class _Padded:
    """The entry costs with a blocked border (see :mod:`_kernels`) and index conversions."""

    def __init__(self, pen: NDArray[np.int32]) -> None:
        self.shape = pen.shape
        self.pshape = tuple(n + 2 for n in pen.shape)
        padded = np.full(self.pshape, BLOCKED, np.int32)
        padded[1:-1, 1:-1, 1:-1] = pen
        self.flat = padded.reshape(-1)
        _, py, pz = self.pshape
        self.offs = (_OFFS[:, 0] * py + _OFFS[:, 1]) * pz + _OFFS[:, 2]
        self.ny, self.nz = py, pz

    def to_padded(self, flat: NDArray[np.int64]) -> NDArray[np.int64]:
        i, j, k = np.unravel_index(np.asarray(flat, np.int64), self.shape)
        return np.ravel_multi_index((i + 1, j + 1, k + 1), self.pshape).astype(np.int64)

    def index(self, idx: Index) -> int:
        return int(np.ravel_multi_index(tuple(int(v) + 1 for v in idx), self.pshape))

    def voxels(self, padded_flat: NDArray[np.int64]) -> NDArray[np.int64]:
        """(n, 3) map voxel indices of padded flat indices."""
        return np.stack(np.unravel_index(padded_flat, self.pshape), axis=1) - 1


@dataclass(frozen=True)
class PathResult:
    """Minimum cost, path (n, 3) voxel indices start first, work (expansions or pops)."""

    cost: int
    path: NDArray[np.int64]
    work: int
    fell_back: bool = False


def _check_ends(pen: NDArray[np.int32], start: Index, goal: Index) -> None:
    for what, idx in (("start", start), ("goal", goal)):
        if len(idx) != 3 or not all(0 <= int(v) < n for v, n in zip(idx, pen.shape)):
            raise GuidanceError(f"{what} {tuple(idx)} is outside the map of {pen.shape} voxels")
        if pen[tuple(int(v) for v in idx)] < 0:
            raise GuidanceError(f"{what} {tuple(idx)} is inside an obstacle or its clearance")


def _unreachable(start: Index, goal: Index) -> GuidanceError:
    return GuidanceError(f"goal {tuple(goal)} is unreachable from {tuple(start)}")


def astar(pen: NDArray[np.int32], start: Index, goal: Index, pmin: int = 0) -> PathResult:
    """Minimum-cost path by A*; one-line error if an end is blocked or the goal unreachable.

    ``pmin`` is a lower bound of every unblocked entry cost (:func:`costs.min_entry_cost`).
    """
    _check_ends(pen, start, goal)
    pp = _Padded(pen)
    s, t = pp.index(start), pp.index(goal)
    cost, parent, expanded, _, _ = K.astar(pp.flat, pp.ny, pp.nz, s, t, pp.offs, _STEPS, pmin)
    if cost >= K.INF:
        raise _unreachable(start, goal)
    return PathResult(int(cost), pp.voxels(_parents_to_path(parent, s, t)), int(expanded))


@njit(cache=True)
def _parents_to_path(parent, start, goal):  # type: ignore[no-untyped-def]
    n = 1
    u = goal
    while u != start:
        u = parent[u]
        n += 1
    out = np.empty(n, np.int64)
    u = goal
    for i in range(n - 1, -1, -1):
        out[i] = u
        u = parent[u]
    return out


@njit(cache=True)
def _changed(nodes, blocked_old, start, goal, g, rhs, pen, offs, steps, ny, nz, pmin, h, size):  # type: ignore[no-untyped-def]
    """Update Node Costs / UpdateVertex of Alg. 2.3.2 for voxels whose entry cost changed.

    A voxel's entry cost is on its incoming arcs only; when its blockage changed, its outgoing
    arcs changed too, so its neighbours are updated as well.
    """
    for u in nodes:
        h, size = K.lpa_update(u, start, goal, g, rhs, pen, offs, steps, ny, nz, pmin, h, size)
        now_blocked = pen[u] < 0
        if now_blocked != blocked_old[u]:
            blocked_old[u] = now_blocked
            for d in range(offs.shape[0]):
                h, size = K.lpa_update(
                    u + offs[d], start, goal, g, rhs, pen, offs, steps, ny, nz, pmin, h, size
                )
    return h, size


class LPAStar:
    """Lifelong-planning A* between fixed ends; ``pen`` is the caller's entry-cost array, which it
    updates in place and then reports with :meth:`repair`."""

    def __init__(
        self, pen: NDArray[np.int32], start: Index, goal: Index, pmin: int = 0, margin: float = 3.0
    ) -> None:
        _check_ends(pen, start, goal)
        self.pen = pen
        self.start: Index = (int(start[0]), int(start[1]), int(start[2]))
        self.goal: Index = (int(goal[0]), int(goal[1]), int(goal[2]))
        self.margin = margin
        self.pmin = int(pmin)
        self.fresh_pops = 0
        self._pp = _Padded(pen)
        self._s, self._t = self._pp.index(start), self._pp.index(goal)
        self._reset()

    def _reset(self) -> None:
        n = self._pp.flat.size
        self.g = np.full(n, K.INF, np.int64)
        self.rhs = np.full(n, K.INF, np.int64)
        self.rhs[self._s] = 0
        self.blocked = self._pp.flat < 0
        h = K.octile(self._s, self._t, self._pp.ny, self._pp.nz, self.pmin)
        self._heap, self._size = K.heap_push(K.new_heap(), 0, K.pack(h, 0), self._s)

    def _run(self, budget: int) -> tuple[int, bool]:
        pp = self._pp
        heap, size, pops, done = K.lpa_compute(
            self._s, self._t, self.g, self.rhs, pp.flat, pp.offs, _STEPS, pp.ny, pp.nz,
            self.pmin, self._heap, self._size, budget,
        )  # fmt: skip
        self._heap, self._size = heap, size
        return int(pops), bool(done)

    def compute(self) -> PathResult:
        """A fresh search (the first one, or after a fall-back): A*, then LPA*'s state from it."""
        pp = self._pp
        self.blocked = pp.flat < 0
        cost, _, expanded, g_astar, closed = K.astar(
            pp.flat, pp.ny, pp.nz, self._s, self._t, pp.offs, _STEPS, self.pmin
        )
        if cost >= K.INF:
            raise _unreachable(self.start, self.goal)
        self.g = np.empty_like(g_astar)
        self.rhs = np.empty_like(g_astar)
        self._heap, self._size = K.lpa_seed(
            g_astar, closed, self._t, pp.ny, pp.nz, self.pmin, self.g, self.rhs
        )
        self.fresh_pops = max(int(expanded) // LPA_POP_WORK, 1)
        return self._result(int(expanded), fell_back=False)

    def compute_lpa(self) -> PathResult:
        """A fresh search by LPA* itself (Alg. 2.3.2's first ComputeShortestPath), for tests."""
        self._reset()
        pops, _ = self._run(np.iinfo(np.int64).max)
        return self._result(pops, fell_back=False)

    def repair(self, changed: NDArray[np.int64]) -> PathResult:
        """Re-plan after the entry costs of the flat voxels ``changed`` changed in ``pen``."""
        _check_ends(self.pen, self.start, self.goal)
        pp = self._pp
        padded = pp.to_padded(changed)
        pp.flat[padded] = self.pen.reshape(-1)[np.asarray(changed, np.int64)]
        self._heap, self._size = _changed(
            padded, self.blocked, self._s, self._t, self.g, self.rhs, pp.flat, pp.offs, _STEPS,
            pp.ny, pp.nz, self.pmin, self._heap, self._size,
        )  # fmt: skip
        budget = max(int(self.margin * self.fresh_pops), 1)
        pops, done = self._run(budget)
        if not done:
            fresh = self.compute()
            return PathResult(fresh.cost, fresh.path, pops + fresh.work, fell_back=True)
        return self._result(pops, fell_back=False)

    def _result(self, pops: int, fell_back: bool) -> PathResult:
        if self.g[self._t] >= K.INF:
            raise _unreachable(self.start, self.goal)
        pp = self._pp
        flat = K.lpa_walk(self._s, self._t, self.g, pp.flat, pp.offs, _STEPS)[::-1]
        return PathResult(int(self.g[self._t]), pp.voxels(flat), pops, fell_back)
