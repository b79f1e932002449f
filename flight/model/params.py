"""Vehicle parameters of the thesis's QRBP, loaded from a hand-edited TOML file.

``load_vehicle(path=None)`` reads ``flight/model/qrbp.toml`` (or ``path``) into frozen dataclasses
and validates every field: a missing field, an unknown field (for example a unit suffix that is not
the one expected, ``mass_g`` instead of ``mass_kg``), a wrong type, a value out of its physical
range, or an inertia matrix that is not symmetric positive definite raises
:class:`flight.errors.ConfigError` naming the file and the field.

Frames and rotor numbering are documented in :mod:`flight.model.frames`.
"""

from __future__ import annotations

import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flight.errors import ConfigError

DEFAULT_PATH = Path(__file__).with_name("qrbp.toml")
SCHEMA_VERSION = 1
GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class WingParams:
    """Two identical straight wings stacked along body z (biplane).

    ``area_m2`` is the planform area of both wings together; ``gap_m`` the distance between them.
    """

    span_m: float
    chord_m: float
    area_m2: float
    gap_m: float
    quarter_chord_x_m: float
    strips_per_wing: int

    @property
    def area_per_wing_m2(self) -> float:
        return self.area_m2 / 2.0

    @property
    def aspect_ratio(self) -> float:
        return self.span_m**2 / self.area_per_wing_m2


@dataclass(frozen=True)
class AeroParams:
    table: str
    air_density_kg_m3: float
    lift_slope_per_rad: float
    broadside_cd: float
    biplane_interference: float
    slipstream_factor: float
    body_drag_area_m2: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """Cd*A per body axis of the fuselage, pods and wing edges (side drag, eq. 3.59-3.61)."""
    force_scale: float = 1.0
    """Multiplies every wing force (uncertainty studies; not in the TOML)."""


@dataclass(frozen=True)
class RotorModel:
    """Thrust map, lag and torque of one rotor (all four are alike).

    ``u1_of_total_thrust_coeffs`` is eq. 4.3 (total thrust of 4 rotors, ascending powers).
    """

    u1_of_total_thrust_coeffs: tuple[float, float, float]
    total_thrust_max_n: float
    time_constant_s: float
    torque_to_thrust_m: float
    prop_diameter_m: float
    map_voltage_v: float
    figure_of_merit: float
    drive_efficiency: float

    @property
    def disk_area_m2(self) -> float:
        return float(np.pi * (self.prop_diameter_m / 2.0) ** 2)

    @property
    def thrust_max_n(self) -> float:
        """Full-power thrust of one rotor at ``map_voltage_v``."""
        return self.total_thrust_max_n / 4.0


@dataclass(frozen=True)
class Rotor:
    """One rotor: hub position in body FRD, spin +1 (angular velocity along +x body) or -1."""

    position_frd_m: tuple[float, float, float]
    spin: int


@dataclass(frozen=True)
class BatteryParams:
    cells: int
    capacity_ah: float
    internal_resistance_ohm: float
    initial_charge: float
    cell_full_v: float
    cell_empty_v: float


@dataclass(frozen=True)
class InertiaEstimate:
    """Component list the inertia estimate is derived from (see :mod:`flight.model.inertia`)."""

    rotor_unit_mass_kg: float
    wing_mass_kg: float
    fuselage_size_m: tuple[float, float, float]


@dataclass(frozen=True)
class PixhawkParams:
    """Moment channels of the Pixhawk: the thesis's maps U(M) (eq. 4.4-4.6) or a linear channel."""

    moment_channel: str
    u2_of_moment_x_coeffs: tuple[float, ...]
    u3_of_moment_y_coeffs: tuple[float, ...]
    u4_of_moment_z_coeffs: tuple[float, ...]


MOMENT_CHANNELS = ("thesis-maps", "linear")


