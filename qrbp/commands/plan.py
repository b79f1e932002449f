"""``qrbp plan``: the tactical guidance system of thesis Chapter 2 on generated maps.

Sub-commands: ``bench-octree`` (Alg. 2.2.1 timings, Fig. 2.1-2.4), ``bench-paths`` (A* against
LPA* while obstacles are dropped on the path, Fig. 2.5-2.8), ``bench-regions`` (MDCA, Bubble-bath,
SFC, IRIS on two-story house paths, Table 2.2) and ``explore`` (the whole loop until 97 % of the
map is explored, Fig. 2.19-2.20; ``--out`` writes the flown trajectory as laboratory JSON).
"""

from __future__ import annotations

import os

# The planners solve many small dense problems; several BLAS threads per process only fight each
# other (and other processes) for the cores. Must be set before numpy is first imported.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

from flight.errors import ConfigError  # noqa: E402
from qrbp.commands import options  # noqa: E402

MAPS = ("random30", "random10", "office", "house")

EPILOG = """examples:
  qrbp plan bench-paths --json                      A* vs LPA* on the 100 x 100 x 30 random map
  qrbp plan bench-paths --behaviour tactical --map office
  qrbp plan bench-octree --json                     Alg. 2.2.1 over the mu1..mu4 grid
  qrbp plan bench-regions --json                    MDCA, Bubble-bath, SFC, IRIS per path point
  qrbp plan explore --map office --behaviour tactical --seed 1 --json --out traj.json

Maps: random30 (20 x 20 x 6 m, 30 % 1 m^3 boxes), random10, office (one floor), house (two
stories with stairs), or a .npy file holding a 3-D boolean occupancy array (0.2 m voxels).
"""


def register(parser: argparse.ArgumentParser) -> None:
    """Add the ``bench-octree``/``bench-paths``/``bench-regions``/``explore`` sub-commands."""
    parser.formatter_class = options.HelpFormatter
    parser.epilog = EPILOG
    sub = parser.add_subparsers(
        dest="plan_command", metavar="SUBCOMMAND", required=True, help="what to run"
    )

    def common(p: argparse.ArgumentParser, default_map: str | None) -> None:
        if default_map is not None:
            p.add_argument("--map", type=MAP, default=default_map, help="map name or .npy file")
        p.add_argument("--seed", type=options.SEED, default=0, help="map seed")
        p.add_argument("--json", action="store_true", help="print exactly one JSON object")

    def behaviour(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--behaviour",
            choices=("reckless", "tactical"),
            default="reckless",
            help="path cost, coasting and goal selection of Sec. 2.6",
        )

    p = sub.add_parser("bench-octree", help="time Alg. 2.2.1 over the mu1..mu4 grid", epilog=EPILOG,
                       formatter_class=options.HelpFormatter)  # fmt: skip
    common(p, None)
    p.add_argument("--maps", type=options.count(1, 1000), default=3,
                   help="random maps of 10..30 %% fill")  # fmt: skip
    p.add_argument("--repeats", type=options.count(1, 1000), default=3,
                   help="timed runs per parameter set")  # fmt: skip
    p.set_defaults(func=run_octree)

    p = sub.add_parser("bench-paths", help="time A* and LPA* as obstacles fall on the path", epilog=EPILOG,
                       formatter_class=options.HelpFormatter)  # fmt: skip
    common(p, "random30")
    behaviour(p)
    p.add_argument("--repeats", type=options.count(1, 1000), default=3, help="maps (seeds) to run")
    p.add_argument("--obstacles", type=options.count(0, 100_000), default=12,
                   help="obstacles added one by one")  # fmt: skip
    p.add_argument("--start", type=VOXEL, default=None, metavar="I,J,K", help="start voxel")
    p.add_argument(
        "--goal",
        type=VOXEL,
        default=None,
        metavar="I,J,K",
        help="goal voxel",
    )
    p.set_defaults(func=run_paths)

    p = sub.add_parser("bench-regions", help="time MDCA, Bubble-bath, SFC, IRIS per path point", epilog=EPILOG,
                       formatter_class=options.HelpFormatter)  # fmt: skip
    common(p, None)
    p.add_argument("--paths", type=options.count(1, 4), default=2, help="house paths (1-4)")
    p.add_argument("--stride", type=options.count(1, 10_000), default=2,
                   help="every N-th path point")  # fmt: skip
    p.set_defaults(func=run_regions)

    p = sub.add_parser("explore", help="explore a map until 97 %% is seen", epilog=EPILOG,
                       formatter_class=options.HelpFormatter)  # fmt: skip
    common(p, "office")
    behaviour(p)
    p.add_argument("--target", type=options.Number(0.0, 1.0, lo_open=True), default=0.97,
                   help="explored fraction to reach")  # fmt: skip
    p.add_argument("--max-goals", type=options.count(1, 1_000_000), default=300,
                   help="give up after this many goals")  # fmt: skip
    p.add_argument(
        "--start",
        type=options.Numbers(options.Number(), n=3, parsed=True),
        default=None,
        metavar="X,Y,Z",
        help="start position in metres (the default is 1,1,1)",
    )
    p.add_argument(
        "--out",
        type=options.OutputFile((".json",)),
        default=None,
        help="write the flown trajectory (laboratory .json)",
    )
    options.overwrite_option(p)
    p.set_defaults(func=run_explore)


