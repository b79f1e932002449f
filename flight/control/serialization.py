"""Controller state <-> plain dict (JSON-able), by field name, for logs and restarts.

Works for any nesting of frozen dataclasses whose fields are floats, ints, bools, strings,
numpy arrays or other such dataclasses. Arrays keep their shape; no flat hand-packed vectors.
"""

from __future__ import annotations

import dataclasses
import typing
from typing import Any, TypeVar

import numpy as np

from flight.errors import ConfigError

T = TypeVar("T")


def to_dict(obj: Any) -> dict[str, Any]:
    """A dataclass instance as nested dicts / lists."""
    if not dataclasses.is_dataclass(obj) or isinstance(obj, type):
        raise TypeError(f"expected a dataclass instance, got {type(obj).__name__}")
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            out[f.name] = to_dict(value)
        elif isinstance(value, np.ndarray):
            out[f.name] = {"shape": list(value.shape), "data": value.ravel().tolist()}
        elif isinstance(value, np.generic):
            out[f.name] = value.item()
        else:
            out[f.name] = value
    return out


def from_dict(cls: type[T], data: dict[str, Any], where: str = "") -> T:
    """Rebuild ``cls`` from :func:`to_dict` output; errors name the field."""
    hints = typing.get_type_hints(cls)
    kwargs: dict[str, Any] = {}
    for f in dataclasses.fields(cls):  # type: ignore[arg-type]
        name = f"{where}.{f.name}" if where else f.name
        if f.name not in data:
            raise ConfigError(f"controller state: field {name} missing")
        raw = data[f.name]
        hint = hints[f.name]
        if isinstance(hint, type) and dataclasses.is_dataclass(hint):
            kwargs[f.name] = from_dict(hint, raw, name)
        elif isinstance(raw, dict) and "shape" in raw and "data" in raw:
            kwargs[f.name] = np.asarray(raw["data"], dtype=float).reshape(raw["shape"])
        else:
            kwargs[f.name] = raw
    return cls(**kwargs)
