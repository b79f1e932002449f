"""Crash-safe MCAP recorder for flights, simulations and bench runs.

One file layout serves every kind of run (``kind`` = "flight", "simulation", "bench", ...):

File layout
-----------
* **Channels** are JSON encoded (``message_encoding="json"``) with a JSON schema
  (``schema encoding="jsonschema"``) derived from the first record written on the channel, so
  Foxglove, ``mcap`` CLI and the npm ``@mcap/core`` reader open them. Field types: numbers
  (``number``; NaN/inf stored as ``null``), booleans, strings, lists of numbers. Every message
  also carries ``t_s`` (the run's time in seconds) so plots in other tools show it directly.
* **Same fields, same order**: write every record of a channel with the fields of its first
  record in the same order (as a record built by the same code does). The reader then parses
  numeric channels with a compiled exact parser; records of another layout are still read, with
  the slower general JSON path for that channel.
* **Poses** use Foxglove's well-known ``foxglove.PoseInFrame`` schema (JSON encoding with its JSON
  schema) on ``/pose`` by default; ``frame_id`` is ``"ned"`` (x north, y east, z down).
* **Time**: ``log_time = publish_time = round(t_s * 1e9)`` nanoseconds since the start of the run
  (the caller's clock, normally the runner's monotonic clock minus its start). The wall-clock start
  is in the ``qrbp`` metadata record (``start_utc``), so runs overlay on a common 0.
* **Metadata** records: ``qrbp`` (kind, software version, log schema version, start time, python),
  then one record per top-level key of ``metadata`` (e.g. ``config``, ``calibration``): string
  values are stored as-is, all others JSON encoded.
* **Attachments**: the configuration files (name -> bytes), media type from the extension.
* **Index** (written at close): the metadata record ``qrbp.index`` holds, as JSON under
  ``summary``, the figures ``qrbp log info`` prints that the MCAP statistics cannot give (rates,
  gaps, modes, tracking RMS, time span), computed from what the recorder kept while recording
  (``flight/log/close_index.py``), so ``qrbp log info`` answers without reading the messages.

Channel naming (one schema design for flights and bench runs)
-------------------------------------------------------------
=================  ========================================================================
``/state``         estimate: ``pos_ned_m`` [3], ``vel_ned_m_s`` [3], ``q_wxyz`` [4],
                   ``omega_frd_rad_s`` [3], optional ``euler_rad`` [3] (roll, pitch, yaw)
``/reference``     setpoint: ``pos_ned_m``, ``vel_ned_m_s``, ``acc_ned_m_s2``, ``yaw_rad``,
                   optional ``attitude_cmd_rad`` [3] (roll, pitch, yaw commands),
                   ``omega_cmd_rad_s`` [3]
``/command``       sent to the vehicle: ``u`` [4] (U1..U4), optional ``motors`` [n] (0..1)
``/controller``    controller diagnostics (adaptive gain norms, saturation flags, ...)
``/timing``        loop timing: ``dt_s``, ``compute_s``, ``late``
``/mode``          ``mode`` (string) and optional ``vtol_state`` (string), written on change
``/battery``       ``voltage_v``, optional ``current_a``, ``remaining``
``/truth``         simulator ground truth (same fields as ``/state``)
``/pose``          ``foxglove.PoseInFrame`` of the estimate (for Foxglove's 3D panel)
``/bench/step``    one record per bench procedure step (command, settle, averages)
``/bench/loadcell``  raw load-cell samples (``thrust_n`` [n], ``torque_nm`` [n])
``/bench/...``     any other bench channel; ``/fixture/...`` for the attitude fixtures
``/events``        free text: ``level``, ``text``
=================  ========================================================================

Crash safety
------------
MCAP is append-only: the recorder writes to ``path`` directly (no temp file + rename, unlike the
project's other writes, because a rename only happens at the end and a killed process would then
lose everything). Messages are collected in small zstd-compressed chunks (default 128 KiB
uncompressed) and every finished chunk is written and flushed to the OS immediately; a chunk is
also closed after ``max_chunk_interval_s`` of wall time so a slow channel does not keep data in
memory. A process killed with SIGKILL therefore loses at most the chunk in progress (and at most
``max_chunk_interval_s`` seconds); :func:`flight.log.mcap_reader.read_mcap` recovers the rest with a
linear read and reports how much it recovered. ``fsync=True`` also survives power loss at the cost
of one ``fsync`` per chunk.
"""

from __future__ import annotations

import importlib.metadata
import json
import math
import os
import platform
import threading
import time
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from mcap.writer import CompressionType, Writer

