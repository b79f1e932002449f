"""The link inspector: every MAVLink message (or DDS topic) seen, its rate and its last value.

The vehicle backend calls :meth:`MessageInspector.on_message` on its receive thread for every
message parsed from the link (``add_message_listener`` of the pymavlink backend, any sender) or
every sample of the topics it reads (``add_topic_listener`` of the DDS backend). That path only
appends a receive time and keeps a reference to the message, so it costs little per message;
formatting happens when the table is asked for (:meth:`rows`).

Rate: over the receptions within the sliding window (``window_s``, default 2 s), the intervals
between the first and the last of them divided by the time they span, so a steady stream reads
its rate from its second message on; a message that stops reads 0 Hz once its last reception
leaves the window, and a message slower than one per window reads 0 Hz (count and age still
show). Messages are keyed by name and source (``system/component``
on MAVLink, ``dds`` on DDS), as QGroundControl's inspector lists them
(``docs/groundstation-tools.md``).
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

WINDOW_S = 2.0
VALUE_CHARS = 160


@dataclass(frozen=True, slots=True)
class InspectorRow:
    name: str
    source: str
    rate_hz: float
    count: int
    age_s: float
    value: str


class _Entry:
    __slots__ = ("times", "count", "first_s", "last")

    def __init__(self, now: float, msg: Any) -> None:
        self.times: deque[float] = deque()
        self.count = 0
        self.first_s = now
        self.last = msg


def describe_value(msg: Any, limit: int = VALUE_CHARS) -> str:
    """``field=value, ...`` of a MAVLink message or a DDS sample, cut to ``limit`` characters."""
    if hasattr(msg, "to_dict"):
        fields = {k: v for k, v in msg.to_dict().items() if k != "mavpackettype"}
    elif dataclasses.is_dataclass(msg) and not isinstance(msg, type):
        fields = {f.name: getattr(msg, f.name) for f in dataclasses.fields(msg)}
    else:
        fields = {"value": msg}
    parts = []
    for k, v in fields.items():
        if isinstance(v, float):
            text = f"{v:.4g}"
        elif isinstance(v, bytes | bytearray):
            text = v.split(b"\x00", 1)[0].decode("ascii", errors="replace")
        elif isinstance(v, list | tuple):
            text = "[" + ", ".join(f"{x:.3g}" if isinstance(x, float) else str(x) for x in v[:8])
            text += ", …]" if len(v) > 8 else "]"
        else:
            text = str(v)
        parts.append(f"{k}={text}")
    out = ", ".join(parts)
    return out if len(out) <= limit else out[: limit - 1] + "…"


class MessageInspector:
    """Counts and rates of every message seen on the vehicle link (thread-safe)."""

    def __init__(
        self, window_s: float = WINDOW_S, clock: Callable[[], float] = time.monotonic
    ) -> None:
        self.window_s = window_s
        self._clock = clock
        self._lock = threading.Lock()
        self._entries: dict[tuple[str, str], _Entry] = {}
        self._unsubscribe: Callable[[], None] | None = None
        self.source = "no vehicle"
        """What is being inspected: ``MAVLink``, ``DDS topics``, or why nothing is."""

    # ---------------------------------------------------------------- attaching
    def attach(self, vehicle: Any) -> None:
        """Inspect ``vehicle`` from now on (None: nothing); the counts start over."""
        self.detach()
        if vehicle is None:
            return
        if hasattr(vehicle, "add_message_listener"):
            self._unsubscribe = vehicle.add_message_listener(self.on_message)
            self.source = "MAVLink messages"
        elif hasattr(vehicle, "add_topic_listener"):
            self._unsubscribe = vehicle.add_topic_listener(self.on_topic)
            self.source = "DDS topics (those the DDS backend reads)"
        else:
            backend = getattr(vehicle, "backend", type(vehicle).__name__)
            self.source = f"not available on the {backend} backend"

    def detach(self) -> None:
        unsubscribe, self._unsubscribe = self._unsubscribe, None
        if unsubscribe is not None:
            unsubscribe()
        with self._lock:
            self._entries.clear()
        self.source = "no vehicle"

    # ---------------------------------------------------------------- receive thread
    def on_message(self, msg: Any) -> None:
        try:
            key = (msg.get_type(), f"{msg.get_srcSystem()}/{msg.get_srcComponent()}")
        except AttributeError:
            return
        self._record(key, msg)

    def on_topic(self, item: tuple[str, Any]) -> None:
        topic, sample = item
        self._record((topic, "dds"), sample)

    def _record(self, key: tuple[str, str], msg: Any) -> None:
        now = self._clock()
        with self._lock:
            entry = self._entries.get(key)
            if entry is None:
                entry = self._entries[key] = _Entry(now, msg)
            entry.times.append(now)
            entry.count += 1
            entry.last = msg
            horizon = now - self.window_s
            while entry.times and entry.times[0] < horizon:
                entry.times.popleft()

    # ---------------------------------------------------------------- reading
    def rate_hz(self, name: str, source: str | None = None) -> float:
        """The current rate of ``name`` (summed over sources unless one is given)."""
        return sum(r.rate_hz for r in self.rows() if r.name == name and source in (None, r.source))

    def rows(self, query: str = "") -> list[InspectorRow]:
        """Every message seen (matching ``query`` in its name), by name."""
        now = self._clock()
        horizon = now - self.window_s
        q = query.strip().lower()
        with self._lock:
            items = [
                (key, [t for t in e.times if t >= horizon], e.count, e.last)
                for key, e in self._entries.items()
                if not q or q in key[0].lower()
            ]
        rows = []
        for (name, source), recent, count, last in sorted(items, key=lambda i: i[0]):
            span = recent[-1] - recent[0] if len(recent) >= 2 else 0.0
            rate = (len(recent) - 1) / span if span > 0 else 0.0
            age = now - recent[-1] if recent else self.window_s
            rows.append(InspectorRow(name, source, rate, count, age, describe_value(last)))
        return rows
