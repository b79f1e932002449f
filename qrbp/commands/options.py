"""Option groups shared by the ``qrbp`` subcommands: one spelling per concept.

Every command that names a vehicle takes ``--connect URL`` (``sim:`` is the simulated vehicle),
every loop rate is ``--rate-hz``, a calibration file is ``--calibration FILE``, and so on. Each
group is a small function adding an argparse group to a parser, so the spelling, the type, the
destination and the help of a concept are written once.

Spellings retired in favour of these are still accepted for one release: they print one line
``qrbp: note: --rate is deprecated; use --rate-hz`` on stderr and have the canonical option's
effect (:func:`deprecated`). :data:`RETIRED` lists them; the CLI tests walk every parser against it.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

SIM_URL = "sim:"
"""The ``--connect`` value naming the simulated vehicle (in-process, or the stand's simulation)."""

BACKENDS = ("pymavlink", "mavsdk")
"""MAVLink clients a ``--connect`` URL can be opened with (``flight.connect.open_vehicle``)."""

RETIRED: dict[str, str] = {
    "--rate": "--rate-hz",
    "--url": "--connect",
    "--sim": "--connect sim:",
    "--speed": "--sim-speed",
    "--tick": "--rate-hz",
}
"""Retired spelling -> its replacement, as the deprecation note prints it. ``qrbp bench tare`` and
``calibrate`` name no vehicle: there ``--sim`` means ``--can sim:`` (the simulated load cells)."""


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Examples keep their layout; every option's help ends with its true default.

    The default is read from the parser, never typed into the help text, so it cannot drift.
    ``None`` and ``False`` (flags, "not given") are not shown; a help text that already says what
    the absence means ("default: the protocol's") keeps its words.
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if not shows_default(action) or "%(default)" in text:
            return text
        return f"{text} (default: %(default)s)"


def shows_default(action: argparse.Action) -> bool:
    """Whether the help of ``action`` states its default (a value a user would otherwise guess)."""
    default = action.default
    if not action.option_strings or action.help == argparse.SUPPRESS:
        return False
    if default is None or default is False or default is argparse.SUPPRESS:
        return False
    return not (isinstance(default, list | tuple) and not default)


class _Deprecated(argparse.Action):
    """A retired spelling: prints one note, then acts as the canonical option would."""

    def __init__(
        self,
        option_strings: Sequence[str],
        dest: str,
        *,
        canonical: argparse.Action,
        replacement: str,
        fixed: Any = None,
        convert: Any = None,
        **kwargs: Any,
    ) -> None:
        nargs = 0 if fixed is not None else None
        super().__init__(option_strings, dest, nargs=nargs, help=argparse.SUPPRESS, **kwargs)
        self.canonical = canonical
        self.replacement = replacement
        self.fixed = fixed
        self.convert = convert
        self._noted: list[argparse.Namespace] = []  # parses told (a repeated option: one note)

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: Any,
        option_string: str | None = None,
    ) -> None:
        if not any(told is namespace for told in self._noted):
            self._noted.append(namespace)
            print(
                f"qrbp: note: {option_string} is deprecated; use {self.replacement}",
                file=sys.stderr,
            )
        value = self.fixed if self.fixed is not None else values
        if self.convert is not None:
            try:
                value = self.convert(value)
            except (ValueError, argparse.ArgumentTypeError) as err:
                parser.error(f"argument {option_string}: {err}")
        elif self.canonical.type is not None and isinstance(value, str):
            value = _typed(self.canonical, value, parser)
        self.canonical(parser, namespace, value, self.canonical.option_strings[0])


def _typed(action: argparse.Action, text: str, parser: argparse.ArgumentParser) -> Any:
    assert callable(action.type)
    try:
        return action.type(text)
    except Refused as err:
        shown = (
            action.option_strings[0] if err.names_value else f"{action.option_strings[0]} {text}"
        )
        parser.error(f"{shown}: {err}")
    except (TypeError, ValueError, argparse.ArgumentTypeError) as err:
        parser.error(f"argument {action.option_strings[0]}: invalid value {text!r} ({err})")


