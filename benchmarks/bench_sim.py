"""Speed of the flight model: real-time factor of ``qrbp simulate --profile hover`` and batch
throughput (vehicle-seconds of simulated flight per wall second) at N = 100.

Run: ``python benchmarks/bench_sim.py`` (prints figures; no assertions). The first run compiles the
numba kernels (cached in __pycache__ afterwards); compile time is printed separately.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np


def _load() -> str:
    try:
        return " / ".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def bench_loop_cpu(controller: str | None) -> None:
    """The same closed loop in-process, timed by wall clock and by this process's CPU time (on a
    shared, overloaded machine the CPU-time figure is what the code itself costs)."""
    from flight.simulate import DEFAULT_CONTROLLER, run_simulation

    name = controller or DEFAULT_CONTROLLER
    run_simulation("hover", controller=name)
    t0, c0 = time.perf_counter(), time.process_time()
    r = run_simulation("hover", controller=name)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    tick = np.median(r.tick_us)
    print(
        f"run_simulation('hover', controller={name!r}) in-process: {r.sim_s / wall:.1f} x real "
        f"time by wall clock, {r.sim_s / cpu:.1f} x by CPU time; controller tick p50 "
        f"{tick:.0f} us; hover RMS x/y/z = "
        + " / ".join(f"{v * 100:.2f} cm" for v in r.rms_m().values())
    )


def bench_cli(controller: str | None, repeats: int = 3) -> None:
    """``qrbp simulate --profile hover --json`` as a user runs it (one process per run)."""
    rt, walls, procs = [], [], []
    extra = ["--controller", controller] if controller else []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-m", "qrbp", "simulate", "--profile", "hover", "--json", *extra],
            capture_output=True,
            text=True,
            check=True,
        )
        procs.append(time.perf_counter() - t0)
        s = json.loads(out.stdout)
        rt.append(s["sim_s"] / s["wall_s"])
        walls.append(s["wall_s"])
    label = " ".join(["qrbp simulate --profile hover", *extra])
    print(
        f"{label}: sim 14.0 s, loop wall {np.median(walls):.3f} s -> "
        f"real-time factor {np.median(rt):.1f} x (median of {repeats}; "
        f"whole process incl. start-up {np.median(procs):.2f} s -> {14.0 / np.median(procs):.1f} x)"
    )


def bench_closed_loop(physics_rt: tuple[float, float], repeats: int = 3) -> None:
    """The default controller (MRAC) at 100 Hz on 1 kHz physics, compiled and reference: the
    loop's real-time factor (``SimResult.wall_s``, the loop only) and its ratio to the physics-only
    rate measured just before; best of ``repeats`` runs (the machine is shared)."""
    from flight.simulate import run_simulation

    for fast in (True, False):
        run_simulation("hover", fast_controller=fast)
        best_wall, best_cpu, ticks = 0.0, 0.0, np.zeros(1)
        for _ in range(repeats):
            c0 = time.process_time()
            r = run_simulation("hover", fast_controller=fast)
            cpu = time.process_time() - c0
            if r.sim_s / r.wall_s > best_wall:
                best_wall, ticks = r.sim_s / r.wall_s, r.tick_us
            best_cpu = max(best_cpu, r.sim_s / cpu)
        label = "compiled" if fast else "reference"
        print(
            f"closed loop, default MRAC ({label}) at 100 Hz on 1 kHz physics: loop "
            f"{best_wall:.1f} x real time by wall clock = {100 * best_wall / physics_rt[0]:.0f} % "
            f"of physics only; whole run_simulation (set-up, loop, result) {best_cpu:.1f} x by "
            f"CPU time = {100 * best_cpu / physics_rt[1]:.0f} % of physics only by CPU; tick p50 "
            f"{np.percentile(ticks, 50):.1f} us, p99 {np.percentile(ticks, 99):.1f} us "
            f"(target: >= 100 x and >= 60 %, p99 <= 100 us)"
        )


def bench_single_physics(seconds: float = 10.0) -> tuple[float, float]:
    """Physics alone (1 kHz RK4, wings + slipstream), inputs held: the kernel's own speed."""
    from flight.sim import Simulator
    from flight.types import ActuatorInputs

    sim = Simulator()
    sim.step(ActuatorInputs(0.5, 0.0, 0.0, 0.0), 0.01)
    t0, c0 = time.perf_counter(), time.process_time()
    sim.step(ActuatorInputs(0.5, 0.01, 0.0, 0.0), seconds)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(
        f"physics only, one vehicle: {seconds / wall:.0f} x real time by wall clock "
        f"({wall / (seconds * 1000) * 1e6:.1f} us per 1 kHz RK4 step), "
        f"{seconds / cpu:.0f} x by CPU time ({cpu / (seconds * 1000) * 1e6:.1f} us)"
    )
    return seconds / wall, seconds / cpu


def bench_batch(n: int = 100, seconds: float = 5.0, rate_hz: float = 100.0) -> None:
    """N vehicles, inputs through each vehicle's mixer at ``rate_hz`` (Monte Carlo setting)."""
    from flight.sim import BatchSimulator

    rng = np.random.default_rng(0)
    batch = BatchSimulator(n, mass_scale=rng.uniform(0.9, 1.1, n))
    inputs = np.column_stack([np.full(n, 0.5), np.zeros((n, 3))])
    batch.step(inputs, 1.0 / rate_hz)
    ticks = int(seconds * rate_hz)
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(ticks):
        inputs[:, 1] = 0.02 * np.sin(0.1 * i)
        batch.step(inputs, 1.0 / rate_hz)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    print(
        f"batch N={n}: {n * seconds / wall:.0f} vehicle-seconds per second by wall clock, "
        f"{n * seconds / cpu:.0f} by CPU time (inputs through each mixer at {rate_hz:.0f} Hz)"
    )


def main() -> None:
    print(f"load average (1/5/15 min): {_load()} on {os.cpu_count()} cores")
    t0 = time.perf_counter()
    from flight.sim import Simulator

    Simulator().step(
        __import__("flight.types", fromlist=["ActuatorInputs"]).ActuatorInputs.zero(), 0.01
    )
    print(f"import + kernel load/compile: {time.perf_counter() - t0:.1f} s")
    physics_rt = bench_single_physics()
    bench_closed_loop(physics_rt)
    for controller in ("cascaded", None):  # the simulator's own controller, then the default
        bench_loop_cpu(controller)
        bench_cli(controller)
    bench_batch()


if __name__ == "__main__":
    main()
