"""``qrbp simulate``: closed-loop numerical simulation without any network."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from flight.control.studies import DEFAULT_UNCERTAINTY
from flight.errors import ConfigError
from flight.sim import STANDS
from flight.sim.model_error import (
    ModelError,
    parse_at,
    parse_rotor_factor,
    parse_triple,
    with_options,
)
from flight.simulate import (
    DEFAULT_CONTROLLER,
    SIM_CONTROLLER,
    SimResult,
    SimStatus,
    run_simulation,
)
from qrbp.commands import options

EPILOG = """\
examples:
  qrbp simulate                                   # thesis hover (Fig. 5.1), default controller
  qrbp simulate --controller mrac                 # the thesis's MRAC (flight.control)
  qrbp simulate --profile forward --out fwd.csv   # forward step (Fig. 5.3), time history as CSV
  qrbp simulate --profile hover --json            # one JSON object: rms_m, status, ...
  qrbp simulate --mass-scale 1.14 --seed 3        # 14 % heavier than the controller believes
  qrbp simulate --stand pendulum --controller mrac --profile pendulum-balance
  qrbp simulate --out hover.mcap                  # MCAP log (Foxglove, qrbp log)
  qrbp simulate --profile transition --plot tr.png  # Fig. 5.1-5.4-style plot of the states
  qrbp simulate --monte-carlo 100 --json          # 100 uncertain vehicles: fraction stable, RMS
  qrbp simulate --monte-carlo 1000 --workers 2 --rotor-efficiency 1=0.8  # on 2 processes
  qrbp simulate --monte-carlo 1000 --cluster tcp://10.0.0.5:8786  # on a Dask cluster (LAN)
  qrbp simulate --monte-carlo 1000 --resume       # continue the same study after an interrupt
  qrbp simulate --mass-scale 1 --inertia-scale 1 --aero-scale 1   # the controller's own model
  qrbp simulate --rotor-efficiency 1=0.75 --compare baseline,mrac  # rotor 1 at 75 %, both
  qrbp simulate --cg-offset-m 0,0.02,0 --wind-mps 1,0,0          # CG 2 cm spanwise, 1 m/s wind
  qrbp simulate --payload-drop-kg 0.4@7 --gust-mps 4@6           # release 0.4 kg at 7 s, gust
  qrbp simulate --scenario rotor1-70 --compare baseline,mrac --json  # a named case, 2 JSON lines
  qrbp simulate --suite uncertainty --plot suite.png              # every case, table + figure

By default the simulated vehicle differs from the controller's model as the real one did (mass
x1.15, inertia x1.3, wing forces x0.8, sensor noise and delay); each profile is flown with its
gain set (forward -> forward, pendulum-* -> pendulum, transition -> transition, else hover).

