"""DDS link benchmarks over loopback (PX4 v1.15 bridge topics, cyclonedds).

Run::

    python benchmarks/bench_dds.py               # about 40 s; prints the figures
    python benchmarks/bench_dds.py --json        # one JSON object on stdout

Figures:

- setpoint publish cost: one ``DdsVehicle.send_actuator_controls`` (thrust-torque: mode + thrust +
  torque samples; motors: qrbp's mixer + mode + ActuatorMotors), microseconds per call;
- telemetry-to-command latency at 100 Hz: a vehicle-side process publishes vehicle_odometry at
  100 Hz; the client answers every sample with a setpoint from its telemetry callback; the
  vehicle side times odometry sent -> setpoint received (both on CLOCK_MONOTONIC of this
  machine), p50 / p99 / max in milliseconds;
- runner tick lateness: :class:`flight.runner.ControllerRunner` at 100 Hz over DDS against
  ``qrbp sim --dds-domain`` in its own process (real time), hover profile, both setpoint paths:
  lateness p50 / p99 / max and overruns (target as on MAVLink: p99 under 1 ms).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import subprocess
import sys
import threading
import time
from typing import Any

import numpy as np

from flight.connect import open_vehicle
from flight.link.dds.node import CLIENT_READER_QOS, PX4_WRITER_QOS, DdsNode
from flight.link.dds.types import zero_sample
from flight.types import ActuatorInputs

DOMAIN_BASE = 180 + os.getpid() % 40


def _pct(values: list[float], scale: float = 1.0) -> dict[str, float]:
    a = np.asarray(values, dtype=float) * scale
    if not a.size:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    return {
        "p50": round(float(np.percentile(a, 50)), 3),
        "p99": round(float(np.percentile(a, 99)), 3),
        "max": round(float(a.max()), 3),
        "n": int(a.size),
    }


def _fake_px4(domain: int, seconds: float, out: Any) -> None:
    """Vehicle side of the latency figure: odometry at 100 Hz, setpoint arrival times."""
    node = DdsNode(domain)
    sent: list[float] = []
    arrivals: list[float] = []
    node.reader("vehicle_status", CLIENT_READER_QOS, lambda _s: None)
    node.reader("offboard_control_mode", CLIENT_READER_QOS, lambda _s: None)
    node.reader("actuator_motors", CLIENT_READER_QOS, lambda _s: arrivals.append(time.monotonic()))
    odo = node.writer("vehicle_odometry", PX4_WRITER_QOS)
    status = node.writer("vehicle_status", PX4_WRITER_QOS)
    node.start()
    q = [0.7071, 0.0, 0.7071, 0.0]
    t_end = time.monotonic() + seconds
    next_t = time.monotonic()
    k = 0
    while time.monotonic() < t_end:
        if k % 20 == 0:
            status.write(zero_sample("VehicleStatus", timestamp=k, arming_state=1, nav_state=4))
        now = time.monotonic()
        sent.append(now)
        odo.write(zero_sample("VehicleOdometry", timestamp=k, timestamp_sample=k * 10_000, q=q,
                              velocity_frame=1, pose_frame=1))  # fmt: skip
        k += 1
        next_t += 0.01
        time.sleep(max(0.0, next_t - time.monotonic()))
    time.sleep(0.1)
    node.close()
    latencies = []
    j = 0
    for a in arrivals:  # each setpoint answers the newest odometry sent before it
        while j + 1 < len(sent) and sent[j + 1] <= a:
            j += 1
        if sent[j] <= a:
            latencies.append(a - sent[j])
    out.put({"sent": len(sent), "answered": len(arrivals), "latency_ms": _pct(latencies, 1e3)})


def latency(seconds: float) -> dict[str, Any]:
    domain = DOMAIN_BASE
    ctx = mp.get_context("spawn")
    out = ctx.Queue()
    proc = ctx.Process(target=_fake_px4, args=(domain, seconds + 2.0, out))
    proc.start()
    vehicle = open_vehicle(f"dds:{domain}?setpoints=motors")
    vehicle.connect(timeout_s=20.0)
    u = ActuatorInputs(0.45, 0.0, 0.0, 0.0)
    vehicle._motor_mixer()  # build the mixer before timing
    vehicle.subscribe(lambda _tel: vehicle.send_actuator_controls(u))
    result = out.get(timeout=seconds + 30.0)
    proc.join(10)
    vehicle.close()
    return result


def publish_cost(n: int) -> dict[str, Any]:
    results: dict[str, Any] = {}
    for i, path in enumerate(("thrust-torque", "motors")):
        domain = DOMAIN_BASE + 1 + i
        listener = DdsNode(domain)  # a matched PX4-side reader, as on the real bridge
        for name in ("offboard_control_mode", "vehicle_thrust_setpoint",
                     "vehicle_torque_setpoint", "actuator_motors", "vehicle_status"):  # fmt: skip
            listener.reader(name, CLIENT_READER_QOS, lambda _s: None)
        listener.start()
        status = listener.writer("vehicle_status", PX4_WRITER_QOS)
        beat = threading.Event()

        def heartbeat(w: Any = status, stop: threading.Event = beat) -> None:
            while not stop.wait(0.1):
                w.write(zero_sample("VehicleStatus", arming_state=1))

        threading.Thread(target=heartbeat, daemon=True).start()
        vehicle = open_vehicle(f"dds:{domain}?setpoints={path}")
        vehicle.connect(timeout_s=20.0)
        time.sleep(0.5)
        u = ActuatorInputs(0.45, 0.01, -0.01, 0.0)
        vehicle.send_actuator_controls(u)
        costs = []
        for _ in range(n):
            t0 = time.perf_counter()
            vehicle.send_actuator_controls(u)
            costs.append(time.perf_counter() - t0)
            time.sleep(0.0005)
        vehicle.close()
        beat.set()
        time.sleep(0.15)
        listener.close()
        results[path] = _pct(costs, 1e6)
    return results


def runner_lateness(seconds: float) -> dict[str, Any]:
    from flight.control.resolver import resolve_controller
    from flight.runner import ControllerRunner, StartConfig, WatchdogConfig
    from flight.trajectory.profiles import hover_profile

    out: dict[str, Any] = {}
    for i, path in enumerate(("thrust-torque", "motors")):
        domain = DOMAIN_BASE + 3 + i
        proc = subprocess.Popen(
            [sys.executable, "-m", "qrbp", "sim", "--connect", "udpin:127.0.0.1:0",
             "--dds-domain", str(domain)],  # fmt: skip
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )  # fmt: skip
        vehicle = open_vehicle(f"dds:{domain}?setpoints={path}")
        try:
            vehicle.connect(timeout_s=60.0)
            deadline = time.monotonic() + 90.0
            while vehicle.latest() is None and time.monotonic() < deadline:
                time.sleep(0.05)  # the simulated vehicle compiles its model first
            hold = max(seconds - 4.0, 1.0)
            runner = ControllerRunner(
                vehicle,
                resolve_controller("baseline", 100.0, gain_set="hover"),
                hover_profile(altitude_m=0.5, climb_rate_m_s=0.5, hold_s=hold),
                rate_hz=100.0,
                start=StartConfig(preroll_s=0.3),
                watchdog=WatchdogConfig(overrun_periods=10.0, overrun_abort_count=1000),
            )
            runner.check(settle_s=30.0)
            runner.arm()
            runner.start()
            result = runner.wait(seconds + 60.0)
            assert result is not None
            t = result.timing
            late = [r.lateness_s for r in result.ticks]
            out[path] = {
                "termination": result.termination.name,
                "ticks": result.n_ticks,
                "lateness_us": {
                    "p50": round(t.lateness_p50_us, 1),
                    "p99": round(t.lateness_p99_us, 1),
                    "max": round(t.lateness_max_us, 1),
                },  # fmt: skip
                "late_over_3_periods": int(sum(x > 0.03 for x in late)),
            }
        finally:
            vehicle.close()
            proc.terminate()
            proc.wait(20)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--seconds", type=float, default=10.0, help="latency and runner runs")
    parser.add_argument("--n", type=int, default=2000, help="setpoints timed per path")
    args = parser.parse_args()
    figures = {
        "load_average_1min": os.getloadavg()[0],
        "setpoint_publish_us": publish_cost(args.n),
        "telemetry_to_command_100hz": latency(args.seconds),
        "runner_100hz": runner_lateness(args.seconds),
    }
    if args.json:
        print(json.dumps(figures))
        return 0
    print(
        f"load average (1 min) at start: {figures['load_average_1min']:.2f} on {os.cpu_count()} cores"
    )
    for path, c in figures["setpoint_publish_us"].items():
        print(f"setpoint publish ({path}): p50 {c['p50']} us, p99 {c['p99']} us, max {c['max']} us")
    lat = figures["telemetry_to_command_100hz"]
    ms = lat["latency_ms"]
    print(f"telemetry -> command at 100 Hz: p50 {ms['p50']} ms, p99 {ms['p99']} ms, max {ms['max']} ms "
          f"({lat['answered']} answers to {lat['sent']} samples)")  # fmt: skip
    for path, r in figures["runner_100hz"].items():
        lt = r["lateness_us"]
        print(f"runner 100 Hz over DDS ({path}): lateness p50 {lt['p50']} us, p99 {lt['p99']} us, "
              f"max {lt['max']} us; {r['late_over_3_periods']} ticks > 3 periods late of "
              f"{r['ticks']} ({r['termination']})")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
