"""``qrbp bench``: thrust/torque stand procedures (Algorithms 4.2.1-4.2.4), fits and fixtures.

The work is :mod:`bench.characterize` (runs and fits) and :mod:`bench.cells` (tare, known-weight
calibration); this module parses, calls them and prints.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
from pathlib import Path
from typing import Any

from flight.errors import ConfigError
from qrbp.commands import options

EXPERIMENT_CMDS = {
    "characterize": None,
    "thrust": "thrust",
    "mx": "mx",
    "my": "my",
    "mz": "mz",
}
WHAT = {
    None: "Algorithms 4.2.1-4.2.4 (all four)",
    "thrust": "Algorithm 4.2.1 (U1 -> thrust)",
    "mx": "Algorithm 4.2.2 (U2 -> M_x^P)",
    "my": "Algorithm 4.2.3 (U3 -> M_y^P)",
    "mz": "Algorithm 4.2.4 (U4 -> M_z^P, torque cells)",
}

EPILOG = """\
examples:
  qrbp bench dry-run characterize --rig thesis-lever     list the steps and the predicted duration
  qrbp bench characterize --connect sim: --fast --out runs/a   full characterization, simulated
  qrbp bench characterize --connect sim: --fast --out runs/b --json   (sim: needs no --arm)
  qrbp bench characterize --connect sim: --fast --out runs/a --resume   continue an interrupted run
  qrbp bench fit runs/b/run.mcap --out runs/b-refit        refit from a run log
  qrbp bench fit runs/a/journal.jsonl --out runs/a-refit   ... or from its journal (a resumed run)
  qrbp bench tare --can sim:                               zero the (simulated) cells
  qrbp bench calibrate r1-thrust --masses 0,0.2,0.5,1.0 --can sim: --overwrite   known weights (the tare kept in history/)
  qrbp bench fixture --help                                attitude fixtures (Ch. 4.3)
  qrbp bench thrust --connect udpin:0.0.0.0:14540 --can socketcand:192.168.1.20:29536/can0 --arm   (hardware)

(hardware): needs the real stand. With two processes, as with hardware (the first in the
background):
  qrbp sim --stand thrust --can socketcand:127.0.0.1:29536 &   (simulated vehicle + cells)
  qrbp bench characterize --connect udpin:127.0.0.1:14540 --can socketcand:127.0.0.1:29536/can0 --arm
