"""Controller tick time: both controllers (mrac, baseline = adaptation off), mixer, thrust maps.

Replays the state estimates of a simulated hover flight (the flight simulator, default model
uncertainty) through each controller and times every ``update`` call; prints p50 / p99 / max in
microseconds. The target is p99 <= 500 us on the development machine. Run:

    python benchmarks/bench_controller.py [--ticks 3000] [--json]

Two clocks: wall time (``perf_counter``), which on a shared machine includes the time the
process waits for a core (the tail then measures the other processes), and this thread's CPU time
(``thread_time``), the controller's own cost. The load average is printed next to the figures.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import time

import numpy as np

from flight.control import build_controller
from flight.control.calibration_file import load_calibration
from flight.control.mixer import MixerGeometry, pixhawk_wrench, rotor_thrusts
from flight.model.params import load_vehicle
from flight.sim import Simulator
from flight.trajectory.profiles import get_profile


def _record(n_ticks: int) -> list:
    """(estimate, setpoint) pairs of a real closed-loop hover."""
    traj = get_profile("hover")
    sim = Simulator(seed=3, mass_scale=1.15, inertia_scale=1.3, aero_scale=0.8)
    ctl = build_controller()
    ctl.reset(sim.estimate())
    pairs = []
    for i in range(n_ticks):
        t = (i % 1400) * 0.01
        est, sp = sim.estimate(), traj.sample(t)
        pairs.append((est, sp))
        sim.step(ctl.update(est, sp).inputs, 0.01)
    return pairs


def _stats(samples_us: list[float]) -> dict[str, float]:
    a = np.asarray(samples_us)
    return {
        "p50_us": round(float(np.percentile(a, 50)), 1),
        "p99_us": round(float(np.percentile(a, 99)), 1),
        "max_us": round(float(a.max()), 1),
        "n": int(a.size),
    }


def _time(fn, args_list) -> dict[str, dict[str, float]]:
    gc.collect()
    gc.disable()  # the controller allocates little; GC pauses are the runtime's, not ours
    try:
        wall, cpu = [], []
        for args in args_list:
            c0 = time.thread_time_ns()
            t0 = time.perf_counter_ns()
            fn(*args)
            t1 = time.perf_counter_ns()
            c1 = time.thread_time_ns()
            wall.append((t1 - t0) / 1000.0)
            cpu.append((c1 - c0) / 1000.0)
    finally:
        gc.enable()
    return {"wall": _stats(wall), "cpu": _stats(cpu)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=3000)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    pairs = _record(min(args.ticks, 1400))
    pairs = (pairs * (args.ticks // len(pairs) + 1))[: args.ticks]
    results: dict[str, dict[str, dict[str, float]]] = {}
    for name in ("mrac", "baseline"):
        for fast in (False, True):  # the readable reference, then the compiled tick
            ctl = build_controller(name, fast=fast)
            ctl.reset(pairs[0][0], pairs[0][1])
            for est, sp in pairs[:200]:  # warm-up
                ctl.update(est, sp)
            results[f"controller_{name}{'_fast' if fast else ''}"] = _time(ctl.update, pairs)
    geom = MixerGeometry.from_vehicle(load_vehicle())
    rng = np.random.default_rng(0)
    wrenches = [(np.array([11.0, 12.0, 0.0, 0.0]) + rng.normal(size=4) * 0.3,) for _ in pairs]
    results["mixer_3.89+4.1"] = _time(
        lambda w: (rotor_thrusts(geom, w), pixhawk_wrench(geom, w)), wrenches
    )
    cal = load_calibration()
    args4 = [(23.0 + 3 * rng.normal(), *(0.3 * rng.normal(size=3))) for _ in pairs]
    results["thrust_maps_4.3-4.6"] = _time(cal.u_from_wrench, args4)
    load = os.getloadavg()
    report = {"results": results, "loadavg_1min": round(load[0], 2), "cores": os.cpu_count()}
    if args.json:
        print(json.dumps(report))
    else:
        print(
            f"controller tick benchmark ({args.ticks} ticks; load average {load[0]:.1f} "
            f"on {os.cpu_count()} cores)"
        )
        for key, both in results.items():
            for clock, st in both.items():
                print(
                    f"  {key:22s} {clock:4s} p50 {st['p50_us']:8.1f} us  p99 {st['p99_us']:8.1f} us"
                    f"  max {st['max_us']:9.1f} us"
                )
        for clock in ("wall", "cpu"):
            ok = all(
                results[f"controller_{n}"][clock]["p99_us"] <= 500.0 for n in ("mrac", "baseline")
            )
            print(f"  target p99 <= 500 us ({clock} clock): {'met' if ok else 'NOT met'}")
            ok = all(
                results[f"controller_{n}_fast"][clock]["p99_us"] <= 100.0
                for n in ("mrac", "baseline")
            )
            print(f"  target p99 <= 100 us, compiled ({clock} clock): {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
