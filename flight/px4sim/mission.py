"""Mission protocol of the simulated vehicle (vehicle side), as PX4 runs it.

Upload is vehicle-driven: MISSION_COUNT -> MISSION_REQUEST_INT(0..n-1) -> MISSION_ACK, with a lost
item re-requested after :data:`ITEM_TIMEOUT_S` (up to :data:`MAX_RETRIES` times). Download answers
MISSION_REQUEST_LIST with MISSION_COUNT and each MISSION_REQUEST_INT (or legacy MISSION_REQUEST)
with the item. MISSION_CLEAR_ALL empties a list. Lists are kept per mission type (mission, fence,
rally). Callers feed messages in and send the replies this returns; :meth:`MissionServer.poll` drives
the retries.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, replace
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2

from flight.link.geo import GeoOrigin

ITEM_TIMEOUT_S = 0.25
MAX_RETRIES = 8

GLOBAL_FRAMES_AMSL = (mavlink2.MAV_FRAME_GLOBAL, mavlink2.MAV_FRAME_GLOBAL_INT)
GLOBAL_FRAMES_REL = (
    mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
)
ACCEPTED_FRAMES = (*GLOBAL_FRAMES_AMSL, *GLOBAL_FRAMES_REL, mavlink2.MAV_FRAME_MISSION)


@dataclass(frozen=True, slots=True)
class StoredItem:
    """One mission item as MISSION_ITEM_INT carries it (x, y in degE7 for global frames)."""

    seq: int
    frame: int
    command: int
    autocontinue: int
    param1: float
    param2: float
    param3: float
    param4: float
    x: int
    y: int
    z: float
    mission_type: int

    def local_ned(self, home: GeoOrigin) -> tuple[float, float, float]:
        """The item's position in local NED metres relative to ``home``."""
        lat, lon = self.x * 1e-7, self.y * 1e-7
        if self.frame in GLOBAL_FRAMES_AMSL:
            return home.to_local(lat, lon, self.z)
        north, east, _ = home.to_local(lat, lon, home.alt_m)
        return north, east, -self.z

    def as_item_int(self, target: tuple[int, int], current: int) -> Any:
        return mavlink2.MAVLink_mission_item_int_message(
            target[0], target[1], self.seq, self.frame, self.command, current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4,
            self.x, self.y, self.z, self.mission_type,
        )  # fmt: skip

    def as_item_float(self, target: tuple[int, int], current: int) -> Any:
        return mavlink2.MAVLink_mission_item_message(
            target[0], target[1], self.seq, self.frame, self.command, current,
            self.autocontinue, self.param1, self.param2, self.param3, self.param4,
            self.x * 1e-7, self.y * 1e-7, self.z, self.mission_type,
        )  # fmt: skip


def _item_from_msg(msg: Any) -> StoredItem:
    is_int = msg.get_type() == "MISSION_ITEM_INT"
    x = int(msg.x) if is_int else int(round(msg.x * 1e7))
    y = int(msg.y) if is_int else int(round(msg.y * 1e7))
    return StoredItem(
        int(msg.seq), int(msg.frame), int(msg.command), int(msg.autocontinue),
        float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
        x, y, float(msg.z), int(getattr(msg, "mission_type", 0)),
    )  # fmt: skip


@dataclass(frozen=True, slots=True)
class _Upload:
    partner: tuple[int, int]
    mission_type: int
    count: int
    items: tuple[StoredItem, ...]
    last_request_s: float
    retries: int


def _ack(partner: tuple[int, int], result: int, mission_type: int) -> Any:
    return mavlink2.MAVLink_mission_ack_message(partner[0], partner[1], result, mission_type)


