"""MAVLink messages pymavlink 2.4.50's dialects lack, registered so every ``Link`` decodes them.

ESC_STATUS (291) is in MAVLink's common.xml but not in the installed pymavlink; the class below is
written like pymavlink's generated ones (CRC extra 10, computed from the field list as mavgen
does) and added to ``mavlink_map`` once at import.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink2


class MAVLink_esc_status_message(mavlink2.MAVLink_message):  # noqa: N801 - pymavlink's naming
    """ESC_STATUS (291), missing from pymavlink 2.4.50's dialects; CRC extra 10 as common.xml."""

    id = 291
    msgname = "ESC_STATUS"
    fieldnames = ["index", "time_usec", "rpm", "voltage", "current"]
    ordered_fieldnames = ["time_usec", "rpm", "voltage", "current", "index"]
    fieldtypes = ["uint8_t", "uint64_t", "int32_t", "float", "float"]
    fielddisplays_by_name: dict[str, str] = {}
    fieldenums_by_name: dict[str, str] = {}
    fieldunits_by_name: dict[str, str] = {"time_usec": "us", "voltage": "V", "current": "A"}
    native_format = bytearray(b"<QiffB")
    orders = [4, 0, 1, 2, 3]
    lengths = [1, 4, 4, 4, 1]
    array_lengths = [0, 4, 4, 4, 0]
    crc_extra = 10
    unpacker = struct.Struct("<Q4i4f4fB")
    instance_field = "index"
    instance_offset = 56

    def __init__(
        self,
        index: int,
        time_usec: int,
        rpm: Sequence[int],
        voltage: Sequence[float],
        current: Sequence[float],
    ) -> None:
        mavlink2.MAVLink_message.__init__(self, self.id, self.msgname)
        self._fieldnames = self.fieldnames
        self._instance_field = self.instance_field
        self._instance_offset = self.instance_offset
        self.index, self.time_usec = index, time_usec
        self.rpm, self.voltage, self.current = list(rpm), list(voltage), list(current)

    def pack(self, mav: Any, force_mavlink1: bool = False) -> bytes:
        payload = self.unpacker.pack(
            self.time_usec, *self.rpm, *self.voltage, *self.current, self.index
        )
        return self._pack(mav, self.crc_extra, payload, force_mavlink1=force_mavlink1)


mavlink2.mavlink_map.setdefault(MAVLink_esc_status_message.id, MAVLink_esc_status_message)
