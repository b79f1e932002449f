"""Rig descriptions: hand-edited TOML (``bench/rigs/*.toml``) loaded into frozen dataclasses.

A rig says which load cells exist (rotor, axis, CAN id, lever arms, counts-to-force calibration),
how the rotors are measured (``layout = "per-rotor"``: one thrust cell, optionally one torque cell,
per rotor, all read at once; ``layout = "moved"``: the thesis's lever, one thrust cell and one torque
cell that the operator moves from rotor to rotor), the safety limits, the timing of every point
(settle, averaging), the slew-rate limit of the inputs and the battery-voltage window.

Lever geometry (thesis Ch. 4.2.1, Fig. 4.4): a thrust cell presses on a lever at ``lever_arm_m`` from
the fulcrum while the rotor sits at ``rotor_arm_m``; thrust = F_cell * lever_arm_m / rotor_arm_m
(the thesis made both 0.28 m so the scale reads the thrust). A torque cell sits at ``lever_arm_m``
from the motor axis: reaction torque = F_cell * lever_arm_m (0.085 m in the thesis).

Inconsistent rigs are refused with :class:`flight.errors.ConfigError` naming the file and field.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from flight.errors import ConfigError

RIGS_DIR = Path(__file__).resolve().parent / "rigs"
Axis = Literal["thrust", "torque"]
Layout = Literal["per-rotor", "moved"]
MOVED_ROTOR = 0
"""``rotor = 0`` marks a cell the operator moves from rotor to rotor."""


@dataclass(frozen=True, slots=True)
class LoadCell:
    """One load cell and how its counts become a force and then a thrust or torque.

    ``newton_per_count`` and ``zero_counts`` are the counts-to-force calibration
    (force_n = (counts - zero_counts) * newton_per_count); ``qrbp bench calibrate`` refits them.
    ``sign`` (+1/-1) orients the cell: the quantity reported is the thrust along the rotor axis
    (positive pushing the vehicle forward, +x^J = -z^P) and the reaction torque about z^P (the axis
    of M_z^P, as ``flight.sim.LoadCells`` reports it). Cells read both signs, so a moved torque cell
    mounted the same way on every rotor needs no SIGN(i) table (Alg. 4.2.4).
    """

    name: str
    rotor: int
    axis: Axis
    can_id: int
    lever_arm_m: float
    rotor_arm_m: float
    newton_per_count: float
    zero_counts: int
    sign: int
    capacity_n: float

    def force_n(self, counts: float) -> float:
        """Force on the cell from raw counts."""
        return (counts - self.zero_counts) * self.newton_per_count

    def quantity_from_force(self, force_n: float) -> float:
        """Thrust (N) or reaction torque (N m) at the rotor from the force on the cell."""
        if self.axis == "thrust":
            return self.sign * force_n * self.lever_arm_m / self.rotor_arm_m
        return self.sign * force_n * self.lever_arm_m

    def force_from_quantity(self, quantity: float) -> float:
        """Inverse of :meth:`quantity_from_force` (the simulated stand uses it)."""
        if self.axis == "thrust":
            return self.sign * quantity * self.rotor_arm_m / self.lever_arm_m
        return self.sign * quantity / self.lever_arm_m

    @property
    def unit(self) -> str:
        return "N" if self.axis == "thrust" else "N m"

    @property
    def quantity_name(self) -> str:
        return "thrust_n" if self.axis == "thrust" else "torque_nm"


@dataclass(frozen=True, slots=True)
class CanConfig:
    """Where the cells are: ``channel`` is ``interface:channel`` (see bench.devices.can_loadcell)."""

    channel: str
    bitrate: int
    frame_rate_hz: float


@dataclass(frozen=True, slots=True)
class Timing:
    """Per-point timing: wait ``settle_s`` after the inputs reach their target, then average
    ``average_s``; a sensor silent for ``stale_after_s`` stops the run; ``prompt_estimate_s`` is the
    operator time assumed by the duration prediction for a Prompt step."""

    settle_s: float
    average_s: float
    stale_after_s: float
    prompt_estimate_s: float


@dataclass(frozen=True, slots=True)
class Limits:
    """Safety limits, checked before each step (commands) and during it (readings).

    ``max_u1`` and ``max_u_moment`` bound the commanded inputs; thrust, torque, current and
    temperature bound the readings (current and temperature only where a source reports them);
    ``min_voltage_v``/``max_voltage_v`` are hard limits (abort), unlike the battery window.
    """

    max_u1: float
    max_u_moment: float
    max_thrust_n: float
    max_torque_nm: float
    max_current_a: float
    min_voltage_v: float
    max_voltage_v: float
    max_temperature_c: float


@dataclass(frozen=True, slots=True)
class BatteryWindow:
    """Measure only while min_v <= battery <= max_v; outside, suspend (outputs zero) until the
    voltage is back inside by ``resume_margin_v`` or ``max_wait_s`` passes (then abort)."""

    min_v: float
    max_v: float
    resume_margin_v: float
    max_wait_s: float

    def contains(self, voltage_v: float) -> bool:
        return self.min_v <= voltage_v <= self.max_v

    def resumable(self, voltage_v: float) -> bool:
        m = self.resume_margin_v
        return self.min_v + m <= voltage_v <= self.max_v - m


@dataclass(frozen=True, slots=True)
class SimSupply:
    """How the simulated stand is powered: a bench supply of ``supply_v`` behind
    ``resistance_ohm`` instead of the vehicle's battery (None: the vehicle's battery model)."""

    supply_v: float | None
    resistance_ohm: float


@dataclass(frozen=True, slots=True)
class Rig:
    """A complete, validated rig description."""

    name: str
    description: str
    layout: Layout
    rotors: int
    cells: tuple[LoadCell, ...]
    can: CanConfig
    timing: Timing
    limits: Limits
    battery: BatteryWindow
    slew_rate_per_s: float
    source: str
    sim: SimSupply = SimSupply(None, 0.0)

    def cells_for(self, axis: Axis) -> tuple[LoadCell, ...]:
        return tuple(c for c in self.cells if c.axis == axis)

    def cell(self, rotor: int, axis: Axis) -> LoadCell | None:
        """The cell measuring ``axis`` of ``rotor`` (the moved cell for a moved rig)."""
        want = MOVED_ROTOR if self.layout == "moved" else rotor
        return next((c for c in self.cells if c.rotor == want and c.axis == axis), None)

    def has_axis(self, axis: Axis) -> bool:
        return any(c.axis == axis for c in self.cells)

    def with_timing(self, timing: Timing) -> Rig:
        """The same rig with other timing (benchmarks scale the thesis timing)."""
        return _replace(self, timing=timing)

    def with_cells(self, cells: tuple[LoadCell, ...]) -> Rig:
        return _replace(self, cells=cells)


def _replace(rig: Rig, **changes: Any) -> Rig:
    import dataclasses

    return dataclasses.replace(rig, **changes)


def rig_path(name_or_path: str | Path) -> Path:
    """A rig file by path, or by name from ``bench/rigs`` (``sim-4cell`` -> sim-4cell.toml)."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    return RIGS_DIR / f"{name_or_path}.toml"


