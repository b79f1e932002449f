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
from pathlib import Path
from typing import Any

from flight.errors import ConfigError, LinkError, SafetyError
from flight.link.dds.url import with_dds_options
from flight.runner.runner import ControllerRunner, RunResult
from flight.runner.states import RunnerState, Termination
from flight.runner.summary import summarize
from flight.types import Trajectory
from qrbp.commands import options

EPILOG = """\
examples:
  qrbp fly --arm                          hover profile on an in-process simulated vehicle
  qrbp fly --arm --lockstep --json        the same, as fast as the simulator answers; JSON summary
  qrbp fly --arm --profile forward --out forward.mcap
  qrbp fly --arm --trajectory tests/data/acsl_trajectories/takeoff_1meter.json --rate-hz 200
  qrbp sim &  qrbp fly --connect udpin:0.0.0.0:14540 --arm     a separate simulated vehicle
  qrbp fly --connect /dev/ttyACM0:921600          checks only; add --arm to fly (hardware)
  qrbp fly --arm --connect udpin:0.0.0.0:14540 --realtime-priority 50   SCHED_FIFO (hardware)
  qrbp sim --dds-domain 7 --lockstep &  qrbp fly --connect dds:7 --lockstep --arm   PX4 v1.15 over uXRCE-DDS
  qrbp fly --connect dds:0?ns=/px4_1 --setpoints motors --arm  direct motors (hardware)

Examples marked (hardware) need a real vehicle. Without --arm the command connects, runs the pre-flight checks and stops: arming is always an
explicit decision. Exit codes: 0 landed and disarmed; 1 the flight was aborted (outputs zeroed,
disarmed; the reason is printed); 2 bad input or refused (nothing flown); 130 Ctrl-C.
"""


