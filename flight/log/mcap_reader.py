"""Read MCAP files (qrbp's own and foreign ones) into a :class:`~flight.log.table.LogTable`.

Two paths:

* **Indexed** (the file has its footer and summary): chunks are located from the chunk indexes,
  each chunk's CRC is checked, and message payloads are cut out with numpy using the message
  indexes, so a one-hour 100 Hz flight opens in well under a second. JSON payloads of a channel are
  parsed in one go by pyarrow's JSON reader (typed from the channel's JSON schema). A CRC mismatch
  means corruption and raises :class:`~flight.errors.LogFormatError`.
* **Recovery** (no footer: the writer was killed): a linear, non-seeking read of every complete
  chunk before the cut; :attr:`LogTable.recovery` says how many messages and bytes it recovered.
  Nothing recovered -> LogFormatError ("truncated beyond recovery").

Decision (attitude of qrbp logs): ``/state.q_wxyz`` is the attitude of the body frame J (FRD, x
along the nose), whose Euler angles are singular in hover (pitch +90 deg, tail-sitter). The
normalized ``attitude`` and ``rates`` of qrbp logs are those of the Pixhawk frame P
(``flight.model.frames.C_P_FROM_J``): the "quadcopter mode" angles, about 0 in hover, which are
also what PX4 logs (the Pixhawk is mounted as a multicopter's) and what the laboratory's
``Phi/Theta/Psi in Use`` show in hover; ``/reference.attitude_cmd_rad`` is read in the same frame.

Decision: time index ``t_s`` is ``log_time / 1e9`` for qrbp files (the recorder writes time since
the start of the run); for foreign files it is ``(log_time - first log_time) / 1e9`` because they
usually carry Unix-epoch times.
"""

from __future__ import annotations

import io
import json
import os
import struct
import zlib
from collections import defaultdict
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.json as pajson
import zstandard
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import (
    Attachment,
    Channel,
    Chunk,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
)
from mcap.stream_reader import StreamReader

from flight.errors import LogFormatError
from flight.log.info_summary import INDEX_RECORD, MCAP_PROFILE, decode_meta
from flight.log.table import LazyTopics, LogTable, Recovery, euler_frame, first_present
from flight.model.frames import C_P_FROM_J

MCAP_MAGIC = b"\x89MCAP0\r\n"
_WORKERS = min(4, os.cpu_count() or 1)
_OP_MESSAGE = 0x05
_MSG_HEADER = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, log_time, publish_time


@dataclass
class _ChannelData:
    """Payloads of one channel collected over all chunks."""

    topic: str
    encoding: str
    schema: Schema | None
    chunks: list[tuple[bytes, np.ndarray]] = field(default_factory=list)  # records, offsets
    times: list[np.ndarray] = field(default_factory=list)
    count: int = 0

    def blob(self) -> tuple[bytes, np.ndarray]:
        """All payloads, newline after each, and their sizes (for the general JSON path)."""
        parts = [_extract(records, offsets) for records, offsets in self.chunks]
        return b"".join(p[0] for p in parts), np.concatenate([p[1] for p in parts])


def _in_parallel(work: Callable[[range], list[Any]], n: int) -> list[Any]:
    """``work`` over ``range(n)`` split into one contiguous slice per worker thread, in order.

    One task per worker (not per chunk): handing each small chunk to a thread costs more than
    decompressing or parsing it when the machine is busy.
    """
    if n < 8 or _WORKERS == 1:
        return work(range(n))
    bounds = np.linspace(0, n, _WORKERS + 1).astype(int)
    slices = [range(a, b) for a, b in zip(bounds[:-1], bounds[1:])]
    with ThreadPoolExecutor(max_workers=_WORKERS) as pool:
        parts = list(pool.map(work, slices))
    return [x for part in parts for x in part]