VOXEL = options.Numbers(options.Number(0, 100_000, integer=True), n=3, parsed=True)
"""A voxel I,J,K (integer indices)."""
MAP = options.Name(
    lambda: MAPS, path_suffix=".npy", file=options.InputFile(lambda p: load_map(str(p), 0))
)
"""A generated map by name, or a .npy occupancy array (loaded, so checked, when given)."""


def load_map(name: str, seed: int) -> Any:
    """A generated map by name, or a .npy occupancy array; one-line errors otherwise."""
    from flight.guidance.maps import make_map
    from flight.guidance.voxmap import VoxelMap

    if not name.endswith(".npy"):
        return make_map(name, seed)
    import numpy as np

    try:
        occ = np.load(name, allow_pickle=False)
    except (OSError, ValueError) as err:
        raise ConfigError(f"{name}: cannot read the map ({err})") from err
    if occ.ndim != 3 or occ.dtype != bool or min(occ.shape) < 2:
        raise ConfigError(
            f"{name}: map is {occ.dtype} of shape {occ.shape}; expected a 3-D boolean array"
        )
    return VoxelMap.from_occupied(occ, name=Path(name).name)


def _emit(doc: dict[str, Any], as_json: bool, lines: list[str]) -> None:
    if as_json:
        print(json.dumps(doc))
    else:
        print("\n".join(lines))


def run_octree(args: argparse.Namespace) -> int:
    from flight.guidance import bench

    doc = bench.bench_octree(seed=args.seed, maps=args.maps, repeats=args.repeats)
    o, c = doc["octree_ms"], doc["octree_cpu_ms"]
    _emit(doc, args.json, [
        f"octree partition on {doc['map']['voxels']} voxels: median {o['median']} ms, p95 {o['p95']} ms "
        f"(thread CPU {c['median']} / {c['p95']} ms); thesis 65-230 ms, target <= 25 ms",
        f"slowest parameters mu1..mu4 = {doc['worst_params']['mu']}: median {doc['worst_params']['median_ms']} ms",
    ])  # fmt: skip
    return 0


def run_paths(args: argparse.Namespace) -> int:
    from flight.guidance import bench

    if args.map.endswith(".npy"):
        raise ConfigError(f"{args.map}: bench-paths runs on the generated maps {', '.join(MAPS)}")
    doc = bench.bench_paths(
        args.map, args.behaviour, args.seed, args.repeats, args.obstacles, args.start, args.goal
    )
    a, lp = doc["astar_ms"], doc["lpastar_ms"]
    thesis = {"reckless": (62.1, 11.4), "tactical": (80.9, 15.4)}[args.behaviour]
    _emit(doc, args.json, [
        f"{args.behaviour} on {doc['map']['name']} {doc['map']['voxels']}: {doc['changes']} map changes",
        f"  A* from scratch: median {a['median']} ms, p95 {a['p95']} ms (thesis {thesis[0]} ms, target <= 10 ms)",
        f"  LPA* repair:     median {lp['median']} ms, p95 {lp['p95']} ms (thesis {thesis[1]} ms, target <= 15 ms)",
        f"  cost mismatches {doc['cost_mismatches']}, fall-backs {doc['fallbacks']}",
    ])  # fmt: skip
    return 0


def run_regions(args: argparse.Namespace) -> int:
    from flight.guidance import bench

    if not 1 <= args.paths <= 4 or args.stride < 1:
        raise ConfigError(
            f"--paths {args.paths} / --stride {args.stride}: expected 1-4 paths and a stride >= 1"
        )
    doc = bench.bench_regions(seed=args.seed, n_paths=args.paths, stride=args.stride)
    slopes = {"mdca": 3.374, "bubble": 8.669, "sfc": 19.684, "iris": 12.537}
    lines = [f"house map, paths of {doc['paths']} points"]
    for meth, slope in slopes.items():
        r = doc[meth]
        lines.append(
            f"  {meth:7s} median {r['ms_per_point']['median']} ms/point (thesis slope {slope}), "
            f"volume median {r['volume_m3']['median']} m^3, unbounded by obstacles {r['unbounded_by_obstacles']}"
        )
    _emit(doc, args.json, lines)
    return 0


def run_explore(args: argparse.Namespace) -> int:
    import numpy as np

    from flight.guidance.explore import explore
    from flight.guidance.export import lab_json

    truth = load_map(args.map, args.seed)
    if not 0 < args.target <= 1 or args.max_goals < 1:
        raise ConfigError(
            f"--target {args.target} / --max-goals {args.max_goals}: expected (0, 1] and >= 1"
        )
    if args.out is not None:
        from flight.outputs import check_file

        check_file(args.out, option="--out", what="trajectory", suffixes=(".json",),
                   overwrite=args.overwrite)  # fmt: skip
    start = np.asarray(args.start, float) if args.start is not None else None
    res = explore(
        truth, args.behaviour, start_m=start, target=args.target, max_goals=args.max_goals
    )
    doc = res.summary()
    doc["map"] = truth.name
    doc["behaviour"] = args.behaviour
    if args.out is not None and res.knots is not None and len(res.knots.t_s) > 1:
        from flight.atomic_write import atomic_write_text

        atomic_write_text(args.out, json.dumps(lab_json(res.knots)))
        doc["out"] = str(args.out)
    _emit(doc, args.json, [f"{k}: {v}" for k, v in doc.items() if k != "out"])
    if "out" in doc:
        options.wrote(args, "trajectory", args.out)
    return 0 if doc["status"] == "complete" else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit("run as: qrbp plan ...")
