"""``qrbp gcs``: the browser ground station (simulated vehicle by default)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from typing import Any

from qrbp.commands import options

EPILOG = """\
examples:
  qrbp gcs                                  simulated vehicle, http://127.0.0.1:8080
  qrbp gcs --port 0                         any free port (the URL printed says which)
  qrbp gcs --stand gimbal-long              simulated vehicle on the longitudinal gimbal
  qrbp gcs --connect udpin:0.0.0.0:14540    a real vehicle or PX4 SITL (hardware)
  qrbp gcs --host 0.0.0.0 --token S3CRET-42  reachable on the LAN; browsers enter the token (LAN)

(hardware): needs a real vehicle or PX4 SITL; (LAN): serves beyond this computer.
In the page: take control, load a trajectory (upload a CSV / .plan / lab JSON or add the hover or
forward profile), 'Use for flight', then Control: Arm (confirm), Start; Hold, Land, Stop as needed.
EMERGENCY STOP is always at the top. Other browsers watch until the holder releases control.
"""


def register(parser: argparse.ArgumentParser) -> None:
    from flight.outputs import logs_dir
    from groundstation.services.access import DEFAULT_PORT

    parser.formatter_class = options.HelpFormatter
    parser.epilog = EPILOG
    server = parser.add_argument_group("web server")
    server.add_argument(
        "--host",
        type=options.Text(),
        default="127.0.0.1",
        help="bind address (others need --token)",
    )
    server.add_argument(
        "--port",
        type=options.Port(),
        default=None,
        help=f"HTTP port, 1..65535, refused when busy; 0: any free port; default {DEFAULT_PORT}, "
        f"or the next free one when {DEFAULT_PORT} is busy (the URL printed says which)",
    )
    server.add_argument(
        "--token",
        type=options.Text(),
        default=None,
        help="access token every browser must enter (required off loopback)",
    )
    server.add_argument(
        "--exit-after",
        type=options.positive("s"),
        default=None,
        metavar="S",
        help="stop after S seconds (smoke tests)",
    )
    options.connection(
        parser,
        default=None,
        help="vehicle URL (default: the embedded simulated vehicle); as qrbp fly",
    )
    parser.add_argument(
        "--no-vehicle", action="store_true", help="start without a vehicle (connect from the page)"
    )
    options.stand(
        parser,
        choices=None,
        help="the stand the vehicle is on, as qrbp sim --stand (the embedded simulated "
        "vehicle's, or a vehicle's given by --connect); anything but free allows the actuator test",
    )
    options.sim_speed(parser)
    parser.add_argument(
        "--record-dir",
        type=options.OutputDir(),
        default=logs_dir(),
        help="where flight logs go (every armed flight is logged, by time; as qrbp fly)",
    )
    parser.add_argument("--no-record", action="store_true", help="start with recording off")
    options.controller(
        parser,
        default="mrac",
        help="initial controller, mrac or baseline (changeable in the page)",
        gain_set="",
        gain_set_help="initial gain set: a name (default hover) or a .toml gain-set file",
    )
    options.calibration(parser)
    options.rate(parser)
    options.realtime_priority(
        parser,
        help="fly with the process's threads under SCHED_FIFO (controller loop at N, 1..99; needs "
        "CAP_SYS_NICE, e.g. root): a busy laptop then cannot delay controller ticks; refused "
        "priority is reported and the flight runs at normal priority",
    )
    options.output(parser, json_help="print one JSON object {url, port, host, vehicle} when ready")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from groundstation.services.access import check_bind, check_port

    check_bind(args.host, args.token)  # before the heavy imports: a refusal is instant
    port = check_port(args.host, args.port)
    config = station_config(args)  # the controller choice checked before anything starts
    if not args.no_record:
        from flight.outputs import check_folder

        check_folder(args.record_dir, option="--record-dir", what="flight logs", resume=True)
    from flight.errors import LinkError
    from groundstation.panels.app import GcsServer
    from groundstation.services.station import Station

    station = Station(config)
    station.notices.subscribe(_print_priority_refusal)
    server = None
    try:
        if not args.no_vehicle:
            what = (
                args.connect or "the simulated vehicle (the first run compiles the model: ~1 min)"
            )
            print(f"qrbp gcs: connecting to {what} ...", file=sys.stderr, flush=True)
            try:
                station.open_vehicle()
            except LinkError as err:
                # a ground station is often up before the vehicle: serve the page anyway
                print(
                    f"qrbp gcs: {err}; starting without a vehicle (connect from the page: "
                    "Vehicle > Connection)",
                    file=sys.stderr,
                    flush=True,
                )
                station.notices.warning("Not connected", str(err))
        server = GcsServer(station, host=args.host, port=port, token=args.token)
        info = {
            "url": server.url,
            "port": server.port,
            "host": args.host,
            "vehicle": station.connection.label,
        }
        if args.json:
            print(json.dumps(info), flush=True)
        else:
            print(
                f"qrbp gcs: open {server.url}  (vehicle: {info['vehicle']}; Ctrl-C to quit)",
                flush=True,
            )
        deadline = None if args.exit_after is None else time.monotonic() + args.exit_after
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
    finally:
        # every way out: stop a flight (zero outputs, disarm), close the log and the link
        station.close()
        if server is not None:
            server.close()
        print(
            "qrbp gcs: stopped (any flight was stopped and the vehicle disarmed)", file=sys.stderr
        )
    return 0


def _print_priority_refusal(notice: Any) -> None:
    """A refused real-time priority is said on the console too, not only in the page."""
    from groundstation.services.controller_host import PRIORITY_NOTICE

    if notice.title == PRIORITY_NOTICE:
        print(f"qrbp gcs: warning: {notice.body}", file=sys.stderr, flush=True)


def station_config(args: argparse.Namespace) -> Any:
    """The :class:`StationConfig` of these options (raises ConfigError for a bad choice)."""
    from groundstation.services.station import StationConfig

    return StationConfig(
        connect_url=args.connect,
        backend=args.backend,
        stand=args.stand,
        sim_speed=args.sim_speed,
        record_dir=args.record_dir,
        record=not args.no_record,
        rate_hz=args.rate_hz,
        realtime_priority=args.realtime_priority,
        controller=args.controller,
        gain_set=_check_controller(args.controller, args.gain_set, args.rate_hz),
        calibration=args.calibration,
    )


def _check_controller(controller: str, gain_set: str, rate_hz: float) -> str:
    """The initial gain set, once the choice is one the page flies (refused before anything
    starts, as the flight itself would refuse it at arming)."""
    from flight.errors import ConfigError
    from flight.runner.selection import check_selection
    from groundstation.services.controller_host import controller_options

    names = tuple(controller_options())
    if controller not in names:
        raise ConfigError(f"--controller {controller!r}: expected one of {', '.join(names)}")
    selection = check_selection(controller, gain_set, rate_hz)
    if controller == "baseline" and not gain_set:
        return "default"
    return selection.gain_set_label or "default"