# -- chunk handling ------------------------------------------------------------------------------
def _decompress(compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return bytes(data)
    if compression == "zstd":
        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return bytes(lz4.frame.decompress(data))
    raise ValueError(f"unsupported chunk compression {compression!r}")


def _parse_chunk_at(buf: memoryview, offset: int) -> tuple[str, int, int, memoryview]:
    """(compression, uncompressed_size, uncompressed_crc, records) of the Chunk record at offset."""
    if buf[offset] != 0x06:
        raise ValueError(f"no chunk record at offset {offset}")
    pos = offset + 1 + 8 + 16
    size, crc = struct.unpack_from("<QI", buf, pos)
    pos += 12
    (clen,) = struct.unpack_from("<I", buf, pos)
    pos += 4
    compression = bytes(buf[pos : pos + clen]).decode()
    pos += clen
    (rlen,) = struct.unpack_from("<Q", buf, pos)
    pos += 8
    if pos + rlen > len(buf):
        raise ValueError(f"chunk at offset {offset} runs past the end of the file")
    return compression, size, crc, buf[pos : pos + rlen]


def _checked_records(compression: str, size: int, crc: int, data: Any, where: str) -> bytes:
    records = _decompress(compression, data, size)
    if crc != 0 and zlib.crc32(records) != crc:
        raise LogFormatError(f"{where}: chunk CRC mismatch (corrupted bytes)")
    return records


def _extract(records: bytes, offsets: np.ndarray) -> tuple[bytes, np.ndarray]:
    """Payloads of the message records at ``offsets``, each followed by a newline, and sizes."""
    arr = np.frombuffer(records, dtype=np.uint8)
    if offsets.size and (offsets.max() + 9 > arr.size or np.any(arr[offsets] != _OP_MESSAGE)):
        raise ValueError("message index does not match the chunk records")
    lens = arr[offsets[:, None] + 1 + np.arange(8)].copy().view("<u8").ravel()
    starts = offsets + _MSG_HEADER
    ends = offsets + 9 + lens.astype(np.int64)
    if ends.size and ends.max() > arr.size:
        raise ValueError("message runs past the end of its chunk")
    view = memoryview(records)
    pieces = [view[a:b] for a, b in zip(starts.tolist(), ends.tolist())]
    return b"\n".join(pieces) + b"\n", ends - starts


# -- the two read paths ----------------------------------------------------------------------
class _Collector:
    """Accumulates channel payloads from chunks, whichever path found them."""

    def __init__(self) -> None:
        self.channels: dict[int, _ChannelData] = {}
        self.schemas: dict[int, Schema] = {}

    def add_schema(self, schema: Schema) -> None:
        self.schemas[schema.id] = schema

    def add_channel(self, channel: Channel) -> None:
        if channel.id not in self.channels:
            self.channels[channel.id] = _ChannelData(
                topic=channel.topic,
                encoding=channel.message_encoding,
                schema=self.schemas.get(channel.schema_id),
            )

    def add_messages(self, channel_id: int, records: bytes, offsets: np.ndarray, times: Any):
        data = self.channels.get(channel_id)
        if data is None:
            raise ValueError(f"message on unknown channel id {channel_id}")
        arr = np.frombuffer(records, dtype=np.uint8)
        if offsets.size and (
            offsets.min() < 0
            or offsets.max() + 31 > arr.size
            or np.any(arr[offsets] != _OP_MESSAGE)
        ):
            raise ValueError(f"message index of channel {channel_id} does not match its chunk")
        data.chunks.append((records, offsets))
        data.times.append(np.asarray(times, dtype=np.uint64))
        data.count += offsets.size


class _NotIndexed(Exception):
    """The file has no summary or no chunk indexes (allowed by the MCAP spec)."""


def _has_chunks(summary: Any) -> bool:
    stats = summary.statistics
    return stats is None or stats.message_count > 0


def _read_indexed(path: Path, buf: memoryview, collector: _Collector) -> dict[str, Any]:
    reader = make_reader(io.BytesIO(buf))  # type: ignore[arg-type]
    summary = reader.get_summary()
    if summary is None or (not summary.chunk_indexes and _has_chunks(summary)):
        raise _NotIndexed
    for schema in summary.schemas.values():
        collector.add_schema(schema)
    for channel in summary.channels.values():
        collector.add_channel(channel)

    def unpack(index: Any) -> bytes:
        where = f"{path}: chunk at byte {index.chunk_start_offset}"
        compression, size, crc, data = _parse_chunk_at(buf, index.chunk_start_offset)
        return _checked_records(compression, size, crc, data, where)

    # zstd and crc32 release the GIL: chunks decompress in parallel
    unpacked = _in_parallel(
        lambda ks: [unpack(summary.chunk_indexes[k]) for k in ks], len(summary.chunk_indexes)
    )
    for index, records in zip(summary.chunk_indexes, unpacked):
        if not index.message_index_offsets:  # written without message indexes
            _add_records(records, collector)
        for channel_id, mi_offset in index.message_index_offsets.items():
            (n_bytes,) = struct.unpack_from("<I", buf, mi_offset + 1 + 8 + 2)
            pairs = np.frombuffer(buf, dtype="<u8", count=n_bytes // 8, offset=mi_offset + 15)
            pairs = pairs.reshape(-1, 2)
            if len(pairs):
                collector.add_messages(
                    channel_id, records, pairs[:, 1].astype(np.int64), pairs[:, 0]
                )
    meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    atts = {a.name: a.data for a in reader.iter_attachments()}
    header = reader.get_header()
    return {"profile": header.profile, "library": header.library, "meta": meta, "atts": atts}


def _read_linear(
    path: Path, buf: memoryview, collector: _Collector
) -> tuple[dict[str, Any], int, str]:
    """Linear read of everything before the cut; returns (info, bytes used, reason it stopped)."""
    stream = io.BytesIO(buf)
    reader = StreamReader(stream, emit_chunks=True, validate_crcs=False)
    info: dict[str, Any] = {"profile": "", "library": "", "meta": {}, "atts": {}}
    used, stopped = 0, ""
    try:
        for record in reader.records:
            if isinstance(record, Schema):
                collector.add_schema(record)
            elif isinstance(record, Channel):
                collector.add_channel(record)
            elif isinstance(record, Chunk):
                _add_chunk_linear(record, collector, f"{path}: chunk before byte {stream.tell()}")
            elif isinstance(record, Metadata):
                info["meta"][record.name] = dict(record.metadata)
            elif isinstance(record, Message):
                _add_loose_message(record, collector)
            elif isinstance(record, Attachment):
                info["atts"][record.name] = record.data
            elif isinstance(record, Header):
                info["profile"] = record.profile
                info["library"] = record.library
            elif isinstance(record, Footer):
                break
            used = stream.tell()
    except LogFormatError:
        raise
    except (McapError, ValueError, struct.error, EOFError, zstandard.ZstdError) as err:
        stopped = f"stopped at byte {used}: {type(err).__name__}"
    return info, used, stopped


def _add_chunk_linear(chunk: Chunk, collector: _Collector, where: str) -> None:
    try:  # the whole chunk record is there: a failure now is corruption, not truncation
        records = _checked_records(
            chunk.compression, chunk.uncompressed_size, chunk.uncompressed_crc, chunk.data, where
        )
        _add_records(records, collector)
    except (zstandard.ZstdError, ValueError, struct.error) as err:
        if isinstance(err, LogFormatError):
            raise
        raise LogFormatError(f"{where}: corrupted chunk ({type(err).__name__}: {err})") from err


def _add_records(records: bytes, collector: _Collector) -> None:
    """Every record of a decompressed chunk, found by walking it (no message index needed)."""
    by_channel: dict[int, list[tuple[int, int]]] = defaultdict(list)
    pos, end = 0, len(records)
    while pos + 9 <= end:
        op, length = struct.unpack_from("<BQ", records, pos)
        if op == _OP_MESSAGE:
            channel_id, _seq, log_time = struct.unpack_from("<HIQ", records, pos + 9)
            by_channel[channel_id].append((log_time, pos))
        elif op == 0x03:  # schema
            collector.add_schema(_parse_schema(records, pos))
        elif op == 0x04:
            collector.add_channel(_parse_channel(records, pos))
        pos += 9 + length
    for channel_id, items in by_channel.items():
        arr = np.array(items, dtype=np.int64)
        collector.add_messages(channel_id, records, arr[:, 1], arr[:, 0])


def _read_str(data: bytes, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", data, pos)
    return data[pos + 4 : pos + 4 + n].decode(), pos + 4 + n


def _parse_schema(records: bytes, pos: int) -> Schema:
    (sid,) = struct.unpack_from("<H", records, pos + 9)
    name, p = _read_str(records, pos + 11)
    encoding, p = _read_str(records, p)
    (n,) = struct.unpack_from("<I", records, p)
    return Schema(id=sid, name=name, encoding=encoding, data=records[p + 4 : p + 4 + n])


def _parse_channel(records: bytes, pos: int) -> Channel:
    cid, sid = struct.unpack_from("<HH", records, pos + 9)
    topic, p = _read_str(records, pos + 13)
    encoding, p = _read_str(records, p)
    return Channel(id=cid, schema_id=sid, topic=topic, message_encoding=encoding, metadata={})


def _add_loose_message(msg: Message, collector: _Collector) -> None:
    """A message outside chunks (unchunked files): framed like a chunk record."""
    body = struct.pack("<HIQQ", msg.channel_id, msg.sequence, msg.log_time, msg.publish_time)
    record = struct.pack("<BQ", _OP_MESSAGE, len(body) + len(msg.data)) + body + msg.data
    collector.add_messages(msg.channel_id, record, np.array([0]), [msg.log_time])


# -- payloads -> DataFrames ------------------------------------------------------------------
def _arrow_type(schema: dict[str, Any]) -> pa.DataType | None:
    kind = schema.get("type")
    kinds = set(kind) if isinstance(kind, list) else {kind}
    kinds.discard("null")
    if kinds == {"number"}:
        return pa.float64()
    if kinds == {"integer"}:
        return pa.int64()
    if kinds == {"boolean"}:
        return pa.bool_()
    if kinds == {"string"}:
        return pa.string()
    if kinds == {"array"}:
        item = _arrow_type(schema.get("items", {}))
        return pa.list_(item) if item is not None else None
    if kinds == {"object"} and "properties" in schema:
        fields = [(k, _arrow_type(v)) for k, v in schema["properties"].items()]
        if any(t is None for _k, t in fields):
            return None
        return pa.struct(fields)
    return None


def _explicit_schema(data: _ChannelData) -> pa.Schema | None:
    if data.schema is None or data.schema.encoding != "jsonschema":
        return None
    try:
        struct_type = _arrow_type(json.loads(data.schema.data))
    except (ValueError, TypeError):
        return None
    if not isinstance(struct_type, pa.StructType):
        return None
    return pa.schema([struct_type.field(i) for i in range(struct_type.num_fields)])


def _table_to_frame(table: pa.Table, index: pd.Index) -> pd.DataFrame:
    table = table.flatten()
    while any(pa.types.is_struct(f.type) for f in table.schema):
        table = table.flatten()
    cols: dict[str, Any] = {}
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_list(col.type):
            lengths = pa.compute.list_value_length(col).to_numpy(zero_copy_only=False)
            width = int(lengths.max()) if len(lengths) else 0
            if len(lengths) and np.all(lengths == width):
                flat = np.concatenate(
                    [c.flatten().to_numpy(zero_copy_only=False) for c in col.chunks]
                ).astype(float)
                mat = flat.reshape(len(index), width)
                for i in range(width):
                    cols[f"{name}[{i}]"] = mat[:, i]
                continue
        cols[name] = col.to_numpy(zero_copy_only=False)
    frame = pd.DataFrame(cols, index=index)
    return frame.drop(columns=["t_s"], errors="ignore")


def _numeric_columns(data: _ChannelData, first: bytes) -> tuple[list[str], list[str]] | None:
    """(column names, boolean columns) if every field is a number, bool or list of numbers."""
    if data.schema is None or data.schema.encoding != "jsonschema":
        return None
    try:
        props = json.loads(data.schema.data)["properties"]
        record = json.loads(first)
    except (ValueError, KeyError, TypeError):
        return None
    if list(record) != list(props):
        return None
    names, bools = [], []
    for key, value in record.items():
        arrow = _arrow_type(props[key])
        if arrow in (pa.float64(), pa.int64()) and not isinstance(value, list):
            names.append(key)
        elif arrow == pa.bool_() and isinstance(value, bool):
            names.append(key)
            bools.append(key)
        elif arrow == pa.list_(pa.float64()) and isinstance(value, list):
            names.extend(f"{key}[{i}]" for i in range(len(value)))
        else:
            return None
    return names, bools


def _compiled_frame(data: _ChannelData, index: pd.Index) -> pd.DataFrame | None:
    """qrbp's numeric channels through the compiled parser (flight.log.json_numbers).

    None (then the general path runs) if a message does not have the first message's layout.
    """
    from flight.log.json_numbers import parse_messages

    records0, offsets0 = data.chunks[0]
    first = _extract(records0, offsets0[:1])[0].rstrip(b"\n")
    found = _numeric_columns(data, first)
    if found is None:
        return None
    names, bools = found
    out = np.empty((data.count, len(names)))
    # the layout of the first message; then every chunk is checked against it
    _bad, _n, layout = parse_messages(
        np.frombuffer(records0, dtype=np.uint8),
        offsets0[:1],
        len(names),
        out,
        0,
        np.zeros((4, 4), dtype=np.int64),
        np.uint64(0),
    )
    layout = np.uint64(layout)  # numba hands a uint64 back as a Python int
    rows = np.concatenate(([0], np.cumsum([o.size for _r, o in data.chunks])))

    def parse(ks: range) -> list[bool]:  # the kernel releases the GIL (nogil)
        fixups = np.zeros((4096, 4), dtype=np.int64)
        done = []
        for k in ks:
            records, offsets = data.chunks[k]
            arr = np.frombuffer(records, dtype=np.uint8)
            bad, nfix, _l = parse_messages(
                arr, offsets, len(names), out, int(rows[k]), fixups, layout
            )
            for r, c, a, b in fixups[:nfix]:  # numbers outside the exact fast paths
                out[r, c] = float(arr[a:b].tobytes())
            done.append(bool(bad == -1))
        return done

    if not all(_in_parallel(parse, len(data.chunks))):
        return None
    frame = pd.DataFrame(out, index=index, columns=names)
    for name in bools:
        frame[name] = frame[name].astype(bool)
    return frame.drop(columns=["t_s"], errors="ignore")


def _channel_frame(data: _ChannelData, t0_ns: int, fast: bool) -> pd.DataFrame:
    times = np.concatenate(data.times) if data.times else np.zeros(0, np.uint64)
    index = pd.Index((times.astype(np.int64) - t0_ns) / 1e9, name="t_s")
    if data.count == 0:
        return pd.DataFrame(index=index)
    frame = _compiled_frame(data, index) if fast and data.encoding == "json" else None
    if frame is None:
        frame = _general_frame(data, index)
    if not frame.index.is_monotonic_increasing:
        frame = frame.sort_index(kind="stable")
    return frame


def _general_frame(data: _ChannelData, index: pd.Index) -> pd.DataFrame:
    blob, sizes = data.blob()
    if data.encoding != "json":
        # decision: foreign binary encodings (protobuf, ros2, ...) are listed with their message
        # times and sizes only; decoding them is left to Foxglove.
        return pd.DataFrame({"payload_bytes": sizes}, index=index)
    explicit = _explicit_schema(data)
    read_opts = pajson.ReadOptions(block_size=max(4 << 20, 2 * int(sizes.max()) + 2))
    parse_opts = pajson.ParseOptions(explicit_schema=explicit, unexpected_field_behavior="infer")
    try:
        table = pajson.read_json(io.BytesIO(blob), read_options=read_opts, parse_options=parse_opts)
    except pa.ArrowInvalid:
        rows = [json.loads(line) for line in blob.splitlines() if line]
        table = pa.Table.from_pylist(rows)
    return _table_to_frame(table, index)


def _loader(data: _ChannelData, t0_ns: int, fast: bool) -> Callable[[], pd.DataFrame]:
    return lambda: _channel_frame(data, t0_ns, fast)


def _times_loader(data: _ChannelData, t0_ns: int) -> Callable[[], np.ndarray]:
    """Message times from the message indexes, sorted as the decoded frame is."""

    def times() -> np.ndarray:
        if not data.times:
            return np.zeros(0)
        return np.sort((np.concatenate(data.times).astype(np.int64) - t0_ns) / 1e9, kind="stable")

    return times


# -- qrbp mapping ------------------------------------------------------------------------------
def _vec(topic: str, field_name: str, names: tuple[str, ...]) -> dict[str, tuple[str, str]]:
    return {n: (topic, f"{field_name}[{i}]") for i, n in enumerate(names)}


_STATE_TOPICS = ("/state", "/truth")  # runner / bench write /state; qrbp simulate writes /truth


def _candidates(
    topics: tuple[str, ...], field_name: str, names: tuple[str, ...]
) -> list[tuple[str, dict[str, str]]]:
    return [(t, {n: f"{field_name}[{i}]" for i, n in enumerate(names)}) for t in topics]


QRBP_CANDIDATES: dict[str, list[tuple[str, dict[str, str]]]] = {
    "attitude_sp": _candidates(
        ("/reference",), "attitude_cmd_rad", ("roll_rad", "pitch_rad", "yaw_rad")
    ),
    "rates_sp": _candidates(("/reference",), "omega_cmd_rad_s", ("p_rad_s", "q_rad_s", "r_rad_s")),
    "position": _candidates(_STATE_TOPICS, "pos_ned_m", ("x_m", "y_m", "z_m")),
    "position_sp": _candidates(("/reference",), "pos_ned_m", ("x_m", "y_m", "z_m")),
    "velocity": _candidates(_STATE_TOPICS, "vel_ned_m_s", ("vx_m_s", "vy_m_s", "vz_m_s")),
    "velocity_sp": _candidates(("/reference",), "vel_ned_m_s", ("vx_m_s", "vy_m_s", "vz_m_s")),
    "battery": [("/battery", {"voltage_v": "voltage_v"})],
    "mode": [("/mode", {"mode": "mode"}), ("/runner", {"mode": "state"})],
    "vtol": [("/mode", {"vtol_state": "vtol_state"})],
}
_OPTIONAL = {"battery": {"current_a": "current_a", "remaining": "remaining"}}


def _picker(group: str) -> Callable[[LogTable], pd.DataFrame | None]:
    """Lazy selection: the first candidate topic present (decoded only when asked for)."""

    def pick(log: LogTable) -> pd.DataFrame | None:
        present = {t: log.topics[t] for t, _ in QRBP_CANDIDATES[group] if t in log.topics}
        found = first_present(present, QRBP_CANDIDATES[group])
        if found is None:
            return None
        topic = next(iter(found.values()))[0]
        frame = present[topic]
        for common, src in _OPTIONAL.get(group, {}).items():
            if src in frame.columns:
                found[common] = (topic, src)
        return pd.DataFrame({c: frame[src] for c, (_t, src) in found.items()})

    return pick


def _qrbp_attitude(log: LogTable) -> pd.DataFrame | None:
    topic = next((t for t in _STATE_TOPICS if t in log.topics), None)
    if topic is None:
        return None
    state = log.topics[topic]
    if "euler_rad[0]" in state.columns:
        cols = [f"euler_rad[{i}]" for i in range(3)]
        return state[cols].set_axis(["roll_rad", "pitch_rad", "yaw_rad"], axis=1)
    qcols = [f"q_wxyz[{i}]" for i in range(4)]
    if not all(c in state.columns for c in qcols):
        return None
    return euler_frame(state.index, state[qcols].to_numpy(), C_P_FROM_J)


def _qrbp_rates(log: LogTable) -> pd.DataFrame | None:
    """Body rates in frame P (omega_P = C_P_FROM_J omega_J), matching the P-frame angles."""
    topic = next((t for t in _STATE_TOPICS if t in log.topics), None)
    cols = [f"omega_frd_rad_s[{i}]" for i in range(3)]
    if topic is None or not all(c in log.topics[topic].columns for c in cols):
        return None
    state = log.topics[topic]
    omega_p = state[cols].to_numpy(dtype=float) @ C_P_FROM_J.T
    return pd.DataFrame(omega_p, index=state.index, columns=["p_rad_s", "q_rad_s", "r_rad_s"])


def _qrbp_actuators(log: LogTable) -> pd.DataFrame | None:
    if "/command" not in log.topics:
        return None
    cmd = log.topics["/command"]
    for prefix in ("motors[", "u["):
        cols = [c for c in cmd.columns if c.startswith(prefix)]
        if cols:
            return cmd[cols].set_axis([f"out_{i}" for i in range(len(cols))], axis=1)
    return None


def qrbp_derived() -> dict[str, Callable[[LogTable], pd.DataFrame | None]]:
    """The normalized groups of a qrbp log, computed from its topics."""
    return {
        **{g: _picker(g) for g in QRBP_CANDIDATES},
        "attitude": _qrbp_attitude,
        "rates": _qrbp_rates,
        "actuators": _qrbp_actuators,
    }


# -- entry point -------------------------------------------------------------------------------
def read_mcap(path: str | Path) -> LogTable:
    """Read an MCAP file; recovers cut-off files (see module docstring).

    Raises
    ------
    LogFormatError
        Not MCAP, empty, corrupted, or truncated before the first complete chunk.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise LogFormatError(f"{path}: cannot read ({err.strerror})") from err
    if not raw.startswith(MCAP_MAGIC):
        raise LogFormatError(f"{path}: not an MCAP file (no MCAP magic at the start)")
    buf = memoryview(raw)
    collector = _Collector()
    complete = len(raw) >= 2 * len(MCAP_MAGIC) and raw.endswith(MCAP_MAGIC)
    recovery = Recovery(True, 0, len(raw), len(raw))
    if complete:
        try:
            info = _read_indexed(path, buf, collector)
        except _NotIndexed:  # valid but without summary/chunk indexes: read it linearly
            collector = _Collector()
            info, _used, stopped = _read_linear(path, buf, collector)
            if stopped:
                raise LogFormatError(f"{path}: corrupted MCAP ({stopped})") from None
        except LogFormatError:
            raise
        except (McapError, ValueError, struct.error, IndexError, zstandard.ZstdError) as err:
            raise LogFormatError(f"{path}: corrupted MCAP ({type(err).__name__}: {err})") from err
    else:
        info, used, stopped = _read_linear(path, buf, collector)
        n = sum(c.count for c in collector.channels.values())
        if n == 0:
            raise LogFormatError(
                f"{path}: truncated MCAP with no complete chunk ({len(raw)} bytes); nothing to recover"
            )
        recovery = Recovery(False, n, used, len(raw), stopped)
    is_qrbp = info["profile"] == MCAP_PROFILE or "qrbp" in info["meta"]
    all_times = [t[0] for c in collector.channels.values() for t in c.times if len(t)]
    t0_ns = 0 if is_qrbp or not all_times else int(min(all_times))
    loaders: dict[str, Callable[[], pd.DataFrame]] = {}
    time_loaders: dict[str, Callable[[], np.ndarray]] = {}
    for cid, data in collector.channels.items():
        name = data.topic if data.topic not in loaders else f"{data.topic}#{cid}"
        loaders[name] = _loader(data, t0_ns, is_qrbp)
        time_loaders[name] = _times_loader(data, t0_ns)
    metadata = {
        "mcap": {"profile": info["profile"], "library": info["library"]},
        **{name: decode_meta(m) for name, m in info["meta"].items() if name != INDEX_RECORD},
        "attachments": info["atts"],
        "message_counts": {
            (d.topic if d.topic in loaders else f"{d.topic}#{cid}"): d.count
            for cid, d in collector.channels.items()
        },
    }
    return LogTable(
        path=path,
        format="qrbp-mcap" if is_qrbp else "mcap",
        topics=LazyTopics(loaders),
        metadata=metadata,
        recovery=recovery,
        time_loaders=time_loaders,
        derived=qrbp_derived() if is_qrbp else {},
    )
