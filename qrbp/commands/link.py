"""``qrbp link check URL``: is the vehicle's link there and complete (DDS: PX4's bridge topics)."""

from __future__ import annotations

import argparse
import json

from flight.errors import ConfigError
from qrbp.commands import options

EPILOG = """\
examples:
  qrbp link check dds:0                       topics seen on DDS domain 0, rates, types (hardware)
  qrbp link check 'dds:0?ns=/px4_1&px4=1.16'  a namespaced PX4 v1.16, versioned names (hardware)
  qrbp link check 'dds:0?iface=eth0' --json   on the companion computer's interface (hardware)

(hardware): needs PX4 and its uXRCE-DDS agent on the network.
Exit code 0 when everything qrbp needs is visible, 1 when something is missing (listed).
"""


def register(parser: argparse.ArgumentParser) -> None:
    parser.formatter_class = options.HelpFormatter
    parser.epilog = EPILOG
    sub = parser.add_subparsers(
        dest="link_command", metavar="ACTION", required=True, help="check: inspect a link"
    )
    check = sub.add_parser(
        "check",
        help="watch the link and report what is seen and missing",
        formatter_class=options.HelpFormatter,
        epilog=EPILOG,
    )
    check.add_argument(
        "url", type=options.URL, metavar="URL", help="dds:DOMAIN[?ns=..&px4=..&iface=..]"
    )
    check.add_argument(
        "--duration",
        type=options.Number(0.2, 600.0, unit="s"),
        default=3.0,
        metavar="S",
        help="watch S seconds",
    )
    check.add_argument("--json", action="store_true", help="print the report as JSON")
    check.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from flight.link.urls import parse_url

    parsed = parse_url(args.url)
    if parsed.scheme != "dds":
        raise ConfigError(f"link URL {args.url!r}: 'link check' inspects dds: links only")
    if not 0.2 <= args.duration <= 600:
        raise ConfigError(f"--duration {args.duration}: expected 0.2..600 s")
    from flight.link.dds.check import format_report, run_check
    from flight.link.dds.url import dds_options

    report = run_check(dds_options(parsed), args.duration)
    print(json.dumps(report.as_dict()) if args.json else format_report(report))
    return 0 if report.ok else 1
