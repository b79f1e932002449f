"""The thesis's guidance experiments as timed runs (Sec. 2.2.4, 2.3.4, 2.5.3), for ``qrbp plan``
and ``benchmarks/bench_guidance.py``. Times are wall-clock milliseconds (``perf_counter``) and
CPU milliseconds of the calling thread (``thread_time``, which a loaded machine inflates less).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flight.guidance import costs, octree, paths, regions
from flight.guidance.camera import Camera, observe
from flight.guidance.maps import make_map
from flight.guidance.voxmap import GuidanceError, VoxelMap

Index = tuple[int, int, int]


def stats(ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms, dtype=float) if ms else np.zeros(1)
    return {"median": round(float(np.median(a)), 3), "p95": round(float(np.percentile(a, 95)), 3)}


def timed(fn: Callable[[], Any]) -> tuple[Any, float, float]:
    """(result, wall ms, thread CPU ms) of one call."""
    t, c = time.perf_counter(), time.thread_time()
    out = fn()
    return out, (time.perf_counter() - t) * 1e3, (time.thread_time() - c) * 1e3


def map_info(m: VoxelMap) -> dict[str, Any]:
    return {
        "name": m.name,
        "voxels": list(m.shape),
        "voxel_m": m.voxel_m,
        "occupied_fraction": round(float(m.occupied.mean()), 4),
    }


def partly_explored(truth: VoxelMap, seed: int, frames: int = 20) -> VoxelMap:
    """A belief map after ``frames`` camera frames from random free poses (octree input)."""
    rng = np.random.default_rng(seed)
    belief = VoxelMap.unknown(truth.shape, truth.name, truth.voxel_m)
    free = np.argwhere(~truth.occupied)
    for _ in range(frames):
        p = truth.centers(free[rng.integers(len(free))][None])[0]
        observe(belief, truth, p, float(rng.uniform(0, 2 * np.pi)), Camera())
    return belief


OCTREE_GRID = {
    "mu12": [(0.35, 0.2), (0.5, 0.6), (0.7, 1.2), (0.9, 2.4)],
    "mu34": [(4.0, 0.0), (40.0, 0.1), (100.0, 0.2), (160.0, 0.3)],
}


def bench_octree(seed: int = 0, maps: int = 3, repeats: int = 3) -> dict[str, Any]:
    """Alg. 2.2.1 over the (mu1, mu2) x (mu3, mu4) grid on random maps of 10..30 % fill."""
    per: dict[tuple[float, ...], list[float]] = {}
    cpu: list[float] = []
    wall: list[float] = []
    m = None
    for j in range(maps):
        fill = 0.1 + 0.2 * j / max(maps - 1, 1)
        truth = make_map("random30", seed + j) if fill >= 0.3 else _random(seed + j, fill)
        m = partly_explored(truth, seed + j)
        for mu1, mu2 in OCTREE_GRID["mu12"]:
            for mu3, mu4 in OCTREE_GRID["mu34"]:
                p = octree.OctreeParams(mu1, mu2, mu3, mu4)
                octree.partition(m, p)  # compiled and warm
                for _ in range(repeats):
                    _, w, c = timed(partial(octree.partition, m, p))
                    per.setdefault((mu1, mu2, mu3, mu4), []).append(w)
                    wall.append(w)
                    cpu.append(c)
    assert m is not None
    worst = max(per.items(), key=lambda kv: float(np.median(kv[1])))
    return {
        "octree_ms": stats(wall),
        "octree_cpu_ms": stats(cpu),
        "worst_params": {"mu": list(worst[0]), "median_ms": stats(worst[1])["median"]},
        "map": map_info(m),
    }


def _random(seed: int, fill: float) -> VoxelMap:
    from flight.guidance.maps import random_boxes

    return random_boxes(seed, fill)


def path_obstacle(
    occ: NDArray[np.bool_], path: NDArray[np.int64], j: int, n: int, keep: tuple[Index, Index]
) -> NDArray[np.bool_]:
    """Sec. 2.3.4: obstacle ``j`` of ``n`` on the path, a 3-voxel cube, not on the ends."""
    p = path[int(len(path) * j / (n + 1))]
    changed = np.zeros_like(occ)
    box = tuple(slice(max(int(c) - 1, 0), int(c) + 2) for c in p)
    changed[box] = ~occ[box]
    for end in keep:
        ends = tuple(slice(max(c - 3, 0), c + 4) for c in end)
        changed[ends] = False
    return changed


def bench_paths(
    map_name: str = "random30",
    behaviour: str = "reckless",
    seed: int = 0,
    repeats: int = 3,
    n_obstacles: int = 12,
    start: Index | None = None,
    goal: Index | None = None,
) -> dict[str, Any]:
    """A* from scratch against LPA* repair while obstacles are dropped on the path one by one."""
    if behaviour not in costs.BEHAVIOURS:
        raise GuidanceError(
            f"behaviour {behaviour!r}; expected one of {', '.join(costs.BEHAVIOURS)}"
        )
    beh = costs.BEHAVIOURS[behaviour]
    pmin = costs.min_entry_cost(beh)
    a_ms: list[float] = []
    l_ms: list[float] = []
    a_cpu: list[float] = []
    l_cpu: list[float] = []
    mismatches = fallbacks = changes = 0
    m = make_map(map_name, seed)
    for r in range(repeats):
        m = make_map(map_name, seed + r)
        occ = m.occupied.copy()
        pen = costs.entry_costs(costs.obstacle_distance_vox(occ), beh)
        s = start or _corner(pen, (1, 1, 1))
        g = goal or _corner(pen, (m.shape[0] - 2, m.shape[1] - 2, 1))
        lpa = paths.LPAStar(pen, s, g, pmin)
        paths.astar(pen, s, g, pmin)  # warm
        res = lpa.compute()
        for j in range(1, n_obstacles + 1):
            changed = path_obstacle(occ, res.path, j, n_obstacles, (s, g))
            occ |= changed
            flat = costs.update_entry_costs(pen, occ, changed, beh)
            try:
                fresh, w, c = timed(partial(paths.astar, pen, s, g, pmin))
            except GuidanceError:
                break  # the obstacles closed every way: the experiment ends here
            res, lw, lc = timed(partial(lpa.repair, flat))
            a_ms.append(w)
            a_cpu.append(c)
            l_ms.append(lw)
            l_cpu.append(lc)
            mismatches += int(res.cost != fresh.cost)
            fallbacks += int(res.fell_back)
            changes += 1
    return {
        "astar_ms": stats(a_ms),
        "lpastar_ms": stats(l_ms),
        "astar_cpu_ms": stats(a_cpu),
        "lpastar_cpu_ms": stats(l_cpu),
        "cost_mismatches": mismatches,
        "fallbacks": fallbacks,
        "changes": changes,
        "behaviour": behaviour,
        "map": map_info(m),
    }


def _corner(pen: NDArray[np.int32], near: Index) -> Index:
    from flight.guidance.explore import nearest_traversable

    return nearest_traversable(pen, near)


HOUSE_ENDS: list[tuple[Index, Index]] = [
    ((10, 10, 3), (90, 80, 20)),
    ((60, 20, 3), (90, 80, 20)),
    ((12, 60, 3), (90, 80, 20)),
    ((85, 15, 3), (90, 80, 20)),
]


def bench_regions(
    seed: int = 0, n_paths: int = 2, stride: int = 1, methods: tuple[str, ...] = regions.METHODS
) -> dict[str, Any]:
    """Sec. 2.5.3: every method at every (``stride``-th) point of house paths; ms per point."""
    m = make_map("house", seed)
    pen = costs.entry_costs(costs.obstacle_distance_vox(m.occupied), costs.RECKLESS)
    out: dict[str, Any] = {"map": map_info(m), "paths": []}
    per: dict[str, dict[str, list[float]]] = {
        k: {"ms": [], "cpu": [], "vol": [], "planes": []} for k in methods
    }
    unbounded = {k: 0 for k in methods}
    for s, g in HOUSE_ENDS[:n_paths]:
        path = m.centers(paths.astar(pen, s, g).path)
        out["paths"].append(len(path))
        for meth in methods:
            regions.region_for(meth, m, path, 0)  # warm
            for i in range(0, len(path) - 1, stride):
                reg, w, c = timed(partial(regions.region_for, meth, m, path, i))
                per[meth]["ms"].append(w)
                per[meth]["cpu"].append(c)
                per[meth]["planes"].append(float(len(reg.b)))
                if i % (10 * stride) == 0:
                    per[meth]["vol"].append(reg.volume_m3())
                    unbounded[meth] += int(not reg.bounded_by_obstacles())
    for meth in methods:
        out[meth] = {
            "ms_per_point": stats(per[meth]["ms"]),
            "cpu_ms_per_point": stats(per[meth]["cpu"]),
            "ms_per_plane": round(
                float(np.median(np.asarray(per[meth]["ms"]) / np.asarray(per[meth]["planes"]))), 4
            ),
            "volume_m3": stats(per[meth]["vol"]),
            "unbounded_by_obstacles": unbounded[meth],
            "points": len(per[meth]["ms"]),
        }
    return out
