"""The calibration file ``calib_data/<rig>/<timestamp>.json``: the one reader, validator and writer.

It lives with the controllers that fly it (beside :mod:`flight.control.polymap` and
:mod:`flight.control.thrust_maps`, whose types it builds) so that ``flight.control`` can load a
calibration by path without an import circle.

Format (schema version 1, ``calib_data/README.md``): ``maps`` U1..U4 (the inverse maps the
controllers load) each with ``input``, ``output``, ``degree``, ``coefficients`` (ascending powers
of the input), ``valid_range``, ``monotonic_range``, ``residual_rms``, ``r2``, ``n_points`` and,
when fitted, ``covariance`` and ``dof`` (the confidence band) and ``hysteresis``; optional
``forward_maps`` with the same fields for quantity(U); optional ``partial`` (a fit from part of its
run, written only when asked for: ``reason`` and, per map, ``samples`` of ``expected``; files
without it are whole runs, as every file before the field was). The bench writes through
:func:`write_calibration` (atomically), every flight front end reads through
:func:`read_calibration_file`, which also gives the exact bytes and their SHA-256 for the log.

Validation is strict: an unknown ``schema_version``, a missing or malformed field, or a map that is
not strictly monotonic on its declared domain (an inverse map that folds back would command the
wrong sign of change) is refused with one line naming the file and the field.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from flight.atomic_write import atomic_write_text
from flight.control.polymap import PolyMap
from flight.control.thrust_maps import MAP_INPUTS, MAP_NAMES, Calibration
from flight.errors import CalibrationError

SCHEMA_VERSION = 1
ATTACHMENT_NAME = "calibration.json"
"""Name of the calibration file's bytes among a flight log's attachments."""
CURRENT_NAME = "CURRENT"
"""In ``calib_data/<rig>/``: a one-line text file naming the rig's current calibration (the last
one written; every earlier one stays beside it, never replaced: ``docs/outputs.md``)."""


def default_calibration_path() -> Path:
    """``calib_data/default.json`` of the repository (eq. 4.3-4.6)."""
    return Path(__file__).resolve().parents[2] / "calib_data" / "default.json"


# ---------------------------------------------------------------------------- decode and validate
def _err(path: str, field: str, msg: str) -> CalibrationError:
    return CalibrationError(f"{path}: {field}: {msg}")


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _range(raw: Any, path: str, field: str) -> tuple[float, float]:
    if not isinstance(raw, list | tuple) or len(raw) != 2 or not all(_number(v) for v in raw):
        raise _err(path, field, f"expected [low, high] numbers, got {raw!r}")
    lo, hi = float(raw[0]), float(raw[1])
    if not lo < hi:
        raise _err(path, field, f"expected low < high, got [{lo}, {hi}]")
    return lo, hi


def _stat(raw: Mapping[str, Any], key: str, path: str, where: str) -> float:
    """A fit statistic; null (written for NaN) and absent mean unknown."""
    value = raw.get(key)
    if value is None:
        return math.nan
    if not isinstance(value, int | float) or isinstance(value, bool):
        raise _err(path, f"{where}.{key}", f"expected a number or null, got {value!r}")
    return float(value)


def _covariance(raw: Any, n: int, path: str, where: str) -> tuple[tuple[float, ...], ...]:
    if raw in (None, []):
        return ()
    ok = (
        isinstance(raw, list)
        and len(raw) == n
        and all(isinstance(r, list) and len(r) == n and all(_number(v) for v in r) for r in raw)
    )
    if not ok:
        raise _err(path, f"{where}.covariance", f"expected a {n}x{n} matrix of numbers")
    return tuple(tuple(float(v) for v in r) for r in raw)


def map_from_json(name: str, raw: Any, path: str, expected_input: str | None = None) -> PolyMap:
    """One map of the document, validated (``where`` in messages: ``maps.<name>``)."""
    where = f"maps.{name}"
    if not isinstance(raw, Mapping):
        raise _err(path, where, "expected an object")
    for key in ("input", "coefficients", "valid_range", "monotonic_range"):
        if key not in raw:
            raise _err(path, f"{where}.{key}", "missing")
    if expected_input is not None and raw["input"] != expected_input:
        raise _err(path, f"{where}.input", f"expected {expected_input!r}, got {raw['input']!r}")
    coeffs = raw["coefficients"]
    if not isinstance(coeffs, list) or not coeffs or not all(_number(c) for c in coeffs):
        raise _err(path, f"{where}.coefficients", f"expected a list of numbers, got {coeffs!r}")
    degree = raw.get("degree", len(coeffs) - 1)
    if degree != len(coeffs) - 1:
        raise _err(path, f"{where}.degree", f"{degree} but {len(coeffs)} coefficients")
    n_points = raw.get("n_points", 0)
    dof = raw.get("dof", 0)
    for key, value in (("n_points", n_points), ("dof", dof)):
        if not isinstance(value, int) or isinstance(value, bool) or value < 0:
            raise _err(path, f"{where}.{key}", f"expected a whole number >= 0, got {value!r}")
    pmap = PolyMap(
        name=name,
        input=str(raw["input"]),
        output=str(raw.get("output", name.lower())),
        coefficients=tuple(float(c) for c in coeffs),
        valid_range=_range(raw["valid_range"], path, f"{where}.valid_range"),
        monotonic_range=_range(raw["monotonic_range"], path, f"{where}.monotonic_range"),
        residual_rms=_stat(raw, "residual_rms", path, where),
        r2=_stat(raw, "r2", path, where),
        n_points=n_points,
        covariance=_covariance(raw.get("covariance"), len(coeffs), path, where),
        dof=dof,
    )
    lo, hi = pmap.domain
    if not lo < hi:
        raise _err(path, where, "valid_range and monotonic_range do not overlap")
    if not pmap.is_monotonic_on(lo, hi):
        raise _err(
            path,
            f"{where}.monotonic_range",
            f"the polynomial is not strictly monotonic on [{lo:.4g}, {hi:.4g}]",
        )
    return pmap


def parse_maps(data: Any, path: str) -> dict[str, PolyMap]:
    """The validated maps a document has (version and every present map checked)."""
    if not isinstance(data, Mapping):
        raise _err(path, "<root>", "expected a JSON object")
    version = data.get("schema_version")
    if version != SCHEMA_VERSION:
        raise _err(path, "schema_version", f"expected {SCHEMA_VERSION}, got {version!r}")
    maps_raw = data.get("maps")
    if not isinstance(maps_raw, Mapping):
        raise _err(path, "maps", "missing or not an object")
    unknown = sorted(set(maps_raw) - set(MAP_NAMES))
    if unknown:
        raise _err(path, "maps", f"unknown {', '.join(unknown)}; expected {', '.join(MAP_NAMES)}")
    partial_reason(data, path)
    return {n: map_from_json(n, maps_raw[n], path, MAP_INPUTS[n]) for n in maps_raw}


def partial_reason(data: Mapping[str, Any], path: str) -> str:
    """The optional ``partial`` record's reason ("" for a whole run; files before it have none)."""
    raw = data.get("partial")
    if raw is None:
        return ""
    if not (isinstance(raw, Mapping) and isinstance(raw.get("reason"), str) and raw["reason"]):
        raise _err(path, "partial", f"expected an object with a non-empty 'reason', got {raw!r}")
    return str(raw["reason"])