from flight.log.close_index import RunIndex
from flight.log.info_summary import INDEX_RECORD, MCAP_PROFILE

__all__ = ["MCAP_PROFILE", "LOG_SCHEMA_VERSION", "Recorder"]

#: Version of the channel layout above; readers use it to recognize qrbp files.
LOG_SCHEMA_VERSION = "1"
DEFAULT_CHUNK_BYTES = 128 * 1024

_POSE_IN_FRAME_SCHEMA: dict[str, Any] = {
    "title": "foxglove.PoseInFrame",
    "description": "A timestamped pose for an object or reference frame in 3D space",
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "title": "time",
            "properties": {
                "sec": {"type": "integer", "minimum": 0},
                "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
            },
        },
        "frame_id": {"type": "string"},
        "pose": {
            "title": "foxglove.Pose",
            "type": "object",
            "properties": {
                "position": {
                    "title": "foxglove.Vector3",
                    "type": "object",
                    "properties": {c: {"type": "number"} for c in "xyz"},
                },
                "orientation": {
                    "title": "foxglove.Quaternion",
                    "type": "object",
                    "properties": {c: {"type": "number"} for c in "xyzw"},
                },
            },
        },
    },
}

_MEDIA_TYPES = {
    ".toml": "application/toml",
    ".json": "application/json",
    ".csv": "text/csv",
    ".yaml": "application/yaml",
    ".yml": "application/yaml",
    ".txt": "text/plain",
    ".plan": "application/json",
}


