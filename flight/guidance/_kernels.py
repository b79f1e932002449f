"""Compiled inner loops of the path planners (numba); :mod:`paths_ref` is their specification.

Nodes are flat indices ``(i * ny + j) * nz + k`` of the map *padded* by one blocked voxel on
every side, so a neighbour is ``u + offset`` without bounds checks (only unblocked voxels are
expanded, and they are inside). Costs are int64 with :data:`INF` for "no path". OPEN is a binary heap over three parallel arrays (two key words and the node) that
doubles when full; stale entries are skipped when popped (lazy DELETE).
"""

from __future__ import annotations

import numpy as np
from numba import njit

INF = np.int64(1) << np.int64(62)


KEY_BITS = np.int64(22)
"""Low bits of a packed key: LPA*'s second key word (or A*'s tie-break) must stay below 2^22."""
KEY_LOW = (np.int64(1) << KEY_BITS) - np.int64(1)


@njit(cache=True, inline="always")
def pack(k1, k2):  # type: ignore[no-untyped-def]
    """One sortable int64 for the key pair (k1, k2), 0 <= k2 <= KEY_LOW; INF keys stay INF."""
    if k1 >= INF:
        return INF
    return (k1 << KEY_BITS) | k2


@njit(cache=True)
def heap_push(h, size, key, node):  # type: ignore[no-untyped-def]
    """Insert (key, node) into the heap rows ``h[:size]``; returns the (maybe grown) heap, size."""
    if size == h.shape[0]:
        grown = np.empty((2 * size, 2), np.int64)
        grown[:size] = h[:size]
        h = grown
    i = size
    while i > 0:
        p = (i - 1) >> 1
        if key < h[p, 0]:
            h[i, 0] = h[p, 0]
            h[i, 1] = h[p, 1]
            i = p
        else:
            break
    h[i, 0] = key
    h[i, 1] = node
    return h, size + 1


@njit(cache=True)
def heap_pop(h, size):  # type: ignore[no-untyped-def]
    """Remove the root (read ``h[0]`` before); returns the new size."""
    size -= 1
    if size == 0:
        return 0
    key, node = h[size, 0], h[size, 1]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= size:
            break
        if c + 1 < size and h[c + 1, 0] < h[c, 0]:
            c += 1
        if h[c, 0] < key:
            h[i, 0] = h[c, 0]
            h[i, 1] = h[c, 1]
            i = c
        else:
            break
    h[i, 0] = key
    h[i, 1] = node
    return size


def new_heap() -> np.ndarray:
    return np.empty((1 << 14, 2), np.int64)