def parse_calibration(data: Any, path: str = "<memory>") -> Calibration:
    """Validate a decoded calibration document for flight: all four maps (module docstring)."""
    maps = parse_maps(data, path)
    missing = [n for n in MAP_NAMES if n not in maps]
    if missing:
        raise _err(path, "maps", f"missing {', '.join(missing)}")
    return Calibration(
        maps=maps,
        rig=str(data.get("rig", "")),
        created_utc=str(data.get("created_utc", "")),
        source_path=path,
    )


# ---------------------------------------------------------------------------- files
@dataclass(frozen=True)
class CalibrationFile:
    """A validated calibration file: its maps, its document and its exact bytes with their hash."""

    path: Path
    data: bytes
    sha256: str
    document: Mapping[str, Any]
    calibration: Calibration

    def log_metadata(self) -> dict[str, Any]:
        """The ``calibration`` metadata record of a flight log (the bytes go as an attachment)."""
        return {
            "file": str(self.path),
            "sha256": self.sha256,
            "rig": self.calibration.rig,
            "created_utc": self.calibration.created_utc,
            "schema_version": SCHEMA_VERSION,
            "partial": partial_reason(self.document, str(self.path)),
            "content": self.data.decode("utf-8"),
        }


def read_calibration_file(path: str | Path | None = None) -> CalibrationFile:
    """Read and validate a calibration file (default: ``calib_data/default.json``)."""
    p = Path(path) if path is not None else default_calibration_path()
    try:
        data = p.read_bytes()
    except OSError as err:
        raise CalibrationError(f"{p}: cannot read calibration: {err.strerror}") from err
    try:
        doc = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as err:
        raise CalibrationError(f"{p}: not UTF-8 text: {err.reason}") from err
    except json.JSONDecodeError as err:
        raise CalibrationError(f"{p}: not valid JSON: {err.msg} (line {err.lineno})") from err
    calibration = parse_calibration(doc, str(p))
    return CalibrationFile(p, data, hashlib.sha256(data).hexdigest(), doc, calibration)


def load_calibration(path: str | Path | None = None) -> Calibration:
    """The validated maps of a calibration file (default: ``calib_data/default.json``)."""
    return read_calibration_file(path).calibration


# ---------------------------------------------------------------------------- writing
def _num(x: float) -> float | None:
    return x if math.isfinite(x) else None


