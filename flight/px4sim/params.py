"""The simulated vehicle's parameters: PX4 names, types and defaults; saved per vehicle.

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


PX4_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("SYS_AUTOSTART", True, 4020, "airframe (simulated quad-rotor biplane tail-sitter)"),
    ParamSpec("MAV_SYS_ID", True, 1, "MAVLink system id"),
    ParamSpec("MAV_TYPE", True, 20, "MAV_TYPE_VTOL_TAILSITTER_QUADROTOR"),
    ParamSpec(
        "COM_DISARM_PRFLT", False, 10.0, "s; disarm when armed this long without take-off; <0 off"
    ),
    ParamSpec("COM_DISARM_LAND", False, 2.0, "s; disarm this long after landing; <0 off"),
    ParamSpec("COM_OF_LOSS_T", False, 1.0, "s; offboard setpoint loss before the failsafe"),
    ParamSpec(
        "COM_OBL_RC_ACT", True, 4, "offboard-loss action: 0/1/5 hold, 2/4 land, 3 RTL, 6/7 disarm"
    ),
    ParamSpec(
        "COM_FLTMODE1", True, -1, "RC flight mode slot 1 (-1 unassigned); exercises negative INT32"
    ),
    ParamSpec("COM_MOT_TEST_EN", True, 1, "motor test commands allowed"),
    ParamSpec("COM_ARM_WO_GPS", True, 1, "allow arming without a global position"),
    ParamSpec(
        "MPC_THR_HOVER",
        False,
        0.48,
        "U1 that hovers (0.48 on the QRBP model, full battery); the position loop feed-forward",
    ),
    ParamSpec("MPC_XY_CRUISE", False, 1.0, "m/s; horizontal speed of missions and RTL"),
    ParamSpec("MPC_Z_V_AUTO_UP", False, 1.0, "m/s; climb speed in auto modes"),
    ParamSpec("MPC_LAND_SPEED", False, 0.5, "m/s; descent speed of LAND"),
    ParamSpec(
        "MPC_TILTMAX_AIR", False, 35.0, "deg; tilt limit of the internal position controller"
    ),
    ParamSpec("MIS_TAKEOFF_ALT", False, 2.0, "m; take-off altitude above home"),
    ParamSpec("NAV_ACC_RAD", False, 0.3, "m; waypoint acceptance radius"),
    ParamSpec("RTL_RETURN_ALT", False, 3.0, "m; RTL altitude above home"),
    ParamSpec("BAT_N_CELLS", True, 6, "battery cells in series (the thesis vehicle: 6S)"),
    ParamSpec("BAT_LOW_THR", False, 0.15, "battery fraction below which arming is refused"),
    ParamSpec(
        "THR_MDL_FAC", False, 0.3, "PX4 thrust curve factor (informational; the model has its own)"
    ),
    ParamSpec("SDLOG_MODE", True, 0, "logging (informational)"),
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
