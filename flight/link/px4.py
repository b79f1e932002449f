"""PX4 conventions on the wire: mode encoding, bytewise integer parameters, ids.

Pure helpers shared by the simulated vehicle and both client backends, so the two sides cannot
disagree about an encoding. Sources: ``docs/facts.md`` (MAVLink, PX4 and MAVSDK) and
PX4's ``px4_custom_mode.h``.
"""

from __future__ import annotations

import struct

from flight.link.vehicle import FlightMode

MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_VTOL_TAILSITTER_QUADROTOR = 20
MAV_TYPE_GCS = 6
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_STATE_STANDBY = 3
MAV_STATE_ACTIVE = 4
AUTOPILOT_SYSTEM_ID = 1
AUTOPILOT_COMPONENT_ID = 1
SYS_STATUS_PREARM_CHECK = 1 << 28
"""MAV_SYS_STATUS_PREARM_CHECK: MAVSDK's ``is_armable`` reads this health bit."""

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9

# PX4 main modes (px4_custom_mode.h) and AUTO sub-modes.
_MAIN = {
    "MANUAL": 1,
    "ALTCTL": 2,
    "POSCTL": 3,
    "AUTO": 4,
    "ACRO": 5,
    "OFFBOARD": 6,
    "STABILIZED": 7,
}
_AUTO_SUB = {"TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}

_MODE_TO_PAIR: dict[FlightMode, tuple[int, int]] = {
    FlightMode.MANUAL: (_MAIN["MANUAL"], 0),
    FlightMode.STABILIZED: (_MAIN["STABILIZED"], 0),
    FlightMode.ALTCTL: (_MAIN["ALTCTL"], 0),
    FlightMode.POSCTL: (_MAIN["POSCTL"], 0),
    FlightMode.OFFBOARD: (_MAIN["OFFBOARD"], 0),
    FlightMode.HOLD: (_MAIN["AUTO"], _AUTO_SUB["LOITER"]),
    FlightMode.MISSION: (_MAIN["AUTO"], _AUTO_SUB["MISSION"]),
    FlightMode.LAND: (_MAIN["AUTO"], _AUTO_SUB["LAND"]),
    FlightMode.RTL: (_MAIN["AUTO"], _AUTO_SUB["RTL"]),
    FlightMode.TAKEOFF: (_MAIN["AUTO"], _AUTO_SUB["TAKEOFF"]),
}
_PAIR_TO_MODE = {pair: mode for mode, pair in _MODE_TO_PAIR.items()}


def mode_to_main_sub(mode: FlightMode) -> tuple[int, int]:
    """PX4 (main_mode, sub_mode) of ``mode``; ``KeyError`` for ``FlightMode.UNKNOWN``."""
    return _MODE_TO_PAIR[mode]


def encode_custom_mode(mode: FlightMode) -> int:
    """HEARTBEAT.custom_mode of ``mode``: ``main_mode << 16 | sub_mode << 24``."""
    main, sub = _MODE_TO_PAIR[mode]
    return (main << 16) | (sub << 24)


def decode_main_sub(main: int, sub: int) -> FlightMode:
    """Mode from PX4 (main_mode, sub_mode); non-AUTO modes ignore ``sub``."""
    if main != _MAIN["AUTO"]:
        sub = 0
    return _PAIR_TO_MODE.get((main, sub), FlightMode.UNKNOWN)


def decode_custom_mode(custom_mode: int) -> FlightMode:
    """Mode of a PX4 HEARTBEAT.custom_mode (inverse of :func:`encode_custom_mode`)."""
    return decode_main_sub((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)


def int32_to_wire(value: int) -> float:
    """An INT32 parameter as PX4 sends it: its four bytes inside the float field (bytewise)."""
    return float(struct.unpack("<f", struct.pack("<i", int(value)))[0])


def wire_to_int32(value: float) -> int:
    """Inverse of :func:`int32_to_wire` (-5 travels as a NaN bit pattern and comes back as -5)."""
    return int(struct.unpack("<i", struct.pack("<f", value))[0])


def param_id_to_str(param_id: str | bytes) -> str:
    """PARAM_* ``param_id`` (16 chars, NUL-padded) as a plain name."""
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", errors="replace")
    return param_id.split("\x00", 1)[0]
