"""ROS 2 ``.msg`` definitions read into field lists (pure text parsing, no DDS).

A ``.msg`` line is ``TYPE NAME`` (a field), ``TYPE[N] NAME`` (a fixed array) or
``TYPE NAME = VALUE`` (a constant, not on the wire); ``#`` starts a comment. PX4's messages use
only primitive types and fixed arrays, which is all this parser accepts: anything else raises
:class:`MsgFormatError` naming the file and line, so a changed definition cannot be half-read.
"""

from __future__ import annotations

import functools
import re
from dataclasses import dataclass
from pathlib import Path

from flight.errors import ConfigError

PRIMITIVES = (
    "bool",
    "int8",
    "uint8",
    "int16",
    "uint16",
    "int32",
    "uint32",
    "int64",
    "uint64",
    "float32",
    "float64",
)
MSG_DIR = Path(__file__).parent / "msg"

_FIELD = re.compile(r"^(?P<type>[a-z0-9]+)(\[(?P<n>[0-9]+)\])?\s+(?P<name>[a-z][a-z0-9_]*)$")
_CONSTANT = re.compile(r"^(?P<type>[a-z0-9]+)\s+(?P<name>[A-Z][A-Z0-9_]*)\s*=\s*(?P<value>\S+)$")


class MsgFormatError(ConfigError):
    """A ``.msg`` file this parser does not understand."""


@dataclass(frozen=True, slots=True)
class Field:
    type: str
    name: str
    array_len: int | None = None  # None: a scalar


@dataclass(frozen=True, slots=True)
class MsgDef:
    name: str
    fields: tuple[Field, ...]
    constants: dict[str, int | float]

    @property
    def message_version(self) -> int:
        """``MESSAGE_VERSION`` (PX4 v1.16+; 0 when absent, as PX4 treats it)."""
        return int(self.constants.get("MESSAGE_VERSION", 0))


def _number(text: str) -> int | float:
    try:
        return int(text, 0)
    except ValueError:
        return float(text)


def parse_msg(name: str, text: str, source: str = "") -> MsgDef:
    """Parse the text of ``NAME.msg``; ``source`` names it in errors."""
    fields: list[Field] = []
    constants: dict[str, int | float] = {}
    for lineno, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        line = re.sub(r"\s+", " ", line)
        const = _CONSTANT.match(line)
        if const:
            constants[const["name"]] = _number(const["value"])
            continue
        field = _FIELD.match(line)
        if field is None or field["type"] not in PRIMITIVES:
            raise MsgFormatError(
                f"{source or name + '.msg'} line {lineno}: {raw.strip()!r}: expected "
                "'TYPE NAME', 'TYPE[N] NAME' or a constant, TYPE one of " + ", ".join(PRIMITIVES)
            )
        n = int(field["n"]) if field["n"] else None
        fields.append(Field(field["type"], field["name"], n))
    return MsgDef(name, tuple(fields), constants)


@functools.cache
def load_msg(version_dir: str, name: str) -> MsgDef:
    """The vendored definition ``msg/<version_dir>/<name>.msg`` (read once per process)."""
    path = MSG_DIR / version_dir / f"{name}.msg"
    try:
        text = path.read_text()
    except FileNotFoundError as err:
        raise ConfigError(f"{path}: no vendored definition of {name}") from err
    return parse_msg(name, text, str(path))
