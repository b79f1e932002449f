"""Clocks for the runner and the devices: wall time, or simulated time that advances a simulator.

``--fast`` runs the same plans with no waiting: the runner's waits advance simulated time (and with
it the simulated stand and vehicle) instead of sleeping.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float: ...

    def sleep(self, duration_s: float) -> None: ...


class WallClock:
    """time.monotonic and time.sleep."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, duration_s: float) -> None:
        if duration_s > 0:
            time.sleep(duration_s)


class SimClock:
    """Simulated time: ``sleep(dt)`` calls every hook with (t_s, dt) and advances ``now``.

    Hooks step the simulated stand (physics, CAN frames) so a sleep of 1 s costs only the compute.
    """

    def __init__(self, start_s: float = 0.0) -> None:
        self._t_s = start_s
        self._hooks: list[Callable[[float, float], None]] = []

    def add_hook(self, hook: Callable[[float, float], None]) -> None:
        self._hooks.append(hook)

    def now(self) -> float:
        return self._t_s

    def sleep(self, duration_s: float) -> None:
        if duration_s <= 0:
            return
        for hook in self._hooks:
            hook(self._t_s, duration_s)
        self._t_s += duration_s