def software_version() -> str:
    """The installed qrbp version, read from package metadata (flight must not import qrbp)."""
    try:
        return importlib.metadata.version("qrbp")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _json_default(value: Any) -> Any:
    """Convert numpy scalars/arrays and tuples for ``json.dumps``."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot record value of type {type(value).__name__}: {value!r}")


def _finite(value: Any) -> Any:
    """Replace NaN/inf by None recursively (JSON has no NaN; JS ``JSON.parse`` rejects it)."""
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return [_finite(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


_STRICT_ENCODER = json.JSONEncoder(separators=(",", ":"), allow_nan=False, default=_json_default)


def _encode(record: Mapping[str, Any]) -> bytes:
    try:
        text = _STRICT_ENCODER.encode(record)
    except ValueError:  # NaN or inf somewhere: store them as null
        text = _STRICT_ENCODER.encode(_finite(record))
    return text.encode()


def _field_schema(channel: str, key: str, value: Any) -> dict[str, Any]:
    """JSON schema of one record field.

    Decision: numbers are typed plain ``"number"`` although NaN/inf are stored as ``null``:
    Foxglove's JSON-schema parser takes one type name per field (a ``["number", "null"]`` union
    is not a field type it knows), and it does not validate values, so ``null`` shows as a gap.
    """
    if isinstance(value, bool | np.bool_):
        return {"type": "boolean"}
    if isinstance(value, int | float | np.integer | np.floating):
        return {"type": "number"}
    if isinstance(value, str):
        return {"type": "string"}
    if isinstance(value, list | tuple | np.ndarray):
        items = list(np.asarray(value).ravel()) if isinstance(value, np.ndarray) else list(value)
        if all(
            isinstance(v, int | float | np.integer | np.floating) and not isinstance(v, bool)
            for v in items
        ):
            return {"type": "array", "items": {"type": "number"}}
    raise TypeError(
        f"channel {channel!r} field {key!r}: expected a number, string, bool or list of numbers, "
        f"got {type(value).__name__}"
    )


def schema_from_record(channel: str, record: Mapping[str, Any]) -> dict[str, Any]:
    """JSON schema (draft 2020-12 subset) describing ``record``; ``t_s`` is always present."""
    props: dict[str, Any] = {"t_s": {"type": "number"}}
    for key, value in record.items():
        if not isinstance(key, str):
            raise TypeError(f"channel {channel!r}: field names must be str, got {key!r}")
        props[key] = _field_schema(channel, key, value)
    return {
        "title": "qrbp" + channel.replace("/", "."),
        "type": "object",
        "properties": props,
        "required": ["t_s"],
    }


class _FlushingFile:
    """Minimal stream for ``mcap.Writer``: every write goes to the OS at once.

    The MCAP writer only writes whole records (header, finished chunks with their message
    indexes, metadata, attachments, summary), so flushing each write costs one syscall per chunk.
    """

    def __init__(self, path: Path, fsync: bool) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        self._pos = 0
        self._fsync = fsync
        self.bytes_written = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
            self._pos += n
        if self._fsync and len(data) > 0:
            os.fsync(self._fd)
        self.bytes_written = self._pos
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        if self._fsync:
            os.fsync(self._fd)

    def close(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


class Recorder:
    """Write one run (flight, simulation, bench run) to an MCAP file.

    Parameters
    ----------
    path : str or Path
        Output file (created or truncated; written directly, append-only; see module docstring).
    kind : str
        What is recorded: "flight", "simulation", "bench", "fixture", ...
    metadata : dict
        Top-level key -> value (dict or scalar): resolved configuration, calibration, ... One MCAP
        metadata record per key.
    attachments : dict[str, bytes]
        File name -> content (the configuration files used).
    chunk_bytes : int
        Uncompressed chunk size; a killed process loses at most one chunk (64-256 KiB advised).
    max_chunk_interval_s : float
        Close the current chunk after this much wall time even if it is not full.
    fsync : bool
        ``fsync`` each finished chunk (survives power loss; slower).

    Examples
    --------
    >>> with Recorder("run.mcap", "flight", {"config": cfg}, {"gains.toml": data}) as rec:
    ...     rec.write("/state", t_s, {"pos_ned_m": [0.0, 0.0, -1.0]})
    ...     rec.write_pose(t_s, [0.0, 0.0, -1.0], [1.0, 0.0, 0.0, 0.0])
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        kind: str,
        metadata: Mapping[str, Any] | None = None,
        attachments: Mapping[str, bytes] | None = None,
        *,
        chunk_bytes: int = DEFAULT_CHUNK_BYTES,
        max_chunk_interval_s: float = 1.0,
        fsync: bool = False,
    ) -> None:
        if chunk_bytes < 1024:
            raise ValueError(f"chunk_bytes={chunk_bytes}: expected at least 1024")
        self.path = Path(path)
        self.kind = kind
        self._lock = threading.Lock()
        self._file = _FlushingFile(self.path, fsync)
        self._writer = Writer(
            self._file,  # type: ignore[arg-type]
            chunk_size=chunk_bytes,
            compression=CompressionType.ZSTD,
            enable_data_crcs=True,  # lets readers check the whole data section (DataEnd CRC)
        )
        self._writer.start(profile=MCAP_PROFILE, library=f"qrbp {software_version()}")
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        self._max_chunk_interval_s = max_chunk_interval_s
        self._last_flush = time.monotonic()
        self._closed = False
        self._index = RunIndex()
        self.message_count = 0
        start = datetime.now(UTC)
        self._write_metadata_records(start, metadata or {})
        for name, data in (attachments or {}).items():
            self._writer.add_attachment(
                create_time=time.time_ns(),
                log_time=0,
                name=name,
                media_type=_MEDIA_TYPES.get(Path(name).suffix.lower(), "application/octet-stream"),
                data=bytes(data),
            )

    # -- setup -------------------------------------------------------------------------------
    def _write_metadata_records(self, start: datetime, metadata: Mapping[str, Any]) -> None:
        self._writer.add_metadata(
            "qrbp",
            {
                "kind": self.kind,
                "software_version": software_version(),
                "log_schema_version": LOG_SCHEMA_VERSION,
                "start_utc": start.isoformat(),
                "python": platform.python_version(),
            },
        )
        for name, value in metadata.items():
            if name == "qrbp":
                raise ValueError("metadata key 'qrbp' is reserved for the recorder")
            items = value if isinstance(value, Mapping) else {"value": value}
            record = {
                str(k): v if isinstance(v, str) else json.dumps(_finite(v), default=_json_default)
                for k, v in items.items()
            }
            self._writer.add_metadata(str(name), record)

    def _channel_id(self, channel: str, record: Mapping[str, Any]) -> int:
        channel_id = self._channels.get(channel)
        if channel_id is None:
            if not channel.startswith("/"):
                raise ValueError(f"channel {channel!r}: names start with '/' (e.g. '/state')")
            schema = schema_from_record(channel, record)
            channel_id = self._register(channel, str(schema["title"]), schema)
        return channel_id

    def _register(self, channel: str, schema_name: str, schema: dict[str, Any]) -> int:
        schema_id = self._writer.register_schema(
            name=schema_name, encoding="jsonschema", data=json.dumps(schema).encode()
        )
        channel_id = self._writer.register_channel(
            topic=channel, message_encoding="json", schema_id=schema_id
        )
        self._channels[channel] = channel_id
        self._sequence[channel_id] = 0
        return channel_id

    # -- writing -----------------------------------------------------------------------------
    def _add(
        self,
        channel: str,
        channel_id: int,
        t_s: float,
        data: bytes,
        record: Mapping[str, Any] | None,
    ) -> None:
        if not t_s >= 0.0:
            raise ValueError(f"t_s={t_s}: expected a time >= 0 s since the start of the run")
        log_time = round(t_s * 1e9)
        self._index.add(channel, log_time, record)
        seq = self._sequence[channel_id]
        self._sequence[channel_id] = seq + 1
        self._writer.add_message(
            channel_id=channel_id, log_time=log_time, data=data, publish_time=log_time, sequence=seq
        )
        self.message_count += 1
        now = time.monotonic()
        if now - self._last_flush > self._max_chunk_interval_s:
            self._writer.flush()
            self._last_flush = now

    def _check_open(self) -> None:
        if self._closed:
            raise ValueError(f"{self.path}: recorder is closed")

    def write(self, channel: str, t_s: float, record: Mapping[str, Any]) -> None:
        """Write one record on a JSON channel (schema from the channel's first record)."""
        with self._lock:
            self._check_open()
            channel_id = self._channel_id(channel, record)
            payload = {"t_s": float(t_s), **record}
            self._add(channel, channel_id, t_s, _encode(payload), record)

    def write_many(
        self, channel: str, t_s: Sequence[float] | np.ndarray, columns: Mapping[str, Any]
    ) -> None:
        """Write many records at once from columns (batch-friendly: one lock, one schema check).

        Parameters
        ----------
        channel : str
            Channel name.
        t_s : array of shape (n,)
            Time of each record.
        columns : mapping name -> array of shape (n,) or (n, k)
            Column values; 2-D arrays become lists of numbers per record.
        """
        times = np.asarray(t_s, dtype=float)
        cols = {k: np.asarray(v) for k, v in columns.items()}
        for key, arr in cols.items():
            if arr.shape[:1] != times.shape:
                raise ValueError(
                    f"channel {channel!r} column {key!r}: {arr.shape[0] if arr.ndim else 0} rows, "
                    f"expected {times.shape[0]} (one per time)"
                )
        if times.size == 0:
            return
        lists = {k: (a.tolist()) for k, a in cols.items()}
        keys = list(lists)
        rows = zip(*(lists[k] for k in keys))
        with self._lock:
            self._check_open()
            first = {k: lists[k][0] for k in keys}
            channel_id = self._channel_id(channel, first)
            for t, row in zip(times.tolist(), rows):
                record = dict(zip(keys, row))
                self._add(channel, channel_id, t, _encode({"t_s": t, **record}), record)

    def write_pose(
        self,
        t_s: float,
        pos_ned_m: Sequence[float] | np.ndarray,
        q_wxyz: Sequence[float] | np.ndarray,
        frame: str = "ned",
        channel: str = "/pose",
    ) -> None:
        """Write a ``foxglove.PoseInFrame`` (position in ``frame``, attitude quaternion w,x,y,z)."""
        x, y, z = (float(v) for v in pos_ned_m)
        qw, qx, qy, qz = (float(v) for v in q_wxyz)
        ns = round(t_s * 1e9)
        msg = {
            "timestamp": {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000},
            "frame_id": frame,
            "pose": {
                "position": {"x": x, "y": y, "z": z},
                "orientation": {"x": qx, "y": qy, "z": qz, "w": qw},
            },
        }
        with self._lock:
            self._check_open()
            channel_id = self._channels.get(channel)
            if channel_id is None:
                channel_id = self._register(channel, "foxglove.PoseInFrame", _POSE_IN_FRAME_SCHEMA)
            self._add(channel, channel_id, t_s, _encode(msg), None)

    def flush(self) -> None:
        """Close the chunk in progress and hand it to the OS (e.g. before a risky manoeuvre)."""
        with self._lock:
            self._check_open()
            self._writer.flush()
            self._last_flush = time.monotonic()

    @property
    def bytes_written(self) -> int:
        """Bytes handed to the OS so far."""
        return self._file.bytes_written

    def close(self) -> None:
        """Write the last chunk and the summary (index); idempotent."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._write_index()
                self._writer.finish()
            finally:
                self._file.flush()
                self._file.close()

    def _write_index(self) -> None:
        """The ``qrbp.index`` record (module docstring); none if the file must be scanned."""
        try:
            parts = self._index.summary_parts(self.path)
        except Exception:  # the log itself must be finished whatever the index does; info scans
            return
        if parts is not None:  # NaN kept as JSON NaN: the scan path reports NaN too
            text = json.dumps(parts, default=_json_default)
            self._writer.add_metadata(INDEX_RECORD, {"summary": text})

    def __enter__(self) -> Recorder:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
