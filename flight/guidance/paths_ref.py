"""Readable reference A* (Alg. 2.3.1) and LPA* (Alg. 2.3.2) in pure Python (heapq).

These are the specification the compiled planners of :mod:`flight.guidance.paths` are tested
against (same costs on the same maps) and the "plain implementation" the benchmark compares to.
Nodes are flat voxel indices; ``pen`` holds the entry cost of every voxel (:mod:`costs`).
"""

from __future__ import annotations

import heapq
import math

import numpy as np
from numpy.typing import NDArray

from flight.guidance.costs import BLOCKED, neighbour_offsets, octile

INF = math.inf


class Grid:
    """26-connected voxel graph over an entry-cost array."""

    def __init__(self, pen: NDArray[np.int32], pmin: int = 0) -> None:
        self.pen = pen
        self.pmin = pmin
        self.shape = pen.shape
        self.flat_pen = pen.reshape(-1)
        self.offsets, self.steps = neighbour_offsets()
        nx, ny, nz = self.shape
        self._stride = (ny * nz, nz, 1)

    def coords(self, n: int) -> tuple[int, int, int]:
        _, ny, nz = self.shape
        return (n // (ny * nz), (n // nz) % ny, n % nz)

    def neighbours(self, n: int) -> list[tuple[int, int]]:
        """(neighbour, step cost) of every in-map neighbour of ``n``."""
        i, j, k = self.coords(n)
        nx, ny, nz = self.shape
        out = []
        for (di, dj, dk), step in zip(self.offsets.tolist(), self.steps.tolist()):
            a, b, c = i + di, j + dj, k + dk
            if 0 <= a < nx and 0 <= b < ny and 0 <= c < nz:
                out.append(((a * ny + b) * nz + c, step))
        return out

    def cost(self, u: int, v: int, step: int) -> float:
        """Arc cost k(u, v): infinite if either end is blocked."""
        pu, pv = int(self.flat_pen[u]), int(self.flat_pen[v])
        if pu == BLOCKED or pv == BLOCKED:
            return INF
        return step + pv

    def h(self, u: int, goal: int) -> int:
        return octile(self.coords(u), self.coords(goal), self.pmin)


def astar(pen: NDArray[np.int32], start: int, goal: int, pmin: int = 0) -> tuple[float, list[int]]:
    """Alg. 2.3.1: minimum cost and path (flat indices, start first); (inf, []) if none."""
    grid = Grid(pen, pmin)
    g: dict[int, float] = {start: 0}
    parent = {start: start}
    open_: list[tuple[float, float, int]] = [(grid.h(start, goal), 0, start)]
    closed: set[int] = set()
    while open_:
        _, _, n = heapq.heappop(open_)  # FIRST(OPEN)
        if n in closed:
            continue  # a stale entry: DELETE(N', OPEN) done lazily
        if n == goal:
            return g[n], _walk(parent, goal)
        closed.add(n)
        for m, step in grid.neighbours(n):
            c = g[n] + grid.cost(n, m, step)
            if c < g.get(m, INF):
                g[m] = c
                parent[m] = n
                heapq.heappush(open_, (c + grid.h(m, goal), -c, m))
    return INF, []


def _walk(parent: dict[int, int], goal: int) -> list[int]:
    path = [goal]
    while parent[path[-1]] != path[-1]:
        path.append(parent[path[-1]])
    return path[::-1]


class LPAStar:
    """Alg. 2.3.2 (Koenig, Likhachev and Furcy's LPA*) with lazy deletion from OPEN.

    The thesis's loop condition reads ``rhs(N_goal) == g(N_goal)``; LPA* runs while the goal is
    locally *inconsistent*, ``rhs != g`` (docs/guidance.md).
    """

    def __init__(self, pen: NDArray[np.int32], start: int, goal: int, pmin: int = 0) -> None:
        self.grid = Grid(pen, pmin)
        self.start, self.goal = start, goal
        self.g: dict[int, float] = {}
        self.rhs: dict[int, float] = {start: 0}
        self.open: list[tuple[float, float, int]] = []
        heapq.heappush(self.open, (*self.key(start), start))
        self.pops = 0

    def key(self, n: int) -> tuple[float, float]:
        m = min(self.g.get(n, INF), self.rhs.get(n, INF))  # eq. 2.2
        return (m + self.grid.h(n, self.goal), m)

    def update_vertex(self, n: int) -> None:
        if n != self.start:
            best = INF
            for p, step in self.grid.neighbours(n):
                best = min(best, self.g.get(p, INF) + self.grid.cost(p, n, step))
            self.rhs[n] = best
        if self.g.get(n, INF) != self.rhs.get(n, INF):
            heapq.heappush(self.open, (*self.key(n), n))

    def _top(self) -> tuple[float, float]:
        while self.open:
            k1, k2, n = self.open[0]
            if self.g.get(n, INF) != self.rhs.get(n, INF) and (k1, k2) == self.key(n):
                return (k1, k2)
            heapq.heappop(self.open)  # stale
        return (INF, INF)

    def compute(self) -> float:
        """ComputeShortestPath; returns the goal's cost (inf if unreachable)."""
        goal = self.goal
        while self._top() < self.key(goal) or self.rhs.get(goal, INF) != self.g.get(goal, INF):
            if not self.open:
                break
            _, _, n = heapq.heappop(self.open)
            self.pops += 1
            if self.g.get(n, INF) > self.rhs.get(n, INF):
                self.g[n] = self.rhs[n]
                for s, _ in self.grid.neighbours(n):
                    self.update_vertex(s)
            else:
                self.g[n] = INF
                self.update_vertex(n)
                for s, _ in self.grid.neighbours(n):
                    self.update_vertex(s)
        return self.g.get(goal, INF)

    def changed(self, nodes: list[int], blocked_changed: set[int]) -> None:
        """Entry costs of ``nodes`` changed (``pen`` updated in place); blockage of some changed."""
        for n in nodes:
            self.update_vertex(n)
            if n in blocked_changed:
                for s, _ in self.grid.neighbours(n):
                    self.update_vertex(s)

    def path(self) -> list[int]:
        """Greedy walk back from the goal along minimum g + k (start first); [] if unreachable."""
        if self.g.get(self.goal, INF) == INF:
            return []
        out = [self.goal]
        n = self.goal
        while n != self.start:
            n = min(
                self.grid.neighbours(n),
                key=lambda ps: self.g.get(ps[0], INF) + self.grid.cost(ps[0], n, ps[1]),
            )[0]
            out.append(n)
        return out[::-1]
