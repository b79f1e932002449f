"""``qrbp bench``: thrust/torque stand procedures (Algorithms 4.2.1-4.2.4), fits and fixtures."""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from flight.errors import ConfigError, QrbpError

FAST_TICK_S = 0.05
"""Runner tick under --fast: each tick is one lockstep setpoint (20 Hz of simulated time, well
above PX4's 2 Hz offboard minimum; 2.5 rotor time constants)."""

SIM_OFFBOARD_LOSS_S = 3.0
"""COM_OF_LOSS_T on the simulated vehicle: the offboard-loss failsafe runs on the wall clock, and
a starved CI machine can pause this process for more than PX4's 1 s (hardware keeps 1 s)."""
FAST_HOLD_TICK_S = 0.2
"""Under --fast, holds advance the lockstep model 0.2 s per setpoint (checks every 0.2 s of
simulated time, below the 0.25 s stale limit)."""

EXPERIMENT_CMDS = {
    "characterize": None,
    "thrust": "thrust",
    "mx": "mx",
    "my": "my",
    "mz": "mz",
}

EPILOG = """\
examples:
  qrbp bench dry-run characterize --rig thesis-lever     list the steps and the predicted duration
  qrbp bench characterize --sim --fast --arm --out runs/a   full characterization, simulated stand
  qrbp bench characterize --sim --fast --out runs/a --json  (--sim implies --arm)
  qrbp bench thrust --connect udpin:0.0.0.0:14540 --can socketcand:127.0.0.1:29536/can0 --arm
  qrbp bench characterize --out runs/a --resume --sim --fast   continue an interrupted run
  qrbp bench fit runs/a/run.mcap                           refit from a run log
  qrbp bench tare --sim                                    zero the cells
  qrbp bench calibrate r1-thrust --masses 0,0.2,0.5,1.0    known-weight calibration of one cell
  qrbp bench fixture --help                                attitude fixtures (Ch. 4.3)

With two processes, as with hardware:
  qrbp sim --stand thrust --can socketcand:127.0.0.1:29536   (simulated vehicle + cells)
  qrbp bench characterize --connect udpin:127.0.0.1:14540 --can socketcand:127.0.0.1:29536/can0 --arm
"""


