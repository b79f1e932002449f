"""Guidance benchmarks (thesis Chapter 2): prints figures, asserts nothing.

Each line: our median time (wall clock and thread CPU), a plain reference implementation timed in
the same run, the thesis's figure, and the target.

1. Octree partition (Alg. 2.2.1) on 100 x 100 x 30 voxels: compiled DIVIDE on summed-area tables
   against a plain recursive DIVIDE that sums each child's voxels with numpy.
2. A* corner to corner and LPA* repair while obstacles drop on the path (Sec. 2.3.4): compiled
   planners against the pure-Python heapq reference (``flight.guidance.paths_ref``).
3. Regions per path point on the two-story house (Table 2.2): each method against the same
   method given every obstacle voxel of the map (no local box).
4. fMPC step (one segment's re-weighted QP pair): the interior-point solver against SciPy's
   SLSQP on the same QP.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_guidance.py [--quick] [--json]``
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from functools import partial
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flight.guidance import bench, costs, octree, paths, paths_ref, regions  # noqa: E402
from flight.guidance.bench import stats, timed  # noqa: E402
from flight.guidance.fmpc import FmpcParams  # noqa: E402
from flight.guidance.maps import make_map  # noqa: E402
from flight.guidance.voxmap import VoxelMap  # noqa: E402


def plain_partition(m: VoxelMap, p: octree.OctreeParams) -> int:
    """Alg. 2.2.1 as written: recursive DIVIDE, counts by summing each child's voxels."""
    occ, exp = m.occupied, m.explored
    leaves = 0

    def divide(lo: np.ndarray, hi: np.ndarray, root: bool) -> None:
        nonlocal leaves
        mid = (lo + hi) // 2
        for c in range(8):
            bits = np.array([(c >> a) & 1 for a in range(3)], bool)
            clo, chi = np.where(bits, mid, lo), np.where(bits, hi, mid)
            if np.any(chi <= clo):
                continue
            box = tuple(slice(a, b) for a, b in zip(clo, chi))
            n = int(np.prod(chi - clo))
            n_exp, n_occ = int(exp[box].sum()), int(occ[box].sum())
            l_min = float(np.min(chi - clo)) * m.voxel_m
            if (
                n > 1
                and n_exp / n < p.mu1
                and l_min / 2 >= p.mu2
                and (n_exp >= p.mu3 or n_occ / n >= p.mu4)
            ):
                divide(clo, chi, False)
            else:
                leaves += 1

    divide(np.zeros(3, int), np.asarray(m.shape), True)
    return leaves


def octree_rows(quick: bool) -> list[dict[str, object]]:
    m = bench.partly_explored(make_map("random30", 0), 0)
    rows = []
    for mu in [(0.35, 0.2, 4.0, 0.0), (0.6, 0.4, 20.0, 0.1), (0.9, 2.4, 160.0, 0.3)]:
        p = octree.OctreeParams(*mu)
        bins = octree.partition(m, p)
        ours = [timed(lambda p=p: octree.partition(m, p)) for _ in range(5)]
        n_ref = plain_partition(m, p)
        ref = [timed(lambda p=p: plain_partition(m, p)) for _ in range(1 if quick else 2)]
        assert n_ref == len(bins), "plain and compiled partitions differ"
        rows.append(row(f"octree mu={mu} ({len(bins)} leaves)", ours, ref, "65-230 ms", "<= 25 ms"))
    return rows


def row(name: str, ours: list, ref: list | None, thesis: str, target: str) -> dict[str, object]:
    return {
        "name": name,
        "ms": stats([w for _, w, _ in ours]),
        "cpu_ms": stats([c for _, _, c in ours]),
        "reference_ms": stats([w for _, w, _ in ref]) if ref else None,
        "thesis": thesis,
        "target": target,
    }


def path_rows(quick: bool) -> list[dict[str, object]]:
    rows = []
    m = make_map("random30", 0)
    d = costs.obstacle_distance_vox(m.occupied)
    for name, beh, thesis in (
        ("reckless", costs.RECKLESS, "62.1 ms"),
        ("tactical", costs.TACTICAL, "80.9 ms"),
    ):
        pen = costs.entry_costs(d, beh)
        pm = costs.min_entry_cost(beh)
        s, g = bench._corner(pen, (1, 1, 1)), bench._corner(pen, (98, 98, 1))
        paths.astar(pen, s, g, pm)
        ours = [timed(partial(paths.astar, pen, s, g, pm)) for _ in range(7)]
        fs, fg = (int(np.ravel_multi_index(v, pen.shape)) for v in (s, g))
        slow = quick and name == "tactical"  # the pure-Python tactical search takes ~20 s
        ref = None if slow else [timed(partial(paths_ref.astar, pen, fs, fg, pm))]
        if ref:
            assert ref[0][0][0] == ours[0][0].cost, "reference and compiled A* costs differ"
        rows.append(row(f"A* corner to corner, {name}", ours, ref, thesis, "<= 10 ms"))
    for name, thesis in (("reckless", "11.4 ms"), ("tactical", "15.4 ms")):
        doc = bench.bench_paths("random30", name, seed=0, repeats=1 if quick else 3)
        rows.append({
            "name": f"LPA* repair, {name} ({doc['changes']} changes, {doc['fallbacks']} fall-backs, {doc['cost_mismatches']} cost mismatches)",
            "ms": doc["lpastar_ms"], "cpu_ms": doc["lpastar_cpu_ms"],
            "reference_ms": doc["astar_ms"], "thesis": thesis, "target": "<= 15 ms (reference: A* from scratch)",
        })  # fmt: skip
    return rows