def deprecated(
    parser: argparse.ArgumentParser | Any,
    old: str,
    canonical: argparse.Action,
    *,
    fixed: Any = None,
    convert: Any = None,
    replacement: str | None = None,
) -> argparse.Action:
    """Accept the retired spelling ``old`` for ``canonical`` (hidden from the help).

    ``fixed``: the value ``old`` stands for when it takes no argument (``--sim`` -> ``sim:``);
    ``convert``: turns the old argument into the canonical value (``--tick S`` -> ``1/S`` Hz).
    """
    metavar = None if fixed is not None else canonical.metavar
    typed: dict[str, Any] = {} if fixed is not None else {"type": str}
    return parser.add_argument(  # type: ignore[no-any-return]
        old,
        action=_Deprecated,
        dest=argparse.SUPPRESS,
        default=argparse.SUPPRESS,
        canonical=canonical,
        replacement=replacement or RETIRED[old],
        fixed=fixed,
        convert=convert,
        metavar=metavar,
        **typed,
    )


def is_deprecated(action: argparse.Action) -> bool:
    return isinstance(action, _Deprecated)


# ----- groups -------------------------------------------------------------------------------------


def connection(
    parser: argparse.ArgumentParser,
    *,
    default: str | None = SIM_URL,
    help: str | None = None,
    backend: bool = True,
    sim_flag: bool = False,
) -> None:
    """``--connect URL`` (``sim:`` = the simulated vehicle) and ``--backend``.

    ``sim_flag``: the command had a ``--sim`` switch; it stays as a deprecated ``--connect sim:``.
    """
    group = parser.add_argument_group("vehicle connection")
    connect = group.add_argument(
        "--connect",
        metavar="URL",
        type=URL,
        default=default,
        help=help
        or "vehicle link: sim: (the simulated vehicle), udpin:HOST:PORT, udpout:HOST:PORT, "
        "tcp:HOST:PORT, a serial device DEVICE:BAUD, or dds:DOMAIN (PX4 v1.15+ over its "
        "uXRCE-DDS bridge, e.g. dds:0?ns=/px4_1)",
    )
    if backend:
        group.add_argument(
            "--backend",
            choices=BACKENDS,
            default=BACKENDS[0],
            help="MAVLink client the --connect URL is opened with",
        )
    if sim_flag:
        deprecated(group, "--sim", connect, fixed=SIM_URL)


def dds_link(parser: argparse.ArgumentParser) -> None:
    """The options of a ``dds:`` link (added to its URL; refused on other links)."""
    group = parser.add_argument_group("DDS link (dds: URLs)")
    group.add_argument(
        "--setpoints",
        choices=("thrust-torque", "motors"),
        default=None,
        help="offboard path: thrust-torque (PX4's allocator mixes; default) or motors (qrbp's "
        "mixer, ActuatorMotors; set THR_MDL_FAC to 0)",
    )
    group.add_argument(
        "--px4-version", choices=("1.15", "1.16"), default=None, help="PX4 message definitions"
    )
    group.add_argument(
        "--dds-interface",
        type=Text(),
        default=None,
        metavar="IFACE",
        help="network interface (default lo)",
    )


def is_sim(url: str | None) -> bool:
    """Whether a ``--connect`` value is the bare ``sim:``: the simulated vehicle in this process,
    stepped directly (``qrbp bench`` and ``qrbp bench fixture``). ``sim:?key=value`` and every
    other URL go through the link layer over MAVLink, as with a real vehicle."""
    return url is not None and url.strip() == SIM_URL


def serve_links(parser: argparse.ArgumentParser, *, help: str) -> None:
    """``--connect URL`` repeatable: the links a simulated vehicle serves (``qrbp sim``)."""
    group = parser.add_argument_group("vehicle connection")
    connect = group.add_argument("--connect", action="append", type=URL, metavar="URL", help=help)
    deprecated(group, "--url", connect)


