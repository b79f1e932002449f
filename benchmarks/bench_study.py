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


def physics_only_rate(seconds: float = 10.0) -> tuple[float, float]:
    """One vehicle's physics alone (1 kHz RK4, inputs held), times real time by wall clock and
    by CPU time (as bench_sim)."""
    from flight.sim import Simulator
    from flight.types import ActuatorInputs

    sim = Simulator()
    sim.step(ActuatorInputs(0.5, 0.0, 0.0, 0.0), 0.01)
    t0, c0 = time.perf_counter(), time.process_time()
    sim.step(ActuatorInputs(0.5, 0.01, 0.0, 0.0), seconds)
    return seconds / (time.perf_counter() - t0), seconds / (time.process_time() - c0)


def _cpu_s() -> float:
    """CPU time of this process and of its finished (reaped) children, e.g. a pool's workers."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _worker_cpu_s() -> float:
    return time.process_time()


def timed(
    study: MonteCarloStudy, n: int, options: StudyOptions, client: object = None
) -> tuple[float, float, float, list]:
    """(vehicle-seconds, wall seconds, CPU seconds, per-vehicle results) of one study. The CPU
    time is this process's and its workers' (on Dask: read on each worker through ``client``);
    on a machine shared with other work it is what the study itself cost."""

    def cpu() -> float:
        extra = sum(client.run(_worker_cpu_s).values()) if client is not None else 0.0  # type: ignore[attr-defined]
        return _cpu_s() + extra

    c0, t0 = cpu(), time.perf_counter()
    out = run_study(functools.partial(fly_vehicle, study), range(n), options)
    wall = time.perf_counter() - t0
    return sum(s["sim_s"] for s in out), wall, cpu() - c0, out


def _line(label: str, vs: float, wall: float, cpu: float) -> str:
    return (
        f"{label}: {vs:.0f} vehicle-s in {wall:.2f} s -> {vs / wall:.1f} vehicle-s/s by wall clock; "
        f"{cpu:.1f} CPU-s -> {vs / cpu:.1f} vehicle-s per CPU-s"
    )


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
    physics, physics_cpu = physics_only_rate()
    print(f"physics only, one vehicle: {physics:.0f} x real time by wall clock, "
          f"{physics_cpu:.0f} x by CPU time")  # fmt: skip

    figures: dict[str, float] = {}
    per_cpu: dict[str, float] = {}
    results: dict[str, list] = {}
    for label, options in (
        ("local, 1 worker", StudyOptions(workers=1)),
        ("local, 2 workers", StudyOptions(workers=2)),
    ):
        vs, wall, cpu, results[label] = timed(study, n, options)
        figures[label], per_cpu[label] = vs / wall, vs / cpu
        print(_line(label, vs, wall, cpu))

    from distributed import LocalCluster

    # the workers' statistical profiler samples the compute thread every 10 ms (measured here:
    # 15.1 CPU-s with it against 10.8 without for the same 8 vehicles); off, as docs/ARCHITECTURE.md
    # advises for study workers
    os.environ.setdefault("DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED", "False")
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
            vs, wall, cpu, results[label] = timed(study, n, dask, client)
            figures[label], per_cpu[label] = vs / wall, vs / cpu
            print(_line(label, vs, wall, cpu))

    same = all(r == results["local, 1 worker"] for r in results.values())
    print(f"per-vehicle results identical on every executor: {same}")
    local2 = figures["local, 2 workers"]
    print(f"Dask / local (2 workers each): {figures['Dask, 2 workers'] / local2:.2f}")
    print(f"2 workers / 1 worker: {local2 / figures['local, 1 worker']:.2f}")
    ceiling = cores * physics
    print(
        f"local 2 workers / ({cores} cores x physics-only {physics:.0f} x) = "
        f"{local2:.1f} / {ceiling:.0f} = {local2 / ceiling:.3f} by wall clock"
    )
    print(
        f"by CPU time (what the study costs, whatever else runs): Dask / local "
        f"{per_cpu['Dask, 2 workers'] / per_cpu['local, 2 workers']:.2f}; one vehicle-second "
        f"costs {1 / per_cpu['local, 2 workers']:.3f} CPU-s on the local executor, so an idle "
        f"{cores}-core machine would give about {cores * per_cpu['local, 2 workers']:.1f} "
        f"vehicle-s/s = {per_cpu['local, 2 workers'] / physics_cpu:.3f} of cores x physics-only "
        "(both by CPU time)"
    )
    print(f"load average after: {_load()}")


if __name__ == "__main__":
    main()
