"""What paces the loop: the wall clock (real time) or the vehicle's answers (lockstep).

- :class:`WallPacer`: absolute deadlines at the configured rate; flight time is wall time.
- :class:`LockstepPacer`: the simulated vehicle advances its time only with the commands it
  receives (``SimVehicleServer(lockstep=True)``), so the runner sends one command and waits for the
  telemetry of the next step instead of the wall clock; flight time is the vehicle's time. The loop
  then runs as fast as the vehicle answers and a run is deterministic.

Both return a :class:`Tick` for the same watchdog. Real time: lateness against the wall deadline,
sample age on the receiving clock. Lockstep: no deadline (lateness 0) and a fresh answer has age 0;
when the vehicle does not answer within ``timeout_s`` the age is the time waited, so a vehicle that
stopped answering trips the stale-telemetry checks exactly as in real time.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from flight.link.vehicle import Telemetry, Vehicle
from flight.runner.timing import Clock, DeadlineScheduler


@dataclass(frozen=True, slots=True)
class Tick:
    """One tick: when it fired, how late, the newest telemetry then and its age (seconds)."""

    now_s: float
    lateness_s: float
    telemetry: Telemetry | None
    sample_age_s: float


class Pacer(Protocol):
    period_s: float

    def wait_next(self) -> Tick: ...

    def time_s(self, tick: Tick) -> float:
        """The loop's time base at ``tick``: wall clock (real time) or vehicle time (lockstep)."""
        ...

    def close(self) -> None: ...


class WallPacer:
    """Real-time pacing on absolute deadlines."""

    def __init__(self, vehicle: Vehicle, rate_hz: float, clock: Clock = time.monotonic):
        self._vehicle = vehicle
        self._sched = DeadlineScheduler(rate_hz, clock)
        self.period_s = self._sched.period_s

    def wait_next(self) -> Tick:
        now, lateness = self._sched.wait_next()
        tel = self._vehicle.latest()
        age = float("inf") if tel is None else now - tel.received_monotonic_s
        return Tick(now, lateness, tel, age)

    def time_s(self, tick: Tick) -> float:
        return tick.now_s

    def close(self) -> None:
        pass


class LockstepPacer:
    """Waits for telemetry newer than the last tick's (vehicle time), bounded by ``timeout_s``.

    A sample counts as the next step's once its vehicle time has advanced by at least half a
    period, so several telemetry messages of one simulated step do not fire several ticks. When
    nothing arrives for ``nudge_after_s`` the last command is re-sent (``nudge``): a setpoint
    that arrived just before the vehicle entered OFFBOARD advanced nothing, and without a new one
    both sides would wait for each other. When nothing arrives within ``timeout_s`` the tick fires
    with the old sample and the watchdog judges its age.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        rate_hz: float,
        timeout_s: float,
        clock: Clock = time.monotonic,
        nudge: Callable[[], None] | None = None,
        nudge_after_s: float = 0.05,
    ):
        self.period_s = 1.0 / rate_hz
        self._timeout_s = timeout_s
        self._nudge = nudge
        self._nudge_after_s = nudge_after_s
        self._clock = clock
        self._cond = threading.Condition()
        self._latest: Telemetry | None = vehicle.latest()
        self._last_t_s = float("-inf")
        self._unsubscribe = vehicle.subscribe(self._on_telemetry)

    def _on_telemetry(self, tel: Telemetry) -> None:
        with self._cond:
            self._latest = tel
            self._cond.notify_all()

    def _fresh(self) -> bool:
        tel = self._latest
        return tel is not None and tel.est.t_s >= self._last_t_s + 0.5 * self.period_s

    def wait_next(self) -> Tick:
        start = self._clock()
        deadline = start + self._timeout_s
        with self._cond:
            while not self._fresh():
                remaining = deadline - self._clock()
                if remaining <= 0:
                    break
                if not self._cond.wait_for(self._fresh, min(remaining, self._nudge_after_s)):
                    self._nudge_locked()
            tel = self._latest
            fresh = self._fresh()
        now = self._clock()
        if tel is None:
            return Tick(now, 0.0, None, float("inf"))
        if fresh:
            self._last_t_s = tel.est.t_s
            return Tick(now, 0.0, tel, 0.0)
        return Tick(now, 0.0, tel, now - start)

    def _nudge_locked(self) -> None:
        # A setpoint that crossed the vehicle's switch into OFFBOARD was taken in real-time mode
        # and advanced nothing: both sides would wait for each other. Re-sending the last command
        # advances the vehicle one step (the telemetry callback needs the lock: release it).
        if self._nudge is None:
            return
        self._cond.release()
        try:
            self._nudge()
        finally:
            self._cond.acquire()

    def time_s(self, tick: Tick) -> float:
        if tick.telemetry is None:
            return self._last_t_s if self._last_t_s > float("-inf") else 0.0
        return tick.telemetry.est.t_s

    def close(self) -> None:
        self._unsubscribe()
