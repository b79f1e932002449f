"""``qrbp simulate``: closed-loop numerical simulation without any network."""

from __future__ import annotations

import argparse
import csv
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from flight.control.studies import (
    DEFAULT_UNCERTAINTY,
    Uncertainty,
    monte_carlo,
    sample_vehicles,
)
from flight.errors import ConfigError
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

By default the simulated vehicle differs from the controller's model as the real one did (mass
x1.15, inertia x1.3, wing forces x0.8, sensor noise and delay); each profile is flown with its
gain set (forward -> forward, pendulum-* -> pendulum, transition -> transition, else hover).

Positions are NED metres relative to the start point. Exit status: 0 when the flight completed,
1 when it crashed or diverged, 2 on bad arguments.
"""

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
        default=unc.mass_scale,
        help=f"true mass / controller's model (default {unc.mass_scale})",
    )
    parser.add_argument(
        "--inertia-scale",
        type=float,
        default=unc.inertia_scale,
        help=f"true inertia / controller's model (default {unc.inertia_scale})",
    )
    parser.add_argument(
        "--aero-scale",
        type=float,
        default=unc.aero_scale,
        help=f"wing forces / controller's model (default {unc.aero_scale})",
    )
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
    parser.add_argument(
        "--calibration",
        type=Path,
        default=None,
        metavar="FILE",
        help="calibration file of the controller (default calib_data/default.json); logged with its hash in an MCAP --out",
    )
    parser.set_defaults(func=run)


def _calibration(args: argparse.Namespace) -> tuple[Any, dict[str, Any]]:
    """The checked calibration the controller flies (warnings on stderr) and its options."""
    from flight.runner.session import calibration_for, coverage_warnings
    from flight.trajectory.profiles import get_profile

    cal_file, coverage = calibration_for(
        args.controller, args.calibration, get_profile(args.profile)
    )
    for warning in coverage_warnings(cal_file, coverage):
        print(f"qrbp simulate: warning: {warning}", file=sys.stderr)
    return cal_file, ({"calibration": cal_file.calibration} if cal_file else {})


def _run_monte_carlo(args: argparse.Namespace) -> int:
    vehicles = sample_vehicles(args.monte_carlo, args.seed)
    _, options = _calibration(args)
    bar = None if args.json or not sys.stderr.isatty() else _Bar()

    def fly(unc: Uncertainty, seed: int) -> dict:
        result = run_simulation(
            profile=args.profile,
            controller=args.controller,
            seed=seed,
            stand=args.stand,
            controller_rate_hz=args.rate,
            physics_hz=args.physics_hz,
            mass_scale=unc.mass_scale,
            inertia_scale=unc.inertia_scale,
            aero_scale=unc.aero_scale,
            controller_options=options,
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
    if args.monte_carlo is not None:
        return _run_monte_carlo(args)
    out: Path | None = args.out
    if out is not None and out.suffix.lower() not in (".csv", ".mcap"):
        raise ConfigError(f"--out {out}: expected a .csv or .mcap file name")
    cal_file, options = _calibration(args)
    bar = _progress_bar(args.json)
    try:
        result = run_simulation(
            profile=args.profile,
            controller=args.controller,
            seed=args.seed,
            stand=args.stand,
            controller_rate_hz=args.rate,
            mass_scale=args.mass_scale,
            inertia_scale=args.inertia_scale,
            aero_scale=args.aero_scale,
            physics_hz=args.physics_hz,
            progress=bar.update if bar is not None else None,
            controller_options=options,
        )
    finally:
        if bar is not None:
            bar.close()
    if out is not None:
        if out.suffix.lower() == ".csv":
            write_csv(result, out)
        else:
            write_mcap(result, out, cal_file)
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


def write_mcap(result: SimResult, path: Path, calibration: Any = None) -> None:
    """Time history as an MCAP log with LOGS' channel layout (``flight.log.recorder``), with the
    calibration flown (``flight.calibration.CalibrationFile``: metadata and the file's bytes)."""
    try:
        from flight.log.recorder import Recorder
    except ModuleNotFoundError as err:
        raise ConfigError(f"--out {path}: MCAP needs flight.log.recorder ({err})") from err
    meta = {"summary": result.summary(), "config": {"vehicle": result.params.source}}
    attachments = {}
    src = Path(result.params.source)
    if src.is_file():
        attachments[src.name] = src.read_bytes()
    if calibration is not None:
        from flight.calibration import ATTACHMENT_NAME

        meta["calibration"] = calibration.log_metadata()
        attachments[ATTACHMENT_NAME] = calibration.data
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
