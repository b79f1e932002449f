"""The controller, gain set and loop rate a front end asks for, checked before anything starts.

:func:`check_selection` is called by ``qrbp gcs`` at start (before the server or a vehicle) and by
:func:`flight.runner.session.prepare_flight` for every flight, so what is asked for is exactly what
is flown: an unknown controller or gain set, an unreadable or invalid gain-set file, or a rate the
controller cannot run at is refused in one line naming the option, the value and what was expected.
The gain set is read once; the flight flies the :class:`GainSet` parsed from the bytes whose SHA-256
goes in the log (a file edited between arming and the next flight gives the next flight's hash).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

from flight.control.gains import GainSet, gain_set_names, gain_set_path, read_gain_set
from flight.control.resolver import (
    DEFAULT_CONTROLLER,
    DEFAULT_GAIN_SET,
    controller_names,
    rate_range_hz,
    uses_calibration,
)
from flight.errors import ConfigError

UNNAMED_GAIN_SETS = (None, "", "default")
"""How a front end says "the controller's default gain set" (:data:`DEFAULT_GAIN_SET`)."""


@dataclass(frozen=True)
class Selection:
    """A checked controller choice: what is flown and what the log records of it."""

    controller: str
    rate_hz: float
    gain_set: GainSet | None
    """None for a controller without gain sets (the cascaded one)."""
    gain_set_label: str | None
    """The name (``hover``) or the file's absolute path, as recorded in the log."""
    gain_set_sha256: str | None
    """SHA-256 of the exact TOML bytes flown."""
    gain_set_bytes: bytes | None

    @property
    def gain_set_is_file(self) -> bool:
        return self.gain_set_label is not None and self.gain_set_label.endswith(".toml")


def check_selection(controller: str | None, gain_set: str | None, rate_hz: float) -> Selection:
    """Check and load the choice (raises :class:`ConfigError`, nothing started)."""
    name = controller or DEFAULT_CONTROLLER
    names = controller_names()
    if name not in names:
        raise ConfigError(f"--controller {name!r}: expected one of {', '.join(names)}")
    check_rate(name, rate_hz)
    if not uses_calibration(name):
        if gain_set not in UNNAMED_GAIN_SETS:
            raise ConfigError(f"--gain-set {gain_set!r}: controller {name!r} has no gain sets")
        return Selection(name, float(rate_hz), None, None, None, None)
    label = DEFAULT_GAIN_SET if gain_set in UNNAMED_GAIN_SETS else str(gain_set)
    gains, data = _read(label)
    if label.endswith(".toml"):
        label = str(Path(label).resolve())  # the log names the file wherever it is read
    digest = hashlib.sha256(data).hexdigest()
    return Selection(name, float(rate_hz), gains, label, digest, data)


def check_rate(controller: str, rate_hz: float) -> None:
    """``rate_hz`` must be finite and inside the controller's range."""
    lo, hi = rate_range_hz(controller)
    if not (math.isfinite(rate_hz) and lo <= rate_hz <= hi):
        raise ConfigError(
            f"--rate-hz {rate_hz:g}: expected a finite rate in {lo:g}..{hi:g} Hz "
            f"for controller {controller!r}"
        )


def _read(label: str) -> tuple[GainSet, bytes]:
    if not gain_set_path(label).is_file():
        raise ConfigError(
            f"--gain-set {label!r}: expected one of {', '.join(gain_set_names())} "
            "or an existing .toml gain-set file"
        )
    try:
        return read_gain_set(label)
    except ConfigError as err:
        raise ConfigError(f"--gain-set {label!r}: {err}") from err
