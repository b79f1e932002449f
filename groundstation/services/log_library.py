"""Log library service behind the ground station's logs panel (no viser import here).

Open MCAP / PX4 ULog / laboratory logs, list their channels and columns, and serve plot-ready
series for a zoom window, decimated so that peaks survive (min/max, the default) or the shape is
kept (LTTB). Two logs can be overlaid on a common time axis (each from its own start, or absolute).

Normalized states are offered as pseudo-channels ``norm:<group>`` (``norm:position``,
``norm:attitude``, ...; see :mod:`flight.log.table`) so the panel can overlay e.g. a PX4 ULog and a
qrbp flight on the same columns.

Thread-safe: the panel's callbacks may run on several threads.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd

from flight.errors import QrbpError
from flight.log import read_log
from flight.log.decimate import lttb, minmax
from flight.log.metrics import summary
from flight.log.table import LogTable

NORM_PREFIX = "norm:"
Method = Literal["minmax", "lttb"]


class LogLibraryError(QrbpError, KeyError):
    """Unknown log id, channel or column."""

    def __str__(self) -> str:  # KeyError would add quotes
        return str(self.args[0]) if self.args else ""


@dataclass(frozen=True)
class LogInfo:
    log_id: str
    path: str
    format: str
    duration_s: float
    start_s: float
    end_s: float
    recovery: str


@dataclass(frozen=True)
class ChannelInfo:
    name: str
    columns: tuple[str, ...]
    count: int
    start_s: float
    end_s: float


@dataclass(frozen=True)
class SeriesData:
    """Decimated samples of one column in a window."""

    log_id: str
    channel: str
    column: str
    t_s: np.ndarray
    values: np.ndarray
    method: str
    source_points: int  # samples in the window before decimation

    def to_json(self) -> dict[str, Any]:
        """Plain lists for the browser (NaN-free: decimation drops NaN)."""
        return {
            "log_id": self.log_id,
            "channel": self.channel,
            "column": self.column,
            "t_s": self.t_s.tolist(),
            "values": self.values.tolist(),
            "method": self.method,
            "source_points": self.source_points,
        }


class LogLibrary:
    """Open logs and serve their channels to the logs panel.

    Parameters
    ----------
    max_open : int
        Logs kept open; opening one more closes the least recently opened.
    """

    def __init__(self, max_open: int = 4) -> None:
        if max_open < 1:
            raise ValueError(f"max_open={max_open}: expected at least 1")
        self._max_open = max_open
        self._logs: dict[str, LogTable] = {}
        self._lock = threading.RLock()
        self._counter = 0

    # -- opening -----------------------------------------------------------------------------
    def open(self, path: str | Path) -> LogInfo:
        """Open a log (LogFormatError, one line, for bad files) and return its info."""
        log = read_log(path)
        with self._lock:
            self._counter += 1
            log_id = f"log{self._counter}"
            self._logs[log_id] = log
            while len(self._logs) > self._max_open:
                self._logs.pop(next(iter(self._logs)))
            return self._info(log_id, log)

    def close(self, log_id: str) -> None:
        with self._lock:
            self._logs.pop(log_id, None)

    def logs(self) -> list[LogInfo]:
        with self._lock:
            return [self._info(k, v) for k, v in self._logs.items()]

    def _info(self, log_id: str, log: LogTable) -> LogInfo:
        t0, t1 = log.time_span_s()
        return LogInfo(
            log_id,
            str(log.path),
            log.format,
            float(log.duration_s),
            t0,
            t1,
            log.recovery.describe(),
        )

    def _get(self, log_id: str) -> LogTable:
        with self._lock:
            if log_id not in self._logs:
                raise LogLibraryError(
                    f"log {log_id!r} is not open; open logs: {', '.join(self._logs) or 'none'}"
                )
            return self._logs[log_id]

    # -- browsing ----------------------------------------------------------------------------
    def _frame(self, log: LogTable, channel: str) -> pd.DataFrame:
        if channel.startswith(NORM_PREFIX):
            frame = log.normalized(channel[len(NORM_PREFIX) :])
        else:
            frame = log.topics.get(channel)
        if frame is None:
            raise LogLibraryError(f"{log.path}: no channel {channel!r}")
        return frame

    def channels(self, log_id: str) -> list[ChannelInfo]:
        """Recorded channels then normalized pseudo-channels, each with its numeric columns."""
        log = self._get(log_id)
        names = list(log.topics) + [NORM_PREFIX + g for g in log.normalized_groups()]
        out = []
        for name in names:
            frame = self._frame(log, name)
            numeric = tuple(c for c in frame.columns if pd.api.types.is_numeric_dtype(frame[c]))
            idx = frame.index
            start, end = (float(idx[0]), float(idx[-1])) if len(idx) else (0.0, 0.0)
            out.append(ChannelInfo(name, numeric, len(frame), start, end))
        return out

    def series(
        self,
        log_id: str,
        channel: str,
        column: str,
        window_s: tuple[float, float] | None = None,
        max_points: int = 2000,
        method: Method = "minmax",
        t_offset_s: float = 0.0,
    ) -> SeriesData:
        """Decimated ``column`` of ``channel`` inside ``window_s`` (after subtracting ``t_offset_s``)."""
        log = self._get(log_id)
        frame = self._frame(log, channel)
        if column not in frame.columns:
            raise LogLibraryError(f"{log.path}: channel {channel!r} has no column {column!r}")
        if not pd.api.types.is_numeric_dtype(frame[column]):
            raise LogLibraryError(f"{log.path}: column {column!r} of {channel!r} is not numeric")
        t = frame.index.to_numpy(dtype=float) - t_offset_s
        y = frame[column].to_numpy(dtype=float)
        if window_s is not None:
            lo, hi = (
                np.searchsorted(t, window_s[0], "left"),
                np.searchsorted(t, window_s[1], "right"),
            )
            t, y = t[lo:hi], y[lo:hi]
        n_source = len(t)
        if method == "minmax":
            td, yd = minmax(t, y, max(1, max_points // 2))
        elif method == "lttb":
            td, yd = lttb(t, y, max(3, max_points))
        else:
            raise LogLibraryError(f"method {method!r}: expected 'minmax' or 'lttb'")
        return SeriesData(log_id, channel, column, td, yd, method, n_source)

    def overlay(
        self,
        log_a: str,
        log_b: str,
        channel: str,
        column: str,
        window_s: tuple[float, float] | None = None,
        max_points: int = 2000,
        method: Method = "minmax",
        align: Literal["start", "absolute"] = "start",
    ) -> tuple[SeriesData, SeriesData]:
        """The same column of two logs on one time axis (``align="start"``: each from its t = 0)."""
        out = []
        for log_id in (log_a, log_b):
            offset = self._get(log_id).time_span_s()[0] if align == "start" else 0.0
            out.append(self.series(log_id, channel, column, window_s, max_points, method, offset))
        return out[0], out[1]

    def summary(self, log_id: str) -> dict[str, Any]:
        """What ``qrbp log info --json`` prints, for the panel's header."""
        return summary(self._get(log_id))