def available_rigs() -> list[str]:
    return sorted(p.stem for p in RIGS_DIR.glob("*.toml"))


def load_rig(name_or_path: str | Path = "sim-4cell") -> Rig:
    """Load and validate a rig description.

    Parameters
    ----------
    name_or_path
        A path to a TOML file or the name of a rig in ``bench/rigs``.

    Raises
    ------
    ConfigError
        Missing file, missing field, wrong type or inconsistent values (message names the field).
    """
    path = rig_path(name_or_path)
    if not path.is_file():
        raise ConfigError(
            f"rig file {path} not found (known rigs: {', '.join(available_rigs()) or 'none'})"
        )
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not a UTF-8 text file (byte {err.start})") from err
    except OSError as err:
        raise ConfigError(f"{path}: cannot read rig file ({err.strerror})") from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{path}: not valid TOML: {err}") from err
    return parse_rig(raw, str(path))


class _Table:
    """Typed field access to one TOML table with messages naming file and field."""

    def __init__(self, raw: Any, where: str, source: str) -> None:
        if not isinstance(raw, dict):
            raise ConfigError(f"{source}: [{where}] must be a table")
        self.raw, self.where, self.source = raw, where, source

    def _get(self, key: str, default: Any) -> Any:
        if key in self.raw:
            return self.raw[key]
        if default is _REQUIRED:
            raise ConfigError(f"{self.source}: missing field {self.where}.{key}")
        return default

    def num(self, key: str, default: Any = None, *, lo: float | None = None, hi=None) -> float:
        value = self._get(key, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{self.source}: {self.where}.{key} = {value!r}: expected a number")
        if not math.isfinite(value):
            raise ConfigError(
                f"{self.source}: {self.where}.{key} = {value!r}: expected a finite number"
            )
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise ConfigError(
                f"{self.source}: {self.where}.{key} = {value!r}: expected a value in "
                f"[{lo if lo is not None else '-inf'}, {hi if hi is not None else 'inf'}]"
            )
        return float(value)

    def integer(self, key: str, default: Any = None, *, lo: int | None = None, hi=None) -> int:
        value = self._get(key, _REQUIRED if default is None else default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{self.source}: {self.where}.{key} = {value!r}: expected an integer")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise ConfigError(
                f"{self.source}: {self.where}.{key} = {value!r}: expected an integer in [{lo}, {hi}]"
            )
        return value

    def text(self, key: str, default: Any = None, *, choices: tuple[str, ...] = ()) -> str:
        value = self._get(key, _REQUIRED if default is None else default)
        if not isinstance(value, str):
            raise ConfigError(f"{self.source}: {self.where}.{key} = {value!r}: expected a string")
        if choices and value not in choices:
            raise ConfigError(
                f"{self.source}: {self.where}.{key} = {value!r}: expected one of {', '.join(choices)}"
            )
        return value

    def table(self, key: str) -> _Table:
        return _Table(self._get(key, _REQUIRED), f"{key}", self.source)


_REQUIRED = object()
GRAM_N = 9.80665e-3


def parse_rig(raw: dict[str, Any], source: str = "<rig>") -> Rig:
    """Validate a parsed TOML document into a :class:`Rig` (see :func:`load_rig`)."""
    top = _Table(raw, "", source)
    head = top.table("rig")
    layout = head.text("layout", choices=("per-rotor", "moved"))
    rotors = head.integer("rotors", 4, lo=1, hi=16)
    can_t = top.table("can")
    can = CanConfig(
        channel=can_t.text("channel"),
        bitrate=can_t.integer("bitrate", 1_000_000, lo=10_000, hi=8_000_000),
        frame_rate_hz=can_t.num("frame_rate_hz", 100.0, lo=1.0, hi=5000.0),
    )
    tim = top.table("timing")
    timing = Timing(
        settle_s=tim.num("settle_s", lo=0.0),
        average_s=tim.num("average_s", lo=0.0),
        stale_after_s=tim.num("stale_after_s", 0.25, lo=0.001),
        prompt_estimate_s=tim.num("prompt_estimate_s", 30.0, lo=0.0),
    )
    lim = top.table("limits")
    limits = Limits(
        max_u1=lim.num("max_u1", 1.0, lo=0.0, hi=1.0),
        max_u_moment=lim.num("max_u_moment", 0.5, lo=0.0, hi=0.5),
        max_thrust_n=lim.num("max_thrust_n", lo=0.0),
        max_torque_nm=lim.num("max_torque_nm", lo=0.0),
        max_current_a=lim.num("max_current_a", lo=0.0),
        min_voltage_v=lim.num("min_voltage_v", lo=0.0),
        max_voltage_v=lim.num("max_voltage_v", lo=0.0),
        max_temperature_c=lim.num("max_temperature_c", lo=-50.0, hi=250.0),
    )
    bat = top.table("battery")
    battery = BatteryWindow(
        min_v=bat.num("min_v", lo=0.0),
        max_v=bat.num("max_v", lo=0.0),
        resume_margin_v=bat.num("resume_margin_v", 0.1, lo=0.0),
        max_wait_s=bat.num("max_wait_s", 600.0, lo=0.0),
    )
    slew = top.table("slew").num("max_rate_per_s", lo=1e-3)
    cells_raw = raw.get("cell")
    if not isinstance(cells_raw, list) or not cells_raw:
        raise ConfigError(f"{source}: no [[cell]] tables: a rig needs at least one load cell")
    cells = tuple(_parse_cell(c, i, source) for i, c in enumerate(cells_raw))
    sim = SimSupply(None, 0.0)
    if "sim" in raw:
        st = top.table("sim")
        sim = SimSupply(
            supply_v=st.num("supply_v", lo=1.0, hi=100.0) if "supply_v" in st.raw else None,
            resistance_ohm=st.num("supply_resistance_ohm", 0.002, lo=0.0, hi=1.0),
        )
    rig = Rig(
        name=head.text("name"),
        description=head.text("description", ""),
        layout=layout,  # type: ignore[arg-type]
        rotors=rotors,
        cells=cells,
        can=can,
        timing=timing,
        limits=limits,
        battery=battery,
        slew_rate_per_s=slew,
        source=source,
        sim=sim,
    )
    _check_consistency(rig)
    return rig


def _parse_cell(raw: Any, index: int, source: str) -> LoadCell:
    t = _Table(raw, f"cell[{index}]", source)
    axis = t.text("axis", choices=("thrust", "torque"))
    lever = t.num("lever_arm_m", lo=1e-4, hi=10.0)
    rotor_arm = t.num("rotor_arm_m", lever if axis == "thrust" else 1.0, lo=1e-4, hi=10.0)
    sign = t.integer("sign", 1, lo=-1, hi=1)
    if sign == 0:
        raise ConfigError(f"{source}: cell[{index}].sign = 0: expected +1 or -1")
    npc = t.num("newton_per_count", GRAM_N * 0.1)
    if npc == 0.0:
        raise ConfigError(f"{source}: cell[{index}].newton_per_count = 0: expected non-zero")
    return LoadCell(
        name=t.text("name", f"cell{index}"),
        rotor=t.integer("rotor", lo=0, hi=16),
        axis=axis,  # type: ignore[arg-type]
        can_id=t.integer("can_id", lo=1, hi=0x7FF),
        lever_arm_m=lever,
        rotor_arm_m=rotor_arm,
        newton_per_count=npc,
        zero_counts=t.integer("zero_counts", 0),
        sign=sign,
        capacity_n=t.num("capacity_n", 50.0, lo=0.0),
    )


def _check_consistency(rig: Rig) -> None:
    src = rig.source

    def fail(msg: str) -> None:
        raise ConfigError(f"{src}: {msg}")

    ids = [c.can_id for c in rig.cells]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        fail(f"cell.can_id {', '.join(hex(i) for i in dup)} used by more than one cell")
    names = [c.name for c in rig.cells]
    if len(set(names)) != len(names):
        fail("cell.name values must be unique")
    keys = [(c.rotor, c.axis) for c in rig.cells]
    if len(set(keys)) != len(keys):
        fail("two cells measure the same rotor and axis")
    if rig.layout == "moved":
        bad = [c.name for c in rig.cells if c.rotor != MOVED_ROTOR]
        if bad:
            fail(f"layout 'moved' needs rotor = 0 on every cell, not on {', '.join(bad)}")
    else:
        bad = [c.name for c in rig.cells if not 1 <= c.rotor <= rig.rotors]
        if bad:
            fail(f"cell.rotor of {', '.join(bad)} outside 1..{rig.rotors}")
        for axis in ("thrust", "torque"):
            have = {c.rotor for c in rig.cells if c.axis == axis}
            if have and have != set(range(1, rig.rotors + 1)):
                missing = sorted(set(range(1, rig.rotors + 1)) - have)
                fail(f"layout 'per-rotor': no {axis} cell for rotor(s) {missing}")
    if not rig.has_axis("thrust"):
        fail("no thrust cell: every plan needs one")
    lim, bat = rig.limits, rig.battery
    if lim.min_voltage_v >= lim.max_voltage_v:
        fail(f"limits.min_voltage_v {lim.min_voltage_v} must be below max_voltage_v")
    if bat.min_v >= bat.max_v:
        fail(f"battery.min_v {bat.min_v} must be below battery.max_v {bat.max_v}")
    if not (lim.min_voltage_v <= bat.min_v and bat.max_v <= lim.max_voltage_v):
        fail(
            f"battery window [{bat.min_v}, {bat.max_v}] V must lie inside the voltage limits "
            f"[{lim.min_voltage_v}, {lim.max_voltage_v}] V"
        )
    if 2 * bat.resume_margin_v >= bat.max_v - bat.min_v:
        fail("battery.resume_margin_v leaves no voltage to resume in")
    if rig.timing.stale_after_s * rig.can.frame_rate_hz < 2:
        fail(
            f"timing.stale_after_s {rig.timing.stale_after_s} s is shorter than two CAN frames at "
            f"{rig.can.frame_rate_hz} Hz"
        )
    for c in rig.cells:
        full_scale = c.capacity_n
        need = (
            abs(c.force_from_quantity(lim.max_thrust_n))
            if c.axis == "thrust"
            else abs(c.force_from_quantity(lim.max_torque_nm))
        )
        if need > full_scale:
            fail(
                f"cell {c.name}: the {c.axis} limit needs {need:.1f} N on the cell, above its "
                f"capacity_n {full_scale:.1f} N (lower the limit or use a bigger cell)"
            )