@njit(cache=True, inline="always")
def octile(u, v, ny, nz, pmin):  # type: ignore[no-untyped-def]
    """Heuristic: obstacle-free step cost plus ``pmin`` per step (every entry costs >= pmin)."""
    a = abs(u // (ny * nz) - v // (ny * nz))
    b = abs((u // nz) % ny - (v // nz) % ny)
    c = abs(u % nz - v % nz)
    hi = max(a, max(b, c))
    lo = min(a, min(b, c))
    mid = a + b + c - hi - lo
    return 17 * lo + 14 * (mid - lo) + 10 * (hi - mid) + pmin * hi


@njit(cache=True)
def astar(pen, ny, nz, start, goal, offs, steps, pmin):  # type: ignore[no-untyped-def]
    """Alg. 2.3.1; returns (cost, parent, expansions, g, closed). Ties prefer the larger g."""
    n = pen.shape[0]
    g = np.full(n, INF, np.int64)
    parent = np.full(n, -1, np.int64)
    closed = np.zeros(n, np.uint8)
    h = np.empty((1 << 14, 2), np.int64)
    g[start] = 0
    parent[start] = start
    h, size = heap_push(h, 0, pack(octile(start, goal, ny, nz, pmin), KEY_LOW), start)
    expanded = 0
    while size > 0:
        u = h[0, 1]
        size = heap_pop(h, size)
        if closed[u]:
            continue
        if u == goal:
            break
        closed[u] = 1
        expanded += 1
        gu = g[u]
        for d in range(offs.shape[0]):
            v = u + offs[d]
            pv = pen[v]
            if pv < 0 or closed[v]:
                continue
            c = gu + steps[d] + pv
            if c < g[v]:
                g[v] = c
                parent[v] = u
                tie = KEY_LOW - min(c, KEY_LOW)  # larger g first among equal f
                h, size = heap_push(h, size, pack(c + octile(v, goal, ny, nz, pmin), tie), v)
    return g[goal], parent, expanded, g, closed


@njit(cache=True, inline="always")
def _arc(pen, p, u, step):  # type: ignore[no-untyped-def]
    if pen[p] < 0 or pen[u] < 0:
        return INF
    return step + pen[u]


@njit(cache=True, inline="always")
def lpa_key(u, goal, g, rhs, ny, nz, pmin):  # type: ignore[no-untyped-def]
    """eq. 2.2, packed: [min(g, rhs) + h, min(g, rhs)]."""
    m = min(g[u], rhs[u])
    return pack(m + octile(u, goal, ny, nz, pmin), m)


@njit(cache=True)
def lpa_update(u, start, goal, g, rhs, pen, offs, steps, ny, nz, pmin, h, size):  # type: ignore[no-untyped-def]
    """UpdateVertex(u) of Alg. 2.3.2 (the old OPEN entry is left stale, not deleted)."""
    if u != start:
        best = INF
        for d in range(offs.shape[0] if pen[u] >= 0 else 0):  # arcs into a blocked voxel: inf
            p = u + offs[d]
            if g[p] >= INF:
                continue
            c = _arc(pen, p, u, steps[d])
            if c < INF and g[p] + c < best:
                best = g[p] + c
        rhs[u] = best
    if g[u] != rhs[u]:
        h, size = heap_push(h, size, lpa_key(u, goal, g, rhs, ny, nz, pmin), u)
    return h, size


@njit(cache=True)
def lpa_compute(start, goal, g, rhs, pen, offs, steps, ny, nz, pmin, h, size, budget):  # type: ignore[no-untyped-def]
    """ComputeShortestPath; stops after ``budget`` pops. Returns heap, size, pops, finished."""
    pops = 0
    while True:
        top = INF
        while size > 0:
            u = h[0, 1]
            if g[u] != rhs[u] and h[0, 0] == lpa_key(u, goal, g, rhs, ny, nz, pmin):
                top = h[0, 0]
                break
            size = heap_pop(h, size)  # stale entry
        if size == 0 or not (
            top < lpa_key(goal, goal, g, rhs, ny, nz, pmin) or rhs[goal] != g[goal]
        ):
            return h, size, pops, True
        if pops >= budget:
            return h, size, pops, False
        u = h[0, 1]
        size = heap_pop(h, size)
        pops += 1
        if g[u] > rhs[u]:
            g[u] = rhs[u]
        else:
            g[u] = INF
            h, size = lpa_update(u, start, goal, g, rhs, pen, offs, steps, ny, nz, pmin, h, size)
        for d in range(offs.shape[0]):
            h, size = lpa_update(
                u + offs[d], start, goal, g, rhs, pen, offs, steps, ny, nz, pmin, h, size
            )


@njit(cache=True)
def lpa_seed(g_astar, closed, goal, ny, nz, pmin, g, rhs):  # type: ignore[no-untyped-def]
    """LPA*'s state after ComputeShortestPath from a finished A* search.

    With a consistent heuristic A*'s closed voxels have their exact cost (g = rhs), its open
    voxels their best one-step look-ahead (rhs = tentative g, g = inf) and the rest are
    untouched (inf): exactly the state LPA* reaches. Returns OPEN as a sorted array (a heap).
    """
    n_open = 0
    for u in range(g_astar.shape[0]):
        rhs[u] = g_astar[u]
        if closed[u]:
            g[u] = g_astar[u]
        else:
            g[u] = INF
            if g_astar[u] < INF:
                n_open += 1
    g[goal] = rhs[goal]
    h = np.empty((max(n_open, 1 << 14), 2), np.int64)
    j = 0
    for u in range(g_astar.shape[0]):
        if g[u] >= INF and rhs[u] < INF:
            h[j, 0] = pack(rhs[u] + octile(u, goal, ny, nz, pmin), rhs[u])
            h[j, 1] = u
            j += 1
    order = np.argsort(h[:j, 0], kind="mergesort")
    h[:j] = h[:j][order]
    return h, j


@njit(cache=True)
def lpa_walk(start, goal, g, pen, offs, steps):  # type: ignore[no-untyped-def]
    """Path from the goal back along minimum g + k (goal first); empty if unreachable."""
    out = np.empty(pen.shape[0], np.int64)
    if g[goal] >= INF:
        return out[:0]
    out[0] = goal
    n_out = 1
    u = goal
    while u != start and n_out < out.shape[0]:
        best, arg = INF, -1
        for d in range(offs.shape[0]):
            p = u + offs[d]
            if g[p] >= INF:
                continue
            c = _arc(pen, p, u, steps[d])
            if c < INF and g[p] + c < best:
                best, arg = g[p] + c, p
        if arg < 0:
            return out[:0]
        u = arg
        out[n_out] = u
        n_out += 1
    return out[:n_out]