def register(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = EPILOG
    sub = parser.add_subparsers(dest="bench_command", metavar="SUBCOMMAND")
    for name, exp in EXPERIMENT_CMDS.items():
        what = "Algorithms 4.2.1-4.2.4 (all four)" if exp is None else {
            "thrust": "Algorithm 4.2.1 (U1 -> thrust)",
            "mx": "Algorithm 4.2.2 (U2 -> M_x^P)",
            "my": "Algorithm 4.2.3 (U3 -> M_y^P)",
            "mz": "Algorithm 4.2.4 (U4 -> M_z^P, torque cells)",
        }[exp]  # fmt: skip
        p = sub.add_parser(name, help=f"run {what} and fit the maps", epilog=EPILOG,
                           formatter_class=argparse.RawDescriptionHelpFormatter)  # fmt: skip
        _run_args(p)
        p.set_defaults(func=_cmd_run, experiment=exp)
    p = sub.add_parser("dry-run", help="list the steps of a plan and its predicted duration")
    p.add_argument("plan", nargs="?", default="characterize", choices=list(EXPERIMENT_CMDS))
    _plan_args(p)
    p.add_argument("--list", action="store_true", help="print every step")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_cmd_dry_run)
    p = sub.add_parser("fit", help="refit the maps from a run log (.mcap) or journal (.jsonl)")
    p.add_argument("log", type=Path)
    p.add_argument("--rig", default=None, help="rig name for the calibration file (default: log)")
    p.add_argument("--out", type=Path, default=None, help="folder for plots (default: log's)")
    p.add_argument("--calib-root", type=Path, default=None, help="default: calib_data")
    p.add_argument("--vehicle", type=Path, default=None, help="vehicle TOML (rotor geometry)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd_fit)
    for name, helptext in (
        ("tare", "zero every load cell (nothing on the stand, motors off)"),
        ("calibrate", "known-weight calibration of one cell (linear fit, residuals, saved)"),
    ):
        p = sub.add_parser(name, help=helptext)
        if name == "calibrate":
            p.add_argument("cell", help="cell name from the rig, e.g. r1-thrust")
            p.add_argument("--masses", required=True, help="known masses in kg, e.g. 0,0.2,0.5")
        p.add_argument("--rig", default="sim-4cell")
        p.add_argument("--sim", action="store_true", help="simulated cells")
        p.add_argument("--can", default=None, help="CAN channel (default: the rig's)")
        p.add_argument("--duration", type=float, default=2.0, help="averaging time per reading, s")
        p.add_argument("--out", type=Path, default=None, help="default: calib_data/<rig>/cells")
        p.add_argument("--json", action="store_true")
        p.set_defaults(func=_cmd_tare if name == "tare" else _cmd_calibrate)
    p = sub.add_parser("fixture", help="attitude fixtures (Ch. 4.3): see 'qrbp bench fixture -h'")
    if _selected_bench_command() in (None, "fixture"):
        _register_fixture(p)  # imports bench.fixtures (scipy.signal: seconds) only when used
    else:
        p.set_defaults(func=lambda args: _fail("bench fixture: parser not loaded"))
    parser.set_defaults(func=lambda args: (parser.print_help(), 0)[1])


def _selected_bench_command() -> str | None:
    """The word after ``bench`` on the command line (``qrbp.cli`` selects modules the same way)."""
    words = [a for a in sys.argv[1:] if not a.startswith("-")]
    if "bench" in words:
        i = words.index("bench")
        return words[i + 1] if i + 1 < len(words) else None
    return None


def _register_fixture(p: argparse.ArgumentParser) -> None:
    from qrbp.commands import fixture

    fixture.register(p)


def _fail(msg: str) -> int:
    raise ConfigError(msg)


def _plan_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--rig", default="sim-4cell", help="rig name (bench/rigs) or TOML path")
    p.add_argument("--settle", type=float, default=None, help="settle time per point, s")
    p.add_argument("--average", type=float, default=None, help="averaging time per point, s")
    p.add_argument("--directions", default="up,down", help="sweep directions: up,down | up")
    p.add_argument("--thrust-u1", default=None, help="U1 grid of Alg. 4.2.1, e.g. 0.1,0.5,0.9")
    p.add_argument("--moment-u1", default=None, help="U1 values of Alg. 4.2.2-4.2.4")
    p.add_argument("--u2", default=None, help="U2 grid (Alg. 4.2.2)")
    p.add_argument("--u3", default=None, help="U3 grid (Alg. 4.2.3)")
    p.add_argument("--u4", default=None, help="U4 grid (Alg. 4.2.4)")


def _run_args(p: argparse.ArgumentParser) -> None:
    _plan_args(p)
    p.add_argument("--sim", action="store_true", help="in-process simulated stand and vehicle")
    p.add_argument("--fast", action="store_true",
                   help="with --sim: same plans, no waiting (simulated time, lockstep)")  # fmt: skip
    p.add_argument("--connect", default=None, help="vehicle MAVLink URL (hardware or qrbp sim)")
    p.add_argument("--can", default=None, help="CAN channel (default: the rig's can.channel)")
    p.add_argument("--arm", action="store_true", help="consent to arm: the props will spin")
    p.add_argument("--out", type=Path, default=None, help="run folder (default runs/bench-...)")
    p.add_argument("--calib-root", type=Path, default=None,
                   help="where calibration files go (default: OUT/calib_data with --out, else calib_data)")  # fmt: skip
    p.add_argument("--resume", action="store_true", help="continue the run journaled in --out")
    p.add_argument("--cells", type=Path, nargs="*", default=[], help="cell calibration JSONs")
    p.add_argument("--vehicle", type=Path, default=None, help="vehicle TOML (rotor geometry)")
    p.add_argument("--seed", type=int, default=0, help="simulation seed")
    p.add_argument("--tick", type=float, default=None,
                   help="runner tick, s (default 0.01; 0.05 with --fast)")  # fmt: skip
    p.add_argument("--lever", action="store_true", help="simulated cells with lever friction")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")


def _floats(text: str | None, what: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError as err:
        raise ConfigError(f"--{what} {text!r}: expected comma-separated numbers") from err


def _stand_config(args: argparse.Namespace) -> Any:
    from bench.plans.stand import PlanTiming, StandConfig, StandGrids
    from bench.rig import load_rig

    rig = load_rig(args.rig)
    if getattr(args, "cells", None):
        from bench.devices.cell_calibration import apply_cell_calibrations

        rig = apply_cell_calibrations(rig, list(args.cells))
    grids = StandGrids()
    changes: dict[str, Any] = {}
    for field, opt in (("thrust_u1", "thrust_u1"), ("moment_u1", "moment_u1"), ("u2", "u2"),
                       ("u3", "u3"), ("u4", "u4")):  # fmt: skip
        v = _floats(getattr(args, opt), opt.replace("_", "-"))
        if v is not None:
            changes[field] = v
    dirs = tuple(d.strip() for d in args.directions.split(",") if d.strip())
    if not dirs or any(d not in ("up", "down") for d in dirs):
        raise ConfigError(f"--directions {args.directions!r}: expected up,down or up or down")
    changes["directions"] = dirs
    grids = replace(grids, **changes)
    timing = None
    if args.settle is not None or args.average is not None:
        timing = PlanTiming(
            args.settle if args.settle is not None else rig.timing.settle_s,
            args.average if args.average is not None else rig.timing.average_s,
        )
        rig = rig.with_timing(
            replace(rig.timing, settle_s=timing.settle_s, average_s=timing.average_s)
        )
    return StandConfig(rig, grids, timing)


def _plan(cfg: Any, experiment: str | None) -> Any:
    from bench.plans.stand import characterization_plan, experiment_plan

    return characterization_plan(cfg) if experiment is None else experiment_plan(cfg, experiment)


# ----- dry-run ------------------------------------------------------------------------------------


def _cmd_dry_run(args: argparse.Namespace) -> int:
    from bench.plans.base import dry_run, format_step, step_to_json

    cfg = _stand_config(args)
    plan = _plan(cfg, EXPERIMENT_CMDS[args.plan])
    d = dry_run(plan, cfg.rig.slew_rate_per_s, cfg.rig.timing.prompt_estimate_s)
    if args.json:
        out: dict[str, Any] = {
            "plan": d.plan,
            "rig": cfg.rig.name,
            "steps": len(d.steps),
            "points": d.n_points,
            "counts": d.counts,
            "predicted_s": round(d.predicted_s, 3),
        }
        if args.list:
            out["step_list"] = [step_to_json(s) for s in d.steps]
        print(json.dumps(out))
        return 0
    if args.list:
        for i, s in enumerate(d.steps, 1):
            print(f"{i:5d}  {format_step(s)}")
    counts = ", ".join(f"{v} {k}" for k, v in d.counts.items())
    print(f"plan {d.plan} on rig {cfg.rig.name}: {len(d.steps)} steps ({counts}), "
          f"{d.n_points} points, predicted {_hms(d.predicted_s)}")  # fmt: skip
    return 0


def _hms(s: float) -> str:
    h, rem = divmod(int(round(s)), 3600)
    m, sec = divmod(rem, 60)
    return f"{h:d}:{m:02d}:{sec:02d}"


# ----- runs ------------------------------------------------------------------------------------


class _ConsoleOperator:
    def confirm(self, message: str) -> bool:
        print(f"\n>>> {message}. Motors are off. Press Enter when done, 'q' to stop: ",
              end="", file=sys.stderr, flush=True)  # fmt: skip
        answer = sys.stdin.readline()
        return bool(answer) and answer.strip().lower() != "q"


def _cmd_run(args: argparse.Namespace) -> int:
    from bench.journal import Journal
    from bench.runner import AutoOperator, RunnerConfig, StandRunner, journal_header

    cfg = _stand_config(args)
    rig = cfg.rig
    plan = _plan(cfg, args.experiment)
    if args.fast and not args.sim:
        raise ConfigError("--fast needs --sim (simulated time only exists on the simulated stand)")
    if not args.sim and not args.connect:
        raise ConfigError("give --connect URL (vehicle) or --sim (simulated stand)")
    out = args.out or Path("runs") / f"bench-{rig.name}-{time.strftime('%Y%m%dT%H%M%S')}"
    out.mkdir(parents=True, exist_ok=True)
    calib_root = args.calib_root or (out / "calib_data" if args.out else Path("calib_data"))
    header = journal_header(rig, plan)
    jpath = out / "journal.jsonl"
    if args.resume:
        if not jpath.exists():
            raise ConfigError(f"--resume: no journal at {jpath}")
        journal = Journal.resume(jpath, {k: header[k] for k in ("rig", "plan", "fingerprint")})
    else:
        journal = Journal.create(jpath, header)
    tick_s = args.tick if args.tick is not None else (FAST_TICK_S if args.fast else 0.01)
    session = None
    stop = threading.Event()
    holder: dict[str, Any] = {}
    previous = _install_signals(stop, holder)
    recorder = None
    try:
        if args.sim:
            from bench.devices.sim_stand import CellBehaviour
            from bench.sim_env import open_sim_session

            behaviour = CellBehaviour.lever() if args.lever else None
            session = open_sim_session(rig, fast=args.fast, tick_s=tick_s, seed=args.seed,
                                       behaviour=behaviour)  # fmt: skip
            vehicle, sensor, clock = session.vehicle, session.sensor, session.clock
            operator: Any = AutoOperator(lambda r: setattr(session.stand.cells, "mounted_rotor", r))
            arm = True  # the simulated stand: nothing spins
        else:
            from bench.clock import WallClock
            from bench.devices.can_loadcell import CanLoadCells
            from flight.link import open_vehicle

            vehicle = open_vehicle(args.connect)
            vehicle.connect()
            clock = WallClock()
            sensor = CanLoadCells(rig, None, clock, channel=args.can)
            operator = _ConsoleOperator()
            arm = args.arm
        recorder = _open_recorder(out, rig, plan, args)
        bar = _progress_bar(len(plan.steps()), args)
        runner = StandRunner(
            rig, plan, vehicle, sensor, clock, journal,
            operator=operator, recorder=recorder, csv_path=out / "samples.csv",
            config=RunnerConfig(tick_s=tick_s, arm=arm,
                                hold_tick_s=FAST_HOLD_TICK_S if args.fast else None,
                                offboard_loss_s=SIM_OFFBOARD_LOSS_S if args.sim else None),
            stop=stop, on_progress=bar.update,
        )  # fmt: skip
        holder["runner"] = runner
        if stop.is_set():
            runner.request_stop()
        try:
            result = runner.run()
        except KeyboardInterrupt:
            result = runner.last_result
        bar.close()
    finally:
        _restore_signals(previous)
        if recorder is not None:
            recorder.close()
        journal.close()
        if session is not None:
            session.close()
        elif "sensor" in locals():
            sensor.close()
            vehicle.close()
    summary = _summarize(result, out, plan)
    code = {"completed": 0, "interrupted": 130}.get(result.status, 3)
    if result.status == "completed":
        summary.update(_fit_and_write(out / "run.mcap", rig.name, out, calib_root, args))
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
    return code


def _install_signals(stop: threading.Event, holder: dict[str, Any]) -> dict[int, Any]:
    """SIGINT/SIGTERM stop the runner: it zeroes and disarms on its next tick."""
    previous = {}

    def handler(signum: int, frame: Any) -> None:
        runner = holder.get("runner")
        if runner is not None:
            runner.request_stop()
        else:
            stop.set()

    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, handler)
    return previous


def _restore_signals(previous: dict[int, Any]) -> None:
    for sig, h in previous.items():
        signal.signal(sig, h)


def _open_recorder(out: Path, rig: Any, plan: Any, args: argparse.Namespace) -> Any:
    from flight.log.recorder import Recorder

    path = out / "run.mcap"
    if path.exists():  # resumed run: keep the old log next to the new one
        n = 1
        while (out / f"run.{n}.mcap").exists():
            n += 1
        path.rename(out / f"run.{n}.mcap")
    attachments = {Path(rig.source).name: Path(rig.source).read_bytes()}
    meta = {"config": {"rig": rig.name, "plan": plan.name, "fingerprint": plan.fingerprint(),
                       "sim": bool(args.sim), "fast": bool(args.fast)}}  # fmt: skip
    return Recorder(path, "bench", meta, attachments)


class _Bar:
    def __init__(self, total: int, quiet: bool) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=total, file=sys.stderr, unit="step", disable=None if not quiet else None,
                         dynamic_ncols=True, mininterval=0.2)  # fmt: skip

    def update(self, p: Any) -> None:
        self._bar.n = p.index
        thrust = sum(v for k, v in p.readings.items() if "thrust" in k)
        self._bar.set_description_str(f"step {p.index}/{p.total}", refresh=False)
        self._bar.set_postfix_str(
            f"{p.label[:40]} | T {thrust:6.2f} N | ETA {_hms(p.eta_s)}", refresh=False
        )
        self._bar.refresh()

    def close(self) -> None:
        self._bar.close()


