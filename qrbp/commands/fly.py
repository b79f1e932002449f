"""``qrbp fly``: fly a controller along a trajectory over MAVLink (simulated vehicle by default).

The command connects, runs the pre-flight checks, and arms only with ``--arm``; then it streams
setpoints, switches to OFFBOARD, runs the controller at ``--rate-hz`` from telemetry, lands and
disarms. Ctrl-C, a lost link or a watchdog abort end in zero outputs and a disarmed vehicle.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

from flight.errors import ConfigError, LinkError, SafetyError
from flight.runner.runner import ControllerRunner, RunResult
from flight.runner.states import RunnerState, Termination
from flight.runner.summary import summarize
from flight.types import FlightController, Trajectory
from qrbp.commands import options

EPILOG = """\
examples:
  qrbp fly --arm                          hover profile on an in-process simulated vehicle
  qrbp fly --arm --lockstep --json        the same, as fast as the simulator answers; JSON summary
  qrbp fly --arm --profile forward --out forward.mcap
  qrbp fly --arm --trajectory tests/data/acsl_trajectories/takeoff_1meter.json --rate-hz 200
  qrbp sim &  qrbp fly --connect udpin:0.0.0.0:14540 --arm     a separate simulated vehicle
  qrbp fly --connect /dev/ttyACM0:921600                        checks only; add --arm to fly
  qrbp fly --arm --connect udpin:0.0.0.0:14540 --realtime-priority 50   SCHED_FIFO loop (root)

Without --arm the command connects, runs the pre-flight checks and stops: arming is always an
explicit decision. Exit codes: 0 landed and disarmed; 1 the flight was aborted (outputs zeroed,
disarmed; the reason is printed); 2 bad input or refused (nothing flown); 130 Ctrl-C.
"""


def register(parser: argparse.ArgumentParser) -> None:
    from flight.trajectory.profiles import profile_names

    parser.formatter_class = options.HelpFormatter
    parser.epilog = EPILOG
    options.connection(parser)
    parser.add_argument(
        "--connect-timeout", type=float, default=10.0, metavar="S", help="link timeout, s"
    )
    src = parser.add_argument_group("trajectory").add_mutually_exclusive_group()
    src.add_argument(
        "--profile",
        default=None,
        metavar="NAME",
        help=f"built-in profile (default: hover; one of {', '.join(profile_names())})",
    )
    src.add_argument(
        "--trajectory", type=Path, default=None, metavar="FILE", help="CSV/.plan/JSON trajectory"
    )
    options.controller(
        parser,
        default=None,
        help="controller name, as qrbp simulate (default: qrbp simulate's default)",
        gain_set="hover",
    )
    options.calibration(parser)
    options.rate(parser)
    options.arm(parser, help="arm and fly (explicit, required)")
    parser.add_argument(
        "--lockstep",
        action="store_true",
        help="pace the loop by the simulated vehicle's answers instead of the wall clock "
        "(sim: adds lockstep=1&dt=1/RATE; a separate 'qrbp sim --lockstep' must use the same dt)",
    )
    options.realtime_priority(
        parser,
        help="run this process's threads under SCHED_FIFO (loop at N, 1..99; needs CAP_SYS_NICE): "
        "keeps tick lateness low on a busy computer",
    )
    options.output(parser, out_help="flight log", metavar="FILE.mcap",
                   json_help="print one JSON summary on stdout")  # fmt: skip
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    trajectory, traj_source, attachments = _trajectory(args)
    controller = build_controller(args.controller, args.gain_set, args.rate_hz)
    url = _url(args.connect, args.lockstep, args.rate_hz)
    vehicle = _open_vehicle(url, args.backend, args.connect_timeout, args.rate_hz)
    try:
        config = _config(args, url, traj_source)
        recorder = _recorder(args.out, config, attachments)
        runner: ControllerRunner | None = None
        try:
            runner = ControllerRunner(
                vehicle,
                controller,
                trajectory,
                recorder,
                rate_hz=args.rate_hz,
                lockstep=args.lockstep,
                realtime_priority=args.realtime_priority,
            )
            runner.check()
            if not args.arm:
                raise SafetyError(
                    "pre-flight checks passed; refusing to arm without --arm "
                    "(run again with --arm to arm and fly)"
                )
            try:
                runner.arm()
                result = _fly_with_progress(runner, trajectory.duration_s, quiet=args.json)
            except BaseException as err:  # armed and leaving by an error: make it safe first
                runner.stop(f"qrbp fly: {type(err).__name__}", interrupted=_is_ctrl_c(err))
                raise
        finally:
            if recorder is not None:
                recorder.close()
                if runner is None or runner.state in (RunnerState.IDLE, RunnerState.CHECKED):
                    args.out.unlink(missing_ok=True)  # nothing was flown: leave no empty log
    finally:
        vehicle.close()
    summary = result_summary(result)
    if args.json:
        print(json.dumps(json_safe(summary), allow_nan=False))
    else:
        _print_human(summary, args.out)
    if result.termination is Termination.INTERRUPTED:
        return 130
    return 0 if result.success else 1


def _is_ctrl_c(err: BaseException) -> bool:
    return isinstance(err, KeyboardInterrupt)


def result_summary(result: RunResult) -> dict[str, Any]:
    """The ``qrbp simulate`` keys plus the runner's own (termination, lateness, safety)."""
    status = "completed" if result.success else result.termination.name.lower()
    summary = summarize(result.ticks, status, result.wall_s, result.origin_ned_m)
    summary.update(
        termination=result.termination.name,
        reason=result.reason,
        outputs_zeroed=result.outputs_zeroed,
        disarmed=result.disarmed,
        tick_lateness_us={  # over every tick of the run, not only the kept window
            "p50": result.timing.lateness_p50_us,
            "p99": result.timing.lateness_p99_us,
            "max": result.timing.lateness_max_us,
        },
        n_ticks=result.n_ticks,
    )
    if result.ticks_dropped:
        # tracking figures above are over the kept (newest) ticks; the flight log has them all
        summary["ticks_in_tracking_summary"] = len(result.ticks)
    if result.errors:
        summary["errors"] = list(result.errors)
    return summary