Positions are NED metres relative to the start point. Exit status: 0 when the flight completed,
1 when it crashed or diverged, 2 on bad arguments.
"""

T = TypeVar("T")
SCALE = options.positive(hi=100.0)
"""A model scale (true / the controller's model)."""


def register(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = options.HelpFormatter
    parser.epilog = EPILOG
    from flight.trajectory.profiles import profile_names

    parser.add_argument(
        "--profile", type=options.Name(profile_names), default="hover", help="trajectory profile"
    )
    options.stand(parser, choices=STANDS, help="stand the simulated vehicle is mounted on")
    options.controller(
        parser,
        default=DEFAULT_CONTROLLER,
        help=f"{SIM_CONTROLLER} (the simulator's plain controller) or a flight.control name: "
        "mrac, baseline (LQR, no adaptation)",
    )
    options.calibration(parser)
    unc = DEFAULT_UNCERTAINTY
    model = parser.add_argument_group("vehicle vs the controller's model")
    model.add_argument("--mass-scale", type=SCALE, default=None,
                       help=f"true mass / controller's model (default {unc.mass_scale})")  # fmt: skip
    model.add_argument("--inertia-scale", type=SCALE, default=None,
                       help=f"true inertia / controller's model (default {unc.inertia_scale})")  # fmt: skip
    model.add_argument("--aero-scale", type=SCALE, default=None,
                       help=f"wing forces / controller's model (default {unc.aero_scale})")  # fmt: skip
    model.add_argument(
        "--monte-carlo",
        type=options.count(1, 100_000),
        metavar="N",
        default=None,
        help="fly N vehicles sampled in mass x[1, 1.15], inertia x[0.7, 1.3], wing x[0.8, 1.2]; "
        "report the fraction stable and the distribution of each RMS",
    )
    options.study(parser)
    options.seed(parser, help="sensor-noise seed (the first of --monte-carlo's)")
    options.rate(parser)
    parser.add_argument("--physics-hz", type=options.positive("Hz", hi=1e6), default=1000.0,
                        metavar="HZ",
                        help="physics rate, Hz")  # fmt: skip
    options.output(parser, out_help="write the time history (.csv or .mcap)", metavar="FILE",
                   json_help="print one JSON summary on stdout",
                   out_type=options.OutputFile((".csv", ".mcap")))  # fmt: skip
    parser.add_argument(
        "--plot",
        type=options.OutputFile((".png",)),
        metavar="FILE.png",
        help="write a Fig. 5.1-5.4-style PNG",
    )
    _register_model_error(parser)
    parser.set_defaults(func=run)


def _calibration(
    args: argparse.Namespace, controller: str | None = None
) -> tuple[Any, dict[str, Any]]:
    """The checked calibration ``controller`` (default ``--controller``) flies (warnings on
    stderr) and its options."""
    from flight.runner.session import calibration_for, coverage_warnings
    from flight.trajectory.profiles import get_profile

    cal_file, coverage = calibration_for(
        controller or args.controller, args.calibration, get_profile(args.profile)
    )
    for warning in coverage_warnings(cal_file, coverage):
        print(f"qrbp simulate: warning: {warning}", file=sys.stderr)
    return cal_file, ({"calibration": cal_file.calibration} if cal_file else {})


def _register_model_error(parser: argparse.ArgumentParser) -> None:
    from flight.uncertainty_suite import SCENARIOS, SUITES

    g = parser.add_argument_group("model error (how the simulated vehicle differs from the model)")
    g.add_argument(
        "--rotor-efficiency",
        action="append",
        type=options.Text(lambda t: parse_rotor_factor("--rotor-efficiency", t)),
        metavar="I=F",
        help="rotor I (1-4) gives F times the thrust the maps predict (repeatable)",
    )
    g.add_argument(
        "--cg-offset-m",
        type=options.Text(lambda t: parse_triple("--cg-offset-m", t)),
        metavar="X,Y,Z",
        help="true centre of gravity minus the nominal one, body FRD metres",
    )
    g.add_argument(
        "--payload-drop-kg",
        type=options.Text(lambda t: parse_at("--payload-drop-kg", t)),
        metavar="M@T",
        help="carry M kg at the centre of gravity and release it at T s",
    )
    g.add_argument(
        "--wind-mps",
        type=options.Text(lambda t: parse_triple("--wind-mps", t)),
        metavar="X,Y,Z",
        help="steady wind velocity NED, m/s",
    )
    g.add_argument(
        "--gust-mps",
        type=options.Text(lambda t: parse_at("--gust-mps", t)),
        metavar="A@T",
        help="a 2 s 1-cos gust of peak A m/s at T s, along the wind (north without wind)",
    )
    g.add_argument(
        "--scenario",
        type=options.Name(lambda: SCENARIOS),
        metavar="NAME",
        help=f"a named model error ({', '.join(SCENARIOS)}); other options override it",
    )
    g.add_argument(
        "--compare",
        type=options.Text(_compared),
        metavar="A,B",
        help="fly the same seed with each controller (e.g. baseline,mrac) and print each",
    )
    g.add_argument(
        "--suite",
        type=options.Name(lambda: SUITES),
        metavar="NAME",
        help=f"run a named set of scenarios with baseline and mrac ({', '.join(SUITES)}): "
        "table, and a figure (--plot, default NAME-suite.png)",
    )


def model_error_of(args: argparse.Namespace) -> ModelError:
    """The vehicle's model error from the options (a --scenario first, then each option)."""
    from flight.uncertainty_suite import DEFAULT_ERROR, scenario

    base = scenario(args.scenario).error if args.scenario else DEFAULT_ERROR
    return with_options(
        base,
        mass_scale=args.mass_scale,
        inertia_scale=args.inertia_scale,
        aero_scale=args.aero_scale,
        rotor_factors=[parse_rotor_factor("--rotor-efficiency", t) for t in args.rotor_efficiency]
        if args.rotor_efficiency
        else None,
        cg_offset_frd_m=_maybe(parse_triple, "--cg-offset-m", args.cg_offset_m),
        payload_drop=_maybe(parse_at, "--payload-drop-kg", args.payload_drop_kg),
        wind_ned_m_s=_maybe(parse_triple, "--wind-mps", args.wind_mps),
        gust=_maybe(parse_at, "--gust-mps", args.gust_mps),
    )


def _maybe(parse: Callable[[str, str], T], option: str, text: str | None) -> T | None:
    return None if text is None else parse(option, text)


def _run_suite(args: argparse.Namespace) -> int:
    from flight.uncertainty_suite import compare, plot_suite, run_suite, suite_names, table

    names = suite_names(args.suite)
    plot = suite_plot(args)
    controllers = _compared(args.compare) if args.compare else ("baseline", "mrac")
    quiet = args.json or not sys.stderr.isatty()
    rows, traces = run_suite(
        names,
        controllers,
        profile=args.profile,
        seed=args.seed,
        options=options.study_options(args, progress=not quiet),
        journal=True,
        controller_rate_hz=args.rate_hz,
        physics_hz=args.physics_hz,
    )
    plot_suite(rows, traces, plot)
    verdict = compare(rows, controllers[0], controllers[-1])
    if args.json:
        print(
            json.dumps({"suite": args.suite, "rows": rows, "compare": verdict, "plot": str(plot)})
        )
    else:
        print(table(rows))
        print(
            f"{controllers[-1]} vs {controllers[0]} over the {verdict['n_cases']} target cases: "
            f"worst-axis RMS {verdict['mean_change'] * 100:+.1f} % on average, worst case "
            f"{verdict['worst_change'] * 100:+.1f} %, new crashes: "
            f"{', '.join(verdict['new_crashes']) or 'none'}"
        )
    options.wrote(args, "figure", plot)
    return 0


def _compared(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if len(names) < 2:
        raise ConfigError(
            f"--compare {text!r}: expected two or more controllers, e.g. baseline,mrac"
        )
    return names


def _run_monte_carlo(args: argparse.Namespace) -> int:
    from flight.monte_carlo import run_monte_carlo

    cal_file, calibration_options = _calibration(args)
    report = run_monte_carlo(
        args.monte_carlo,
        profile=args.profile,
        controller=args.controller,
        seed=args.seed,
        stand=args.stand,
        controller_rate_hz=args.rate_hz,
        physics_hz=args.physics_hz,
        model_error=_monte_carlo_error(args),
        controller_options=calibration_options,
        options=options.study_options(args, progress=not args.json and sys.stderr.isatty()),
        journal=True,
        header_extra={"calibration_sha256": cal_file.sha256 if cal_file else None},
    )
    if args.json:
        print(json.dumps(report))
    else:
        print(
            f"{args.profile} with {args.controller}: {report['fraction_stable'] * 100:.1f} % of "
            f"{report['n']} vehicles stable"
        )
        for axis, dist in report["rms_m"].items():
            print(
                f"  RMS {axis}: p50 {dist['p50']:.4f} m, p90 {dist['p90']:.4f}, max {dist['max']:.4f}"
            )
    return 0 if report["n_unstable"] == 0 else 1


def check_outputs(args: argparse.Namespace) -> None:
    """Refuse, before anything is simulated, outputs that would not be written, or would replace
    an existing file without ``--overwrite`` (:mod:`flight.outputs`)."""
    from flight.log.simulation import SUFFIXES
    from flight.outputs import check_file

    mode = next(
        (opt for opt, on in (("--suite", args.suite), ("--monte-carlo", args.monte_carlo),
                             ("--compare", args.compare)) if on is not None),
        None,
    )  # fmt: skip
    if mode is not None and args.out is not None:
        raise ConfigError(
            f"--out {args.out}: {mode} writes no time history (one flight's); leave --out out "
            "and use --json for its report"
        )
    if mode in ("--monte-carlo", "--compare") and args.plot is not None:
        raise ConfigError(
            f"--plot {args.plot}: {mode} draws no figure; --plot goes with one flight or --suite"
        )
    if args.out is not None:
        check_file(args.out, option="--out", what="time history", suffixes=SUFFIXES,
                   overwrite=args.overwrite)  # fmt: skip
    plot = args.plot if args.plot is not None or not args.suite else suite_plot(args)
    if plot is not None:
        check_file(plot, option="--plot", what="plot", suffixes=(".png",),
                   overwrite=args.overwrite)  # fmt: skip


def suite_plot(args: argparse.Namespace) -> Path:
    return args.plot or Path(f"{args.suite}-suite.png")


def _monte_carlo_error(args: argparse.Namespace) -> ModelError:
    """The model error every Monte-Carlo vehicle shares. Its mass, inertia and wing scales
    multiply the box's sample: each is the option when given, else a --scenario's scale relative
    to the default error (mass-160: 1.6 / 1.15), else 1."""
    from dataclasses import replace

    from flight.uncertainty_suite import DEFAULT_ERROR

    err = model_error_of(args)
    scales = {}
    for key in ("mass_scale", "inertia_scale", "aero_scale"):
        given = getattr(args, key)
        if given is not None:
            scales[key] = given
        elif args.scenario:
            scales[key] = getattr(err, key) / getattr(DEFAULT_ERROR, key)
        else:
            scales[key] = 1.0
    return replace(err, **scales)


def run(args: argparse.Namespace) -> int:
    check_outputs(args)
    if args.suite:
        return _run_suite(args)
    if args.monte_carlo is None:
        _refuse_study_options(args)
    err = model_error_of(args)
    if args.monte_carlo is not None:
        return _run_monte_carlo(args)
    if args.compare:
        return _run_compare(args, err)
    out: Path | None = args.out
    cal_file, calibration_options = _calibration(args)
    result = _simulate(args, args.controller, err, calibration_options)
    if out is not None:
        from flight.log.simulation import write_history

        write_history(result, out, cal_file)
    if args.plot is not None:
        from flight.control.plots import plot_result

        plot_result(result, args.plot)
    summary = result.summary()
    if args.json:
        print(json.dumps(summary))
    else:
        _print_human(summary, None)
    if out is not None:
        options.wrote(args, "time history", out)
    if args.plot is not None:
        options.wrote(args, "plot", args.plot)
    return 0 if result.status is SimStatus.COMPLETED else 1


def _simulate(
    args: argparse.Namespace,
    controller: str,
    err: ModelError,
    controller_options: dict[str, Any] | None = None,
) -> SimResult:
    bar = _progress_bar(args.json)
    try:
        return run_simulation(
            profile=args.profile,
            controller=controller,
            seed=args.seed,
            stand=args.stand,
            controller_rate_hz=args.rate_hz,
            model_error=err,
            physics_hz=args.physics_hz,
            progress=bar.update if bar is not None else None,
            controller_options=controller_options,
        )
    finally:
        if bar is not None:
            bar.close()


def _refuse_study_options(args: argparse.Namespace) -> None:
    for option, value in (("--workers", args.workers), ("--cluster", args.cluster),
                          ("--resume", args.resume), ("--journal", args.journal)):  # fmt: skip
        if value:
            raise ConfigError(f"{option} runs a study: give --monte-carlo N or --suite NAME")


def _run_compare(args: argparse.Namespace, err: ModelError) -> int:
    """Each controller on the same seed and vehicle; one summary (or JSON line) each."""
    ok = True
    for name in _compared(args.compare):
        summary = _simulate(args, name, err, _calibration(args, name)[1]).summary()
        ok = ok and summary["status"] == SimStatus.COMPLETED.value
        if args.json:
            print(json.dumps(summary))
        else:
            _print_human(summary, None)
    return 0 if ok else 1


class _Bar:
    def __init__(self) -> None:
        from tqdm import tqdm

        self._bar = tqdm(total=100, unit="%", file=sys.stderr, desc="simulating", leave=False)
        self._pct = 0

    def update(self, t_s: float, total_s: float) -> None:
        pct = int(100 * t_s / max(total_s, 1e-9))
        if pct > self._pct:
            self._bar.update(pct - self._pct)
            self._pct = pct

    def close(self) -> None:
        self._bar.close()


def _progress_bar(quiet: bool) -> _Bar | None:
    return None if quiet or not sys.stderr.isatty() else _Bar()


def _print_human(s: dict, out: Path | None) -> None:
    rms = s["rms_m"]
    print(
        f"{s['profile']} with {s['controller']} on stand {s['stand']}: {s['status']} ({s['reason']})"
    )
    print(
        f"  simulated {s['sim_s']:.1f} s in {s['wall_s']:.2f} s ({s['realtime_factor']} x real time)"
    )
    print(f"  position RMS vs command: x {rms['x']:.3f} m, y {rms['y']:.3f} m, z {rms['z']:.3f} m")
    print(
        f"  max pitch from hover {s['max_abs_pitch_deg']:.1f} deg; final position {s['final_pos_m']}"
    )
    if out is not None:
        print(f"  time history written to {out}")