@dataclass(frozen=True)
class VehicleParams:
    """Everything the model needs about the vehicle. Frozen; use :meth:`scaled` for variations."""

    name: str
    mass_kg: float
    inertia_kgm2: NDArray[np.float64]
    wings: WingParams
    aero: AeroParams
    rotor_model: RotorModel
    rotors: tuple[Rotor, ...]
    battery: BatteryParams
    inertia_estimate: InertiaEstimate
    pixhawk: PixhawkParams
    source: str = "<defaults>"

    @property
    def weight_n(self) -> float:
        return self.mass_kg * GRAVITY_M_S2

    def rotor_positions_frd_m(self) -> NDArray[np.float64]:
        """(4, 3) hub positions in body FRD."""
        return np.array([r.position_frd_m for r in self.rotors], dtype=float)

    def rotor_spins(self) -> NDArray[np.float64]:
        return np.array([r.spin for r in self.rotors], dtype=float)

    def scaled(self, mass: float = 1.0, inertia: float = 1.0, aero: float = 1.0) -> VehicleParams:
        """A copy with mass, inertia and aerodynamic forces scaled (uncertainty studies).

        ``aero`` scales every wing force (``AeroParams.force_scale``).
        """
        for label, value in (("mass", mass), ("inertia", inertia)):
            if not (np.isfinite(value) and value > 0):
                raise ConfigError(f"{label} scale factor: expected a positive number, got {value}")
        if not (np.isfinite(aero) and aero >= 0):
            raise ConfigError(
                f"aero scale factor: expected a number >= 0 (0: no wings), got {aero}"
            )
        new_aero = replace(self.aero, force_scale=self.aero.force_scale * aero)
        return replace(
            self,
            mass_kg=self.mass_kg * mass,
            inertia_kgm2=self.inertia_kgm2 * inertia,
            aero=new_aero,
        )


