"""``qrbp sim``: a simulated PX4-like MAVLink vehicle (optionally on a stand).

Thin CLI over :class:`flight.px4sim.vehicle.SimVehicleServer` around ``flight.sim.Simulator``.
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from flight.errors import ConfigError
from flight.sim import STANDS
from qrbp.commands import options

EPILOG = """\
examples:
  qrbp sim                                   # like PX4 SITL: sends to 127.0.0.1:14540 and :14550
  qrbp sim --connect udpin:127.0.0.1:14560   # wait for clients on one port instead
  qrbp sim --lockstep                        # time advances with each offboard setpoint (tests)
  qrbp sim --sim-speed 5 --seed 3            # five times real time
  qrbp sim --stand thrust --can socketcand:127.0.0.1:29536   # thrust stand + simulated load cells
  qrbp sim --signing-key $(openssl rand -hex 32)             # refuse unsigned commands
  qrbp sim --params vehicle1-params.json     # parameters saved per vehicle
  qrbp sim --dds-domain 0                    # also PX4 v1.15's uXRCE-DDS topics on DDS domain 0

Connect with: qrbp fly --connect udpin:0.0.0.0:14540, MAVSDK (udpin://0.0.0.0:14540),
QGroundControl or MAVProxy (udp 14550). Ctrl-C stops it (disarmed).

Lockstep rule: while disarmed or in OFFBOARD, each SET_ACTUATOR_CONTROL_TARGET (or attitude /
position setpoint) advances simulated time by --dt (default 0.01 s); in other armed modes time
runs at --sim-speed. Timestamps in all telemetry are simulated time.
"""


def register(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = options.HelpFormatter
    parser.epilog = EPILOG
    options.serve_links(
        parser,
        help="link to serve (repeatable): udpout:HOST:PORT, udpin:HOST:PORT, tcpin:HOST:PORT, "
        "tcp:HOST:PORT, serial device (default: udpout:127.0.0.1:14540 and "
        "udpout:127.0.0.1:14550, as PX4 SITL)",
    )
    options.stand(parser, choices=STANDS, help="stand the simulated vehicle is mounted on")
    clock = parser.add_argument_group("simulated time").add_mutually_exclusive_group()
    options.sim_speed(clock, retired_speed=True)
    clock.add_argument(
        "--lockstep", action="store_true", help="advance time with the setpoints received"
    )
    parser.add_argument(
        "--dt",
        type=options.positive("s", hi=1.0),
        default=0.01,
        metavar="S",
        help="lockstep period per setpoint, s",
    )
    parser.add_argument(
        "--step",
        type=options.Number(0.0005, 0.05, unit="s"),
        default=0.004,
        metavar="S",
        help="real-time physics step, also the finest telemetry period, s (0.0025 for 400 Hz)",
    )
    options.seed(parser, help="sensor-noise seed")
    parser.add_argument("--signing-key", type=options.Text(_signing_key), metavar="HEX",
                        help="MAVLink 2 signing key, 64 hex chars")  # fmt: skip
    parser.add_argument("--params", type=options.OutputFile((".json",), existing=_read_params),
                        metavar="FILE", help="JSON file the parameters persist in")  # fmt: skip
    parser.add_argument(
        "--can",
        type=options.Text(_cell_server),
        metavar="URL",
        help="with --stand thrust: also serve the simulated load cells there (bench)",
    )
    dds = parser.add_argument_group("DDS (PX4 v1.15+ uXRCE-DDS bridge topics, as PX4 + agent)")
    dds.add_argument("--dds-domain", type=options.count(0, 232), metavar="N",
                     help="serve the topics on domain N")  # fmt: skip
    dds.add_argument("--dds-ns", type=options.Text(empty=True), default="", metavar="NS",
                     help="topic namespace, e.g. /px4_1")  # fmt: skip
    dds.add_argument("--px4-version", choices=("1.15", "1.16"), default="1.15",
                     help="message definitions and topic names (1.16: _vN names)")  # fmt: skip
    dds.add_argument(
        "--dds-interface",
        type=options.Text(),
        metavar="IFACE",
        help="network interface (default loopback)",
    )
    parser.add_argument(
        "--duration",
        type=options.positive("s"),
        metavar="S",
        help="stop after S wall-clock seconds",
    )
    options.output(parser, json_help="print one JSON object describing the endpoint")
    parser.set_defaults(func=run)


def _signing_key(text: str) -> Any:
    from flight.link.link import parse_signing_key

    return parse_signing_key(text)


def _read_params(path: Any) -> Any:
    from flight.px4sim.params import ParamStore

    return ParamStore(path)


def _cell_server(url: str) -> None:
    """``--can socketcand:HOST:PORT[?rig=NAME]``: well formed, its rig loads, its port is free."""
    from bench.rig import load_rig
    from bench.sim_env import parse_cell_server_url

    host, port, rig = parse_cell_server_url(url)
    load_rig(rig)
    if port:
        options.port_is_free(port, host)


def _start_load_cells(server: Any, args: argparse.Namespace) -> Callable[[], None] | None:
    """``--stand thrust --can URL``: serve the simulated load cells of the server's simulator."""
    if args.can is None:
        return None
    if args.stand != "thrust":
        raise ConfigError(f"--can {args.can}: load cells exist only with --stand thrust")
    from bench.sim_env import start_cli_cells

    stop: Callable[[], None] = start_cli_cells(server, args.can, args.seed)
    return stop


def _build_server(args: argparse.Namespace) -> Any:
    from flight.link.link import parse_signing_key
    from flight.link.urls import parse_url
    from flight.px4sim.vehicle import DEFAULT_URLS, SimVehicleServer
    from flight.sim import make_simulator

    # validate everything before building the (slow to import) flight model
    if not (args.dt > 0):
        raise ConfigError(f"--dt {args.dt}: expected a positive period in seconds")
    if not (args.sim_speed > 0):
        raise ConfigError(f"--sim-speed {args.sim_speed}: expected a positive factor")
    if not (0.0005 <= args.step <= 0.05):
        raise ConfigError(f"--step {args.step}: expected 0.0005..0.05 s")
    if args.can is not None and args.stand != "thrust":
        raise ConfigError(f"--can {args.can}: load cells exist only with --stand thrust")
    for url in args.connect or ():
        parse_url(url)
    key = parse_signing_key(args.signing_key) if args.signing_key else None
    simulator = make_simulator(args.stand, args.seed)
    return SimVehicleServer(
        simulator,
        tuple(args.connect) if args.connect else DEFAULT_URLS,
        lockstep=args.lockstep,
        speed=args.sim_speed,
        seed=args.seed,
        signing_key=key,
        param_file=args.params,
        lockstep_dt_s=args.dt,
        step_s=args.step,
    )


def _describe(server: Any, args: argparse.Namespace) -> dict[str, Any]:
    return {
        "urls": [link.description for link in server.links],
        "ports": server.ports,
        "stand": server.stand,
        "lockstep": server.lockstep,
        "speed": server.speed,
        "lockstep_dt_s": server.lockstep_dt_s,
        "step_s": server.step_s,
        "seed": args.seed,
        "signed": args.signing_key is not None,
        "params": args.params,
        "can": args.can,
        "system_id": server.system_id,
        "dds_domain": args.dds_domain,
    }


def _start_dds(server: Any, args: argparse.Namespace) -> Any:
    if args.dds_domain is None:
        return None
    from flight.px4sim.dds_bridge import DdsBridge

    bridge = DdsBridge(
        server,
        args.dds_domain,
        px4_version=args.px4_version,
        namespace=args.dds_ns,
        interface=args.dds_interface,
    ).start()
    print(f"qrbp sim: serving {bridge.describe()}", file=sys.stderr, flush=True)
    return bridge


def run(args: argparse.Namespace) -> int:
    if args.dds_domain is not None and not 0 <= args.dds_domain <= 232:
        raise ConfigError(f"--dds-domain {args.dds_domain}: expected 0..232")
    server = _build_server(args)
    stop_cells: Callable[[], None] | None = None
    bridge: Any = None
    done = threading.Event()
    server.start()
    try:
        stop_cells = _start_load_cells(server, args)
        bridge = _start_dds(server, args)
        if args.json:
            print(json.dumps(_describe(server, args)), flush=True)
        print(f"qrbp sim: serving {server.describe()}", file=sys.stderr, flush=True)
        if args.can:
            print(f"qrbp sim: simulated load cells on {args.can}", file=sys.stderr, flush=True)
        print("qrbp sim: Ctrl-C to stop", file=sys.stderr, flush=True)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        while not done.wait(0.2):
            if deadline is not None and time.monotonic() >= deadline:
                break
    except KeyboardInterrupt:
        pass
    finally:
        if stop_cells is not None:
            stop_cells()
        if bridge is not None:
            bridge.stop()
        server.stop()
    print(
        f"qrbp sim: stopped at t = {server.simulator.t_s:.2f} s simulated "
        f"({server.steps} steps, disarmed)",
        file=sys.stderr,
    )
    return 0
