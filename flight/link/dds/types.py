"""The vendored ``.msg`` definitions as cyclonedds ``IdlStruct`` types, on the wire as ROS 2.

Field order and types are those of the ``.msg`` file (constants are not fields); the type name
is ``px4_msgs::msg::dds_::Name_``; cyclonedds encodes them as XCDR1 little-endian, as ROS 2 does
for these final, flat structs. Types are built once per (message, PX4 version) and cached.
"""

from __future__ import annotations

import functools
from typing import Any

from cyclonedds.idl import IdlStruct, make_idl_struct
from cyclonedds.idl import types as idl

from flight.link.dds.msgdefs import Field, MsgDef
from flight.link.dds.topics import DEFAULT_PX4_VERSION, dds_type_name, message_def

IDL_TYPES: dict[str, Any] = {
    "bool": bool,
    "int8": idl.int8,
    "uint8": idl.uint8,
    "int16": idl.int16,
    "uint16": idl.uint16,
    "int32": idl.int32,
    "uint32": idl.uint32,
    "int64": idl.int64,
    "uint64": idl.uint64,
    "float32": idl.float32,
    "float64": idl.float64,
}


def field_type(field: Field) -> Any:
    base = IDL_TYPES[field.type]
    return base if field.array_len is None else idl.array[base, field.array_len]  # type: ignore[misc]


def struct_for(definition: MsgDef) -> type[IdlStruct]:
    fields = {f.name: field_type(f) for f in definition.fields}
    return make_idl_struct(f"{definition.name}_", dds_type_name(definition.name), fields)


@functools.cache
def message_type(msg: str, px4_version: str = DEFAULT_PX4_VERSION) -> type[IdlStruct]:
    """The IdlStruct class of ``msg`` (e.g. ``"VehicleOdometry"``) in ``px4_version``."""
    return struct_for(message_def(msg, px4_version))


@functools.cache
def _zeros(msg: str, px4_version: str) -> tuple[tuple[str, Any, int | None], ...]:
    out = []
    for f in message_def(msg, px4_version).fields:
        scalar: Any = False if f.type == "bool" else (0.0 if f.type.startswith("float") else 0)
        out.append((f.name, scalar, f.array_len))
    return tuple(out)


def zero_sample(msg: str, px4_version: str = DEFAULT_PX4_VERSION, **values: Any) -> Any:
    """A sample with every field zero (False, 0, 0.0, arrays of zeros) except ``values``."""
    kwargs = {name: z if n is None else [z] * n for name, z, n in _zeros(msg, px4_version)}
    if not values.keys() <= kwargs.keys():
        unknown = sorted(set(values) - set(kwargs))
        raise KeyError(f"{msg}: no field {unknown[0]!r}")
    kwargs.update(values)
    return message_type(msg, px4_version)(**kwargs)