def controller(
    parser: argparse.ArgumentParser,
    *,
    default: str | None,
    help: str,
    choices: Sequence[str] | None = None,
    gain_set: str | None = None,
    gain_set_help: str = "gain set of the controller (flight.control's gain sets)",
    adaptation: bool = False,
) -> None:
    """``--controller NAME`` and, where the command has them, ``--gain-set`` and ``--no-adaptation``."""
    group = parser.add_argument_group("controller")
    typed: dict[str, Any] = {"choices": choices} if choices else {"type": Text()}
    group.add_argument("--controller", default=default, help=help, **typed)
    if gain_set is not None:
        group.add_argument(
            "--gain-set",
            default=gain_set,
            type=Text(empty=True),
            metavar="NAME",
            help=gain_set_help,
        )
    if adaptation:
        group.add_argument(
            "--no-adaptation",
            action="store_true",
            help="baseline controller only (the adaptive part off)",
        )


def calibration(parser: argparse.ArgumentParser) -> None:
    """``--calibration FILE``: the stand's calibration to fly (dest ``calibration``, a Path or None)."""
    group = parser.add_argument_group("calibration")
    group.add_argument(
        "--calibration",
        type=InputFile(_read_calibration, text=True),
        default=None,
        metavar="FILE",
        help="calibration JSON written by 'qrbp bench' (default: calib_data/default.json)",
    )


def rate(
    parser: argparse.ArgumentParser | Any,
    *,
    default: float | None = 100.0,
    help: str = "controller loop rate, Hz",
    tick_flag: bool = False,
) -> argparse.Action:
    """``--rate-hz HZ`` (was ``--rate``; ``tick_flag``: also the old ``--tick S``, a period)."""
    action = parser.add_argument(
        "--rate-hz", type=positive("Hz"), default=default, metavar="HZ", help=help
    )
    deprecated(parser, "--rate", action)
    if tick_flag:
        deprecated(parser, "--tick", action, convert=_period_to_hz)
    return action  # type: ignore[no-any-return]


def _period_to_hz(text: str) -> float:
    try:
        period_s = float(text)
    except ValueError:
        period_s = 0.0
    if not period_s > 0:
        raise argparse.ArgumentTypeError(f"--tick {text!r}: expected a positive period in seconds")
    return 1.0 / period_s


def seed(parser: argparse.ArgumentParser | Any, *, help: str = "simulation seed") -> None:
    parser.add_argument("--seed", type=SEED, default=0, metavar="N", help=help)


def output(
    parser: argparse.ArgumentParser,
    *,
    out_help: str | None = None,
    metavar: str = "PATH",
    required: bool = False,
    json_help: str = "print exactly one JSON object on stdout",
    overwrite: bool | None = None,
    out_type: Check | None = None,
) -> Any:
    """``--out PATH`` (when ``out_help`` is given), ``--overwrite`` (by default with ``--out``)
    and ``--json``; returns the group (a command adds its other outputs to it). ``out_type``:
    what ``--out`` names (default: a folder for ``metavar="DIR"``, else a file of any name)."""
    group = parser.add_argument_group("output")
    if out_help is not None:
        if out_type is None:
            out_type = OutputDir() if metavar == "DIR" else OutputFile()
        group.add_argument(
            "--out", type=out_type, default=None, metavar=metavar, required=required, help=out_help
        )
    if overwrite if overwrite is not None else out_help is not None:
        overwrite_option(group)
    if json_help:
        group.add_argument("--json", action="store_true", help=json_help)
    return group


def overwrite_option(parser: argparse.ArgumentParser | Any) -> None:
    """``--overwrite``: replace an existing output (log, run folder, report, plot, calibration
    file); without it an existing one is refused before anything runs (:mod:`flight.outputs`)."""
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace existing outputs (without it an existing file or run folder is refused "
        "before anything runs)",
    )


def wrote(args: argparse.Namespace, what: str, path: Path | str) -> None:
    """One line ``wrote WHAT: PATH``: on stdout, or on stderr when ``--json`` has stdout."""
    stream = sys.stderr if getattr(args, "json", False) else sys.stdout
    print(f"wrote {what}: {path}", file=stream)


