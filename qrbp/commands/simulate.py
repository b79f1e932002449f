"""``qrbp simulate``: closed-loop numerical simulation without any network."""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

from flight.control.studies import (
    DEFAULT_UNCERTAINTY,
    Uncertainty,
    monte_carlo,
    sample_vehicles,
)
from flight.errors import ConfigError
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

EPILOG = """\
examples:
  qrbp simulate                                   # thesis hover (Fig. 5.1), default controller
  qrbp simulate --controller mrac                 # the thesis's MRAC (flight.control)
  qrbp simulate --profile forward --out fwd.csv   # forward step (Fig. 5.3), time history as CSV
  qrbp simulate --profile hover --json            # one JSON object: rms_m, status, ...
  qrbp simulate --mass-scale 1.14 --seed 3        # 14 % heavier than the controller believes
  qrbp simulate --stand pendulum --controller mrac --profile pendulum-balance
  qrbp simulate --out run.mcap                    # MCAP log (Foxglove, qrbp log)
  qrbp simulate --profile transition --plot tr.png  # Fig. 5.1-5.4-style plot of the states
  qrbp simulate --monte-carlo 100 --json          # 100 uncertain vehicles: fraction stable, RMS
  qrbp simulate --mass-scale 1 --inertia-scale 1 --aero-scale 1   # the controller's own model
  qrbp simulate --rotor-efficiency 1=0.75 --compare baseline,mrac  # rotor 1 at 75 %, both
  qrbp simulate --cg-offset-m 0,0.02,0 --wind-mps 2,0,0          # CG 2 cm spanwise, 2 m/s wind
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

STANDS = ("free", "thrust", "gimbal-long", "gimbal-rollyaw", "pendulum", "pendulum-wood")


def register(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = EPILOG
    parser.add_argument("--profile", default="hover", help="trajectory profile (default: hover)")
    parser.add_argument("--seed", type=int, default=0, help="sensor-noise seed (default: 0)")
    parser.add_argument("--stand", default="free", choices=STANDS, help="stand (default: free)")
    parser.add_argument(
        "--controller",
        default=DEFAULT_CONTROLLER,
        help=(
            f"{SIM_CONTROLLER} (the simulator's plain controller) or a flight.control name: "
            f"mrac, baseline (LQR, no adaptation) (default: {DEFAULT_CONTROLLER})"
        ),
    )
    unc = DEFAULT_UNCERTAINTY
    parser.add_argument(
        "--mass-scale",
        type=float,
        default=None,
        help=f"true mass / controller's model (default {unc.mass_scale})",
    )
    parser.add_argument(
        "--inertia-scale",
        type=float,
        default=None,
        help=f"true inertia / controller's model (default {unc.inertia_scale})",
    )
    parser.add_argument(
        "--aero-scale",
        type=float,
        default=None,
        help=f"wing forces / controller's model (default {unc.aero_scale})",
    )
    _register_model_error(parser)
    parser.add_argument(
        "--monte-carlo",
        type=int,
        metavar="N",
        default=None,
        help="fly N vehicles sampled in mass x[1, 1.15], inertia x[0.7, 1.3], wing x[0.8, 1.2]; "
        "report the fraction stable and the distribution of each RMS",
    )
    parser.add_argument(
        "--plot", type=Path, metavar="FILE.png", help="write a Fig. 5.1-5.4-style PNG"
    )
    parser.add_argument(
        "--rate", type=float, default=100.0, help="controller rate, Hz (default 100)"
    )
    parser.add_argument(
        "--physics-hz", type=float, default=1000.0, help="physics rate (default 1000)"
    )
    parser.add_argument("--out", type=Path, help="write the time history (.csv or .mcap)")
    parser.add_argument("--json", action="store_true", help="print one JSON summary on stdout")
    parser.set_defaults(func=run)


def _register_model_error(parser: argparse.ArgumentParser) -> None:
    from flight.uncertainty_suite import SCENARIOS, SUITES

    g = parser.add_argument_group("model error (how the simulated vehicle differs from the model)")
    g.add_argument(
        "--rotor-efficiency",
        action="append",
        metavar="I=F",
        help="rotor I (1-4) gives F times the thrust the maps predict (repeatable)",
    )
    g.add_argument(
        "--cg-offset-m",
        metavar="X,Y,Z",
        help="true centre of gravity minus the nominal one, body FRD metres",
    )
    g.add_argument(
        "--payload-drop-kg",
        metavar="M@T",
        help="carry M kg at the centre of gravity and release it at T s",
    )
    g.add_argument(
        "--wind-mps",
        metavar="X,Y,Z",
        help="steady wind velocity NED, m/s",
    )
    g.add_argument(
        "--gust-mps",
        metavar="A@T",
        help="a 2 s 1-cos gust of peak A m/s at T s, along the wind (north without wind)",
    )
    g.add_argument(
        "--scenario",
        metavar="NAME",
        help=f"a named model error ({', '.join(SCENARIOS)}); other options override it",
    )
    g.add_argument(
        "--compare",
        metavar="A,B",
        help="fly the same seed with each controller (e.g. baseline,mrac) and print each",
    )
    g.add_argument(
        "--suite",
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
    plot = args.plot or Path(f"{args.suite}-suite.png")
    controllers = _compared(args.compare) if args.compare else ("baseline", "mrac")
    quiet = args.json or not sys.stderr.isatty()
    rows, results = run_suite(
        names,
        controllers,
        profile=args.profile,
        seed=args.seed,
        progress=None if quiet else lambda n, c: print(f"  {n} / {c}", file=sys.stderr),
        controller_rate_hz=args.rate,
        physics_hz=args.physics_hz,
    )
    plot_suite(rows, results, plot)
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
        print(f"figure written to {plot}")
    return 0


def _compared(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if len(names) < 2:
        raise ConfigError(
            f"--compare {text!r}: expected two or more controllers, e.g. baseline,mrac"
        )
    return names


def _run_monte_carlo(args: argparse.Namespace, err: ModelError) -> int:
    """Sampled mass, inertia and wing factors; the other model errors of the options kept."""
    from dataclasses import replace

    vehicles = sample_vehicles(args.monte_carlo, args.seed)
    bar = None if args.json or not sys.stderr.isatty() else _Bar()

    def fly(unc: Uncertainty, seed: int) -> dict:
        result = run_simulation(
            profile=args.profile,
            controller=args.controller,
            seed=seed,
            stand=args.stand,
            controller_rate_hz=args.rate,
            physics_hz=args.physics_hz,
            model_error=replace(err, **unc.as_dict()),
        )
        return result.summary()

    try:
        report = monte_carlo(
            fly,
            vehicles,
            args.seed,
            progress=(lambda i, n: bar.update(i, n)) if bar is not None else None,
        )
    finally:
        if bar is not None:
            bar.close()
    report.update(profile=args.profile, controller=args.controller, stand=args.stand)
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


def run(args: argparse.Namespace) -> int:
    if args.plot is not None and args.plot.suffix.lower() != ".png":
        raise ConfigError(f"--plot {args.plot}: expected a .png file name")
    if args.suite:
        return _run_suite(args)
    err = model_error_of(args)
    if args.monte_carlo is not None:
        return _run_monte_carlo(args, err)
    if args.compare:
        return _run_compare(args, err)
    out: Path | None = args.out
    if out is not None and out.suffix.lower() not in (".csv", ".mcap"):
        raise ConfigError(f"--out {out}: expected a .csv or .mcap file name")
    result = _simulate(args, args.controller, err)
    if out is not None:
        if out.suffix.lower() == ".csv":
            write_csv(result, out)
        else:
            write_mcap(result, out)
    if args.plot is not None:
        from flight.control.plots import plot_result

        plot_result(result, args.plot)
    summary = result.summary()
    if args.json:
        print(json.dumps(summary))
    else:
        _print_human(summary, out)
    return 0 if result.status is SimStatus.COMPLETED else 1


def _simulate(args: argparse.Namespace, controller: str, err: ModelError) -> SimResult:
    bar = _progress_bar(args.json)
    try:
        return run_simulation(
            profile=args.profile,
            controller=controller,
            seed=args.seed,
            stand=args.stand,
            controller_rate_hz=args.rate,
            model_error=err,
            physics_hz=args.physics_hz,
            progress=bar.update if bar is not None else None,
        )
    finally:
        if bar is not None:
            bar.close()


def _run_compare(args: argparse.Namespace, err: ModelError) -> int:
    """Each controller on the same seed and vehicle; one summary (or JSON line) each."""
    ok = True
    for name in _compared(args.compare):
        summary = _simulate(args, name, err).summary()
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


CSV_COLUMNS = (
    ["t_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s", "qw", "qx", "qy", "qz"]
    + ["p_rad_s", "q_rad_s", "r_rad_s", "x_sp_m", "y_sp_m", "z_sp_m", "u1", "u2", "u3", "u4"]
    + [f"motor{i}" for i in range(1, 5)]
    + [f"thrust{i}_n" for i in range(1, 5)]
    + ["battery_v"]
)


def write_csv(result: SimResult, path: Path) -> None:
    """Time history as CSV (atomic: temp file + rename)."""
    table = np.column_stack(
        [
            result.t_s,
            result.pos_ned_m,
            result.vel_ned_m_s,
            result.q_wxyz,
            result.omega_frd_rad_s,
            result.pos_sp_ned_m,
            result.inputs_u,
            result.motor_outputs,
            result.rotor_thrust_n,
            result.battery_v,
        ]
    )
    path = path.resolve()
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(CSV_COLUMNS)
            for row in table:
                w.writerow([f"{v:.6g}" for v in row])
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_mcap(result: SimResult, path: Path) -> None:
    """Time history as an MCAP log with LOGS' channel layout (``flight.log.recorder``)."""
    try:
        from flight.log.recorder import Recorder
    except ModuleNotFoundError as err:
        raise ConfigError(f"--out {path}: MCAP needs flight.log.recorder ({err})") from err
    meta = {"summary": result.summary(), "config": {"vehicle": result.params.source}}
    attachments = {}
    src = Path(result.params.source)
    if src.is_file():
        attachments[src.name] = src.read_bytes()
    with Recorder(path, kind="simulation", metadata=meta, attachments=attachments) as rec:
        for i, t in enumerate(result.t_s):
            t = float(t)
            state = {
                "pos_ned_m": result.pos_ned_m[i].tolist(),
                "vel_ned_m_s": result.vel_ned_m_s[i].tolist(),
                "q_wxyz": result.q_wxyz[i].tolist(),
                "omega_frd_rad_s": result.omega_frd_rad_s[i].tolist(),
            }
            rec.write("/truth", t, state)
            rec.write("/reference", t, {"pos_ned_m": result.pos_sp_ned_m[i].tolist()})
            rec.write(
                "/command",
                t,
                {"u": result.inputs_u[i].tolist(), "motors": result.motor_outputs[i].tolist()},
            )
            rec.write("/battery", t, {"voltage_v": float(result.battery_v[i])})
            rec.write_pose(t, result.pos_ned_m[i], result.q_wxyz[i])
