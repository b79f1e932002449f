"""Link benchmarks: the simulated vehicle's telemetry throughput and command-to-effect latency.

Run::

    python benchmarks/bench_link.py            # about 25 s; prints the figures
    python benchmarks/bench_link.py --json     # one JSON object on stdout

Figures (all over real UDP on 127.0.0.1, the real flight model ``flight.sim.Simulator``):

- telemetry throughput: messages per second a raw pymavlink client receives at the default stream
  rates, and with every state stream asked for at 1 kHz (state streams go out at most once per
  4 ms physics step, so 7 streams top out near 1750 msg/s), and the CPU the simulated vehicle
  (physics at 1 kHz, telemetry, this client) uses in real time;
- Vehicle sample rate: ODOMETRY samples per second delivered by each backend (pymavlink, MAVSDK)
  at the 100 Hz the backends ask for;
- command-to-effect latency: SET_ACTUATOR_CONTROL_TARGET sent -> first ACTUATOR_OUTPUT_STATUS whose
  motor outputs reflect it (ACTUATOR_OUTPUT_STATUS at 250 Hz, every physics step), real time and
  lockstep; p50 / p99 / max in milliseconds.

The runner's tick lateness is measured by ``benchmarks/bench_runner.py``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from flight.connect import open_vehicle
from flight.link.link import Link, open_link
from flight.px4sim.vehicle import SimVehicleServer


def _server(**kw: Any) -> SimVehicleServer:
    from flight.sim import Simulator

    return SimVehicleServer(Simulator(seed=0), ["udpin:127.0.0.1:0"], **kw).start()


def _client(server: SimVehicleServer) -> Link:
    link = open_link(f"udpout:127.0.0.1:{server.ports[0]}")
    link.send(link.mav.heartbeat_encode(6, 8, 0, 0, 4))
    return link


def _command(link: Link, command: int, *params: float) -> None:
    p = [*params, *[0.0] * (7 - len(params))]
    link.send(link.mav.command_long_encode(1, 1, command, 0, *p))


def _count(link: Link, duration_s: float) -> Counter[str]:
    counts: Counter[str] = Counter()
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        for msg in link.recv(0.01):
            counts[msg.get_type()] += 1
    return counts


STATE_IDS = (
    mavlink2.MAVLINK_MSG_ID_ODOMETRY,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE,
    mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU,
    mavlink2.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS,
)


def telemetry_throughput(duration_s: float) -> dict[str, Any]:
    server = _server()
    try:
        link = _client(server)
        _count(link, 0.5)  # warm-up (the model's kernels load on first use)
        cpu0, wall0 = time.process_time(), time.monotonic()
        default = _count(link, duration_s)
        cpu_fraction = (time.process_time() - cpu0) / (time.monotonic() - wall0)
        for mid in STATE_IDS:
            _command(link, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, mid, 1000)  # 1 kHz asked
        _count(link, 0.5)
        flooded = _count(link, duration_s)
        link.close()
    finally:
        server.stop()
    return {
        "default_msg_per_s": sum(default.values()) / duration_s,
        "default_by_type_per_s": {k: v / duration_s for k, v in sorted(default.items())},
        "default_cpu_fraction_of_a_core": cpu_fraction,
        "all_state_streams_1khz_msg_per_s": sum(flooded.values()) / duration_s,
        "server_overruns": server.overruns,
    }


def vehicle_sample_rates(duration_s: float) -> dict[str, float]:
    from flight.sim import Simulator

    rates = {}
    for backend in ("pymavlink", "mavsdk"):
        with open_vehicle("sim:", backend=backend, simulator=Simulator()) as v:
            v.connect(timeout_s=20)
            counter = Counter[str]()
            unsubscribe = v.subscribe(lambda _t, c=counter: c.update(("n",)))
            time.sleep(0.5)
            counter.clear()
            time.sleep(duration_s)
            unsubscribe()
            rates[f"{backend}_odometry_samples_per_s"] = counter["n"] / duration_s
    return rates


def _outputs_mean(msg: Any) -> float:
    return float(np.mean(msg.actuator[:4]))


def command_latency(samples: int, lockstep: bool) -> dict[str, float]:
    """Send alternating U1 (0.30 / 0.45); time until ACTUATOR_OUTPUT_STATUS shows the new value."""
    server = _server(lockstep=lockstep, lockstep_dt_s=0.004)
    try:
        link = _client(server)
        _command(link, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
                 mavlink2.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS, 4000)  # fmt: skip
        _count(link, 0.5)
        # the outputs follow U1 only when armed; arm in OFFBOARD (the model sits on the ground)
        for _ in range(5):
            link.send(link.mav.set_actuator_control_target_encode(0, 0, 1, 1, [0] * 8))
            time.sleep(0.02)
        _command(link, mavlink2.MAV_CMD_DO_SET_MODE, 1, 6, 0)
        _command(link, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        _command(link, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        _count(link, 0.3)
        latencies = []
        for i in range(samples):
            u1 = 0.30 if i % 2 == 0 else 0.45
            controls = [0.0, 0.0, 0.0, u1, 0.0, 0.0, 0.0, 0.0]
            t0 = time.perf_counter()
            link.send(link.mav.set_actuator_control_target_encode(0, 0, 1, 1, controls))
            seen = None
            while seen is None and time.perf_counter() - t0 < 1.0:
                for msg in link.recv(0.002):
                    if (
                        msg.get_type() == "ACTUATOR_OUTPUT_STATUS"
                        and abs(_outputs_mean(msg) - u1) < 0.06
                    ):
                        seen = time.perf_counter()
                        break
            if seen is not None:
                latencies.append((seen - t0) * 1000.0)
            time.sleep(0.01)  # keep the stream alive (> 2 Hz) without flooding
        link.close()
    finally:
        server.stop()
    lat = np.array(latencies)
    return {
        "n": float(len(lat)),
        "lost": float(samples - len(lat)),
        "p50_ms": float(np.percentile(lat, 50)) if len(lat) else float("nan"),
        "p99_ms": float(np.percentile(lat, 99)) if len(lat) else float("nan"),
        "max_ms": float(lat.max()) if len(lat) else float("nan"),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--duration", type=float, default=3.0, help="seconds per rate figure")
    parser.add_argument("--samples", type=int, default=200, help="latency samples per mode")
    args = parser.parse_args(argv)
    result = {
        "telemetry": telemetry_throughput(args.duration),
        "vehicle_samples": vehicle_sample_rates(args.duration),
        "latency_realtime": command_latency(args.samples, lockstep=False),
        "latency_lockstep": command_latency(args.samples, lockstep=True),
    }
    if args.json:
        print(json.dumps(result))
        return 0
    tel = result["telemetry"]
    print(
        f"telemetry, default streams      : {tel['default_msg_per_s']:8.0f} msg/s "
        f"(vehicle + client: {tel['default_cpu_fraction_of_a_core']:.0%} of a core)"
    )
    print(f"telemetry, state streams at 1kHz: {tel['all_state_streams_1khz_msg_per_s']:8.0f} msg/s")
    for key, value in result["vehicle_samples"].items():
        print(f"{key:32s}: {value:8.1f} /s (100 Hz asked)")
    for mode in ("realtime", "lockstep"):
        lat = result[f"latency_{mode}"]
        print(
            f"command -> ACTUATOR_OUTPUT_STATUS ({mode:8s}): p50 {lat['p50_ms']:.2f} ms, "
            f"p99 {lat['p99_ms']:.2f} ms, max {lat['max_ms']:.2f} ms "
            f"({lat['n']:.0f} samples, {lat['lost']:.0f} lost)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
