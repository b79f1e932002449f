"""PX4's conventions on the DDS bridge, shared by the client backend and the simulated vehicle.

Numbers are read from the vendored ``.msg`` constants (so they cannot drift from the
definitions): navigation states, arming states, command ids and results. Commands are MAVLink's
(``VehicleCommand`` follows COMMAND_LONG: 400 arm/disarm, 176 set mode with PX4's main/sub mode
in param2/param3), results MAVLink's MAV_RESULT.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from flight.link import px4
from flight.link.dds.topics import DEFAULT_PX4_VERSION, message_def
from flight.link.dds.types import zero_sample
from flight.link.vehicle import FlightMode

_STATUS = message_def("VehicleStatus").constants
_COMMAND = message_def("VehicleCommand").constants
_ACK = message_def("VehicleCommandAck").constants

ARMING_STATE_ARMED = int(_STATUS["ARMING_STATE_ARMED"])
ARMING_STATE_DISARMED = int(_STATUS["ARMING_STATE_DISARMED"])
CMD_ARM_DISARM = int(_COMMAND["VEHICLE_CMD_COMPONENT_ARM_DISARM"])
CMD_DO_SET_MODE = int(_COMMAND["VEHICLE_CMD_DO_SET_MODE"])
CMD_ACTUATOR_TEST = int(_COMMAND["VEHICLE_CMD_ACTUATOR_TEST"])
"""param1 value, param2 timeout s, param5 MAVLink output function (1 = motor 1), as over MAVLink:
PX4's commander maps both the same way."""
RESULT_ACCEPTED = int(_ACK["VEHICLE_CMD_RESULT_ACCEPTED"])
RESULT_DENIED = int(_ACK["VEHICLE_CMD_RESULT_DENIED"])
RESULT_UNSUPPORTED = int(_ACK["VEHICLE_CMD_RESULT_UNSUPPORTED"])
RESULT_NAMES = {
    int(v): k.removeprefix("VEHICLE_CMD_RESULT_")
    for k, v in _ACK.items()
    if k.startswith("VEHICLE_CMD_RESULT_")
}
FORCE_MAGIC = 21196.0
"""param2 of arm/disarm that forces it (MAVLink)."""
MOTORS_MAX = 12
"""ActuatorMotors.control has 12 entries; unused ones are NaN (stopped)."""

_NAV_OF_MODE = {
    FlightMode.MANUAL: "MANUAL",
    FlightMode.ALTCTL: "ALTCTL",
    FlightMode.POSCTL: "POSCTL",
    FlightMode.MISSION: "AUTO_MISSION",
    FlightMode.HOLD: "AUTO_LOITER",
    FlightMode.RTL: "AUTO_RTL",
    FlightMode.OFFBOARD: "OFFBOARD",
    FlightMode.STABILIZED: "STAB",
    FlightMode.TAKEOFF: "AUTO_TAKEOFF",
    FlightMode.LAND: "AUTO_LAND",
}
NAV_STATE: dict[FlightMode, int] = {
    mode: int(_STATUS[f"NAVIGATION_STATE_{name}"]) for mode, name in _NAV_OF_MODE.items()
}
_MODE_OF_NAV = {nav: mode for mode, nav in NAV_STATE.items()}


def mode_of_nav_state(nav_state: int) -> FlightMode:
    return _MODE_OF_NAV.get(int(nav_state), FlightMode.UNKNOWN)


def command_sample(
    command: int,
    params: Sequence[float],
    *,
    timestamp_us: int,
    target_system: int = 1,
    source_system: int = 255,
    source_component: int = 190,
    confirmation: int = 0,
    px4_version: str = DEFAULT_PX4_VERSION,
) -> Any:
    """A VehicleCommand as a ground station sends it over the bridge (``from_external``)."""
    p = [float(x) for x in params] + [0.0] * (7 - len(params))
    names = ("param1", "param2", "param3", "param4", "param5", "param6", "param7")
    return zero_sample(
        "VehicleCommand",
        px4_version,
        timestamp=timestamp_us,
        command=command,
        target_system=target_system,
        target_component=1,
        source_system=source_system,
        source_component=source_component,
        confirmation=min(confirmation, 255),
        from_external=True,
        **dict(zip(names, p)),
    )


def set_mode_params(mode: FlightMode) -> list[float]:
    """DO_SET_MODE params: custom-mode flag, PX4 main mode, sub mode (as over MAVLink)."""
    main, sub = px4.mode_to_main_sub(mode)
    return [float(px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)]


def motor_controls(commands: Sequence[float]) -> list[float]:
    """ActuatorMotors.control: the given motors, NaN (stopped) for the unused outputs."""
    if len(commands) > MOTORS_MAX:
        raise ValueError(f"{len(commands)} motor commands: ActuatorMotors has {MOTORS_MAX}")
    return [float(c) for c in commands] + [math.nan] * (MOTORS_MAX - len(commands))