"""


def register(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = options.HelpFormatter
    parser.epilog = EPILOG
    sub = parser.add_subparsers(dest="bench_command", metavar="SUBCOMMAND", help="the procedure")

    def add(name: str, help: str) -> argparse.ArgumentParser:
        return sub.add_parser(name, help=help, epilog=EPILOG, formatter_class=options.HelpFormatter)

    for name, exp in EXPERIMENT_CMDS.items():
        p = add(name, f"run {WHAT[exp]} and fit the maps")
        _run_args(p)
        p.set_defaults(func=_cmd_run, experiment=exp)
    p = add("dry-run", "list the steps of a plan and its predicted duration")
    p.add_argument("plan", nargs="?", default="characterize", choices=list(EXPERIMENT_CMDS),
                   help="which plan")  # fmt: skip
    _plan_args(p)
    p.add_argument("--list", action="store_true", help="print every step")
    options.output(p)
    p.set_defaults(func=_cmd_dry_run)
    p = add("fit", "refit the maps from a run log (.mcap) or journal (.jsonl)")
    p.add_argument("log", type=options.InputFile(_stand_log, suffixes=(".mcap", ".jsonl")),
                   help="run.mcap or journal.jsonl of a stand run")  # fmt: skip
    p.add_argument("--rig", type=RIG, default=None,
                   help="rig name for the calibration file (default: the log's)")  # fmt: skip
    p.add_argument("--calib-root", type=options.OutputDir(), default=Path("calib_data"),
                   help="where calibration files go")  # fmt: skip
    options.vehicle_file(p)
    p.add_argument("--allow-partial", action="store_true",
                   help="write the maps of a log holding only part of its run (marked partial "
                   "in the calibration file); without it such a fit fails, exit 1")  # fmt: skip
    options.output(p, out_help="folder for plots (default: the log's)", metavar="DIR")
    p.set_defaults(func=_cmd_fit)
    for name, helptext in (
        ("tare", "zero every load cell (nothing on the stand, motors off)"),
        ("calibrate", "known-weight calibration of one cell (linear fit, residuals, saved)"),
    ):
        p = add(name, helptext)
        if name == "calibrate":
            p.add_argument(
                "cell", type=options.Text(), help="cell name from the rig, e.g. r1-thrust"
            )
            p.add_argument("--masses", type=options.Numbers(options.Number(0.0, 1000.0, unit="kg")),
                           required=True, help="known masses in kg, e.g. 0,0.2,0.5")  # fmt: skip
        p.add_argument("--rig", type=RIG, default="sim-4cell",
                       help="rig name (bench/rigs) or TOML path")  # fmt: skip
        can = p.add_argument("--can", type=options.Text(), default=None, metavar="CHANNEL",
                             help="CAN channel, sim: for simulated cells (default: the rig's)")  # fmt: skip
        options.deprecated(p, "--sim", can, fixed="sim:", replacement="--can sim:")
        p.add_argument("--duration", type=options.positive("s", hi=600.0), default=2.0, metavar="S",
                       help="averaging time per reading, s")  # fmt: skip
        options.output(p, out_help="folder of the cell files (default: calib_data/RIG/cells)",
                       metavar="DIR")  # fmt: skip
        p.set_defaults(func=_cmd_tare if name == "tare" else _cmd_calibrate)
    p = sub.add_parser("fixture", help="attitude fixtures (Ch. 4.3): see 'qrbp bench fixture -h'")
    if _selected_bench_command() in (None, "fixture"):
        _register_fixture(p)  # imports bench.fixtures (scipy.signal: seconds) only when used
    else:
        p.set_defaults(func=lambda args: _fail("bench fixture: parser not loaded"))

    def show_help(_args: argparse.Namespace) -> int:
        parser.print_help()
        return 0

    parser.set_defaults(func=show_help)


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
    g = p.add_argument_group("plan")
    g.add_argument("--rig", type=RIG, default="sim-4cell",
                   help="rig name (bench/rigs) or TOML path")  # fmt: skip
    g.add_argument("--settle", type=options.positive("s", hi=3600.0), default=None, metavar="S",
                   help="settle time per point, s (default: the rig's)")  # fmt: skip
    g.add_argument("--average", type=options.positive("s", hi=3600.0), default=None, metavar="S",
                   help="averaging time per point, s (default: the rig's)")  # fmt: skip
    g.add_argument("--directions", type=options.Text(), default="up,down",
                   help="sweep directions: up,down | up | down")  # fmt: skip
    g.add_argument("--thrust-u1", type=U1_LIST, default=None, metavar="LIST",
                   help="U1 grid of Alg. 4.2.1, e.g. 0.1,0.5,0.9 (default: the thesis's)")  # fmt: skip
    for opt, what in (("moment-u1", "U1 values of Alg. 4.2.2-4.2.4"), ("u2", "U2 grid (Alg. 4.2.2)"),
                      ("u3", "U3 grid (Alg. 4.2.3)"), ("u4", "U4 grid (Alg. 4.2.4)")):  # fmt: skip
        g.add_argument(f"--{opt}", type=U1_LIST if opt == "moment-u1" else U_LIST, default=None,
                       metavar="LIST", help=f"{what} (default: the thesis's)")  # fmt: skip


def _run_args(p: argparse.ArgumentParser) -> None:
    _plan_args(p)
    options.connection(
        p,
        default=None,
        help="sim: (the simulated stand and vehicle in this process) or the vehicle's MAVLink "
        "URL (hardware or qrbp sim)",
        backend=False,
        sim_flag=True,
    )
    p.add_argument("--fast", action="store_true",
                   help="with --connect sim:, the same plans without waiting (simulated time, lockstep)")  # fmt: skip
    p.add_argument("--can", type=options.Text(), default=None, metavar="CHANNEL",
                   help="CAN channel of the cells (default: the rig's can.channel)")  # fmt: skip
    options.arm(p, help="consent to arm: the props will spin")
    options.output(p, out_help="run folder (default: runs/bench-RIG-TIME)", metavar="DIR")
    p.add_argument("--calib-root", type=options.OutputDir(), default=None, metavar="DIR",
                   help="where calibration files go (default: OUT/calib_data with --out, else calib_data)")  # fmt: skip
    p.add_argument("--resume", action="store_true", help="continue the run journaled in --out")
    p.add_argument("--cells", type=options.InputFile(_read_cell, text=True), nargs="*", default=[],
                   metavar="FILE",
                   help="cell calibration JSONs")  # fmt: skip
    options.vehicle_file(p)
    options.seed(p)
    options.rate(p, default=None, tick_flag=True,
                 help="runner tick rate, Hz (default: 100; 20 in simulated time with --fast)")  # fmt: skip
    p.add_argument("--lever", action="store_true", help="simulated cells with lever friction")
    p.add_argument("--no-plots", action="store_true", help="write no PNG plots")


def _load_rig(name_or_path: str) -> Any:
    from bench.rig import load_rig

    return load_rig(name_or_path)


def _stand_log(path: Path) -> None:
    """A stand run's MCAP log (recognized from its content) or its UTF-8 JSONL journal."""
    if path.suffix.lower() == ".mcap":
        from flight.log.reader import detect_format

        if detect_format(path) != "mcap":
            raise ConfigError(f"{path}: not an MCAP file")
    else:
        try:
            path.read_text(encoding="utf-8")
        except UnicodeDecodeError as err:
            raise ConfigError(f"{path}: not a UTF-8 text file (byte {err.start})") from err


