"""``qrbp`` command dispatcher.

Each subcommand lives in its own module exposing ``register(parser)``: it adds its arguments and
sets ``parser.set_defaults(func=run)`` where ``run(args) -> int``. Modules are imported lazily,
only for the subcommand being run, so ``qrbp --help`` stays fast.

User errors (bad files, bad values) are refused by the option checks while parsing
(``qrbp/commands/options.py``) or raised as :class:`flight.errors.QrbpError`; either way they are
printed as one line ``qrbp...: error: ...`` with exit code 2 and no traceback. Anything else is a
bug: the last-resort handler prints one line and the path of a crash report (traceback, command
line, versions) and exits 1, also when the error happened on a background thread, and the
process never waits on a thread left running (:func:`entry`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import os
import platform
import sys
import threading
import time
import traceback
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import NoReturn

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
    from qrbp.commands.options import Parser

    parser = Parser(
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
    try:
        parser = build_parser(selected)
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version, or a value refused (said in one line)
            return exc.code if isinstance(exc.code, int) else 2
        func = getattr(args, "func", None)
        if func is None:
            parser.print_help()
            return 0 if not argv else 2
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
    except Exception as err:  # the last resort: a bug, said in one line and kept in a report
        report_crash(type(err), err, err.__traceback__, argv)
        return 1


CRASH_DIR_ENV = "QRBP_CRASH_DIR"
"""Where crash reports go (default ``$XDG_STATE_HOME/qrbp/crashes``, else ``~/.local/state/...``)."""


def crash_dir() -> Path:
    if os.environ.get(CRASH_DIR_ENV):
        return Path(os.environ[CRASH_DIR_ENV])
    state = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(state) / "qrbp" / "crashes"


def report_crash(
    kind: type[BaseException],
    err: BaseException,
    tb: TracebackType | None,
    argv: Sequence[str],
    thread: str | None = None,
) -> Path | None:
    """Write a crash report (traceback, command line, versions) and say it in one line."""
    from qrbp import __version__

    where = f" in thread {thread}" if thread else ""
    text = "".join(
        [
            f"qrbp {__version__} crashed{where} at {time.strftime('%Y-%m-%dT%H:%M:%S%z')}\n",
            f"argv: {[sys.argv[0], *argv]!r}\ncwd: {os.getcwd()}\n",
            f"python {sys.version.split()[0]} on {platform.platform()}\n\n",
            *traceback.format_exception(kind, err, tb),
        ]
    )
    path: Path | None = None
    for folder in (crash_dir(), Path(os.environ.get("TMPDIR", "/tmp"))):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / f"qrbp-crash-{time.strftime('%Y%m%d-%H%M%S')}-{os.getpid()}.txt"
            path.write_text(text, encoding="utf-8")
            break
        except OSError:
            path = None
    summary = f"{kind.__name__}: {err}".splitlines()[0] if str(err) else kind.__name__
    kept = f"; report: {path}" if path else "; no report could be written"
    print(f"qrbp: internal error{where} ({summary[:200]}){kept}", file=sys.stderr, flush=True)
    return path


def _thread_excepthook(hook: threading.ExceptHookArgs) -> None:
    if hook.exc_type is SystemExit or hook.exc_value is None:
        return
    name = hook.thread.name if hook.thread is not None else "?"
    report_crash(hook.exc_type, hook.exc_value, hook.exc_traceback, sys.argv[1:], name)
    _crashed_threads.append(name)


_crashed_threads: list[str] = []

#: after ``main`` returns, how long threads still running may take before the process leaves
THREAD_GRACE_S = 5.0


def entry() -> NoReturn:
    """The ``qrbp`` program: :func:`main`, then leave even if a thread is still running (a
    thread left behind by an error must not hold the process forever)."""
    threading.excepthook = _thread_excepthook
    code = main()
    if _crashed_threads and code == 0:
        code = 1
    deadline = time.monotonic() + THREAD_GRACE_S
    left = []
    for t in threading.enumerate():
        if t is not threading.current_thread() and not t.daemon:
            t.join(max(0.0, deadline - time.monotonic()))
            if t.is_alive():
                left.append(t.name)
    if not left:
        sys.exit(code)
    print(f"qrbp: leaving with thread(s) still running: {', '.join(left)}", file=sys.stderr)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(OSError, ValueError):
            stream.flush()
    os._exit(code if code else 1)


if __name__ == "__main__":
    entry()