def _progress_bar(total: int, args: argparse.Namespace) -> _Bar:
    return _Bar(total, bool(args.json))


def _summarize(result: Any, out: Path, plan: Any) -> dict[str, Any]:
    return {
        "status": result.status,
        "reason": result.reason,
        "plan": plan.name,
        "steps": result.steps_total,
        "steps_done": result.steps_done,
        "points": len(result.results),
        "out": str(out),
        "journal": str(out / "journal.jsonl"),
        "log": str(out / "run.mcap"),
        "csv": str(out / "samples.csv"),
        "wall_s": round(result.wall_s, 3),
        "run_s": round(result.run_s, 3),
        "overhead_per_step_ms": round(1e3 * result.overhead_per_step_s, 3)
        if result.executed_steps
        else None,
        "zero_latency_s": result.zero_latency_s,
        "suspensions": result.suspensions,
    }


def _fit_and_write(
    log: Path, rig_name: str, out: Path, calib_root: Path, args: argparse.Namespace
) -> dict[str, Any]:
    from bench.files import write_fit_calibration
    from bench.fitting.geometry import arms_from_vehicle
    from bench.fitting.maps import fit_stand
    from bench.runlog import read_results
    from flight.log.recorder import software_version

    journal = out / "journal.jsonl"
    results, _ = read_results(journal)  # the journal holds every sample, resumed ones included
    params = None
    if getattr(args, "vehicle", None):
        from flight.model.params import load_vehicle

        params = load_vehicle(args.vehicle)
    fit = fit_stand(results, arms_from_vehicle(params))
    # a resumed run's MCAP holds only the last part; its journal holds every sample
    source = log if log.exists() and not getattr(args, "resume", False) else journal
    path = write_fit_calibration(fit, rig_name, calib_root, source, software_version())
    summary: dict[str, Any] = {"calib_file": str(path), "maps": _maps_summary(fit)}
    if not getattr(args, "no_plots", False):
        summary["plots"] = _plots(fit, out)
    return summary