def region_rows(quick: bool) -> list[dict[str, object]]:
    m = make_map("house", 0)
    pen = costs.entry_costs(costs.obstacle_distance_vox(m.occupied), costs.RECKLESS)
    path = m.centers(paths.astar(pen, *bench.HOUSE_ENDS[0]).path)
    every = m.centers(np.argwhere(m.occupied))
    slopes = {"mdca": ("3.374 ms/pt", "<= 0.337 ms/pt"), "bubble": ("8.669 ms/pt", "<= 0.867 ms/pt"),
              "sfc": ("19.684 ms/pt", "<= 0.5 ms/pt"), "iris": ("12.537 ms/pt", "<= 0.7 ms/obstacle box")}  # fmt: skip
    rows = []
    idx = range(0, len(path) - 1, 8 if quick else 3)
    for meth, (thesis, target) in slopes.items():
        regions.region_for(meth, m, path, 0)
        ours = [timed(lambda meth=meth, i=i: regions.region_for(meth, m, path, i)) for i in idx]
        orig = regions.local_obstacles
        regions.local_obstacles = partial(_every_obstacle, orig, every)  # type: ignore[assignment]
        try:
            ref = [
                timed(lambda meth=meth, i=i: regions.region_for(meth, m, path, i))
                for i in list(idx)[:5]
            ]
        finally:
            regions.local_obstacles = orig  # type: ignore[assignment]
        planes = np.median([len(r.b) for r, _, _ in ours])
        rows.append(
            row(f"{meth} per path point ({planes:.0f} planes median)", ours, ref, thesis, target)
        )
    return rows


def _every_obstacle(orig, every, mm, centre, half_m):  # type: ignore[no-untyped-def]
    """The local box of ``orig`` with every obstacle of the map in it (the plain variant)."""
    loc = orig(mm, centre, half_m)
    return regions.Local(every, loc.lo, loc.hi)


def fmpc_rows(quick: bool) -> list[dict[str, object]]:
    from scipy.optimize import minimize

    import flight.guidance.fmpc as fm
    from flight.guidance.pipeline import plan_along

    m = make_map("office", 0)
    d = costs.obstacle_distance_vox(m.occupied)
    res = paths.astar(costs.entry_costs(d, costs.RECKLESS), (10, 10, 5), (90, 80, 5))
    captured: list[tuple] = []
    solve = fm.solve_qp

    def spy(*a, **k):  # type: ignore[no-untyped-def]
        captured.append(a)
        return solve(*a, **k)

    fm.solve_qp = spy  # type: ignore[assignment]
    try:
        plan = plan_along(m, res.path, d, FmpcParams(mu13=0.7))
    finally:
        fm.solve_qp = solve  # type: ignore[assignment]
    step_ms = plan.knots.solve_ms
    ours = [(None, w, w) for w in step_ms]
    ref = []
    for H, c, E, e, G, h in captured[: 3 if quick else 8]:
        cons = [
            {"type": "eq", "fun": lambda z, E=E, e=e: E @ z - e},
            {"type": "ineq", "fun": lambda z, G=G, h=h: h - G @ z},
        ]
        ref.append(timed(lambda H=H, c=c, cons=cons: minimize(lambda z: 0.5 * z @ H @ z + c @ z, np.zeros(len(c)),
                   jac=lambda z: H @ z + c, method="SLSQP", constraints=cons, options={"maxiter": 300})))  # fmt: skip
    r = row(f"fMPC step ({len(step_ms)} segments, 2 QPs each)", ours, None, "none", "<= 10 ms")
    r["cpu_ms"] = None
    r["reference_ms"] = stats([2 * w for _, w, _ in ref])
    r["name"] += "; reference: SciPy SLSQP on the same QPs"
    return [r]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats (about a minute)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    rows = (
        octree_rows(args.quick)
        + path_rows(args.quick)
        + region_rows(args.quick)
        + fmpc_rows(args.quick)
    )
    if args.json:
        print(json.dumps(rows))
        return
    for r in rows:
        ref = r["reference_ms"]
        cpu = r["cpu_ms"]
        print(r["name"])
        print(
            f"    ours median {r['ms']['median']} ms (p95 {r['ms']['p95']})"  # type: ignore[index]
            + (f", thread CPU {cpu['median']} ms" if cpu else "")  # type: ignore[index]
            + (f" | reference median {ref['median']} ms" if ref else "")  # type: ignore[index]
            + f" | thesis {r['thesis']} | target {r['target']}"
        )
    print(f"load average at the end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