def register(parser: argparse.ArgumentParser) -> None:
    from flight.trajectory.profiles import profile_names

    parser.formatter_class = options.HelpFormatter
    parser.epilog = EPILOG
    options.connection(parser)
    options.dds_link(parser)
    parser.add_argument(
        "--connect-timeout",
        type=options.positive("s", hi=3600.0),
        default=10.0,
        metavar="S",
        help="link timeout, s",
    )
    src = parser.add_argument_group("trajectory").add_mutually_exclusive_group()
    src.add_argument(
        "--profile",
        type=options.Name(profile_names),
        default=None,
        metavar="NAME",
        help=f"built-in profile (default: hover; one of {', '.join(profile_names())})",
    )
    src.add_argument(
        "--trajectory",
        type=options.InputFile(options.read_trajectory, text=True),
        default=None,
        metavar="FILE",
        help="CSV/.plan/JSON trajectory",
    )
    options.controller(
        parser,
        default=None,
        help="controller name, as qrbp simulate (default: qrbp simulate's default)",
        gain_set="",
        gain_set_help="gain set: a name (default hover) or a .toml gain-set file; flown and "
        "recorded in the log (name, or file path and SHA-256)",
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
    out = options.output(parser, out_help="flight log (default: an armed flight is logged to "
                         "logs/TIME-PROFILE.mcap)", metavar="FILE.mcap",
                         json_help="print one JSON summary on stdout",
                         out_type=options.OutputFile((".mcap",)))  # fmt: skip
    out.add_argument("--no-log", action="store_true", help="keep no log of the flight")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from flight.runner.session import FlightRequest, prepare_flight

    trajectory, traj_source, traj_files = _trajectory(args)
    log_path = flight_log_path(args)
    url = with_dds_options(
        _url(args.connect, args.lockstep, args.rate_hz),
        setpoints=args.setpoints,
        px4_version=args.px4_version,
        interface=args.dds_interface,
    )
    flight = prepare_flight(  # refusals (calibration, flight area) before anything connects
        FlightRequest(
            trajectory=trajectory,
            trajectory_source=traj_source,
            trajectory_files=traj_files,
            vehicle_url=url,
            backend=args.backend,
            controller=args.controller,
            gain_set=args.gain_set,
            calibration=args.calibration,
            rate_hz=args.rate_hz,
            lockstep=bool(args.lockstep),
            realtime_priority=args.realtime_priority,
        )
    )
    for warning in flight.warnings:
        print(f"qrbp fly: warning: {warning}", file=sys.stderr)
    vehicle = _open_vehicle(url, args.backend, args.connect_timeout, args.rate_hz)
    try:
        recorder = writing = None
        if log_path is not None:
            # an existing log (--overwrite) is replaced only once a flight has been recorded
            writing = log_path.with_name(f".{log_path.name}.new") if log_path.exists() else log_path
            log_path.parent.mkdir(parents=True, exist_ok=True)
            recorder = flight.open_recorder(writing)
        runner: ControllerRunner | None = None
        try:
            runner = flight.runner(vehicle, recorder)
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
            if recorder is not None and writing is not None:
                recorder.close()
                if runner is None or runner.state in (RunnerState.IDLE, RunnerState.CHECKED):
                    writing.unlink(missing_ok=True)  # nothing was flown: leave no empty log
                    log_path = None
                elif writing != log_path:
                    writing.replace(log_path)  # type: ignore[arg-type]
    finally:
        vehicle.close()
    summary = result_summary(result, str(traj_source.get("profile") or traj_source.get("file")))
    if args.json:
        print(json.dumps(json_safe(summary), allow_nan=False))
    else:
        _print_human(summary, None)
    if log_path is not None:
        options.wrote(args, "flight log", log_path)
    if result.termination is Termination.INTERRUPTED:
        return 130
    return 0 if summary["status"] == "completed" else 1


def flight_log_path(args: argparse.Namespace) -> Path | None:
    """The flight log: ``--out`` (checked: .mcap, not existing unless ``--overwrite``), else an
    armed flight's ``logs/TIME-PROFILE.mcap`` (none with ``--no-log`` or without ``--arm``)."""
    from flight.outputs import check_file, check_folder, logs_dir, time_named

    if args.out is not None:
        if args.no_log:
            raise ConfigError("--no-log and --out: give one of them")
        return check_file(args.out, option="--out", what="flight log", suffixes=(".mcap",),
                          overwrite=args.overwrite)  # fmt: skip
    if args.no_log or not args.arm:
        return None
    label = args.trajectory.stem if args.trajectory is not None else (args.profile or "hover")
    check_folder(logs_dir(), option="logs folder", what="flight logs", resume=True)
    return time_named(logs_dir(), label)  # the folder is made when the log is opened


def _is_ctrl_c(err: BaseException) -> bool:
    return isinstance(err, KeyboardInterrupt)


def result_summary(result: RunResult, profile: str = "") -> dict[str, Any]:
    """The ``qrbp simulate`` keys plus the runner's own (termination, lateness, safety); a landed
    flight that did not do what it was for (:func:`flight.runner.summary.flight_outcome`) is
    ``failed`` with ``outcome`` saying why."""
    from flight.runner.summary import flight_outcome

    status = "completed" if result.success else result.termination.name.lower()
    failed = None
    if result.success:
        failed = flight_outcome(
            result.ticks, result.origin_ned_m, profile, not result.ticks_dropped
        )
        status = "failed" if failed else status
    summary = summarize(result.ticks, status, result.wall_s, result.origin_ned_m)
    if failed:
        summary["outcome"] = failed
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
    if summary.get("outcome"):
        print(f"failed: {summary['outcome']}")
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
    told = runner.realtime_priority is None
    with tqdm(
        total=total, unit="s", desc="flying", file=sys.stderr, disable=quiet, leave=False
    ) as bar:
        try:
            while True:
                result = runner.wait(0.1)
                if not told and (runner.realtime_refused or result is not None):
                    told = True
                    if runner.realtime_refused:  # the flight goes on at normal priority
                        tqdm.write(
                            f"qrbp fly: warning: {runner.realtime_refused}; "
                            "flying at normal priority",
                            file=sys.stderr,
                        )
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
        return traj, {"file": path.name}, {path.name: data}
    from flight.trajectory.profiles import get_profile

    name = args.profile or "hover"
    return get_profile(name), {"profile": name, "params": {}}, {}


def _url(connect: str, lockstep: bool, rate_hz: float) -> str:
    from flight.link.urls import parse_url

    parsed = parse_url(connect)
    if lockstep and parsed.scheme == "sim":
        # The simulated vehicle's lockstep rule: each setpoint advances simulated time by dt; one per tick.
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
