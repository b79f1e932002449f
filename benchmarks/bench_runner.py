"""Runner tick lateness over loopback MAVLink at 100 Hz and 400 Hz (target: p99 < 1 ms at 100 Hz).

Each case starts LINK's simulated PX4-like vehicle in real time on a free loopback UDP port,
connects the pymavlink Vehicle to it, and flies the hover profile with the controller ``qrbp fly``
uses (CONTROL's ``build_controller``, MODEL's baseline until it lands) through
:class:`flight.runner.ControllerRunner`. Lateness = how late each tick started against its absolute
deadline; controller = compute time of ``update``; overruns = ticks later than 2 periods.

Run: ``python benchmarks/bench_runner.py [--seconds 10] [--rates 100 400] [--json]``
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np


def run_case(rate_hz: float, seconds: float) -> dict[str, float | int | str]:
    from flight.link import open_vehicle
    from flight.runner import ControllerRunner
    from flight.runner.cli import build_controller
    from flight.trajectory.profiles import hover_profile

    vehicle = open_vehicle("sim:", telemetry_hz=max(100.0, rate_hz))
    vehicle.connect(timeout_s=10.0)
    try:
        climb_s = 2.0
        traj = hover_profile(altitude_m=1.0, climb_rate_m_s=1.0 / climb_s, hold_s=seconds)
        controller = build_controller("mrac", "hover", rate_hz)
        runner = ControllerRunner(vehicle, controller, traj, rate_hz=rate_hz)
        runner.check()
        runner.arm()
        t0 = time.perf_counter()
        result = runner.run()
        wall_s = time.perf_counter() - t0
    finally:
        vehicle.close()
    flown = [t for t in result.ticks if t.state in ("RUNNING", "HOLDING", "LANDING")]
    late_us = np.array([t.lateness_s for t in result.ticks]) * 1e6
    comp_us = np.array([t.compute_s for t in flown if t.compute_s > 0]) * 1e6
    return {
        "rate_hz": rate_hz,
        "termination": result.termination.name,
        "ticks": len(result.ticks),
        "wall_s": round(wall_s, 2),
        "lateness_p50_us": float(np.percentile(late_us, 50)),
        "lateness_p99_us": float(np.percentile(late_us, 99)),
        "lateness_max_us": float(late_us.max()),
        "overruns": int(sum(t.late for t in result.ticks)),
        "controller_p50_us": float(np.percentile(comp_us, 50)) if comp_us.size else float("nan"),
        "controller_p99_us": float(np.percentile(comp_us, 99)) if comp_us.size else float("nan"),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="hover hold per rate")
    parser.add_argument("--rates", type=float, nargs="+", default=[100.0, 400.0])
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    rows = [run_case(rate, args.seconds) for rate in args.rates]
    if args.json:
        print(json.dumps(rows))
        return 0
    print("runner tick lateness over loopback MAVLink (simulated vehicle, real time)")
    for r in rows:
        print(
            f"{r['rate_hz']:5.0f} Hz: lateness p50 {r['lateness_p50_us']:7.1f} us  "
            f"p99 {r['lateness_p99_us']:7.1f} us  max {r['lateness_max_us']:8.1f} us  "
            f"overruns {r['overruns']}/{r['ticks']}  controller p50 {r['controller_p50_us']:.0f} "
            f"us p99 {r['controller_p99_us']:.0f} us  ({r['termination']}, {r['wall_s']} s)"
        )
    target = next((r for r in rows if r["rate_hz"] == 100.0), None)
    if target is not None:
        ok = float(target["lateness_p99_us"]) < 1000.0
        print(f"target p99 < 1000 us at 100 Hz: {'met' if ok else 'NOT met'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
