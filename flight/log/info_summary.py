"""What ``qrbp log info`` prints, assembled in one place, and its fast path for qrbp MCAP files.

The recorder computes, when it closes a file, the figures of the summary that need the messages
(rates, gaps, modes, tracking RMS, normalized groups, time span; see ``flight/log/close_index.py``)
and stores them in the metadata record :data:`INDEX_RECORD`. :func:`indexed_summary` then answers
from the MCAP footer, summary section and that record alone, without reading the data section.
This module imports neither pandas nor numpy, so the fast path starts quickly.
"""

from __future__ import annotations

import json
import struct
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, BinaryIO

#: Profile string in the MCAP header of qrbp files.
MCAP_PROFILE = "qrbp"
#: Name of the metadata record holding the summary figures computed at close.
INDEX_RECORD = "qrbp.index"
#: Keys of the summary that come from the messages (computed at close or by a scan).
DATA_KEYS = (
    "duration_s",
    "start_s",
    "end_s",
    "channels",
    "message_counts",
    "rates_hz",
    "modes",
    "gaps",
    "normalized",
)


def decode_meta(record: Mapping[str, str]) -> dict[str, Any]:
    """Metadata values that the recorder JSON-encoded are decoded; plain strings stay strings."""
    out: dict[str, Any] = {}
    for key, value in record.items():
        try:
            out[key] = json.loads(value)
        except ValueError:
            out[key] = value
    return out


def assemble_summary(
    file: str,
    log_format: str,
    parts: Mapping[str, Any],
    recovery: dict[str, Any],
    metadata: Mapping[str, Any],
) -> dict[str, Any]:
    """The ``qrbp log info`` dict, keys in the order the CLI's ``--json`` prints them."""
    info: dict[str, Any] = {"file": file, "format": log_format}
    info.update({k: parts[k] for k in DATA_KEYS})
    info["recovery"] = recovery
    if parts.get("tracking_rms_m") is not None:
        info["tracking_rms_m"] = parts["tracking_rms_m"]
    if log_format == "qrbp-mcap" and "qrbp" in metadata:
        info["recording"] = metadata["qrbp"]
    calibration = metadata.get("calibration") if log_format == "qrbp-mcap" else None
    if isinstance(calibration, dict):  # the calibration flown
        info["calibration"] = {
            k: calibration.get(k) for k in ("file", "sha256", "rig", "created_utc")
        }
    return info


_FOOTER_BYTES = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc
_DATA_END_BYTES = 1 + 8 + 4  # opcode, length, data_section_crc
_BLOCK_BYTES = 8 << 20


def _data_section_intact(fh: BinaryIO, size: int) -> bool:
    """True if the data section's CRC (DataEnd record) matches its bytes.

    The index is only trusted for a file whose messages are intact, so ``info`` still reports a
    damaged file as the scan does; checking the CRC reads the file once (zlib.crc32 runs at
    memory speed) without parsing or decompressing anything.
    """
    fh.seek(size - 8 - _FOOTER_BYTES)
    footer = fh.read(_FOOTER_BYTES)
    (summary_start,) = struct.unpack_from("<Q", footer, 9)
    data_end = summary_start - _DATA_END_BYTES
    if footer[0] != 0x02 or data_end <= 0:
        return False
    fh.seek(data_end)
    op, _length, expected = struct.unpack("<BQI", fh.read(_DATA_END_BYTES))
    if op != 0x0F or expected == 0:
        return False
    fh.seek(0)
    crc, left = 0, data_end
    while left > 0:
        block = fh.read(min(_BLOCK_BYTES, left))
        if not block:
            return False
        crc = zlib.crc32(block, crc)
        left -= len(block)
    return crc == expected


def indexed_summary(path: str | Path) -> dict[str, Any] | None:
    """The summary from a closed qrbp file's summary section and index, or None.

    None (the caller then scans the file) for a file that is not MCAP, not closed (no footer),
    has no index record (older qrbp logs, foreign MCAP) or whose index disagrees with the MCAP
    statistics (message counts per channel).
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    path = Path(path)
    try:
        with path.open("rb") as fh:
            size = fh.seek(0, 2)
            fh.seek(0)
            reader = make_reader(fh)
            header = reader.get_header()
            summary = reader.get_summary()
            if header.profile != MCAP_PROFILE or summary is None or summary.statistics is None:
                return None
            if all(i.name != INDEX_RECORD for i in summary.metadata_indexes):
                return None
            if not _data_section_intact(fh, size):
                return None  # the scan names the corruption
            meta = {m.name: decode_meta(m.metadata) for m in reader.iter_metadata()}
    except (OSError, McapError, ValueError, EOFError, struct.error):
        return None
    parts = meta.get(INDEX_RECORD, {}).get("summary")
    if not isinstance(parts, dict) or any(k not in parts for k in DATA_KEYS):
        return None
    counts = {
        summary.channels[cid].topic: n
        for cid, n in summary.statistics.channel_message_counts.items()
    }
    if counts != parts["message_counts"]:
        return None
    recovery = {
        "complete": True,
        "messages": 0,
        "bytes_used": size,
        "bytes_total": size,
        "detail": "complete",
    }
    return assemble_summary(str(path), "qrbp-mcap", parts, recovery, meta)