class MissionServer:
    """Stores the vehicle's mission lists and answers the mission protocol."""

    def __init__(self) -> None:
        self._lists: dict[int, tuple[StoredItem, ...]] = {}
        self._upload: _Upload | None = None
        self._lock = threading.Lock()
        self.current_seq = 0
        self.version = 0  # bumped on every change, so the executor restarts a new mission

    def items(
        self, mission_type: int = mavlink2.MAV_MISSION_TYPE_MISSION
    ) -> tuple[StoredItem, ...]:
        with self._lock:
            return self._lists.get(mission_type, ())

    def handle(self, msg: Any, now_s: float) -> list[Any]:
        """Replies to one mission-protocol message (empty for other messages)."""
        kind = msg.get_type()
        partner = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = int(getattr(msg, "mission_type", 0))
        with self._lock:
            if kind == "MISSION_COUNT":
                return self._on_count(partner, int(msg.count), mission_type, now_s)
            if kind in ("MISSION_ITEM_INT", "MISSION_ITEM"):
                return self._on_item(partner, msg, now_s)
            if kind == "MISSION_REQUEST_LIST":
                count = len(self._lists.get(mission_type, ()))
                return [mavlink2.MAVLink_mission_count_message(*partner, count, mission_type)]
            if kind in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
                return self._on_request(partner, int(msg.seq), mission_type, kind)
            if kind == "MISSION_CLEAR_ALL":
                self._clear(mission_type)
                return [_ack(partner, mavlink2.MAV_MISSION_ACCEPTED, mission_type)]
            if kind == "MISSION_SET_CURRENT":
                return self._on_set_current(int(msg.seq))
        return []

    def _clear(self, mission_type: int) -> None:
        if mission_type == mavlink2.MAV_MISSION_TYPE_ALL:
            self._lists.clear()
        else:
            self._lists.pop(mission_type, None)
        self.current_seq = 0
        self.version += 1

    def _on_count(self, partner: tuple[int, int], count: int, mission_type: int, now_s: float):
        if count == 0:
            self._clear(mission_type)
            return [_ack(partner, mavlink2.MAV_MISSION_ACCEPTED, mission_type)]
        if count > 1000:
            return [_ack(partner, mavlink2.MAV_MISSION_NO_SPACE, mission_type)]
        self._upload = _Upload(partner, mission_type, count, (), now_s, 0)
        return [mavlink2.MAVLink_mission_request_int_message(*partner, 0, mission_type)]

    def _on_item(self, partner: tuple[int, int], msg: Any, now_s: float) -> list[Any]:
        up = self._upload
        if up is None or partner != up.partner:
            return []
        seq = int(msg.seq)
        expected = len(up.items)
        if seq != expected:  # duplicate or out of order: ask again for the one we need
            return [
                mavlink2.MAVLink_mission_request_int_message(*partner, expected, up.mission_type)
            ]
        item = replace(_item_from_msg(msg), mission_type=up.mission_type)
        if item.frame not in ACCEPTED_FRAMES or not all(
            math.isfinite(v) for v in (item.param1, item.z)
        ):
            self._upload = None
            return [_ack(partner, mavlink2.MAV_MISSION_UNSUPPORTED_FRAME, up.mission_type)]
        items = (*up.items, item)
        if len(items) < up.count:
            self._upload = replace(up, items=items, last_request_s=now_s, retries=0)
            return [
                mavlink2.MAVLink_mission_request_int_message(*partner, len(items), up.mission_type)
            ]
        self._lists[up.mission_type] = items
        self._upload = None
        self.current_seq = 0
        self.version += 1
        return [_ack(partner, mavlink2.MAV_MISSION_ACCEPTED, up.mission_type)]

    def _on_request(self, partner: tuple[int, int], seq: int, mission_type: int, kind: str):
        items = self._lists.get(mission_type, ())
        if not 0 <= seq < len(items):
            return [_ack(partner, mavlink2.MAV_MISSION_INVALID_SEQUENCE, mission_type)]
        current = int(seq == self.current_seq)
        item = items[seq]
        if kind == "MISSION_REQUEST":
            return [item.as_item_float(partner, current)]
        return [item.as_item_int(partner, current)]

    def _on_set_current(self, seq: int) -> list[Any]:
        items = self._lists.get(mavlink2.MAV_MISSION_TYPE_MISSION, ())
        if 0 <= seq < len(items):
            self.current_seq = seq
            self.version += 1
        return [mavlink2.MAVLink_mission_current_message(self.current_seq, len(items), 0, 0)]

    def poll(self, now_s: float) -> list[Any]:
        """Re-request a lost item, or give up the upload after :data:`MAX_RETRIES`."""
        with self._lock:
            up = self._upload
            if up is None or now_s - up.last_request_s < ITEM_TIMEOUT_S:
                return []
            if up.retries >= MAX_RETRIES:
                self._upload = None
                return [_ack(up.partner, mavlink2.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)]
            self._upload = replace(up, last_request_s=now_s, retries=up.retries + 1)
            seq = len(up.items)
            return [mavlink2.MAVLink_mission_request_int_message(*up.partner, seq, up.mission_type)]
