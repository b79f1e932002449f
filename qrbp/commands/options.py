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
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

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
        "--dds-interface", default=None, metavar="IFACE", help="network interface (default lo)"
    )


def is_sim(url: str | None) -> bool:
    """Whether a ``--connect`` value is the bare ``sim:``: the simulated vehicle in this process,
    stepped directly (``qrbp bench`` and ``qrbp bench fixture``). ``sim:?key=value`` and every
    other URL go through the link layer over MAVLink, as with a real vehicle."""
    return url is not None and url.strip() == SIM_URL


def serve_links(parser: argparse.ArgumentParser, *, help: str) -> None:
    """``--connect URL`` repeatable: the links a simulated vehicle serves (``qrbp sim``)."""
    group = parser.add_argument_group("vehicle connection")
    connect = group.add_argument("--connect", action="append", metavar="URL", help=help)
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
    group.add_argument("--controller", default=default, choices=choices, help=help)
    if gain_set is not None:
        group.add_argument("--gain-set", default=gain_set, metavar="NAME", help=gain_set_help)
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
        type=Path,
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
    action = parser.add_argument("--rate-hz", type=float, default=default, metavar="HZ", help=help)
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
    parser.add_argument("--seed", type=int, default=0, metavar="N", help=help)


def output(
    parser: argparse.ArgumentParser,
    *,
    out_help: str | None = None,
    metavar: str = "PATH",
    required: bool = False,
    json_help: str = "print exactly one JSON object on stdout",
) -> None:
    """``--out PATH`` (when ``out_help`` is given) and ``--json``."""
    group = parser.add_argument_group("output")
    if out_help is not None:
        group.add_argument(
            "--out", type=Path, default=None, metavar=metavar, required=required, help=out_help
        )
    if json_help:
        group.add_argument("--json", action="store_true", help=json_help)


def stand(
    parser: argparse.ArgumentParser | Any,
    *,
    choices: Sequence[str] | None,
    default: str | None = "free",
    help: str = "the simulated vehicle's stand",
) -> None:
    parser.add_argument("--stand", choices=choices, default=default, help=help)


def sim_speed(parser: argparse.ArgumentParser | Any, *, retired_speed: bool = False) -> Any:
    """``--sim-speed X``: simulated time per real second (``qrbp sim`` spelt it ``--speed``)."""
    action = parser.add_argument(
        "--sim-speed",
        type=float,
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
        "--realtime-priority", type=fifo_priority, default=None, metavar="N", help=help
    )


def fifo_priority(text: str) -> int:
    """argparse type: a SCHED_FIFO priority 1..99."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= 99:
        raise argparse.ArgumentTypeError(f"expected an integer 1..99, got {text!r}")
    return value


def vehicle_file(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--vehicle",
        type=Path,
        default=None,
        metavar="TOML",
        help="vehicle TOML for the rotor geometry (default: the thesis vehicle)",
    )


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
        type=positive_int,
        default=None,
        metavar="N",
        help="local worker processes for the runs (default: the cores; 1: in this process)",
    )
    group.add_argument(
        "--cluster",
        default=None,
        metavar="tcp://HOST:8786",
        help="run on a Dask distributed cluster: 'dask scheduler' on HOST, then "
        "'dask worker tcp://HOST:8786 --nthreads 1' on each machine",
    )
    group.add_argument("--resume", action="store_true", help=resume_help)
    if journal:
        group.add_argument(
            "--journal",
            type=Path,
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


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected an integer >= 1, got {text!r}")
    return value