def stand(
    parser: argparse.ArgumentParser | Any,
    *,
    choices: Sequence[str] | None,
    default: str | None = "free",
    help: str = "the simulated vehicle's stand",
) -> None:
    typed: dict[str, Any] = {"choices": choices} if choices else {"type": Name(_stand_names)}
    parser.add_argument("--stand", default=default, help=help, **typed)


def sim_speed(parser: argparse.ArgumentParser | Any, *, retired_speed: bool = False) -> Any:
    """``--sim-speed X``: simulated time per real second (``qrbp sim`` spelt it ``--speed``)."""
    action = parser.add_argument(
        "--sim-speed",
        type=positive("x real time", hi=1000.0),
        default=1.0,
        metavar="X",
        help="simulated vehicle's speed, times real time",
    )
    if retired_speed:
        deprecated(parser, "--speed", action)
    return action


def arm(parser: argparse.ArgumentParser, *, help: str) -> None:
    parser.add_argument("--arm", action="store_true", help=help)


def realtime_priority(parser: argparse.ArgumentParser, *, help: str) -> None:
    parser.add_argument(
        "--realtime-priority", type=FIFO_PRIORITY, default=None, metavar="N", help=help
    )


def vehicle_file(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--vehicle",
        type=InputFile(_read_vehicle, text=True),
        default=None,
        metavar="TOML",
        help="vehicle TOML for the rotor geometry (default: the thesis vehicle)",
    )


# ----- typed values -------------------------------------------------------------------------------
# Every option's ``type=`` is one of these checks (or the option has ``choices``, or takes no
# value): the value is refused while parsing, before anything runs, with one line
# ``qrbp CMD: error: --option VALUE: what was expected``. ``tests/cli/test_bad_values.py`` walks
# every parser and feeds each check the bad values of its kind.


class Refused(argparse.ArgumentTypeError):
    """A value refused by a check. ``names_value``: the message already names the value (a
    file's loader names the file), so the option is printed without it."""

    def __init__(self, message: str, *, names_value: bool = False) -> None:
        super().__init__(message)
        self.names_value = names_value


class Check:
    """An argparse ``type=``: ``check(text)`` returns the value or raises :class:`Refused`.

    ``kind`` says which bad values apply (``tests/cli/test_bad_values.py``): ``number``,
    ``integer``, ``port``, ``numbers``, ``file``, ``output-file``, ``output-dir``, ``text``.
    """

    kind = "text"

    def __call__(self, text: str) -> Any:
        raise NotImplementedError

    def __repr__(self) -> str:  # argparse names the type in some messages
        return type(self).__name__.lower()


def _bound(value: float, integer: bool) -> str:
    if math.isinf(value):
        return "inf" if value > 0 else "-inf"
    return str(int(value)) if integer else f"{value:g}"


class Number(Check):
    """A finite number in a range: ``[lo, hi]``, or open ends with ``lo_open`` / ``hi_open``."""

    def __init__(
        self,
        lo: float = -math.inf,
        hi: float = math.inf,
        *,
        integer: bool = False,
        lo_open: bool = False,
        hi_open: bool = False,
        unit: str = "",
    ) -> None:
        self.lo, self.hi, self.integer = lo, hi, integer
        self.lo_open, self.hi_open, self.unit = lo_open, hi_open, unit
        self.kind = "integer" if integer else "number"

    def expected(self) -> str:
        what = "an integer" if self.integer else "a finite number"
        lo, hi = _bound(self.lo, self.integer), _bound(self.hi, self.integer)
        unit = f" {self.unit}" if self.unit else ""
        if math.isinf(self.lo) and math.isinf(self.hi):
            return what
        if math.isinf(self.hi):
            return f"{what} {'>' if self.lo_open else '>='} {lo}{unit}"
        if math.isinf(self.lo):
            return f"{what} {'<' if self.hi_open else '<='} {hi}{unit}"
        if self.integer:
            return f"an integer {lo}..{hi}{unit}"
        left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        return f"{what} in {left}{lo}, {hi}{right}{unit}"

    def parse(self, text: str) -> float:
        try:
            value = int(text.strip()) if self.integer else float(text)
        except (ValueError, OverflowError):
            raise Refused(f"expected {self.expected()}") from None
        if not math.isfinite(value):
            raise Refused(f"expected {self.expected()}")
        below = value <= self.lo if self.lo_open else value < self.lo
        above = value >= self.hi if self.hi_open else value > self.hi
        if below or above:
            raise Refused(f"expected {self.expected()}")
        return value

    def __call__(self, text: str) -> float:
        return self.parse(text)


