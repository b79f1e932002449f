"""The simulated vehicle's parameters: PX4 names, types, defaults and ranges; saved per vehicle.

``PX4_PARAMS`` is also the ground station's metadata table (unit, range, description), PX4's
parameter reference for these names: PX4 itself stores any value it is sent (the range is for the
ground station to enforce, as QGroundControl does), and so does this vehicle. Where the QRBP
default lies outside PX4's documented range, the range is widened to include it (noted per entry).

Only parameters the simulated autopilot acts on (or that tools commonly read) exist; an unknown name
gets no reply, as PX4 does. INT32 values travel bytewise in PARAM_VALUE's float field
(:func:`flight.link.px4.int32_to_wire`). With a file, every set is written atomically (temp file +
``os.replace``), so a vehicle keeps its parameters across restarts like PX4's flash.
"""

from __future__ import annotations

import json
import math
import threading
from dataclasses import dataclass
from pathlib import Path

from flight.atomic_write import atomic_write_text
from flight.errors import ConfigError
from flight.link.px4 import MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32


@dataclass(frozen=True, slots=True)
class ParamSpec:
    name: str
    is_int: bool
    default: float | int
    doc: str
    min: float = -math.inf
    max: float = math.inf
    unit: str = ""


PX4_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "SYS_AUTOSTART",
        True,
        4020,
        "airframe (simulated quad-rotor biplane tail-sitter)",
        0,
        9999999,
    ),
    ParamSpec("MAV_SYS_ID", True, 1, "MAVLink system id", 1, 250),
    ParamSpec("MAV_TYPE", True, 20, "MAV_TYPE_VTOL_TAILSITTER_QUADROTOR", 0, 22),
    ParamSpec(
        "COM_DISARM_PRFLT",
        False,
        10.0,
        "disarm when armed this long without take-off; <0 off",
        -1.0,
        20.0,
        "s",
    ),
    ParamSpec(
        "COM_DISARM_LAND", False, 2.0, "disarm this long after landing; <0 off", -1.0, 20.0, "s"
    ),
    ParamSpec(
        "COM_OF_LOSS_T", False, 1.0, "offboard setpoint loss before the failsafe", 0.0, 60.0, "s"
    ),
    ParamSpec(
        "COM_OBL_RC_ACT",
        True,
        4,
        "offboard-loss action: 0/1/5 hold, 2/4 land, 3 RTL, 6/7 disarm",
        0,
        7,
    ),
    ParamSpec(
        "COM_FLTMODE1",
        True,
        -1,
        "RC flight mode slot 1 (-1 unassigned); exercises negative INT32",
        -1,
        17,
    ),
    ParamSpec("COM_MOT_TEST_EN", True, 1, "motor test commands allowed (0/1)", 0, 1),
    ParamSpec("COM_ARM_WO_GPS", True, 1, "allow arming without a global position (0/1)", 0, 1),
    ParamSpec(
        "MPC_THR_HOVER",
        False,
        0.48,
        "U1 that hovers (0.48 on the QRBP model, full battery); the position loop feed-forward",
        0.1,
        0.8,
        "norm",
    ),
    ParamSpec(
        "MPC_XY_CRUISE",
        False,
        1.0,
        "horizontal speed of missions and RTL (PX4: 3..20; widened for the 1 m/s default)",
        0.5,
        20.0,
        "m/s",
    ),
    ParamSpec("MPC_Z_V_AUTO_UP", False, 1.0, "climb speed in auto modes", 0.5, 8.0, "m/s"),
    ParamSpec(
        "MPC_LAND_SPEED",
        False,
        0.5,
        "descent speed of LAND (PX4: from 0.6; widened for the 0.5 m/s default)",
        0.2,
        3.0,
        "m/s",
    ),
    ParamSpec(
        "MPC_TILTMAX_AIR",
        False,
        35.0,
        "tilt limit of the internal position controller",
        20.0,
        89.0,
        "deg",
    ),
    ParamSpec("MIS_TAKEOFF_ALT", False, 2.0, "take-off altitude above home", 0.0, 80.0, "m"),
    ParamSpec("NAV_ACC_RAD", False, 0.3, "waypoint acceptance radius", 0.05, 200.0, "m"),
    ParamSpec("RTL_RETURN_ALT", False, 3.0, "RTL altitude above home", 0.0, 150.0, "m"),
    ParamSpec("BAT_N_CELLS", True, 6, "battery cells in series (the thesis vehicle: 6S)", 1, 16),
    ParamSpec(
        "BAT_LOW_THR",
        False,
        0.15,
        "battery fraction below which arming is refused",
        0.12,
        0.5,
        "norm",
    ),
    ParamSpec(
        "THR_MDL_FAC",
        False,
        0.3,
        "PX4 thrust curve factor (informational; the model has its own)",
        0.0,
        1.0,
    ),
    ParamSpec("SDLOG_MODE", True, 0, "logging (informational)", -1, 4),
)


class ParamStore:
    """Thread-safe parameter table with PX4's wire encoding and optional persistence."""

    def __init__(self, path: str | Path | None = None, specs: tuple[ParamSpec, ...] = PX4_PARAMS):
        self._specs = {s.name: s for s in specs}
        self._names = [s.name for s in specs]
        self._values: dict[str, float | int] = {s.name: s.default for s in specs}
        self._path = Path(path) if path is not None else None
        self._lock = threading.Lock()
        if self._path is not None and self._path.exists():
            self._load(self._path)

    def _load(self, path: Path) -> None:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except UnicodeDecodeError as err:
            raise ConfigError(f"{path}: not a UTF-8 text file (byte {err.start})") from err
        except (OSError, json.JSONDecodeError) as err:
            raise ConfigError(f"{path}: cannot read parameters ({err})") from err
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: expected a JSON object name -> value")
        for name, value in data.items():
            spec = self._specs.get(name)
            if spec is None:
                raise ConfigError(f"{path}: unknown parameter {name!r}")
            if not isinstance(value, int | float) or isinstance(value, bool):
                raise ConfigError(f"{path}: parameter {name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ConfigError(f"{path}: parameter {name} must be finite, got {value!r}")
            if spec.is_int and int(value) != value:
                raise ConfigError(f"{path}: parameter {name} is INT32, got {value!r}")
            self._values[name] = int(value) if spec.is_int else float(value)

    def _save(self) -> None:
        if self._path is None:
            return
        atomic_write_text(self._path, json.dumps(self._values, indent=1, sort_keys=True))

    def __len__(self) -> int:
        return len(self._names)

    def names(self) -> list[str]:
        return list(self._names)

    def has(self, name: str) -> bool:
        return name in self._specs

    def index(self, name: str) -> int:
        return self._names.index(name)

    def name_at(self, index: int) -> str | None:
        return self._names[index] if 0 <= index < len(self._names) else None

    def is_int(self, name: str) -> bool:
        return self._specs[name].is_int

    def param_type(self, name: str) -> int:
        return MAV_PARAM_TYPE_INT32 if self._specs[name].is_int else MAV_PARAM_TYPE_REAL32

    def get(self, name: str) -> float | int:
        with self._lock:
            return self._values[name]

    def get_float(self, name: str) -> float:
        return float(self.get(name))

    def set(self, name: str, value: float | int) -> float | int:
        """Set (coercing to the parameter's type) and persist; returns the stored value."""
        spec = self._specs[name]
        if spec.is_int:
            stored: float | int = int(value)
        else:
            stored = float(value)
            if not math.isfinite(stored):
                raise ConfigError(f"parameter {name}: expected a finite number, got {value!r}")
        with self._lock:
            self._values[name] = stored
            self._save()
        return stored
