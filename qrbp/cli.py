"""``qrbp`` command dispatcher.

Each subcommand lives in its own module exposing ``register(parser)``: it adds its arguments and
sets ``parser.set_defaults(func=run)`` where ``run(args) -> int``. Modules are imported lazily,
only for the subcommand being run, so ``qrbp --help`` stays fast.

User errors (bad files, bad values) are raised as :class:`flight.errors.QrbpError`; they are
printed as one line ``qrbp: error: ...`` with exit code 2 and no traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

#: subcommand -> (module, one-line help). Order is the order of ``qrbp --help``.
COMMANDS: dict[str, tuple[str, str]] = {
    "gcs": ("qrbp.commands.gcs", "browser ground station (simulated vehicle by default)"),
    "simulate": ("qrbp.commands.simulate", "closed-loop numerical simulation, no network"),
    "sim": ("qrbp.commands.sim", "simulated PX4-like MAVLink vehicle (optionally on a stand)"),
    "fly": ("qrbp.commands.fly", "fly the controllers over MAVLink (the runner)"),
    "bench": ("qrbp.commands.bench", "thrust/torque stand procedures, fits and attitude fixtures"),
    "log": ("qrbp.commands.log", "review MCAP, PX4 ULog and laboratory logs"),
    "link": ("qrbp.commands.link", "check a vehicle link (DDS: which PX4 bridge topics are seen)"),
    "plan": ("qrbp.commands.plan", "guidance: maps, octree goals, A*/LPA*, regions, fMPC, explore"),
}


def build_parser(selected: str | None) -> argparse.ArgumentParser:
    """Build the parser; only the module of ``selected`` is imported."""
    from qrbp import __version__

    parser = argparse.ArgumentParser(
        prog="qrbp",
        description=(
            "Bring up the quad-rotor biplane tail-sitter: characterize the rotors on the stand, "
            "tune attitude on the fixtures, fly the thesis's adaptive controllers, review logs. "
            "Every command runs on a simulated vehicle when no hardware is connected."
        ),
        epilog="Run 'qrbp COMMAND --help' for the options of one command.",
    )
    parser.add_argument("--version", action="version", version=f"qrbp {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module_name, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == selected:
            module = importlib.import_module(module_name)
            module.register(p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from flight.errors import QrbpError

    argv = list(sys.argv[1:] if argv is None else argv)
    selected = next((a for a in argv if not a.startswith("-")), None)
    if selected not in COMMANDS:
        selected = None
    parser = build_parser(selected)
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 0 if not argv else 2
    try:
        return int(func(args) or 0)
    except QrbpError as err:
        print(f"qrbp: error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # Output piped into a reader that stopped (e.g. `| head`): stop quietly, as POSIX tools do.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print("qrbp: interrupted; outputs were driven to a safe state", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