def positive(unit: str = "", hi: float = math.inf) -> Number:
    """A finite number > 0 (a time, a rate, a scale)."""
    return Number(0.0, hi, lo_open=True, unit=unit)


def count(lo: int = 1, hi: int = 1_000_000) -> Number:
    """An integer in ``lo..hi``."""
    return Number(lo, hi, integer=True)


SEED = Number(0, 2**32 - 1, integer=True)
"""A random seed: numpy's ``SeedSequence`` takes 0..2**32-1."""
FIFO_PRIORITY = Number(1, 99, integer=True)
"""A SCHED_FIFO priority (``--realtime-priority``)."""


class Numbers(Check):
    """A comma-separated list of finite numbers, each checked by ``each``; ``n``: exactly n of
    them. Returns the text unchanged (the command splits it) unless ``parsed``."""

    kind = "numbers"

    def __init__(self, each: Number, *, n: int | None = None, parsed: bool = False) -> None:
        self.each, self.n, self.parsed = each, n, parsed

    def __call__(self, text: str) -> Any:
        parts = [p.strip() for p in text.split(",")]
        if parts == [""] or (self.n is not None and len(parts) != self.n) or "" in parts:
            many = f"{self.n} " if self.n is not None else ""
            raise Refused(f"expected {many}comma-separated numbers, each {self.each.expected()}")
        values = []
        for part in parts:
            try:
                values.append(self.each.parse(part))
            except Refused:
                raise Refused(f"{part!r} in the list: expected {self.each.expected()}") from None
        return tuple(values) if self.parsed else text


class Port(Check):
    """A TCP/UDP port 1..65535 (``zero``: 0 = any free port), free on 127.0.0.1 when ``free``."""

    kind = "port"

    def __init__(self, *, zero: bool = True, free: bool = True) -> None:
        self.zero, self.free = zero, free

    def __call__(self, text: str) -> int:
        lo = 0 if self.zero else 1
        try:
            port = int(text.strip())
        except ValueError:
            port = -1
        if not lo <= port <= 65535:
            raise Refused("expected 1..65535" + (" (or 0: any free port)" if self.zero else ""))
        if port and self.free:
            port_is_free(port)
        return port


def port_is_free(port: int, host: str = "127.0.0.1") -> None:
    """Refuse a port something already listens on (SO_REUSEADDR: a closed run's TIME_WAIT is
    not "in use")."""
    import socket

    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as err:
            raise Refused(
                f"cannot serve on {host}:{port} ({err.strerror}); expected a free port"
            ) from None


class Text(Check):
    """Free text: not empty, no control characters. ``check``: a function raising a
    :class:`flight.errors.QrbpError` for a malformed value (a URL, a grid); the text is kept."""

    def __init__(self, check: Any = None, *, empty: bool = False, kind: str = "text") -> None:
        self.check, self.empty, self.kind = check, empty, kind

    def __call__(self, text: str) -> str:
        if not text.strip() and not self.empty:
            raise Refused("expected a non-empty value")
        if any(ord(c) < 32 for c in text):
            raise Refused("expected printable text")
        if self.check is not None and text.strip():
            _run_loader(self.check, text)
        return text


