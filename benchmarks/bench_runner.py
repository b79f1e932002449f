"""Runner tick lateness over loopback MAVLink at 100 Hz and 400 Hz (target: p99 < 1 ms at 100 Hz).

Each case starts the simulated PX4-like vehicle in real time (``qrbp sim`` in its own process, as
a Pixhawk is its own computer; ``--vehicle inproc`` serves it from this process instead, where its
physics competes with the loop for the GIL), connects the pymavlink Vehicle over loopback UDP and
flies the hover profile with the controller ``qrbp fly`` uses, through
:class:`flight.runner.ControllerRunner`. Lateness = how late each tick started against its absolute
deadline; controller = compute time of ``update``; overruns = ticks later than the watchdog's
overrun limit. ``--realtime-priority N`` adds rows with the loop thread under SCHED_FIFO.

Run: ``python benchmarks/bench_runner.py [--seconds 10] [--rates 100 400] [--realtime-priority 50]``
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from typing import Any

import numpy as np


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@contextlib.contextmanager
def _vehicle(kind: str, rate_hz: float) -> Iterator[Any]:
    from flight.connect import open_vehicle

    telemetry_hz = max(100.0, rate_hz)
    if kind == "inproc":
        vehicle = open_vehicle("sim:", telemetry_hz=telemetry_hz)
        proc = None
    else:
        port = _free_udp_port()
        proc = subprocess.Popen(
            [sys.executable, "-m", "qrbp", "sim", "--connect", f"udpin:127.0.0.1:{port}"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        vehicle = open_vehicle(f"udpout:127.0.0.1:{port}", telemetry_hz=telemetry_hz)
    try:
        vehicle.connect(timeout_s=60.0)
        yield vehicle
    finally:
        vehicle.close()
        if proc is not None:
            proc.terminate()
            proc.wait(10)


def run_case(
    rate_hz: float, seconds: float, kind: str, priority: int | None, controller_name: str | None
) -> dict[str, float | int | str | None]:
    from flight.runner import ControllerRunner
    from flight.trajectory.profiles import hover_profile
    from qrbp.commands.fly import build_controller

    with _vehicle(kind, rate_hz) as vehicle:
        traj = hover_profile(altitude_m=1.0, climb_rate_m_s=0.5, hold_s=seconds)
        controller = build_controller(controller_name, "hover", rate_hz)
        runner = ControllerRunner(
            vehicle, controller, traj, rate_hz=rate_hz, realtime_priority=priority
        )
        runner.check()
        runner.arm()
        t0 = time.perf_counter()
        result = runner.run()
        wall_s = time.perf_counter() - t0
    flown = [t for t in result.ticks if t.state in ("RUNNING", "HOLDING", "LANDING")]
    late_us = np.array([t.lateness_s for t in result.ticks]) * 1e6
    comp_us = np.array([t.compute_s for t in flown if t.compute_s > 0]) * 1e6
    return {
        "rate_hz": rate_hz,
        "vehicle": kind,
        "realtime_priority": priority,
        "termination": result.termination.name,
        "reason": result.reason,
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
    parser = argparse.ArgumentParser(description=(__doc__ or "").splitlines()[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="hover hold per case")
    parser.add_argument("--rates", type=float, nargs="+", default=[100.0, 400.0])
    parser.add_argument("--vehicle", choices=("process", "inproc"), default="process")
    parser.add_argument(
        "--realtime-priority", type=int, default=None, help="also run with SCHED_FIFO at N"
    )
    parser.add_argument("--controller", default=None, help="as qrbp fly (default: its default)")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    priorities: list[int | None] = [None]
    if args.realtime_priority is not None:
        priorities.append(args.realtime_priority)
    rows = [
        run_case(rate, args.seconds, args.vehicle, prio, args.controller)
        for prio in priorities
        for rate in args.rates
    ]
    if args.json:
        print(json.dumps(rows))
        return 0
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(
        f"runner tick lateness over loopback MAVLink (simulated vehicle {args.vehicle}, real "
        f"time, {os.cpu_count()} cores, load average {load:.1f}, controller "
        f"{args.controller or 'default'})"
    )
    for r in rows:
        prio = "normal" if r["realtime_priority"] is None else f"FIFO {r['realtime_priority']}"
        print(
            f"{r['rate_hz']:5.0f} Hz {prio:>8}: lateness p50 {r['lateness_p50_us']:7.1f} us  "
            f"p99 {r['lateness_p99_us']:8.1f} us  max {r['lateness_max_us']:8.1f} us  "
            f"overruns {r['overruns']}/{r['ticks']}  controller p50 {r['controller_p50_us']:.0f} "
            f"us p99 {r['controller_p99_us']:.0f} us  ({r['termination']}, {r['wall_s']} s)"
        )
        if r["termination"] not in ("COMPLETED", "LANDED_ON_REQUEST"):
            print(f"        ended early: {r['reason']}")
    for r in rows:
        if r["rate_hz"] == 100.0:
            ok = float(r["lateness_p99_us"] or 0.0) < 1000.0
            prio = "normal" if r["realtime_priority"] is None else f"FIFO {r['realtime_priority']}"
            verdict = "met" if ok else "NOT met"
            if r["termination"] not in ("COMPLETED", "LANDED_ON_REQUEST"):
                verdict = "not measured (run ended early)"
            print(f"target p99 < 1000 us at 100 Hz ({prio}): {verdict}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
