"""Thrust and moment maps: forces/moments in frame P -> normalized Pixhawk inputs U1..U4.

Reads the calibration JSON of ``calib_data/README.md`` (schema version 1; the default
``calib_data/default.json`` holds the thesis's eq. 4.3-4.6). Each map is a polynomial
``U = sum c_k x^k`` in ascending powers of its input.

Decision (docs/thesis-decisions.md #3): a map is evaluated only on its *domain* = ``valid_range``
intersected with ``monotonic_range``; the loader refuses a map that is not strictly monotonic on
that domain (an inverse map that folds back would command the wrong sign of change). Outside the
domain the input is clamped to the nearest edge and the map is reported as out of range
(:attr:`MapValue.clamped`, and ``ControllerOutput.saturated`` in the controllers); with
``strict=True`` a :class:`~flight.errors.CalibrationError` is raised instead. Nothing is ever
extrapolated. For eq. 4.4 the domain ends where the cubic peaks near 1 N m (U2 = 0.5, the edge of
the sweep); for eq. 4.6 where U4 reaches the sweep's +-0.4 (about +-0.26 N m), not the printed
+-0.6 N m at which the cubic gives U4 = 0.83. Eq. 4.6's printed "6.7110^-3" is 6.71e-3 (#4).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flight.errors import CalibrationError
from flight.types import ActuatorInputs

SCHEMA_VERSION = 1
MAP_NAMES = ("U1", "U2", "U3", "U4")
#: input quantity expected for each map (frame P, eq. 4.1)
MAP_INPUTS = {"U1": "thrust_n", "U2": "moment_x_nm", "U3": "moment_y_nm", "U4": "moment_z_nm"}


def default_calibration_path() -> Path:
    """``calib_data/default.json`` of the repository (eq. 4.3-4.6)."""
    return Path(__file__).resolve().parents[2] / "calib_data" / "default.json"


@dataclass(frozen=True)
class MapValue:
    """One evaluation: the input actually used, the output, and whether it was clamped."""

    input_value: float
    u: float
    clamped: bool


@dataclass(frozen=True)
class PolyMap:
    """A fitted map ``output(input)`` with its ranges and fit statistics."""

    name: str
    input: str
    output: str
    coefficients: tuple[float, ...]
    valid_range: tuple[float, float]
    monotonic_range: tuple[float, float]
    residual_rms: float = 0.0
    r2: float = 1.0
    n_points: int = 0

    @property
    def domain(self) -> tuple[float, float]:
        """Where the map may be used: valid_range intersected with monotonic_range."""
        return (
            max(self.valid_range[0], self.monotonic_range[0]),
            min(self.valid_range[1], self.monotonic_range[1]),
        )

    def raw(self, x: float) -> float:
        """The polynomial itself (no range handling; for tests and fitting reports)."""
        acc = 0.0
        for c in reversed(self.coefficients):
            acc = acc * x + c
        return acc

    def evaluate(self, x: float, strict: bool = False) -> MapValue:
        """Map ``x``; outside :attr:`domain` clamp to its edge and report (or raise if strict)."""
        lo, hi = self.domain
        if not math.isfinite(x):
            raise CalibrationError(f"map {self.name}: input {self.input}={x} is not finite")
        if lo <= x <= hi:
            return MapValue(x, self.raw(x), False)
        if strict:
            raise CalibrationError(
                f"map {self.name}: {self.input}={x:.4g} outside its domain [{lo:.4g}, {hi:.4g}]"
            )
        edge = lo if x < lo else hi
        return MapValue(edge, self.raw(edge), True)

    def inverse(self, u: float) -> float:
        """The input that gives ``u`` (clamped to the domain's image); for tests and models."""
        lo, hi = self.domain
        u_lo, u_hi = self.raw(lo), self.raw(hi)
        increasing = u_hi > u_lo
        if (u <= u_lo) == increasing:
            return lo
        if (u >= u_hi) == increasing:
            return hi
        a, b = lo, hi
        for _ in range(80):  # bisection: the map is strictly monotonic on the domain
            mid = 0.5 * (a + b)
            if (self.raw(mid) < u) == increasing:
                a = mid
            else:
                b = mid
        return 0.5 * (a + b)


@dataclass(frozen=True)
class Calibration:
    """The four maps of one calibration file and where they came from."""

    maps: Mapping[str, PolyMap]
    rig: str
    created_utc: str
    source_path: str

    def u_from_wrench(
        self, thrust_n: float, m_x_p_nm: float, m_y_p_nm: float, m_z_p_nm: float
    ) -> tuple[ActuatorInputs, tuple[str, ...]]:
        """Eq. 4.3-4.6: ``[T, M_x^P, M_y^P, M_z^P] -> U1..U4``; names of out-of-range maps."""
        values = [
            self.maps[name].evaluate(x)
            for name, x in zip(MAP_NAMES, (thrust_n, m_x_p_nm, m_y_p_nm, m_z_p_nm))
        ]
        out = tuple(f"{name}_map" for name, v in zip(MAP_NAMES, values) if v.clamped)
        return ActuatorInputs(*(v.u for v in values)), out

    def wrench_from_u(self, inputs: ActuatorInputs) -> tuple[float, float, float, float]:
        """Inverse of :meth:`u_from_wrench` on the maps' domains."""
        us = inputs.as_array()
        t, mx, my, mz = (self.maps[n].inverse(float(u)) for n, u in zip(MAP_NAMES, us))
        return t, mx, my, mz


def _err(path: str, field: str, msg: str) -> CalibrationError:
    return CalibrationError(f"{path}: {field}: {msg}")


def _range(raw: Any, path: str, field: str) -> tuple[float, float]:
    if (
        not isinstance(raw, list | tuple)
        or len(raw) != 2
        or not all(isinstance(v, int | float) and math.isfinite(v) for v in raw)
    ):
        raise _err(path, field, f"expected [low, high] numbers, got {raw!r}")
    lo, hi = float(raw[0]), float(raw[1])
    if not lo < hi:
        raise _err(path, field, f"expected low < high, got [{lo}, {hi}]")
    return lo, hi


def _parse_map(name: str, raw: Any, path: str) -> PolyMap:
    where = f"maps.{name}"
    if not isinstance(raw, Mapping):
        raise _err(path, where, "expected an object")
    for key in ("input", "coefficients", "valid_range", "monotonic_range"):
        if key not in raw:
            raise _err(path, f"{where}.{key}", "missing")
    if raw["input"] != MAP_INPUTS[name]:
        raise _err(path, f"{where}.input", f"expected {MAP_INPUTS[name]!r}, got {raw['input']!r}")
    coeffs = raw["coefficients"]
    if (
        not isinstance(coeffs, list)
        or not coeffs
        or not all(isinstance(c, int | float) and math.isfinite(c) for c in coeffs)
    ):
        raise _err(path, f"{where}.coefficients", f"expected a list of numbers, got {coeffs!r}")
    degree = raw.get("degree", len(coeffs) - 1)
    if degree != len(coeffs) - 1:
        raise _err(path, f"{where}.degree", f"{degree} but {len(coeffs)} coefficients")
    stats: dict[str, float] = {}
    for key in ("residual_rms", "r2", "n_points"):
        value = raw.get(key, {"residual_rms": 0.0, "r2": 1.0, "n_points": 0}[key])
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise _err(path, f"{where}.{key}", f"expected a number, got {value!r}")
        stats[key] = float(value)
    pmap = PolyMap(
        name=name,
        input=str(raw["input"]),
        output=str(raw.get("output", name.lower())),
        coefficients=tuple(float(c) for c in coeffs),
        valid_range=_range(raw["valid_range"], path, f"{where}.valid_range"),
        monotonic_range=_range(raw["monotonic_range"], path, f"{where}.monotonic_range"),
        residual_rms=stats["residual_rms"],
        r2=stats["r2"],
        n_points=int(stats["n_points"]),
    )
    lo, hi = pmap.domain
    if not lo < hi:
        raise _err(path, where, "valid_range and monotonic_range do not overlap")
    grid = np.linspace(lo, hi, 401)
    deriv = np.polynomial.Polynomial(pmap.coefficients).deriv()(grid)
    if not (np.all(deriv > 0) or np.all(deriv < 0)):
        raise _err(
            path,
            f"{where}.monotonic_range",
            f"the polynomial is not strictly monotonic on [{lo:.4g}, {hi:.4g}]",
        )
    return pmap


def parse_calibration(data: Any, path: str = "<memory>") -> Calibration:
    """Validate a decoded calibration document (see ``calib_data/README.md``)."""
    if not isinstance(data, Mapping):
        raise _err(path, "<root>", "expected a JSON object")
    version = data.get("schema_version")
    if version != SCHEMA_VERSION:
        raise _err(path, "schema_version", f"expected {SCHEMA_VERSION}, got {version!r}")
    maps_raw = data.get("maps")
    if not isinstance(maps_raw, Mapping):
        raise _err(path, "maps", "missing or not an object")
    missing = [n for n in MAP_NAMES if n not in maps_raw]
    if missing:
        raise _err(path, "maps", f"missing {', '.join(missing)}")
    maps = {name: _parse_map(name, maps_raw[name], path) for name in MAP_NAMES}
    return Calibration(
        maps=maps,
        rig=str(data.get("rig", "")),
        created_utc=str(data.get("created_utc", "")),
        source_path=path,
    )


def load_calibration(path: str | Path | None = None) -> Calibration:
    """Load and validate a calibration JSON file (default: ``calib_data/default.json``)."""
    p = Path(path) if path is not None else default_calibration_path()
    try:
        text = p.read_text(encoding="utf-8")
    except OSError as err:
        raise CalibrationError(f"{p}: cannot read calibration: {err.strerror}") from err
    try:
        data = json.loads(text)
    except json.JSONDecodeError as err:
        raise CalibrationError(f"{p}: not valid JSON: {err.msg} (line {err.lineno})") from err
    return parse_calibration(data, str(p))