class Name(Check):
    """One of a list of names, read when the option is given (``names()``: the list), or, when
    ``path_suffix`` is given, a path ending in it (checked by ``file``)."""

    def __init__(self, names: Any, *, path_suffix: str | None = None, file: Check | None = None):
        self.names, self.path_suffix, self.file = names, path_suffix, file

    def __call__(self, text: str) -> Any:
        if self.path_suffix is not None and (
            text.endswith(self.path_suffix) or "/" in text or Path(text).exists()
        ):
            return str(self.file(text)) if self.file is not None else text  # names are text
        names = list(self.names())
        if text not in names:
            also = f", or a {self.path_suffix} file" if self.path_suffix else ""
            raise Refused(f"expected one of {', '.join(names)}{also}")
        return text


def _run_loader(loader: Any, value: Any) -> Any:
    """``loader(value)``; a user error it raises (naming the file and field) is the refusal."""
    from flight.errors import QrbpError

    try:
        return loader(value)
    except QrbpError as err:
        raise Refused(str(err), names_value=True) from None
    except UnicodeDecodeError as err:
        raise Refused(f"not UTF-8 text (byte {err.start})") from None
    except OSError as err:
        raise Refused(f"cannot read ({err.strerror})") from None


class InputFile(Check):
    """An existing, readable file (``folder``: or a folder), UTF-8 text when ``text``, whose
    content ``loader(path)`` accepts (the one reader of that kind of file, which raises a
    one-line error naming the file and field). Returns a Path."""

    kind = "file"

    def __init__(
        self,
        loader: Any = None,
        *,
        text: bool = False,
        folder: bool = False,
        suffixes: Sequence[str] = (),
    ) -> None:
        self.loader, self.text, self.folder, self.suffixes = loader, text, folder, tuple(suffixes)

    def __call__(self, text: str) -> Path:
        if not text.strip():
            raise Refused("expected a file name")
        path = Path(text)
        if self.suffixes and path.suffix.lower() not in self.suffixes:
            raise Refused(f"expected a {' or '.join(self.suffixes)} file")
        if not path.exists():
            raise Refused("no such file")
        if path.is_dir():
            if not self.folder:
                raise Refused("is a folder; expected a file")
        elif not path.is_file():
            raise Refused("not a regular file")
        else:
            try:
                with path.open("rb") as fh:
                    head = fh.read()
            except OSError as err:
                raise Refused(f"cannot read ({err.strerror})") from None
            if self.text:
                try:
                    head.decode("utf-8")
                except UnicodeDecodeError as err:
                    raise Refused(f"not a UTF-8 text file (byte {err.start})") from None
        if self.loader is not None:
            _run_loader(self.loader, path)
        return path


def _writable_folder(folder: Path) -> None:
    if not folder.is_dir():
        raise Refused(f"{folder} is not a folder" if folder.exists() else f"no folder {folder}")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise Refused(f"folder {folder} is not writable")


class OutputFile(Check):
    """A file to write: its folder exists and is writable, it is not a folder or a device, and
    its name ends in one of ``suffixes`` (the format written). ``existing``: the reader of a file
    that is read first when it exists (a parameter file that persists). Returns a Path."""

    kind = "output-file"

    def __init__(self, suffixes: Sequence[str] = (), *, existing: Any = None) -> None:
        self.suffixes, self.existing = tuple(suffixes), existing

    def __call__(self, text: str) -> Path:
        if not text.strip():
            raise Refused("expected a file name")
        path = Path(text)
        if self.suffixes and path.suffix.lower() not in self.suffixes:
            raise Refused(f"expected a {' or '.join(self.suffixes)} file name")
        if path.is_dir():
            raise Refused("is a folder; expected a file name")
        if path.exists() and not path.is_file():
            raise Refused("not a regular file; expected a file name")
        _writable_folder(path.parent)
        if self.existing is not None and path.exists():
            InputFile(self.existing, text=True)(text)
        return path


class OutputDir(Check):
    """A folder to write into: an existing writable folder, or a new one whose nearest existing
    parent is a writable folder. Returns a Path."""

    kind = "output-dir"

    def __call__(self, text: str) -> Path:
        if not text.strip():
            raise Refused("expected a folder name")
        path = Path(text)
        if path.exists():
            if not path.is_dir():
                raise Refused("exists and is not a folder; expected a folder")
            _writable_folder(path)
            return path
        parent = path.absolute().parent
        while not parent.exists():
            parent = parent.parent
        _writable_folder(parent)
        return path


