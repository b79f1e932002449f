"""Throughput of the study executor: a Monte Carlo of hover vehicles in vehicle-seconds of
simulated flight per wall second, on the local executor with 1 and 2 worker processes and on a
Dask LocalCluster of 2 single-threaded worker processes on loopback; the ratio Dask / local, and
the ratio to (cores x the single-vehicle physics-only rate) measured in the same run.

Run: ``python benchmarks/bench_study.py [--quick] [--n N] [--controller NAME]`` (prints figures;
no assertions). Every executor must return the same per-vehicle results; the script says whether
they do. Every Dask worker is warmed up (imports, numba cache: one vehicle each) before the timed study,
as on a long-lived cluster; the cluster's start-up is printed separately.
"""

from __future__ import annotations

import argparse
import functools
import os
import time

from flight.monte_carlo import MonteCarloStudy, fly_vehicle
from flight.study.executor import StudyOptions, default_workers, run_study


def _load() -> str:
    try:
        return " / ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def physics_only_rate(seconds: float = 10.0) -> float:
    """One vehicle's physics alone (1 kHz RK4, inputs held), times real time (as bench_sim)."""
    from flight.sim import Simulator
    from flight.types import ActuatorInputs

    sim = Simulator()
    sim.step(ActuatorInputs(0.5, 0.0, 0.0, 0.0), 0.01)
    t0 = time.perf_counter()
    sim.step(ActuatorInputs(0.5, 0.01, 0.0, 0.0), seconds)
    return seconds / (time.perf_counter() - t0)


def timed(study: MonteCarloStudy, n: int, options: StudyOptions) -> tuple[float, float, list]:
    """(vehicle-seconds, wall seconds, per-vehicle results) of one study."""
    t0 = time.perf_counter()
    out = run_study(functools.partial(fly_vehicle, study), range(n), options)
    wall = time.perf_counter() - t0
    return sum(s["sim_s"] for s in out), wall, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="8 vehicles instead of 40")
    ap.add_argument("--n", type=int, default=None, help="vehicles per study")
    ap.add_argument("--controller", default=None, help="controller (default: qrbp's default)")
    args = ap.parse_args()
    n = args.n or (8 if args.quick else 40)
    cores = default_workers()
    print(f"load average (1/5/15 min): {_load()} on {cores} cores; {n} hover vehicles per study")
    study = MonteCarloStudy(profile="hover", controller=args.controller, seed=0)
    fly_vehicle(study, 0)  # imports and the numba cache, before anything is timed
    physics = physics_only_rate()
    print(f"physics only, one vehicle: {physics:.0f} x real time")

    figures: dict[str, float] = {}
    results: dict[str, list] = {}
    for label, options in (
        ("local, 1 worker", StudyOptions(workers=1)),
        ("local, 2 workers", StudyOptions(workers=2)),
    ):
        vs, wall, results[label] = timed(study, n, options)
        figures[label] = vs / wall
        print(f"{label}: {vs:.0f} vehicle-s in {wall:.2f} s -> {vs / wall:.1f} vehicle-s/s")

    from distributed import LocalCluster

    t0 = time.perf_counter()
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:  # fmt: skip
        up = time.perf_counter() - t0
        dask = StudyOptions(cluster=cluster.scheduler_address)
        from distributed import Client

        t0 = time.perf_counter()
        with Client(cluster.scheduler_address, set_as_default=False) as client:
            client.run(functools.partial(fly_vehicle, study, 0))  # on every worker
        warm = time.perf_counter() - t0
        print(f"Dask LocalCluster (2 processes x 1 thread, loopback): up in {up:.1f} s, "
              f"workers warmed in {warm:.1f} s")  # fmt: skip
        label = "Dask, 2 workers"
        vs, wall, results[label] = timed(study, n, dask)
        figures[label] = vs / wall
        print(f"{label}: {vs:.0f} vehicle-s in {wall:.2f} s -> {vs / wall:.1f} vehicle-s/s")

    same = all(r == results["local, 1 worker"] for r in results.values())
    print(f"per-vehicle results identical on every executor: {same}")
    local2 = figures["local, 2 workers"]
    print(f"Dask / local (2 workers each): {figures['Dask, 2 workers'] / local2:.2f}")
    print(f"2 workers / 1 worker: {local2 / figures['local, 1 worker']:.2f}")
    ceiling = cores * physics
    print(
        f"local 2 workers / ({cores} cores x physics-only {physics:.0f} x) = "
        f"{local2:.1f} / {ceiling:.0f} = {local2 / ceiling:.3f}"
    )
    print(f"load average after: {_load()}")


if __name__ == "__main__":
    main()