def _maps_summary(fit: Any) -> dict[str, Any]:
    from bench.fitting.maps import deviation_from_thesis

    out = {}
    for k, m in fit.inverse.items():
        dev = deviation_from_thesis(m, k)
        out[k] = {
            "input": m.input,
            "coefficients": list(m.coefficients),
            "valid_range": list(m.valid_range),
            "monotonic_range": list(m.monotonic_range),
            "residual_rms": m.residual_rms,
            "r2": m.r2,
            "max_dev_from_thesis_u": dev["raw"],
            "max_dev_from_thesis_anchored_u": dev["anchored"],
            "hysteresis": fit.data[k].hysteresis,
        }
    return out


def _plots(fit: Any, out: Path) -> list[str]:
    from bench.fitting.plots import plot_manufacturer, plot_maps

    shared = Path(__file__).resolve().parents[2] / "shared" / "data" / "props"
    paths = [str(plot_maps(fit, out / "maps.png", "Fig. 4.5 a-d: fitted maps"))]
    if shared.is_dir():
        paths.append(str(plot_manufacturer(fit, shared, out / "manufacturer.png")))
    return paths


def _print_summary(s: dict[str, Any]) -> None:
    print(f"{s['status']}: {s['steps_done']}/{s['steps']} steps, {s['points']} points "
          f"in {s['wall_s']:.1f} s wall ({s['out']})")  # fmt: skip
    if s.get("reason"):
        print(f"  reason: {s['reason']}")
    if s.get("calib_file"):
        print(f"  calibration: {s['calib_file']}")
        for k, m in s["maps"].items():
            c = ", ".join(f"{x:.4g}" for x in m["coefficients"])
            print(f"  {k}: [{c}] on [{m['valid_range'][0]:.3g}, {m['valid_range'][1]:.3g}], "
                  f"RMS {m['residual_rms']:.4f}, R^2 {m['r2']:.4f}, "
                  f"max |dU| vs thesis {m['max_dev_from_thesis_u']:.4f} "
                  f"(through the origin {m['max_dev_from_thesis_anchored_u']:.4f})")  # fmt: skip
    for p in s.get("plots", []):
        print(f"  plot: {p}")