class Parser(argparse.ArgumentParser):
    """The ``qrbp`` parsers: a refused value is one line naming the option, the value and what
    was expected (no usage block), exit 2."""

    def _get_value(self, action: argparse.Action, arg_string: str) -> Any:
        if not isinstance(action.type, Check):
            return super()._get_value(action, arg_string)
        try:
            return action.type(arg_string)
        except Refused as err:
            name = action.option_strings[0] if action.option_strings else str(action.metavar
                                                                                or action.dest)  # fmt: skip
            value = arg_string if arg_string.strip() and " " not in arg_string else repr(arg_string)
            shown = name if err.names_value else f"{name} {value}"
            if str(err).startswith(f"{name} ") or (err.names_value and not action.option_strings):
                # the check named the option and value itself, or the file a positional names
                raise argparse.ArgumentError(None, str(err)) from None
            raise argparse.ArgumentError(None, f"{shown}: {err}") from None

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


URL = Text(lambda text: _parse_url(text))
"""A vehicle link URL (``flight.link.urls.parse_url`` says what is malformed)."""


def _parse_url(text: str) -> Any:
    from flight.link.urls import parse_url

    return parse_url(text)


def _read_calibration(path: Path) -> Any:
    from flight.control.calibration_file import read_calibration_file

    return read_calibration_file(path)


def _read_vehicle(path: Path) -> Any:
    from flight.model.params import load_vehicle

    return load_vehicle(path)


def _stand_names() -> Sequence[str]:
    from flight.sim.stands import STANDS

    return tuple(STANDS)


def read_trajectory(path: Path) -> Any:
    from flight.trajectory.files import load_trajectory

    return load_trajectory(path)


def study(
    parser: argparse.ArgumentParser,
    *,
    journal: bool = True,
    resume_help: str = "continue the interrupted study from its journal (give the same options)",
) -> None:
    """How a study's runs are executed (``flight.study.executor``): ``--workers N``,
    ``--cluster tcp://HOST:8786``, ``--resume`` and (``journal``) ``--journal FILE``."""
    group = parser.add_argument_group("study execution (Monte Carlo, suites, sweeps)")
    group.add_argument(
        "--workers",
        type=count(1, 1024),
        default=None,
        metavar="N",
        help="local worker processes for the runs (default: the cores; 1: in this process)",
    )
    group.add_argument(
        "--cluster",
        type=Text(_cluster_address),
        default=None,
        metavar="tcp://HOST:8786",
        help="run on a Dask distributed cluster: 'dask scheduler' on HOST, then "
        "'dask worker tcp://HOST:8786 --nthreads 1' on each machine",
    )
    group.add_argument("--resume", action="store_true", help=resume_help)
    if journal:
        group.add_argument(
            "--journal",
            type=OutputFile((".jsonl",)),
            default=None,
            metavar="FILE",
            help="journal of the finished runs (default: one file per study under "
            "$XDG_CACHE_HOME/qrbp/studies, else .cache/qrbp/studies in the home folder)",
        )


def study_options(args: argparse.Namespace, *, progress: bool) -> Any:
    """The ``flight.study.executor.StudyOptions`` of the :func:`study` options in ``args``."""
    from flight.study.executor import StudyOptions

    return StudyOptions(
        workers=args.workers,
        cluster=args.cluster,
        resume=args.resume,
        journal=getattr(args, "journal", None),
        progress=progress,
    )


def _cluster_address(text: str) -> str:
    """A Dask scheduler address ``tcp://HOST:PORT``; a one-line error otherwise."""
    from flight.errors import ConfigError

    scheme, _, rest = text.partition("://")
    host, _, port = rest.rpartition(":")
    if scheme != "tcp" or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"expected a scheduler address tcp://HOST:PORT, got {text!r}")
    return text
