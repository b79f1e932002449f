"""The summary figures of a run, gathered while it is recorded and computed when it closes.

:class:`RunIndex` keeps what ``qrbp log info`` needs beyond the MCAP statistics: every message
time (int64 ns, 8 bytes a message), each channel's column layout, and the few fields the
summary reads values of (positions for the tracking RMS, mode strings for the mode segments).
At close it builds a :class:`~flight.log.table.LogTable` of exactly those columns (the others
present but empty, NaN) and runs the same :func:`flight.log.metrics.summary` a full scan runs,
so the stored figures equal the scan's (a test holds the two paths to the same output).

A channel whose records change layout (other fields, other list lengths) would be read back by
the reader's general path, whose columns this class does not model: the index is then not
written and ``qrbp log info`` scans the file.
"""

from __future__ import annotations

import math
from array import array
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from flight.log.info_summary import DATA_KEYS

#: channel -> fields whose values the summary reads (the rest: column names only)
VALUE_FIELDS: dict[str, tuple[str, ...]] = {
    "/state": ("pos_ned_m",),
    "/truth": ("pos_ned_m",),
    "/reference": ("pos_ned_m",),
    "/mode": ("mode", "vtol_state"),
    "/runner": ("state",),
}


_SCALARS = (float, int, bool, str)


def _layout(record: Mapping[str, Any]) -> tuple[tuple[str, int], ...]:
    """(field, list length or -1) of every field, in order (called for every message)."""
    return tuple(
        [
            (
                k,
                -1
                if type(v) in _SCALARS or not isinstance(v, list | tuple | np.ndarray)
                else len(v),
            )
            for k, v in record.items()
        ]
    )


def _columns(layout: tuple[tuple[str, int], ...]) -> list[str]:
    """Column names the reader gives a channel of this layout (lists as ``name[i]``)."""
    out: list[str] = []
    for key, n in layout:
        out.extend([key] if n < 0 else [f"{key}[{i}]" for i in range(n)])
    return out


class _Channel:
    def __init__(self, layout: tuple[tuple[str, int], ...] | None, fields: tuple[str, ...]):
        self.layout = layout
        self.times = array("q")
        self.values: dict[str, list[Any] | array] = {
            f: array("d") if dict(layout or ()).get(f, -1) >= 0 else [] for f in fields
        }


class RunIndex:
    """Collects message times and the few values the summary needs; see module docstring."""

    def __init__(self) -> None:
        self._channels: dict[str, _Channel] = {}
        self.consistent = True

    def add(self, channel: str, log_time_ns: int, record: Mapping[str, Any] | None) -> None:
        """One message; ``record`` None for a channel whose columns the summary never reads."""
        data = self._channels.get(channel)
        layout = None if record is None else _layout(record)
        if data is None:
            fields = VALUE_FIELDS.get(channel, ()) if layout is not None else ()
            data = self._channels[channel] = _Channel(layout, fields)
        elif layout != data.layout:
            self.consistent = False  # no index will be written: stop collecting values
        data.times.append(log_time_ns)
        if record is None or not self.consistent:
            return
        for name, values in data.values.items():
            value = record.get(name)
            if isinstance(values, array):  # a list field of the (checked) first layout
                values.extend(math.nan if v is None else float(v) for v in record[name])
            else:
                values.append(value)

    def summary_parts(self, path: Path) -> dict[str, Any] | None:
        """The data figures of ``qrbp log info``, or None if the file must be scanned."""
        if not self.consistent or not self._channels:
            return None
        import pandas as pd

        from flight.log.mcap_reader import qrbp_derived
        from flight.log.metrics import summary
        from flight.log.table import LogTable, Recovery

        topics = {name: self._frame(data, pd) for name, data in self._channels.items()}
        table = LogTable(
            path=path,
            format="qrbp-mcap",
            topics=topics,
            recovery=Recovery(True, 0, 0, 0),
            derived=qrbp_derived(),
        )
        info = summary(table)
        return {k: info.get(k) for k in (*DATA_KEYS, "tracking_rms_m")}

    @staticmethod
    def _frame(data: _Channel, pd: Any) -> Any:
        times = np.frombuffer(data.times, dtype=np.int64)
        index = pd.Index(times / 1e9, name="t_s")
        cols: dict[str, Any] = {}
        for key, n in data.layout or ():
            values = data.values.get(key)
            if values is None:
                names = [key] if n < 0 else [f"{key}[{i}]" for i in range(n)]
                cols.update({c: np.full(len(times), np.nan) for c in names})
            elif isinstance(values, array):
                mat = np.frombuffer(values, dtype=float).reshape(len(times), n)
                cols.update({f"{key}[{i}]": mat[:, i] for i in range(n)})
            else:
                cols[key] = np.asarray(values, dtype=object)
        frame = pd.DataFrame(cols, index=index, columns=_columns(data.layout or ()))
        if not frame.index.is_monotonic_increasing:
            frame = frame.sort_index(kind="stable")
        return frame