# ----- fit -----------------------------------------------------------------------------------


def _cmd_fit(args: argparse.Namespace) -> int:
    from bench.runlog import read_results

    results, meta = read_results(args.log)
    rig = args.rig or meta.get("config.rig") or meta.get("rig") or "unknown-rig"
    rig = json.loads(rig) if rig.startswith('"') else rig
    out = args.out or args.log.parent
    calib_root = args.calib_root or Path("calib_data")
    from bench.files import write_fit_calibration
    from bench.fitting.geometry import arms_from_vehicle
    from bench.fitting.maps import fit_stand
    from flight.log.recorder import software_version

    params = None
    if args.vehicle:
        from flight.model.params import load_vehicle

        params = load_vehicle(args.vehicle)
    fit = fit_stand(results, arms_from_vehicle(params))
    path = write_fit_calibration(fit, rig, calib_root, args.log, software_version())
    summary = {
        "calib_file": str(path),
        "points": len(results),
        "maps": _maps_summary(fit),
        "plots": _plots(fit, out),
        "status": "completed",
        "steps_done": len(results),
        "steps": len(results),
        "wall_s": 0.0,
        "out": str(out),
    }
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
    return 0


# ----- tare / calibrate -------------------------------------------------------------------------


def _cells_session(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    """(rig, sensor, cleanup) for tare/calibrate: simulated cells at rest, or the rig's bus."""
    from bench.clock import WallClock
    from bench.devices.can_loadcell import CanLoadCells
    from bench.rig import load_rig

    rig = load_rig(args.rig)
    if args.sim:
        import can
        import numpy as np

        from bench.devices.sim_stand import SimStand

        name = f"qrbp-tare-{id(args)}"
        tx, rx = (
            can.Bus(interface="virtual", channel=name),
            can.Bus(interface="virtual", channel=name),
        )
        masses = {"kg": 0.0}

        def truth() -> tuple[Any, Any]:
            return np.full(rig.rotors, masses["kg"] * 9.80665), np.zeros(rig.rotors)

        stand = SimStand(rig, truth, tx)
        stand.start()
        sensor = CanLoadCells(rig, rx, WallClock())

        def cleanup() -> None:
            stand.stop()
            sensor.close()
            tx.shutdown()
            rx.shutdown()

        args._sim_masses = masses
        return rig, sensor, cleanup
    sensor = CanLoadCells(rig, None, WallClock(), channel=args.can)
    return rig, sensor, sensor.close


def _mean_counts(sensor: Any, duration_s: float) -> dict[str, float]:
    import numpy as np

    counts: dict[str, list[int]] = {}
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        for r in sensor.poll():
            counts.setdefault(r.cell, []).append(r.counts)
        time.sleep(0.01)
    sensor.check()
    return {k: float(np.mean(v)) for k, v in counts.items()}


def _cmd_tare(args: argparse.Namespace) -> int:
    from bench.devices.can_loadcell import tared
    from bench.devices.cell_calibration import CellCalibration, save_cell_calibration

    rig, sensor, cleanup = _cells_session(args)
    try:
        means = _mean_counts(sensor, args.duration)
    finally:
        cleanup()
    out = args.out or Path("calib_data") / rig.name / "cells"
    written = {}
    for cell in rig.cells:
        if cell.name not in means:
            raise QrbpError(f"cell {cell.name}: no readings during tare")
        t = tared(cell, means[cell.name])
        cal = CellCalibration(
            cell.name, t.newton_per_count, t.zero_counts, (), (), (means[cell.name],)
        )
        written[cell.name] = str(save_cell_calibration(cal, out / f"{cell.name}.json"))
    result = {"rig": rig.name, "zero_counts": {k: round(v, 1) for k, v in means.items()},
              "files": written}  # fmt: skip
    print(json.dumps(result) if args.json else "\n".join(f"{k}: zero {v:.1f} counts"
                                                         for k, v in means.items()))  # fmt: skip
    return 0


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from bench.devices.cell_calibration import fit_known_weights, save_cell_calibration

    masses = _floats(args.masses, "masses") or ()
    rig, sensor, cleanup = _cells_session(args)
    if args.cell not in {c.name for c in rig.cells}:
        cleanup()
        raise ConfigError(
            f"cell {args.cell!r} not in rig {rig.name}: {[c.name for c in rig.cells]}"
        )
    counts = []
    try:
        for m in masses:
            if args.sim:
                args._sim_masses["kg"] = m
                time.sleep(0.05)
                sensor.poll()
            else:
                print(f"put {m} kg on {args.cell} and press Enter", file=sys.stderr)
                sys.stdin.readline()
            counts.append(_mean_counts(sensor, args.duration)[args.cell])
    finally:
        cleanup()
    cal = fit_known_weights(args.cell, list(masses), counts)
    out = args.out or Path("calib_data") / rig.name / "cells"
    path = save_cell_calibration(cal, out / f"{args.cell}.json")
    res = {"cell": args.cell, "newton_per_count": cal.newton_per_count,
           "zero_counts": cal.zero_counts, "residual_rms_n": cal.residual_rms_n, "file": str(path)}  # fmt: skip
    print(json.dumps(res) if args.json else
          f"{args.cell}: {cal.newton_per_count:.6g} N/count, zero {cal.zero_counts}, "
          f"residual RMS {cal.residual_rms_n:.4f} N -> {path}")  # fmt: skip
    return 0
