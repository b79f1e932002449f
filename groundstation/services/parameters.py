"""The vehicle's parameters for the ground station: list, search, checked edits, diffs, files.

- The list comes from the vehicle (``list_params``: the MAVLink parameter protocol); the metadata
  (unit, range, default, description) from the PX4-like table :data:`flight.px4sim.params.PX4_PARAMS`.
  A parameter the table does not know is checked only against its wire type.
- An edit is checked before anything is sent: the type (an integer parameter takes a whole
  number within its MAV_PARAM_TYPE's bounds, a float one a finite number) and the range; a
  refusal is one line naming the parameter, the value and what was expected.
- Files are QGroundControl's ``.params`` format (:func:`format_params_file`): ``#`` comment
  lines, then one tab-separated line per parameter: vehicle id, component id, name, value,
  MAV_PARAM_TYPE; integers as integers, floats at full precision (18 decimals, as QGroundControl
  writes them, so a saved REAL32 reads back bit for bit). Written atomically (temp + rename).
- A restore checks every line of the file first and sends nothing if one fails; then it sets
  only the parameters whose value differs.
- Every change (edit or restore) is appended to a changes file, one JSON object per line
  (time, browser, name, old, new, source), and announced as a notification.

No viser here: the panel is a thin view of this service. Decisions: ``docs/groundstation-tools.md``.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flight.errors import ConfigError, LinkError
from flight.link.vehicle import ParamInfo
from flight.px4sim.params import PX4_PARAMS, ParamSpec
from groundstation.services.connection import VehicleConnection
from groundstation.services.errors import ActionRefused
from groundstation.services.notifications import NotificationCenter

PARAM_TYPE_NAMES = {
    1: "UINT8",
    2: "INT8",
    3: "UINT16",
    4: "INT16",
    5: "UINT32",
    6: "INT32",
    7: "UINT64",
    8: "INT64",
    9: "REAL32",
    10: "REAL64",
}
"""MAV_PARAM_TYPE: the last column of a ``.params`` line."""
INT_BOUNDS = {
    1: (0, 2**8 - 1),
    2: (-(2**7), 2**7 - 1),
    3: (0, 2**16 - 1),
    4: (-(2**15), 2**15 - 1),
    5: (0, 2**32 - 1),
    6: (-(2**31), 2**31 - 1),
    7: (0, 2**64 - 1),
    8: (-(2**63), 2**63 - 1),
}
REAL32, REAL64, INT32 = 9, 10, 6
FILE_HEADER = "# Vehicle-Id Component-Id Name Value Type"


def is_int_type(param_type: int) -> bool:
    return param_type in INT_BOUNDS


def same_value(a: float | int, b: float | int, param_type: int) -> bool:
    """Equal as the vehicle stores them: integers exactly, REAL32 after rounding to float32."""
    if is_int_type(param_type):
        return int(a) == int(b)
    if param_type == REAL32:
        return bool(np.float32(a) == np.float32(b))
    return float(a) == float(b)


def format_value(value: float | int, param_type: int) -> str:
    """A value as QGroundControl writes it: integers plain, floats with 18 decimals."""
    if is_int_type(param_type):
        return str(int(value))
    v = float(np.float32(value)) if param_type == REAL32 else float(value)
    return f"{v:.18f}"


# ----------------------------------------------------------------------------- .params files


@dataclass(frozen=True, slots=True)
class ParamFileEntry:
    """One line of a ``.params`` file."""

    vehicle_id: int
    component_id: int
    name: str
    value: float | int
    param_type: int


def format_params_file(
    entries: Iterable[ParamFileEntry], vehicle_id: int = 1, comment: Sequence[str] = ()
) -> str:
    """The text of a ``.params`` file (QGroundControl's parameter file format)."""
    lines = [f"# Onboard parameters for Vehicle {vehicle_id}", "#"]
    lines += [f"# {c}" for c in comment]
    if comment:
        lines.append("#")
    lines.append(FILE_HEADER)
    for e in entries:
        value = format_value(e.value, e.param_type)
        lines.append(f"{e.vehicle_id}\t{e.component_id}\t{e.name}\t{value}\t{e.param_type}")
    return "\n".join(lines) + "\n"


def parse_params_file(text: str, source: str = "parameter file") -> list[ParamFileEntry]:
    """The entries of a ``.params`` file; :class:`ConfigError` naming ``source:line`` on a bad line."""
    entries: list[ParamFileEntry] = []
    seen: set[str] = set()
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split("\t")
        where = f"{source}: line {number}"
        if len(fields) != 5:
            raise ConfigError(
                f"{where}: expected 5 tab-separated fields (vehicle id, component id, name, "
                f"value, type), got {len(fields)}"
            )
        sys_text, comp_text, name, value_text, type_text = (f.strip() for f in fields)
        try:
            vehicle_id, component_id, param_type = int(sys_text), int(comp_text), int(type_text)
        except ValueError:
            raise ConfigError(
                f"{where}: vehicle id, component id and type must be integers, got "
                f"{sys_text!r}, {comp_text!r}, {type_text!r}"
            ) from None
        if param_type not in PARAM_TYPE_NAMES:
            raise ConfigError(f"{where}: type {param_type}: expected a MAV_PARAM_TYPE 1..10")
        if not name or len(name) > 16:
            raise ConfigError(f"{where}: name {name!r}: expected 1..16 characters")
        if name in seen:
            raise ConfigError(f"{where}: {name} appears twice")
        seen.add(name)
        value = _parse_typed(value_text, param_type, f"{where}: {name}")
        entries.append(ParamFileEntry(vehicle_id, component_id, name, value, param_type))
    return entries


def _parse_typed(text: str, param_type: int, what: str) -> float | int:
    try:
        number = float(text)
    except ValueError:
        raise ConfigError(f"{what} = {text!r}: expected a number") from None
    if not math.isfinite(number):
        raise ConfigError(f"{what} = {text!r}: expected a finite number")
    if is_int_type(param_type):
        if number != int(number):
            raise ConfigError(
                f"{what} = {text}: expected a whole number ({PARAM_TYPE_NAMES[param_type]})"
            )
        low, high = INT_BOUNDS[param_type]
        value = int(text) if text.lstrip("+-").isdigit() else int(number)
        if not low <= value <= high:
            raise ConfigError(
                f"{what} = {text}: outside {PARAM_TYPE_NAMES[param_type]} ({low}..{high})"
            )
        return value
    return number


def read_params_file(path: str | Path) -> list[ParamFileEntry]:
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ConfigError(f"{p}: cannot read the parameter file ({err})") from None
    return parse_params_file(text, str(p))


def write_params_file(path: str | Path, text: str) -> Path:
    """Write atomically (temp file in the same folder, then rename)."""
    p = Path(path)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=p.name, suffix=".tmp")
    except OSError as err:
        raise ConfigError(f"{p}: cannot write the parameter file ({err.strerror})") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