def _read_cell(path: Path) -> Any:
    from bench.devices.cell_calibration import read_cell_calibration

    return read_cell_calibration(path)


RIG = options.Text(_load_rig, kind="file")
"""A rig: a name in bench/rigs or a TOML file, loaded (and so checked) when given."""
U1_LIST = options.Numbers(options.Number(0.0, 1.0))
U_LIST = options.Numbers(options.Number(-1.0, 1.0))


def _floats(text: str | None, what: str) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        return tuple(float(x) for x in text.split(",") if x.strip())
    except ValueError as err:
        raise ConfigError(f"--{what} {text!r}: expected comma-separated numbers") from err


def _stand_config(args: argparse.Namespace) -> Any:
    from bench.characterize import Grids, stand_config

    grids = Grids(
        thrust_u1=_floats(args.thrust_u1, "thrust-u1"),
        moment_u1=_floats(args.moment_u1, "moment-u1"),
        u2=_floats(args.u2, "u2"),
        u3=_floats(args.u3, "u3"),
        u4=_floats(args.u4, "u4"),
        directions=tuple(d.strip() for d in args.directions.split(",") if d.strip()),
        settle_s=args.settle,
        average_s=args.average,
    )
    return stand_config(args.rig, grids, getattr(args, "cells", None))


# ----- dry-run ------------------------------------------------------------------------------------


def _cmd_dry_run(args: argparse.Namespace) -> int:
    from bench.characterize import plan_for
    from bench.plans.base import dry_run, format_step, step_to_json

    cfg = _stand_config(args)
    plan = plan_for(cfg, EXPERIMENT_CMDS[args.plan])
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
    from bench.characterize import StandRun, default_out, run_stand

    cfg = _stand_config(args)
    sim = options.is_sim(args.connect)
    run = StandRun(
        experiment=args.experiment,
        out=args.out or default_out(cfg.rig.name),
        calib_root=args.calib_root or (args.out / "calib_data" if args.out else Path("calib_data")),
        sim=sim,
        fast=args.fast,
        connect=None if sim else args.connect,
        can=args.can,
        arm=args.arm,
        resume=args.resume,
        seed=args.seed,
        tick_s=None if args.rate_hz is None else 1.0 / args.rate_hz,
        lever=args.lever,
        vehicle=args.vehicle,
        plots=not args.no_plots,
        overwrite=args.overwrite,
    )
    from bench.characterize import check_run, plan_for

    check_run(run)
    stop = threading.Event()
    holder: dict[str, Any] = {}
    bar = _Bar(len(plan_for(cfg, run.experiment).steps()))
    previous = _install_signals(stop, holder)
    try:
        result, summary = run_stand(
            cfg, run, _ConsoleOperator(), stop=stop,
            on_runner=lambda r: holder.update(runner=r), on_progress=bar.update,
        )  # fmt: skip
    finally:
        bar.close()
        _restore_signals(previous)
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
    if Path(summary["out"]).is_dir():
        options.wrote(args, "run folder", summary["out"])
    _say_wrote(args, summary)
    return {"completed": 0, "interrupted": 130}.get(result.status, 3)


