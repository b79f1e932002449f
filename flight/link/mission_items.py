"""MissionItem (local NED metres) <-> MISSION_ITEM_INT fields, shared by both backends.

Waypoints travel as MAV_CMD_NAV_WAYPOINT in MAV_FRAME_GLOBAL_RELATIVE_ALT_INT (PX4 rejects local
frames), positions projected from the vehicle's home (HOME_POSITION) with a flat earth;
``hold_s`` is param1 (hold time). Pure.
"""

from __future__ import annotations

from dataclasses import dataclass

from flight.link.geo import GeoOrigin
from flight.link.vehicle import MissionItem

MAV_CMD_NAV_WAYPOINT = 16
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = 6
MAV_FRAME_GLOBAL_INT = 5
MAV_FRAME_GLOBAL = 0
MAV_FRAME_GLOBAL_RELATIVE_ALT = 3


@dataclass(frozen=True, slots=True)
class WireItem:
    """The fields of a MISSION_ITEM_INT that qrbp sets (x, y in degE7; z in m)."""

    seq: int
    frame: int
    command: int
    param1: float
    x: int
    y: int
    z: float


def to_wire(items: list[MissionItem], home: GeoOrigin) -> list[WireItem]:
    out = []
    for seq, item in enumerate(items):
        lat, lon, _ = home.to_global(item.north_m, item.east_m, item.down_m)
        out.append(
            WireItem(
                seq,
                MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                MAV_CMD_NAV_WAYPOINT,
                float(item.hold_s),
                int(round(lat * 1e7)),
                int(round(lon * 1e7)),
                float(-item.down_m),
            )
        )
    return out


def from_wire(item: WireItem, home: GeoOrigin) -> MissionItem:
    lat, lon = item.x * 1e-7, item.y * 1e-7
    if item.frame in (MAV_FRAME_GLOBAL_INT, MAV_FRAME_GLOBAL):
        north, east, down = home.to_local(lat, lon, item.z)
    else:
        north, east, _ = home.to_local(lat, lon, home.alt_m)
        down = -item.z
    return MissionItem(north, east, down, max(float(item.param1), 0.0))