def map_to_json(m: PolyMap, hysteresis: float = math.nan) -> dict[str, Any]:
    return {
        "input": m.input,
        "output": m.output,
        "degree": m.degree,
        "coefficients": list(m.coefficients),
        "valid_range": list(m.valid_range),
        "monotonic_range": list(m.monotonic_range),
        "residual_rms": _num(m.residual_rms),
        "r2": _num(m.r2),
        "n_points": m.n_points,
        "covariance": [list(r) for r in m.covariance],
        "dof": m.dof,
        "hysteresis": _num(hysteresis),
    }


def calibration_document(
    inverse: Mapping[str, PolyMap],
    forward: Mapping[str, PolyMap],
    rig: str,
    source_log: Path | None,
    software_version: str,
    hysteresis: Mapping[str, float] | None = None,
    partial: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The JSON document of fitted maps (see the module docstring); ``partial``: the maps come
    from part of their run (its ``reason`` and, per map, ``samples`` of ``expected``)."""
    hyst = hysteresis or {}
    src: dict[str, Any] = {"path": None, "sha256": None}
    if source_log is not None and Path(source_log).is_file():
        digest = hashlib.sha256(Path(source_log).read_bytes()).hexdigest()
        src = {"path": str(source_log), "sha256": digest}
    return {
        "schema_version": SCHEMA_VERSION,
        "rig": rig,
        "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "source_log": src,
        "software_version": software_version,
        "maps": {k: map_to_json(m, hyst.get(k, math.nan)) for k, m in inverse.items()},
        "forward_maps": {k: map_to_json(m) for k, m in forward.items()},
        **({"partial": dict(partial)} if partial else {}),
    }


def write_calibration(
    document: Mapping[str, Any], out_root: Path, stamp: str | None = None
) -> Path:
    """Write ``out_root/<rig>/<timestamp>.json`` atomically and return its path; it becomes the
    rig's current calibration (``out_root/<rig>/CURRENT``), the earlier ones stay.

    The document is validated first: every map it has must be one flight would accept. A partial
    stand run (e.g. thrust only) may write fewer than four maps; flight refuses such a file.
    """
    parse_maps(document, "<calibration being written>")
    stamp = stamp or datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    path = Path(out_root) / str(document["rig"]) / f"{stamp}.json"
    n = 1
    while path.exists():
        path = path.with_name(f"{stamp}-{n}.json")
        n += 1
    atomic_write_text(path, json.dumps(document, indent=2, allow_nan=False) + "\n")
    atomic_write_text(path.parent / CURRENT_NAME, path.name + "\n")
    return path


def current_calibration(rig_folder: Path) -> Path | None:
    """The file ``rig_folder/CURRENT`` names (None when there is none, or it names no file)."""
    try:
        name = (Path(rig_folder) / CURRENT_NAME).read_text(encoding="utf-8").strip()
    except (OSError, UnicodeDecodeError):
        return None
    path = Path(rig_folder) / name
    return path if name and "/" not in name and path.is_file() else None


# ---------------------------------------------------------------------------- catalogue
@dataclass(frozen=True)
class CalibrationEntry:
    """One file of a calibration folder, for pickers: who, when, how good (or why unusable)."""

    path: Path
    rig: str
    created_utc: str
    min_r2: float
    max_residual_rms: float
    n_points: int
    error: str = ""
    partial: str = ""
    """Why the maps come from part of their run ("" for a whole run)."""

    @property
    def quality(self) -> str:
        if self.error:
            return "unusable"
        if self.partial:
            return f"PARTIAL ({self.partial})"
        if self.n_points == 0:
            return "printed maps (no fit statistics)"
        return f"R^2 >= {self.min_r2:.4f}, RMS <= {self.max_residual_rms:.4f}, {self.n_points} pts"


def describe_calibration(path: Path) -> CalibrationEntry:
    """The catalogue entry of one file (never raises for a bad file: ``error`` says why)."""
    try:
        cal_file = read_calibration_file(path)
    except CalibrationError as err:
        return CalibrationEntry(path, "", "", math.nan, math.nan, 0, str(err))
    cal = cal_file.calibration
    maps = list(cal.maps.values())
    return CalibrationEntry(
        path,
        cal.rig,
        cal.created_utc,
        min(m.r2 for m in maps),
        max(m.residual_rms for m in maps),
        sum(m.n_points for m in maps),
        partial=partial_reason(cal_file.document, str(path)),
    )


def list_calibrations(root: Path) -> list[CalibrationEntry]:
    """Every ``*.json`` under ``root`` (``<rig>/<time>.json`` and the default), newest first."""
    files = sorted(Path(root).rglob("*.json")) if Path(root).is_dir() else []
    entries = [describe_calibration(p) for p in files]
    return sorted(entries, key=lambda e: (e.created_utc, str(e.path)), reverse=True)
