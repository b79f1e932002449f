"""Telemetry history for the live plots: commanded against measured, bounded in memory and points.

The vehicle may stream thousands of samples per second; the plots need 10-20 updates per second of
a few hundred points (each update resends the whole arrays to every browser, docs/facts.md). So:

- :meth:`TelemetryHistory.append` thins at the source (one sample per ``min_interval_s``), cheap
  enough to call from the link's receive thread for every message;
- a *recent* ring holds the last ``recent_s`` seconds at full resolution (sliding-window plots and
  the 3D trail);
- a *whole-flight* buffer of fixed capacity halves its resolution whenever it fills (keeps every
  other sample and doubles its interval), so a flight of any length fits in ``capacity`` rows;
- :meth:`series` returns at most ``max_points`` points by even striding.

Channels follow the thesis's figures: longitudinal x, z, theta (Fig. 5.1, 5.3) and lateral
y, phi, psi (Fig. 5.2, 5.4); positions NED metres, angles radians (degrees only at the UI edge).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

CHANNELS = ("x", "y", "z", "roll", "pitch", "yaw")
"""Column order of a row's measured and commanded parts: NED metres, then the thesis's phi, theta,
psi in radians (:func:`flight.model.frames.thesis_angles`, regular in hover; not PX4's Euler
angles of the body, which are singular there)."""
N_CH = len(CHANNELS)


def next_due(due_s: float, t_s: float, interval_s: float) -> float:
    """When the next sample is due after keeping one at ``t_s``: on a fixed grid (no drift from
    late samples), restarting from ``t_s`` after a gap."""
    grid = due_s + interval_s
    return grid if t_s < grid else t_s + interval_s


@dataclass(frozen=True)
class PlotSeries:
    """Arrays for plotting: ``t_s`` (n,), ``measured`` and ``commanded`` (n, 6) in CHANNELS order.

    Commanded entries are NaN where nothing was commanded (no run, or an angle the controller does
    not command).
    """

    t_s: FloatArray
    measured: FloatArray
    commanded: FloatArray

    def channel(self, name: str) -> tuple[FloatArray, FloatArray]:
        i = CHANNELS.index(name)
        return self.measured[:, i], self.commanded[:, i]

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


class _Thinned:
    """Rows appended no closer than ``interval_s``; a fixed-capacity ring or a halving buffer."""

    def __init__(self, capacity: int, interval_s: float, halving: bool) -> None:
        self.rows = np.zeros((capacity, 1 + 2 * N_CH))
        self.n = 0
        self.start = 0  # ring start index (ring mode only)
        self.interval_s = interval_s
        self.halving = halving
        self.due_t = -math.inf

    def append(self, row: FloatArray) -> None:
        t = float(row[0])
        if t < self.due_t:
            return
        self.due_t = next_due(self.due_t, t, self.interval_s)
        cap = self.rows.shape[0]
        if self.n < cap:
            self.rows[(self.start + self.n) % cap] = row
            self.n += 1
        elif self.halving:
            kept = self.rows[0 : self.n : 2].copy()
            self.n = kept.shape[0]
            self.rows[: self.n] = kept
            self.interval_s *= 2.0
            self.rows[self.n] = row
            self.n += 1
        else:
            self.rows[self.start] = row
            self.start = (self.start + 1) % cap

    def ordered(self) -> FloatArray:
        cap = self.rows.shape[0]
        idx = (self.start + np.arange(self.n)) % cap
        return self.rows[idx]

    def clear(self, interval_s: float) -> None:
        self.n = 0
        self.start = 0
        self.interval_s = interval_s
        self.due_t = -math.inf


class TelemetryHistory:
    """Thread-safe, bounded history of (t, measured, commanded) rows.

    Parameters
    ----------
    recent_s : float
        Length of the full-resolution recent window.
    min_interval_s : float
        Finest spacing kept (50 Hz by default: above the 10-20 Hz plot rate).
    capacity : int
        Rows of the whole-flight buffer; its resolution halves each time it fills.
    """

    def __init__(
        self, recent_s: float = 60.0, min_interval_s: float = 0.02, capacity: int = 4096
    ) -> None:
        self._lock = threading.Lock()
        self._min_interval_s = min_interval_s
        self._recent = _Thinned(
            int(math.ceil(recent_s / min_interval_s)) + 1, min_interval_s, False
        )
        self._whole = _Thinned(capacity, min_interval_s, True)
        self.revision = 0
        """Increments on every kept row (lets the UI skip redraws when nothing changed)."""

    def append(self, t_s: float, measured: FloatArray, commanded: FloatArray | None = None) -> None:
        """Add one sample (``measured``/``commanded``: 6 values in CHANNELS order)."""
        row = np.empty(1 + 2 * N_CH)
        row[0] = t_s
        row[1 : 1 + N_CH] = measured
        row[1 + N_CH :] = np.nan if commanded is None else commanded
        with self._lock:
            before = self._recent.n, self._recent.start
            self._recent.append(row)
            self._whole.append(row)
            if (self._recent.n, self._recent.start) != before:
                self.revision += 1

    def clear(self) -> None:
        with self._lock:
            self._recent.clear(self._min_interval_s)
            self._whole.clear(self._min_interval_s)
            self.revision += 1

    def series(self, window_s: float | None = 30.0, max_points: int = 300) -> PlotSeries:
        """At most ``max_points`` rows: the last ``window_s`` seconds, or everything (None)."""
        with self._lock:
            recent = self._recent.ordered()
            rows = (
                recent
                if window_s is not None and self._covers(recent, window_s)
                else self._whole.ordered()
            )
        if window_s is not None and rows.shape[0]:
            rows = rows[rows[:, 0] >= rows[-1, 0] - window_s]
        if rows.shape[0] > max_points:
            idx = np.linspace(0, rows.shape[0] - 1, max_points).round().astype(int)
            rows = rows[idx]
        return PlotSeries(
            rows[:, 0].copy(), rows[:, 1 : 1 + N_CH].copy(), rows[:, 1 + N_CH :].copy()
        )

    def _covers(self, recent: FloatArray, window_s: float) -> bool:
        """Whether the recent ring holds the whole window (else the coarse buffer has more)."""
        if recent.shape[0] == 0 or self._recent.n < self._recent.rows.shape[0]:
            return True
        return bool(recent[-1, 0] - recent[0, 0] >= window_s - self._min_interval_s)

    def trail(self, max_points: int = 500) -> FloatArray:
        """Recent measured positions (n, 3) NED metres, for the 3D trail."""
        with self._lock:
            rows = self._recent.ordered()
        if rows.shape[0] > max_points:
            rows = rows[-max_points:]
        return rows[:, 1:4].copy()

    def __len__(self) -> int:
        with self._lock:
            return self._whole.n