# ----------------------------------------------------------------------------- the service


@dataclass(frozen=True, slots=True)
class ParamRow:
    """One parameter for the table: the vehicle's value and what the metadata says of it."""

    name: str
    value: float | int
    param_type: int
    default: float | int | None
    minimum: float
    maximum: float
    unit: str
    doc: str

    @property
    def type_name(self) -> str:
        return PARAM_TYPE_NAMES.get(self.param_type, str(self.param_type))

    @property
    def is_default(self) -> bool:
        return self.default is not None and same_value(self.value, self.default, self.param_type)

    def range_text(self) -> str:
        if math.isinf(self.minimum) and math.isinf(self.maximum):
            return ""
        unit = f" {self.unit}" if self.unit else ""
        return f"{_num(self.minimum)}..{_num(self.maximum)}{unit}"


@dataclass(frozen=True, slots=True)
class DiffRow:
    """A parameter whose value differs from the reference (``None``: not in one of them)."""

    name: str
    current: float | int | None
    reference: float | int | None


def _num(x: float | int) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


class ParameterService:
    """Parameters of the connected vehicle, checked edits, diffs, ``.params`` files, change log."""

    def __init__(
        self,
        connection: VehicleConnection,
        notices: NotificationCenter,
        changes_path: Path,
        metadata: Sequence[ParamSpec] = PX4_PARAMS,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.connection = connection
        self.notices = notices
        self.changes_path = Path(changes_path)
        self.metadata = {s.name: s for s in metadata}
        self._clock = clock
        self._lock = threading.Lock()
        self._values: dict[str, ParamInfo] = {}
        self._vehicle: Any = None  # the vehicle the cached values came from

    # ---------------------------------------------------------------- reading
    def _list_capable_vehicle(self) -> Any:
        vehicle = self.connection.vehicle  # raises ActionRefused when not connected
        if not hasattr(vehicle, "list_params"):
            backend = getattr(vehicle, "backend", type(vehicle).__name__)
            raise ActionRefused(f"listing parameters is not supported by the {backend} backend")
        return vehicle

    def refresh(self, timeout_s: float = 15.0) -> int:
        """Read every parameter from the vehicle; returns how many."""
        vehicle = self._list_capable_vehicle()
        try:
            params = vehicle.list_params(timeout_s)
        except LinkError as err:
            raise ActionRefused(f"parameter list: {err}") from None
        with self._lock:
            self._values = {p.name: p for p in params}
            self._vehicle = vehicle
        return len(params)

    def _current(self) -> dict[str, ParamInfo]:
        """The cached values, read first if there are none or the vehicle changed."""
        vehicle = self.connection.vehicle
        with self._lock:
            fresh = self._values and self._vehicle is vehicle
        if not fresh:
            self.refresh()
        with self._lock:
            return dict(self._values)

    @property
    def loaded(self) -> bool:
        with self._lock:
            return bool(self._values)

    def _row(self, p: ParamInfo) -> ParamRow:
        spec = self.metadata.get(p.name)
        if spec is None:
            return ParamRow(p.name, p.value, p.param_type, None, -math.inf, math.inf, "", "")
        return ParamRow(
            p.name, p.value, p.param_type, spec.default, spec.min, spec.max, spec.unit, spec.doc
        )

    def rows(self, query: str = "") -> list[ParamRow]:
        """Parameters whose name or description contains ``query`` (any case), by name."""
        with self._lock:
            values = list(self._values.values())
        q = query.strip().lower()
        rows = [self._row(p) for p in sorted(values, key=lambda p: p.name)]
        return [r for r in rows if not q or q in r.name.lower() or q in r.doc.lower()]

    # ---------------------------------------------------------------- checking and editing
    def check(self, name: str, text: str | float | int) -> float | int:
        """The value ``text`` means for parameter ``name``, or :class:`ConfigError` (one line)."""
        current = self._current().get(name)
        if current is None:
            raise ConfigError(f"parameter {name!r}: the vehicle has no such parameter")
        return self._checked(current.name, current.param_type, str(text).strip())

    def _checked(self, name: str, param_type: int, text: str, what: str = "") -> float | int:
        """``text`` parsed for ``name`` of ``param_type`` and range-checked; ``what`` names the
        value in the message (default ``parameter NAME``)."""
        what = what or f"parameter {name}"
        if not text:
            raise ConfigError(f"{what}: expected a value")
        value = _parse_typed(text, param_type, what)
        spec = self.metadata.get(name)
        if spec is not None and not spec.min <= value <= spec.max:
            unit = f" {spec.unit}" if spec.unit else ""
            raise ConfigError(
                f"{what} = {text}: out of range; expected {_num(spec.min)}..{_num(spec.max)}{unit}"
            )
        return value

    def set(self, name: str, text: str | float | int, client_id: int | None = None) -> float | int:
        """Check, send, wait for the vehicle's echo, log the change; returns the value set."""
        value = self.check(name, text)
        old = self._current()[name]
        if same_value(old.value, value, old.param_type):
            return value
        self._send(name, value)
        with self._lock:
            self._values[name] = ParamInfo(name, value, old.param_type, old.index)
        self._log([(name, old.value, value)], client_id, "edit")
        return value

    def _send(self, name: str, value: float | int) -> None:
        try:
            self.connection.vehicle.set_param(name, value)
        except LinkError as err:
            raise ActionRefused(f"parameter {name}: {err}") from None

    def reset_to_default(self, name: str, client_id: int | None = None) -> float | int:
        spec = self.metadata.get(name)
        if spec is None:
            raise ConfigError(f"parameter {name!r}: no default known (not in the metadata table)")
        return self.set(name, spec.default, client_id)

    # ---------------------------------------------------------------- diffs
    def diff_defaults(self) -> list[DiffRow]:
        """Parameters that differ from their metadata default (unknown ones are left out)."""
        out = []
        for p in sorted(self._current().values(), key=lambda p: p.name):
            spec = self.metadata.get(p.name)
            if spec is not None and not same_value(p.value, spec.default, p.param_type):
                out.append(DiffRow(p.name, p.value, spec.default))
        return out

    def diff_file(self, path: str | Path) -> list[DiffRow]:
        """Parameters that differ between the vehicle and the file (or are in only one)."""
        entries = {e.name: e for e in read_params_file(path)}
        current = self._current()
        out = []
        for name in sorted(set(entries) | set(current)):
            e, p = entries.get(name), current.get(name)
            if e is None or p is None:
                out.append(
                    DiffRow(name, None if p is None else p.value, None if e is None else e.value)
                )
            elif not same_value(p.value, e.value, p.param_type):
                out.append(DiffRow(name, p.value, e.value))
        return out

    # ---------------------------------------------------------------- files
    def save(self, path: str | Path) -> int:
        """Write every parameter (read fresh from the vehicle) to a ``.params`` file."""
        self.refresh()
        with self._lock:
            params = sorted(self._values.values(), key=lambda p: p.name)
        vehicle = self.connection.vehicle
        sys_id, comp_id = getattr(vehicle, "target", (1, 1))
        entries = [ParamFileEntry(sys_id, comp_id, p.name, p.value, p.param_type) for p in params]
        text = format_params_file(
            entries, sys_id, ("Stack: PX4 Pro", f"Vehicle: {self.connection.label}")
        )
        write_params_file(path, text)
        self.notices.info("Parameters saved", f"{len(entries)} parameters to {path}")
        return len(entries)

    def restore(self, path: str | Path, client_id: int | None = None) -> list[str]:
        """Set the vehicle's parameters to the file's; returns the names changed.

        Every entry is checked first (known to the vehicle, same type, in range); one failure
        refuses the whole restore before anything is sent."""
        entries = read_params_file(path)
        current = self._current()
        planned: list[tuple[str, float | int, float | int]] = []
        for e in entries:
            p = current.get(e.name)
            if p is None:
                raise ConfigError(f"{path}: {e.name}: the vehicle has no such parameter")
            if is_int_type(p.param_type) != is_int_type(e.param_type):
                raise ConfigError(
                    f"{path}: {e.name}: type {PARAM_TYPE_NAMES[e.param_type]} in the file, "
                    f"{PARAM_TYPE_NAMES.get(p.param_type, p.param_type)} on the vehicle"
                )
            shown = repr(e.value)  # exact: float(repr(x)) == x
            value = self._checked(e.name, p.param_type, shown, f"{path}: {e.name}")
            if not same_value(p.value, value, p.param_type):
                planned.append((e.name, p.value, value))
        done: list[tuple[str, float | int, float | int]] = []
        try:
            for name, old, value in planned:
                self._send(name, value)
                p = current[name]
                with self._lock:
                    self._values[name] = ParamInfo(name, value, p.param_type, p.index)
                done.append((name, old, value))
        finally:
            self._log(done, client_id, f"restore {path}")
        if not planned:
            self.notices.info("Parameters restored", f"{path}: nothing differs")
        return [name for name, _, _ in done]

    # ---------------------------------------------------------------- change log
    def _log(
        self,
        changes: Sequence[tuple[str, float | int, float | int]],
        client_id: int | None,
        source: str,
    ) -> None:
        if not changes:
            return
        stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(self._clock()))
        lines = [
            json.dumps(
                {
                    "time": stamp,
                    "browser": client_id,
                    "name": name,
                    "old": old,
                    "new": new,
                    "source": source,
                    "vehicle": self.connection.label,
                }  # fmt: skip
            )
            for name, old, new in changes
        ]
        try:
            self.changes_path.parent.mkdir(parents=True, exist_ok=True)
            with self.changes_path.open("a", encoding="utf-8") as f:
                f.write("\n".join(lines) + "\n")
        except OSError as err:
            self.notices.error("Parameter change log", f"{self.changes_path}: {err.strerror}")
        summary = ", ".join(f"{n} {_num(o)} -> {_num(v)}" for n, o, v in changes[:5])
        more = f" (+{len(changes) - 5} more)" if len(changes) > 5 else ""
        self.notices.info("Parameters changed", f"{summary}{more} ({source})")

    def changes(self) -> list[dict[str, Any]]:
        """The change log, oldest first."""
        try:
            text = self.changes_path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return []
        return [json.loads(line) for line in text.splitlines() if line.strip()]