def _install_signals(stop: threading.Event, holder: dict[str, Any]) -> dict[int, Any]:
    """SIGINT/SIGTERM stop the runner: it zeroes and disarms on its next tick."""
    previous: dict[int, Any] = {}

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


class _Bar:
    def __init__(self, total: int) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=total, file=sys.stderr, unit="step", disable=None,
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


def _print_summary(s: dict[str, Any]) -> None:
    print(f"{s['status']}: {s['steps_done']}/{s['steps']} steps, {s['points']} points "
          f"in {s['wall_s']:.1f} s wall ({s['out']})")  # fmt: skip
    if s.get("reason"):
        print(f"  reason: {s['reason']}")
    if s.get("calib_file"):
        for k, m in s["maps"].items():
            c = ", ".join(f"{x:.4g}" for x in m["coefficients"])
            print(f"  {k}: [{c}] on [{m['valid_range'][0]:.3g}, {m['valid_range'][1]:.3g}], "
                  f"RMS {m['residual_rms']:.4f}, R^2 {m['r2']:.4f}, "
                  f"max |dU| vs thesis {m['max_dev_from_thesis_u']:.4f} "
                  f"(through the origin {m['max_dev_from_thesis_anchored_u']:.4f})")  # fmt: skip


# ----- fit, tare, calibrate -----------------------------------------------------------------


def _cmd_fit(args: argparse.Namespace) -> int:
    from bench.characterize import PartialFit, refit

    try:
        summary = refit(args.log, rig=args.rig, out=args.out, calib_root=args.calib_root,
                        vehicle=args.vehicle, overwrite=args.overwrite,
                        allow_partial=args.allow_partial)  # fmt: skip
    except PartialFit as err:  # an honest outcome, not a usage error: exit 1
        print(json.dumps({"status": "failed", "reason": str(err)}) if args.json else str(err))
        return 1
    if args.json:
        print(json.dumps(summary))
    else:
        _print_summary(summary)
    _say_wrote(args, summary)
    return 0


def _say_wrote(args: argparse.Namespace, summary: dict[str, Any]) -> None:
    if summary.get("calib_file"):
        options.wrote(args, "calibration", summary["calib_file"])
    for p in summary.get("plots", []):
        options.wrote(args, "plot", p)


def _cmd_tare(args: argparse.Namespace) -> int:
    from bench.cells import tare

    result = tare(args.rig, args.can, args.duration, args.out, overwrite=args.overwrite)
    zero = result["zero_counts"]
    print(json.dumps(result) if args.json else
          "\n".join(f"{k}: zero {v:.1f} counts" + (" (known-weight newton_per_count kept)"
                                                    if k in result["kept_known_weight_slope"]
                                                    else "")
                    for k, v in zero.items()))  # fmt: skip
    for path in result["files"].values():
        options.wrote(args, "cell calibration", path)
    return 0


def _prompt_weight(cell: str) -> Any:
    def prompt(kg: float) -> None:
        print(f"put {kg} kg on {cell} and press Enter", file=sys.stderr)
        sys.stdin.readline()

    return prompt


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from bench.cells import calibrate_cell

    masses = _floats(args.masses, "masses") or ()
    res = calibrate_cell(args.rig, args.cell, masses, args.can, args.duration, args.out,
                         _prompt_weight(args.cell), overwrite=args.overwrite)  # fmt: skip
    print(json.dumps(res) if args.json else
          f"{args.cell}: {res['newton_per_count']:.6g} N/count, zero {res['zero_counts']}, "
          f"residual RMS {res['residual_rms_n']:.4f} N")  # fmt: skip
    options.wrote(args, "cell calibration", res["file"])
    return 0