class _Reader:
    """Typed, range-checked access to one TOML table; errors name file and dotted field."""

    def __init__(self, data: Mapping[str, Any], where: str, path: str) -> None:
        self.data = data
        self.where = where
        self.path = path
        self.used: set[str] = set()

    def _err(self, key: str, msg: str) -> ConfigError:
        dotted = f"{self.where}.{key}" if self.where else key
        return ConfigError(f"{self.path}: field '{dotted}': {msg}")

    def raw(self, key: str) -> Any:
        if key not in self.data:
            raise self._err(key, "missing")
        self.used.add(key)
        return self.data[key]

    def number(
        self, key: str, lo: float | None = None, hi: float | None = None, lo_open: bool = False
    ) -> float:
        v = self.raw(key)
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self._err(key, f"expected a number, got {v!r}")
        v = float(v)
        if not np.isfinite(v):
            raise self._err(key, f"expected a finite number, got {v}")
        if lo is not None and (v <= lo if lo_open else v < lo):
            raise self._err(key, f"expected {'>' if lo_open else '>='} {lo}, got {v}")
        if hi is not None and v > hi:
            raise self._err(key, f"expected <= {hi}, got {v}")
        return v

    def integer(self, key: str, lo: int, hi: int) -> int:
        v = self.raw(key)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self._err(key, f"expected an integer, got {v!r}")
        if not lo <= v <= hi:
            raise self._err(key, f"expected an integer in [{lo}, {hi}], got {v}")
        return v

    def string(self, key: str) -> str:
        v = self.raw(key)
        if not isinstance(v, str) or not v:
            raise self._err(key, f"expected a non-empty string, got {v!r}")
        return v

    def vector(self, key: str, n: int) -> tuple[float, ...]:
        v = self.raw(key)
        if not isinstance(v, list) or len(v) != n:
            raise self._err(key, f"expected a list of {n} numbers, got {v!r}")
        out = []
        for x in v:
            if isinstance(x, bool) or not isinstance(x, int | float) or not np.isfinite(x):
                raise self._err(key, f"expected a list of {n} finite numbers, got {v!r}")
            out.append(float(x))
        return tuple(out)

    def table(self, key: str) -> _Reader:
        v = self.raw(key)
        if not isinstance(v, dict):
            raise self._err(key, "expected a table")
        return _Reader(v, f"{self.where}.{key}" if self.where else key, self.path)

    def done(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise self._err(
                extra[0], "unknown field (misspelt, or a unit other than the one expected?)"
            )


def _inertia(r: _Reader) -> NDArray[np.float64]:
    v = r.raw("inertia_kgm2")
    ok = (
        isinstance(v, list)
        and len(v) == 3
        and all(isinstance(row, list) and len(row) == 3 for row in v)
    )
    if not ok:
        raise r._err("inertia_kgm2", "expected a 3x3 list of lists in kg m^2")
    try:
        arr = np.array(v, dtype=float)
    except (TypeError, ValueError) as err:
        raise r._err("inertia_kgm2", f"expected numbers: {err}") from err
    if not np.all(np.isfinite(arr)):
        raise r._err("inertia_kgm2", "expected finite numbers")
    if not np.allclose(arr, arr.T, atol=1e-9):
        raise r._err("inertia_kgm2", "expected a symmetric matrix")
    eig = np.linalg.eigvalsh(arr)
    if eig.min() <= 0:
        raise r._err("inertia_kgm2", f"not positive definite (eigenvalues {eig.round(6).tolist()})")
    d = np.diag(arr)
    # triangle inequality of principal moments: a physical body has I_i <= I_j + I_k
    if any(d[i] > d[(i + 1) % 3] + d[(i + 2) % 3] + 1e-12 for i in range(3)):
        raise r._err("inertia_kgm2", f"diagonal {d.tolist()} violates I_i <= I_j + I_k")
    return arr


def _wings(r: _Reader) -> WingParams:
    w = WingParams(
        span_m=r.number("span_m", 0.0, 10.0, lo_open=True),
        chord_m=r.number("chord_m", 0.0, 5.0, lo_open=True),
        area_m2=r.number("area_m2", 0.0, 50.0, lo_open=True),
        gap_m=r.number("gap_m", 0.0, 5.0, lo_open=True),
        quarter_chord_x_m=r.number("quarter_chord_x_m", -2.0, 2.0),
        strips_per_wing=r.integer("strips_per_wing", 1, 64),
    )
    r.done()
    # guards against the lab's wing area computed with the wrong chord (6x too small)
    ratio = w.area_m2 / (2.0 * w.span_m * w.chord_m)
    if not 0.7 <= ratio <= 1.1:
        raise r._err(
            "area_m2",
            f"{w.area_m2} m^2 is {ratio:.2f} x 2 x span x chord; expected the planform area of "
            "both wings (about 2 x span x chord)",
        )
    return w


def _rotor_model(r: _Reader) -> RotorModel:
    coeffs = r.vector("u1_of_total_thrust_coeffs", 3)
    m = RotorModel(
        u1_of_total_thrust_coeffs=(coeffs[0], coeffs[1], coeffs[2]),
        total_thrust_max_n=r.number("total_thrust_max_n", 0.0, 1000.0, lo_open=True),
        time_constant_s=r.number("time_constant_s", 0.0, 0.5, lo_open=True),
        torque_to_thrust_m=r.number("torque_to_thrust_m", 0.0, 1.0, lo_open=True),
        prop_diameter_m=r.number("prop_diameter_m", 0.0, 2.0, lo_open=True),
        map_voltage_v=r.number("map_voltage_v", 0.0, 100.0, lo_open=True),
        figure_of_merit=r.number("figure_of_merit", 0.0, 1.0, lo_open=True),
        drive_efficiency=r.number("drive_efficiency", 0.0, 1.0, lo_open=True),
    )
    r.done()
    if m.torque_to_thrust_m > 0.05:
        raise r._err(
            "torque_to_thrust_m",
            f"{m.torque_to_thrust_m} m is not a torque-to-thrust ratio of a small propeller "
            "(about 0.01 m); a thrust coefficient (e.g. 0.10) is not a length in metres",
        )
    c0, c1, c2 = m.u1_of_total_thrust_coeffs
    t_max = m.total_thrust_max_n
    slope_end = c1 + 2 * c2 * t_max
    if c1 <= 0 or slope_end <= 0 or not 0 <= c0 < 1:
        raise r._err(
            "u1_of_total_thrust_coeffs",
            "expected U1(T) increasing on [0, total_thrust_max_n] with 0 <= U1(0) < 1",
        )
    if c0 + c1 * t_max + c2 * t_max**2 > 1.0:
        raise r._err("total_thrust_max_n", "U1(total_thrust_max_n) exceeds 1")
    return m


def _rotors(raw: Any, path: str) -> tuple[Rotor, ...]:
    if not isinstance(raw, list) or len(raw) != 4:
        raise ConfigError(
            f"{path}: field 'rotors': expected 4 [[rotors]] tables (quad), got {raw!r}"
        )
    rotors = []
    for i, item in enumerate(raw):
        if not isinstance(item, dict):
            raise ConfigError(f"{path}: field 'rotors[{i}]': expected a table")
        r = _Reader(item, f"rotors[{i}]", path)
        pos = r.vector("position_frd_m", 3)
        spin = r.raw("spin")
        if spin not in (1, -1) or isinstance(spin, bool):
            raise r._err("spin", f"expected +1 or -1, got {spin!r}")
        r.done()
        rotors.append(Rotor((pos[0], pos[1], pos[2]), int(spin)))
    if sum(r.spin for r in rotors) != 0:
        raise ConfigError(f"{path}: field 'rotors': expected two rotors of each spin direction")
    return tuple(rotors)


def _battery(r: _Reader) -> BatteryParams:
    b = BatteryParams(
        cells=r.integer("cells", 1, 14),
        capacity_ah=r.number("capacity_ah", 0.0, 100.0, lo_open=True),
        internal_resistance_ohm=r.number("internal_resistance_ohm", 0.0, 1.0),
        initial_charge=r.number("initial_charge", 0.0, 1.0),
        cell_full_v=r.number("cell_full_v", 0.0, 5.0, lo_open=True),
        cell_empty_v=r.number("cell_empty_v", 0.0, 5.0, lo_open=True),
    )
    r.done()
    if b.cell_empty_v >= b.cell_full_v:
        raise r._err("cell_empty_v", "expected below cell_full_v")
    return b


def _drag_areas(r: _Reader) -> tuple[float, float, float]:
    v = r.vector("body_drag_area_m2", 3)
    if min(v) < 0 or max(v) > 1.0:
        raise r._err("body_drag_area_m2", f"expected three areas in [0, 1] m^2, got {list(v)}")
    return (v[0], v[1], v[2])


def _pixhawk(r: _Reader) -> PixhawkParams:
    channel = r.string("moment_channel")
    if channel not in MOMENT_CHANNELS:
        raise r._err("moment_channel", f"expected one of {MOMENT_CHANNELS}, got {channel!r}")
    maps = {}
    for key in ("u2_of_moment_x_coeffs", "u3_of_moment_y_coeffs", "u4_of_moment_z_coeffs"):
        coeffs = r.vector(key, 4)
        if coeffs[1] <= 0:
            raise r._err(key, "expected a positive slope at zero moment (coefficient 1)")
        maps[key] = coeffs
    r.done()
    return PixhawkParams(channel, **maps)


def parse_vehicle(data: Mapping[str, Any], path: str = "<memory>") -> VehicleParams:
    """Validate a parsed TOML document into :class:`VehicleParams`."""
    top = _Reader(data, "", path)
    version = top.integer("schema_version", 1, 1000)
    if version != SCHEMA_VERSION:
        raise top._err("schema_version", f"expected {SCHEMA_VERSION}, got {version}")
    name = top.string("name")
    body = top.table("body")
    mass = body.number("mass_kg", 0.0, 1000.0, lo_open=True)
    inertia = _inertia(body)
    body.done()
    est = top.table("inertia_estimate")
    size = est.vector("fuselage_size_m", 3)
    estimate = InertiaEstimate(
        rotor_unit_mass_kg=est.number("rotor_unit_mass_kg", 0.0, 100.0),
        wing_mass_kg=est.number("wing_mass_kg", 0.0, 100.0),
        fuselage_size_m=(size[0], size[1], size[2]),
    )
    est.done()
    wings = _wings(top.table("wings"))
    ar = top.table("aero")
    aero = AeroParams(
        table=ar.string("table"),
        air_density_kg_m3=ar.number("air_density_kg_m3", 0.0, 5.0, lo_open=True),
        lift_slope_per_rad=ar.number("lift_slope_per_rad", 0.0, 2 * np.pi, lo_open=True),
        broadside_cd=ar.number("broadside_cd", 0.0, 3.0, lo_open=True),
        biplane_interference=ar.number("biplane_interference", 0.0, 1.0, lo_open=True),
        slipstream_factor=ar.number("slipstream_factor", 0.0, 3.0),
        body_drag_area_m2=_drag_areas(ar),
    )
    ar.done()
    rotor_model = _rotor_model(top.table("rotor_model"))
    rotors = _rotors(top.raw("rotors"), path)
    battery = _battery(top.table("battery"))
    pixhawk = _pixhawk(top.table("pixhawk"))
    top.done()
    if 4 * rotor_model.thrust_max_n <= mass * GRAVITY_M_S2:
        raise ConfigError(
            f"{path}: field 'rotor_model.total_thrust_max_n': {rotor_model.total_thrust_max_n} N "
            f"cannot lift the mass {mass} kg"
        )
    return VehicleParams(
        name=name,
        mass_kg=mass,
        inertia_kgm2=inertia,
        wings=wings,
        aero=aero,
        rotor_model=rotor_model,
        rotors=rotors,
        battery=battery,
        inertia_estimate=estimate,
        pixhawk=pixhawk,
        source=path,
    )


def load_vehicle(path: str | Path | None = None) -> VehicleParams:
    """Load and validate a vehicle TOML (default: ``flight/model/qrbp.toml``).

    Raises
    ------
    ConfigError
        The file is missing, not TOML, or a field is missing / unknown / of the wrong type or range.
    """
    p = Path(path) if path is not None else DEFAULT_PATH
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(f"{p}: not a UTF-8 text file (byte {err.start})") from err
    except OSError as err:
        raise ConfigError(f"{p}: cannot read vehicle file: {err.strerror}") from err
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{p}: not valid TOML: {err}") from err
    return parse_vehicle(data, str(p))
