"""The generated DDS types against the vendored .msg files, read by an independent parser
(rosbags), and their CDR bytes against rosbags' independent CDR serializer."""

from __future__ import annotations

import typing
from pathlib import Path

import numpy as np
import pytest
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.base import Nodetype

from flight.link.dds.msgdefs import MSG_DIR, MsgFormatError, parse_msg
from flight.link.dds.topics import MESSAGES, PX4_VERSIONS, dds_topic, dds_type_name
from flight.link.dds.types import message_type

CASES = [(v, m) for v in PX4_VERSIONS for m in MESSAGES]
NUMPY = {
    "bool": np.bool_,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}


def _rosbags_fields(version: str, msg: str) -> tuple[object, list]:
    path = MSG_DIR / PX4_VERSIONS[version] / f"{msg}.msg"
    name = f"px4_msgs/msg/{msg}"
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(path.read_text(), name))
    return store, store.fielddefs[name][1]


def _idl_kind(hint: object) -> tuple[str, int | None]:
    """('uint64', None) or ('float32', 4) from a cyclonedds field annotation."""
    meta = typing.get_args(hint)[1] if typing.get_origin(hint) is typing.Annotated else None
    if meta is None:
        assert hint is bool
        return "bool", None
    if isinstance(meta, str):
        return meta, None
    inner = typing.get_args(typing.get_args(typing.get_args(hint)[0])[0])
    kind = inner[1] if inner else "bool"
    return kind, meta.length


@pytest.mark.parametrize(("version", "msg"), CASES)
def test_fields_match_the_msg_file(version: str, msg: str) -> None:
    _, ros_fields = _rosbags_fields(version, msg)
    cls = message_type(msg, version)
    hints = typing.get_type_hints(cls, include_extras=True)
    assert list(hints) == [name for name, _ in ros_fields], "field names or order differ"
    for name, (node, spec) in ros_fields:
        if node == Nodetype.BASE:
            expected = (spec[0], None)
        else:
            assert node == Nodetype.ARRAY, f"{msg}.{name}: only fixed arrays are expected"
            expected = (spec[0][1][0], spec[1])
        assert _idl_kind(hints[name]) == expected, f"{msg}.{name}"
    assert cls.__idl_typename__ == dds_type_name(msg) == f"px4_msgs::msg::dds_::{msg}_"


def _sample_values(fields: list, seed: int) -> dict[str, object]:
    """Distinct non-zero values per field (within each type's range)."""
    rng = np.random.default_rng(seed)
    values: dict[str, object] = {}
    for name, (node, spec) in fields:
        kind, n = (spec[0], None) if node == Nodetype.BASE else (spec[0][1][0], spec[1])
        count = 1 if n is None else n
        if kind == "bool":
            raw = rng.integers(0, 2, count).astype(bool)
        elif kind.startswith("float"):
            raw = rng.normal(0, 100, count).astype(NUMPY[kind])
        else:
            info = np.iinfo(NUMPY[kind])
            raw = rng.integers(info.min, info.max, count, dtype=NUMPY[kind], endpoint=True)
        values[name] = raw if n is not None else raw[0]
    return values


@pytest.mark.parametrize(("version", "msg"), CASES)
def test_cdr_bytes_equal_rosbags(version: str, msg: str) -> None:
    store, fields = _rosbags_fields(version, msg)
    values = _sample_values(fields, seed=len(msg) * 7 + len(version))
    ros_cls = store.types[f"px4_msgs/msg/{msg}"]
    expected = bytes(store.serialize_cdr(ros_cls(**values), f"px4_msgs/msg/{msg}"))
    plain = {k: (v.tolist() if isinstance(v, np.ndarray) else v.item()) for k, v in values.items()}
    sample = message_type(msg, version)(**plain)
    encoded = sample.serialize()
    assert encoded == expected
    assert encoded[:4] == b"\x00\x01\x00\x00"  # XCDR1, little-endian (CDR_LE)
    assert message_type(msg, version).deserialize(expected) == sample


def test_topic_names_with_namespace_and_versions() -> None:
    assert dds_topic("vehicle_odometry") == "rt/fmu/out/vehicle_odometry"
    assert dds_topic("actuator_motors", namespace="px4_1") == "rt/px4_1/fmu/in/actuator_motors"
    assert dds_topic("vehicle_status", "1.15") == "rt/fmu/out/vehicle_status"
    assert dds_topic("vehicle_status", "1.16", "/px4_1/") == "rt/px4_1/fmu/out/vehicle_status_v1"
    assert dds_topic("vehicle_odometry", "1.16") == "rt/fmu/out/vehicle_odometry"  # version 0


def test_v116_definitions_differ_where_px4_changed_them() -> None:
    old = typing.get_type_hints(message_type("VehicleStatus", "1.15"))
    new = typing.get_type_hints(message_type("VehicleStatus", "1.16"))
    assert "avoidance_system_required" in old and "avoidance_system_required" not in new


def test_parser_rejects_what_it_cannot_read(tmp_path: Path) -> None:
    with pytest.raises(MsgFormatError, match=r"Foo.msg line 2: .*string\[\] names"):
        parse_msg("Foo", "uint64 timestamp\nstring[] names\n", "Foo.msg")
    with pytest.raises(MsgFormatError, match="line 1"):
        parse_msg("Foo", "px4_msgs/Other nested\n", "Foo.msg")
    parsed = parse_msg("Foo", "# c\nuint8 A = 3 # k\nfloat32[4] q  # q\n")
    assert parsed.constants == {"A": 3} and [f.array_len for f in parsed.fields] == [4]
