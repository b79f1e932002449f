"""``qrbp simulate``: closed-loop numerical simulation without any network."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from flight.control.studies import DEFAULT_UNCERTAINTY
from flight.errors import ConfigError
from flight.sim import STANDS
from flight.simulate import DEFAULT_CONTROLLER, SIM_CONTROLLER, SimStatus, run_simulation
from qrbp.commands import options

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

By default the simulated vehicle differs from the controller's model as the real one did (mass
x1.15, inertia x1.3, wing forces x0.8, sensor noise and delay); each profile is flown with its
gain set (forward -> forward, pendulum-* -> pendulum, transition -> transition, else hover).

Positions are NED metres relative to the start point. Exit status: 0 when the flight completed,
1 when it crashed or diverged, 2 on bad arguments.
"""


def register(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = options.HelpFormatter
    parser.epilog = EPILOG
    parser.add_argument("--profile", default="hover", help="trajectory profile")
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
    model.add_argument("--mass-scale", type=float, default=unc.mass_scale,
                       help="true mass / controller's model")  # fmt: skip
    model.add_argument("--inertia-scale", type=float, default=unc.inertia_scale,
                       help="true inertia / controller's model")  # fmt: skip
    model.add_argument("--aero-scale", type=float, default=unc.aero_scale,
                       help="wing forces / controller's model")  # fmt: skip
    model.add_argument(
        "--monte-carlo",
        type=int,
        metavar="N",
        default=None,
        help="fly N vehicles sampled in mass x[1, 1.15], inertia x[0.7, 1.3], wing x[0.8, 1.2]; "
        "report the fraction stable and the distribution of each RMS",
    )
    options.seed(parser, help="sensor-noise seed (the first of --monte-carlo's)")
    options.rate(parser)
    parser.add_argument("--physics-hz", type=float, default=1000.0, metavar="HZ",
                        help="physics rate, Hz")  # fmt: skip
    options.output(parser, out_help="write the time history (.csv or .mcap)", metavar="FILE",
                   json_help="print one JSON summary on stdout")  # fmt: skip
    parser.add_argument(
        "--plot", type=Path, metavar="FILE.png", help="write a Fig. 5.1-5.4-style PNG"
    )
    parser.set_defaults(func=run)


def _run_monte_carlo(args: argparse.Namespace) -> int:
    from flight.monte_carlo import run_monte_carlo

    bar = None if args.json or not sys.stderr.isatty() else _Bar()
    try:
        report = run_monte_carlo(
            args.monte_carlo,
            profile=args.profile,
            controller=args.controller,
            seed=args.seed,
            stand=args.stand,
            controller_rate_hz=args.rate_hz,
            physics_hz=args.physics_hz,
            progress=(lambda i, n: bar.update(i, n)) if bar is not None else None,
        )
    finally:
        if bar is not None:
            bar.close()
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
    if args.monte_carlo is not None:
        return _run_monte_carlo(args)
    out: Path | None = args.out
    if out is not None:
        from flight.log.simulation import check_output_path

        check_output_path(out)
    bar = _progress_bar(args.json)
    try:
        result = run_simulation(
            profile=args.profile,
            controller=args.controller,
            seed=args.seed,
            stand=args.stand,
            controller_rate_hz=args.rate_hz,
            mass_scale=args.mass_scale,
            inertia_scale=args.inertia_scale,
            aero_scale=args.aero_scale,
            physics_hz=args.physics_hz,
            progress=bar.update if bar is not None else None,
        )
    finally:
        if bar is not None:
            bar.close()
    if out is not None:
        from flight.log.simulation import write_history

        write_history(result, out)
    if args.plot is not None:
        from flight.control.plots import plot_result

        plot_result(result, args.plot)
    summary = result.summary()
    summary["uncertainty"] = {
        "mass_scale": args.mass_scale,
        "inertia_scale": args.inertia_scale,
        "aero_scale": args.aero_scale,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        _print_human(summary, out)
    return 0 if result.status is SimStatus.COMPLETED else 1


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
