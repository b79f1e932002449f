"""Stand runner speed: per-step overhead in --fast mode, and predicted vs actual duration of a full
run with the thesis's timings (estimated by a time-scaled real-time run).

1. ``--fast`` (lockstep simulated time): the full characterization (Alg. 4.2.1-4.2.4, thesis grids,
   up and down) on the default simulated stand. Overhead per step = wall time of the step loop
   minus the time spent inside the clock's waits (which stand for settle and averaging: the
   simulator stepping and the cells' frames), divided by the steps executed. Target < 5 ms.
2. Thesis timings (settle 3 s, average 2 s per point, rig ``thesis-lever`` values) would take
   about 33 min on the 4-cell stand. Estimated by a real-time run (wall clock, the simulated
   vehicle in real time) with every duration divided by ``--scale`` (and the slew rate multiplied
   by it): its actual - predicted difference is the runner's absolute overhead, which does not
   scale; the full-timing estimate is predicted(thesis) + that difference.

Run: ``python benchmarks/bench_stand.py`` (``--quick`` for a smaller grid).
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from dataclasses import replace
from pathlib import Path

from bench.journal import Journal
from bench.plans.base import predict_duration_s
from bench.plans.stand import StandConfig, StandGrids, characterization_plan
from bench.rig import load_rig
from bench.runner import AutoOperator, RunnerConfig, StandRunner, journal_header
from bench.sim_env import open_sim_session

QUICK = StandGrids(
    thrust_u1=(0.2, 0.4, 0.6, 0.8),
    moment_u1=(0.5,),
    u2=(-0.4, -0.2, 0.0, 0.2, 0.4),
    u3=(-0.4, -0.2, 0.0, 0.2, 0.4),
    u4=(-0.3, -0.15, 0.0, 0.15, 0.3),
)


def run_plan(rig, grids, fast: bool, tick_s: float, out: Path, hold_tick_s=None):
    session = open_sim_session(rig, fast=fast, tick_s=tick_s)
    try:
        plan = characterization_plan(StandConfig(rig, grids))
        journal = Journal.create(out, journal_header(rig, plan))
        runner = StandRunner(
            rig, plan, session.vehicle, session.sensor, session.clock, journal,
            operator=AutoOperator(),
            # COM_OF_LOSS_T 3 s as `qrbp bench --connect sim:` does (wall-clock failsafe, starved CPUs)
            config=RunnerConfig(tick_s=tick_s, arm=True, hold_tick_s=hold_tick_s,
                                offboard_loss_s=3.0),  # fmt: skip
        )  # fmt: skip
        t0 = time.perf_counter()
        res = runner.run()
        journal.close()
        predicted = predict_duration_s(plan.steps(), rig.slew_rate_per_s, 0.0)
        return res, predicted, time.perf_counter() - t0
    finally:
        session.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small grid instead of the thesis's")
    ap.add_argument("--scale", type=float, default=50.0, help="time scale of the thesis-timing run")
    ap.add_argument("--skip-fast", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    grids = QUICK if args.quick else StandGrids()
    tmp = Path(tempfile.mkdtemp(prefix="bench-stand-"))
    report: dict[str, object] = {"grid": "quick" if args.quick else "thesis"}

    if not args.skip_fast:
        rig = load_rig("sim-4cell")
        res, predicted, wall = run_plan(rig, grids, True, 0.05, tmp / "fast.jsonl", 0.2)
        report["fast"] = {
            "status": res.status,
            "steps": res.executed_steps,
            "sim_s": round(res.run_s, 1),
            "predicted_s": round(predicted, 1),
            "wall_s": round(wall, 1),
            "loop_wall_s": round(res.loop_wall_s, 2),
            "waiting_wall_s": round(res.loop_waiting_s, 2),
            "reading_cells_wall_s": round(res.loop_polling_s, 2),
            "wall_per_step_ms": round(1e3 * res.loop_wall_s / max(res.executed_steps, 1), 3),
            "overhead_per_step_ms": round(1e3 * res.overhead_per_step_s, 3),
        }

    lever = load_rig("thesis-lever")
    thesis = load_rig("sim-4cell").with_timing(
        replace(lever.timing, prompt_estimate_s=0.0)
    )  # the thesis's 3 s + 2 s per point on the 4-cell stand
    thesis_plan = characterization_plan(StandConfig(thesis, grids))
    k = args.scale
    predicted_thesis = predict_duration_s(thesis_plan.steps(), thesis.slew_rate_per_s, 0.0)
    scaled = replace(
        thesis.with_timing(
            replace(
                thesis.timing,
                settle_s=thesis.timing.settle_s / k,
                average_s=thesis.timing.average_s / k,
            )  # fmt: skip
        ),
        slew_rate_per_s=thesis.slew_rate_per_s * k,
    )
    res, predicted_scaled, wall = run_plan(scaled, grids, False, 0.01, tmp / "scaled.jsonl")
    extra = res.loop_wall_s - predicted_scaled
    steps = res.executed_steps
    report["thesis_timing"] = {
        "status": res.status,
        "scale": k,
        "steps": steps,
        "predicted_thesis_s": round(predicted_thesis, 1),
        "scaled_predicted_s": round(predicted_scaled, 2),
        "scaled_actual_s": round(res.loop_wall_s, 2),
        "overhead_per_step_ms": round(1e3 * extra / max(steps, 1), 3),
        "estimated_actual_thesis_s": round(predicted_thesis + extra, 1),
        "estimate_error_pct": round(100 * extra / predicted_thesis, 3),
    }
    if args.json:
        print(json.dumps(report))
        return
    if "fast" in report:
        f = report["fast"]
        print(f"--fast full characterization ({report['grid']} grid, {f['status']}): "
              f"{f['steps']} steps, "
              f"{f['sim_s']} s simulated in {f['wall_s']} s wall ({f['wall_per_step_ms']} ms/step "
              f"all in: simulation {f['waiting_wall_s']} s, reading frames "
              f"{f['reading_cells_wall_s']} s); runner overhead beyond settle+averaging "
              f"{f['overhead_per_step_ms']} ms/step (target < 5 ms)")  # fmt: skip
    t = report["thesis_timing"]
    print(f"thesis timings ({t['status']}; 3 s settle + 2 s average per point): predicted "
          f"{t['predicted_thesis_s']} s; scaled 1/{k:g} real-time run: predicted "
          f"{t['scaled_predicted_s']} s, actual {t['scaled_actual_s']} s -> "
          f"{t['overhead_per_step_ms']} ms/step beyond settle+averaging -> estimated actual "
          f"{t['estimated_actual_thesis_s']} s ({t['estimate_error_pct']} % over prediction)")  # fmt: skip


if __name__ == "__main__":
    main()
