"""Absolute-deadline tick scheduling and lateness statistics.

Deadlines are ``t0 + k * period`` (never ``previous wake + period``), so small oversleeps do not
accumulate into drift. ``precise_sleep_until`` sleeps with the OS timer until shortly before the
deadline and spins on the clock for the rest: Linux's ``time.sleep`` oversleeps by 50-100 us,
which alone would leave p99 lateness near the 1 ms target at 100 Hz under load.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

Clock = Callable[[], float]

SPIN_S = 0.0005
"""Final stretch before a deadline that is spun rather than slept."""


def precise_sleep_until(deadline_s: float, clock: Clock = time.monotonic) -> float:
    """Sleep until ``clock() >= deadline_s``; returns the clock at wake-up."""
    while True:
        now = clock()
        remaining = deadline_s - now
        if remaining <= 0:
            return now
        if remaining > SPIN_S:
            time.sleep(remaining - SPIN_S)
        else:
            # Yield the GIL while spinning so the telemetry thread keeps receiving.
            time.sleep(0)


class DeadlineScheduler:
    """Ticks at ``rate_hz`` on absolute deadlines; reports each tick's lateness.

    If the loop falls more than ``max_skip_periods`` behind, the schedule is re-based at the
    current time instead of firing a burst of catch-up ticks (the watchdog sees the lateness).
    """

    def __init__(self, rate_hz: float, clock: Clock = time.monotonic, max_skip_periods: int = 5):
        self.period_s = 1.0 / rate_hz
        self._clock = clock
        self._max_skip = max_skip_periods
        self._t0 = clock()
        self._k = 0

    def wait_next(self) -> tuple[float, float]:
        """Block until the next deadline; returns ``(now_s, lateness_s)``."""
        self._k += 1
        deadline = self._t0 + self._k * self.period_s
        now = precise_sleep_until(deadline, self._clock)
        lateness = now - deadline
        if lateness > self._max_skip * self.period_s:
            self._t0 = now
            self._k = 0
        return now, max(0.0, lateness)


@dataclass(frozen=True, slots=True)
class TimingStats:
    """Percentiles of tick lateness and controller compute time (microseconds)."""

    n_ticks: int
    lateness_p50_us: float
    lateness_p99_us: float
    lateness_max_us: float
    compute_p50_us: float
    compute_p99_us: float

    @staticmethod
    def from_samples(lateness_s: Sequence[float], compute_s: Sequence[float]) -> TimingStats:
        late = np.asarray(lateness_s, dtype=float) * 1e6
        comp = np.asarray(compute_s, dtype=float) * 1e6

        def pct(a: np.ndarray, q: float) -> float:
            return float(np.percentile(a, q)) if a.size else float("nan")

        return TimingStats(
            n_ticks=int(late.size),
            lateness_p50_us=pct(late, 50),
            lateness_p99_us=pct(late, 99),
            lateness_max_us=float(late.max()) if late.size else float("nan"),
            compute_p50_us=pct(comp, 50),
            compute_p99_us=pct(comp, 99),
        )
