"""A minimal in-process Vehicle and controller for the runner's logic tests.

Used only for what the real simulated vehicle cannot provoke on demand (a controller that hangs
inside ``update``, a vehicle that refuses OFFBOARD, exact control of telemetry timing). The
end-to-end tests fly the real simulated vehicle over MAVLink instead.

The plant is vertical only: down acceleration g (1 - u1 / U_HOVER) when armed, clamped on the
ground (down = 0).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import numpy as np

from flight.errors import LinkError
from flight.link.vehicle import FlightMode, Health, Telemetry
from flight.types import ActuatorInputs, ControllerOutput, Setpoint, StateEstimate

G = 9.81
U_HOVER = 0.5


class FakeVehicle:
    def __init__(self, telemetry_hz: float = 250.0, refuse_offboard: bool = False):
        self._lock = threading.Lock()
        self._subs: list[Callable[[Telemetry], None]] = []
        self.armed = False
        self.mode = FlightMode.POSCTL
        self.refuse_offboard = refuse_offboard
        self.commands: list[tuple[float, ActuatorInputs]] = []
        self.disarm_calls: list[bool] = []
        self.send_telemetry = True
        self.nan_from_t_s: float | None = None
        self._z = 0.0
        self._vz = 0.0
        self._t = 0.0
        self._u = ActuatorInputs.zero()
        self._latest: Telemetry | None = None
        self._stop = threading.Event()
        self._dt = 1.0 / telemetry_hz
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    # -- plant
    def _loop(self) -> None:
        last = time.monotonic()
        while not self._stop.wait(self._dt):
            now = time.monotonic()
            dt, last = min(now - last, 0.05), now  # real elapsed time, even on a loaded machine
            with self._lock:
                u1 = self._u.u1 if self.armed else 0.0
                acc = G * (1.0 - u1 / U_HOVER)
                self._vz += acc * dt
                self._z += self._vz * dt
                if self._z >= 0.0:
                    self._z, self._vz = 0.0, min(self._vz, 0.0)
                self._t += dt
                pos = np.array([0.0, 0.0, self._z])
                if self.nan_from_t_s is not None and self._t >= self.nan_from_t_s:
                    pos = np.array([np.nan, 0.0, self._z])
                est = StateEstimate(
                    self._t,
                    pos,
                    np.array([0.0, 0.0, self._vz]),
                    np.array([1.0, 0, 0, 0]),
                    np.zeros(3),
                )
                tel = Telemetry(est, time.monotonic(), self.armed, self.mode)
                if self.send_telemetry:
                    self._latest = tel
                subs = list(self._subs) if self.send_telemetry else []
            for cb in subs:
                cb(tel)

    # -- Vehicle protocol
    def connect(self, timeout_s: float = 10.0) -> None:
        pass

    def close(self) -> None:
        self._stop.set()
        self._thread.join(1.0)

    def health(self) -> Health:
        return Health(0.1, self.armed, self.mode, True, True, 16.0, 1.0, 1.0)

    def arm(self, timeout_s: float = 3.0) -> None:
        with self._lock:
            self.armed = True

    def disarm(self, force: bool = False, timeout_s: float = 3.0) -> None:
        with self._lock:
            self.disarm_calls.append(force)
            self.armed = False

    def set_mode(self, mode: FlightMode, timeout_s: float = 3.0) -> None:
        if self.refuse_offboard and mode is FlightMode.OFFBOARD:
            raise LinkError("OFFBOARD denied (test)")
        with self._lock:
            self.mode = mode

    def send_actuator_controls(self, u: ActuatorInputs) -> None:
        with self._lock:
            self._u = u
            self.commands.append((time.monotonic(), u))

    def latest(self) -> Telemetry | None:
        with self._lock:
            return self._latest

    def subscribe(self, callback: Callable[[Telemetry], None]) -> Callable[[], None]:
        with self._lock:
            self._subs.append(callback)
        return lambda: self._subs.remove(callback)

    @property
    def last_command(self) -> ActuatorInputs:
        with self._lock:
            return self.commands[-1][1]


class AltitudeController:
    """PD on down position around the hover input (enough to fly the fake plant)."""

    def __init__(self, rate_hz: float = 100.0, hang_at_s: float | None = None):
        self._rate = rate_hz
        self.hang_at_s = hang_at_s
        self.release = threading.Event()
        self.resets = 0

    @property
    def rate_hz(self) -> float:
        return self._rate

    def reset(self, est: StateEstimate) -> None:
        self.resets += 1

    def update(self, est: StateEstimate, sp: Setpoint) -> ControllerOutput:
        if self.hang_at_s is not None and sp.t_s >= self.hang_at_s:
            self.release.wait(5.0)  # a controller stuck inside update()
        ez = float(est.pos_ned_m[2] - sp.pos_ned_m[2])
        evz = float(est.vel_ned_m_s[2] - sp.vel_ned_m_s[2])
        u1 = U_HOVER * (1.0 + (16.0 * ez + 8.0 * evz) / G)
        return ControllerOutput(ActuatorInputs(u1, 0.0, 0.0, 0.0), (), {"ez_m": ez})
