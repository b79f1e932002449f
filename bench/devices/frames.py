"""Load-cell CAN frames: the layout of ``loadcell.dbc`` used through cantools, plus the checksum.

One classic 8-byte frame per cell (four int32 readings and their status would not fit one frame):
value_counts int32, status, sequence counter, temperature, checksum. The arbitration id says
which cell (rig TOML ``cell.can_id``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import cantools
from cantools.database.can import Message

DBC_PATH = Path(__file__).resolve().parent / "loadcell.dbc"
STATUS_OVERLOAD = 0x01
STATUS_ADC_ERROR = 0x02
STATUS_NOT_READY = 0x04


class GarbledFrame(ValueError):
    """A frame that is not a valid load-cell frame (length, checksum, decode)."""


@dataclass(frozen=True, slots=True)
class CellFrame:
    """The decoded content of one frame."""

    can_id: int
    value_counts: int
    status: int
    sequence: int
    temperature_c: int


@lru_cache(maxsize=1)
def _message() -> Message:
    db = cantools.database.load_file(str(DBC_PATH))
    assert isinstance(db, cantools.database.can.Database), DBC_PATH  # a DBC file is a CAN database
    return db.get_message_by_name("LoadCell")


def checksum(can_id: int, first7: bytes) -> int:
    """0xFF xor (sum of bytes 0..6 + id low byte + id high byte) mod 256 (see the DBC)."""
    return 0xFF ^ ((sum(first7) + (can_id & 0xFF) + ((can_id >> 8) & 0xFF)) & 0xFF)


def encode(frame: CellFrame) -> bytes:
    """The 8 data bytes of ``frame`` with its checksum."""
    # ranges are enforced here, so cantools' (4x slower) strict checking is switched off
    data = bytearray(
        _message().encode(
            {
                "value_counts": max(-(2**31), min(2**31 - 1, int(frame.value_counts))),
                "status": int(frame.status) & 0xFF,
                "sequence": int(frame.sequence) & 0xFF,
                "temperature_c": max(-128, min(127, int(frame.temperature_c))),
                "checksum": 0,
            },
            scaling=False,
            strict=False,
        )
    )
    data[7] = checksum(frame.can_id, bytes(data[:7]))
    return bytes(data)


def decode(can_id: int, data: bytes) -> CellFrame:
    """Decode and check one frame; raises :class:`GarbledFrame` when it is not valid."""
    if len(data) != 8:
        raise GarbledFrame(f"id 0x{can_id:03X}: {len(data)} data bytes, expected 8")
    if data[7] != checksum(can_id, bytes(data[:7])):
        raise GarbledFrame(f"id 0x{can_id:03X}: checksum mismatch")
    try:
        sig = _message().decode(bytes(data), decode_choices=False, scaling=False)
    except Exception as err:  # cantools raises several types for bad payloads
        raise GarbledFrame(f"id 0x{can_id:03X}: {err}") from err
    if not isinstance(sig, dict):  # only container messages decode to a list
        raise GarbledFrame(f"id 0x{can_id:03X}: not a LoadCell frame")
    return CellFrame(
        can_id,
        _raw(sig, "value_counts"),
        _raw(sig, "status"),
        _raw(sig, "sequence"),
        _raw(sig, "temperature_c"),
    )


def _raw(signals: Mapping[str, object], name: str) -> int:
    """A raw (unscaled) signal value: an integer, since the frame is decoded with scaling off."""
    value = signals[name]
    if not isinstance(value, int | float):
        raise GarbledFrame(f"signal {name}: {value!r} is not a number")
    return int(value)