def json_safe(value: Any) -> Any:
    """NaN and inf become null (strict JSON; a run without flown ticks has no metrics)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    return value


def _print_human(summary: dict[str, Any], out: Path | None) -> None:
    rms = summary["rms_m"]
    tick = summary["tick_lateness_us"]
    print(f"{summary['termination']}: {summary['reason']}")
    print(
        f"flew {summary['sim_s']:.2f} s in {summary['wall_s']:.2f} s wall; rms error "
        f"x {rms['x']:.3f} y {rms['y']:.3f} z {rms['z']:.3f} m; "
        f"max |pitch| {summary['max_abs_pitch_deg']:.1f} deg"
    )
    print(
        f"tick lateness p50 {tick['p50']:.0f} us, p99 {tick['p99']:.0f} us; controller "
        f"p50 {summary['controller_tick_us']['p50']:.0f} us; outputs zeroed: "
        f"{summary['outputs_zeroed']}, disarmed: {summary['disarmed']}"
    )
    if out is not None:
        print(f"log: {out}")


def _fly_with_progress(runner: ControllerRunner, duration_s: float, quiet: bool) -> RunResult:
    """Run on a background thread; the main thread shows progress and turns Ctrl-C into stop."""
    from tqdm import tqdm

    runner.start()
    total = round(duration_s, 1)
    with tqdm(
        total=total, unit="s", desc="flying", file=sys.stderr, disable=quiet, leave=False
    ) as bar:
        try:
            while True:
                result = runner.wait(0.1)
                bar.n = min(total, round(runner.status().t_s, 1))
                bar.refresh()
                if result is not None:
                    return result
        except KeyboardInterrupt:
            runner.stop("interrupted (Ctrl-C)", interrupted=True)
            result = runner.wait(10.0)
            if result is None:
                raise SafetyError("runner did not stop within 10 s after Ctrl-C") from None
            return result


# ---------------------------------------------------------------------------- inputs
def _trajectory(args: argparse.Namespace) -> tuple[Trajectory, dict[str, Any], dict[str, bytes]]:
    if args.trajectory is not None:
        from flight.trajectory.files import load_trajectory

        path: Path = args.trajectory
        traj = load_trajectory(path)
        try:
            data = path.read_bytes()
        except OSError as err:
            raise ConfigError(f"{path}: cannot read trajectory: {err}") from err
        return traj, {"file": str(path)}, {path.name: data}
    from flight.trajectory.profiles import get_profile

    name = args.profile or "hover"
    return get_profile(name), {"profile": name}, {}


def build_controller(name: str | None, gain_set: str, rate_hz: float) -> FlightController:
    """The controller by name through MODEL's one resolver (baseline or CONTROL's)."""
    from flight.model.params import load_vehicle
    from flight.simulate import DEFAULT_CONTROLLER, resolve_controller

    name = name or DEFAULT_CONTROLLER
    options = {} if name == "baseline" else {"gain_set": gain_set}
    return resolve_controller(name, rate_hz, load_vehicle(), **options)


def _url(connect: str, lockstep: bool, rate_hz: float) -> str:
    from flight.link.urls import parse_url

    parsed = parse_url(connect)
    if lockstep and parsed.scheme == "sim":
        # LINK's lockstep rule: each setpoint advances simulated time by dt; one per tick.
        options = {"lockstep": "1", "dt": f"{1.0 / rate_hz:.6g}", **parsed.options}
        return str(dataclasses.replace(parsed, options=options))
    return connect


def _open_vehicle(url: str, backend: str, timeout_s: float, rate_hz: float) -> Any:
    from flight.connect import open_vehicle

    # telemetry (ODOMETRY) at least at the loop rate, so every tick sees a new sample
    vehicle = open_vehicle(url, backend=backend, telemetry_hz=max(100.0, rate_hz))
    try:
        vehicle.connect(timeout_s=timeout_s)
    except (LinkError, OSError) as err:
        vehicle.close()
        raise LinkError(f"{url}: cannot connect to the vehicle: {err}") from err
    except BaseException:
        vehicle.close()
        raise
    return vehicle


def _config(args: argparse.Namespace, url: str, traj_source: dict[str, Any]) -> dict[str, Any]:
    from flight.runner.runner import LandingConfig, StartConfig
    from flight.runner.watchdog import WatchdogConfig

    return {
        "command": "qrbp fly",
        "connect": url,
        "backend": args.backend,
        "trajectory": traj_source,
        "controller": args.controller,
        "gain_set": args.gain_set,
        "rate_hz": args.rate_hz,
        "lockstep": bool(args.lockstep),
        "realtime_priority": args.realtime_priority,
        "watchdog": dataclasses.asdict(WatchdogConfig()),
        "landing": dataclasses.asdict(LandingConfig()),
        "start": dataclasses.asdict(StartConfig()),
        "started_unix_s": time.time(),
    }


def _calibration() -> tuple[dict[str, Any], dict[str, bytes]]:
    """The calibration in use (CONTROL's default file, validated) as metadata and attachment."""
    from flight.control.thrust_maps import load_calibration

    calib = load_calibration()
    path = Path(calib.source_path)
    data = path.read_bytes()
    meta = {
        "source": str(path),
        "rig": calib.rig,
        "created_utc": calib.created_utc,
        "content": json.loads(data),
    }
    return meta, {"calibration.json": data}


def _recorder(out: Path | None, config: dict[str, Any], attachments: dict[str, bytes]) -> Any:
    if out is None:
        return None
    from flight.log.recorder import Recorder

    calib_meta, calib_files = _calibration()
    try:
        return Recorder(
            out,
            "flight",
            {"config": config, "calibration": calib_meta},
            {**attachments, **calib_files, "config.json": json.dumps(config).encode()},
        )
    except OSError as err:
        raise ConfigError(f"--out {out}: cannot write the flight log: {err}") from err
