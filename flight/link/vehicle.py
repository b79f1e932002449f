"""The ``Vehicle`` protocol: what plans, runners and the UI see of an autopilot.

Two implementations satisfy it (pymavlink and MAVSDK) and one contract test suite checks both
against ``qrbp sim`` (and against hardware when a URL is given). Calls are synchronous and
thread-safe; telemetry arrives on a background thread and is read with :meth:`Vehicle.latest`
or pushed to subscribers.
"""

from __future__ import annotations

import enum
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from flight.types import ActuatorInputs, StateEstimate


class FlightMode(enum.Enum):
    """PX4 main modes (and AUTO sub-modes) that qrbp uses."""

    MANUAL = "MANUAL"
    STABILIZED = "STABILIZED"
    ALTCTL = "ALTCTL"
    POSCTL = "POSCTL"
    OFFBOARD = "OFFBOARD"
    HOLD = "AUTO.LOITER"
    MISSION = "AUTO.MISSION"
    LAND = "AUTO.LAND"
    RTL = "AUTO.RTL"
    TAKEOFF = "AUTO.TAKEOFF"
    UNKNOWN = "UNKNOWN"


@dataclass(frozen=True, slots=True)
class Health:
    """Autopilot health as reported by HEARTBEAT / SYS_STATUS / BATTERY_STATUS."""

    heartbeat_age_s: float
    armed: bool
    mode: FlightMode
    prearm_ok: bool
    sensors_ok: bool
    battery_v: float
    battery_remaining: float  # 0..1, NaN when unknown
    link_quality: float  # 0..1 (fraction of expected messages received)


@dataclass(frozen=True, slots=True)
class Telemetry:
    """One telemetry sample: the estimate plus when it was received on our clock."""

    est: StateEstimate
    received_monotonic_s: float
    armed: bool
    mode: FlightMode


@dataclass(frozen=True, slots=True)
class MissionItem:
    """A waypoint in local NED metres relative to home (converted to MISSION_ITEM_INT)."""

    north_m: float
    east_m: float
    down_m: float
    hold_s: float = 0.0


@dataclass(frozen=True, slots=True)
class ParamInfo:
    """One parameter as the vehicle reports it (PARAM_VALUE): decoded value and MAV_PARAM_TYPE."""

    name: str
    value: float | int
    param_type: int  # MAV_PARAM_TYPE (6 INT32, 9 REAL32 on PX4)
    index: int


class Vehicle(Protocol):
    def connect(self, timeout_s: float = 10.0) -> None: ...

    def close(self) -> None: ...

    def health(self) -> Health: ...

    def arm(self, timeout_s: float = 3.0) -> None: ...

    def disarm(self, force: bool = False, timeout_s: float = 3.0) -> None: ...

    def set_mode(self, mode: FlightMode, timeout_s: float = 3.0) -> None: ...

    def send_actuator_controls(self, u: ActuatorInputs) -> None: ...

    def latest(self) -> Telemetry | None: ...

    def subscribe(self, callback: Callable[[Telemetry], None]) -> Callable[[], None]:
        """Call ``callback`` for every new sample; returns an unsubscribe function."""
        ...

    def get_param(self, name: str, timeout_s: float = 3.0) -> float | int: ...

    def set_param(self, name: str, value: float | int, timeout_s: float = 3.0) -> None: ...

    def upload_mission(self, items: Sequence[MissionItem], timeout_s: float = 10.0) -> None: ...

    def download_mission(self, timeout_s: float = 10.0) -> list[MissionItem]: ...

    def clear_mission(self, timeout_s: float = 5.0) -> None: ...
