"""Vehicle connection: the embedded simulated vehicle (default) or a real one by URL.

The simulated vehicle is the PX4-like MAVLink endpoint (``SimVehicleServer``) around the flight
simulator, served on a free loopback port and reached through the same ``open_vehicle`` as a real
one, so the ground station exercises the real MAVLink path either way. Telemetry samples are thinned
here (``sample_interval_s``) before anything else touches them: the link may deliver thousands of
messages per second, the plots and the 3D view need 50.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flight.errors import LinkError
from flight.link.vehicle import FlightMode, Health, Telemetry, Vehicle
from flight.model.frames import thesis_angles
from groundstation.services.errors import ActionRefused
from groundstation.services.telemetry import next_due

SampleListener = Callable[[float, NDArray[np.float64]], None]


@dataclass(frozen=True, slots=True)
class HealthView:
    """What the connection panel shows (formatted at the UI edge, values here)."""

    connected: bool
    label: str
    heartbeat_age_s: float
    mode: str
    armed: bool
    battery_v: float
    battery_remaining: float
    link_quality: float
    prearm_ok: bool
    sensors_ok: bool

    @staticmethod
    def disconnected(label: str = "no vehicle") -> HealthView:
        nan = math.nan
        return HealthView(
            False, label, nan, FlightMode.UNKNOWN.value, False, nan, nan, 0.0, False, False
        )


class VehicleConnection:
    """Owns the vehicle (and the embedded simulated one) for the ground station."""

    def __init__(self, sample_interval_s: float = 0.02) -> None:
        self._lock = threading.Lock()
        self._vehicle: Vehicle | None = None
        self._server: Any = None
        self._unsubscribe: Callable[[], None] | None = None
        self._listeners: list[SampleListener] = []
        self._interval_s = sample_interval_s
        #: the heading the plotted phi / psi are measured from (the flight's yaw set point; 0 when
        #: nothing is flown); set by the controller host on each tick
        self.heading_rad = 0.0
        self._next_sample_s = -math.inf
        self._t0 = time.monotonic()
        self.label = "no vehicle"
        self.stand = "free"
        self.lockstep = False
        self.samples_received = 0

    # ---------------------------------------------------------------- opening
    def start_simulated(
        self,
        stand: str = "free",
        speed: float = 1.0,
        seed: int = 0,
        lockstep: bool = False,
        telemetry_hz: float = 100.0,
    ) -> None:
        """Serve a simulated vehicle on a free loopback port and connect to it over MAVLink.

        The ``sim:`` URL starts a ``SimVehicleServer`` around a new ``flight.sim.Simulator``
        and connects a real MAVLink client to it; closing the vehicle stops the server.
        """
        from flight.connect import open_vehicle

        query = f"stand={stand}&speed={speed:g}&seed={seed}" + ("&lockstep=1" if lockstep else "")
        vehicle = open_vehicle(f"sim:?{query}", telemetry_hz=telemetry_hz)
        try:
            vehicle.connect(timeout_s=10.0)
        except BaseException:
            _close_quietly(vehicle)
            raise
        self._attach(
            vehicle, getattr(vehicle, "server", None), f"simulated vehicle ({stand}, {speed:g}x)"
        )
        self.stand = stand
        self.lockstep = lockstep

    def connect(self, url: str, backend: str = "pymavlink") -> None:
        """Connect to a real (or external simulated) vehicle at ``url``."""
        from flight.connect import open_vehicle

        vehicle = open_vehicle(url, backend=backend)
        try:
            vehicle.connect(timeout_s=10.0)
        except BaseException:
            _close_quietly(vehicle)
            raise
        self._attach(vehicle, None, url)
        self.stand = "free"
        self.lockstep = False

    def _attach(self, vehicle: Vehicle, server: Any, label: str) -> None:
        self.close()
        with self._lock:
            self._vehicle = vehicle
            self._server = server
            self.label = label
            self._unsubscribe = vehicle.subscribe(self._on_telemetry)

    def close(self) -> None:
        with self._lock:
            vehicle, unsub = self._vehicle, self._unsubscribe
            self._vehicle, self._server, self._unsubscribe = None, None, None
            self.label = "no vehicle"
        if unsub is not None:
            unsub()
        if vehicle is not None:
            _close_quietly(vehicle)

    # ---------------------------------------------------------------- access
    @property
    def connected(self) -> bool:
        with self._lock:
            return self._vehicle is not None

    @property
    def vehicle(self) -> Vehicle:
        with self._lock:
            if self._vehicle is None:
                raise ActionRefused("no vehicle connected")
            return self._vehicle

    @property
    def server(self) -> Any:
        """The embedded ``SimVehicleServer`` (None for a real vehicle)."""
        return self._server

    def health(self) -> Health:
        return self.vehicle.health()

    def health_view(self) -> HealthView:
        with self._lock:
            vehicle, label = self._vehicle, self.label
        if vehicle is None:
            return HealthView.disconnected(label)
        try:
            h = vehicle.health()
        except LinkError:
            return HealthView.disconnected(label + " (link lost)")
        return HealthView(
            True,
            label,
            h.heartbeat_age_s,
            h.mode.value,
            h.armed,
            h.battery_v,
            h.battery_remaining,
            h.link_quality,
            h.prearm_ok,
            h.sensors_ok,
        )

    def latest(self) -> Telemetry | None:
        with self._lock:
            vehicle = self._vehicle
        return None if vehicle is None else vehicle.latest()

    def time_s(self, monotonic_s: float | None = None) -> float:
        """Ground-station time (seconds since this service started), the plots' x axis."""
        return (time.monotonic() if monotonic_s is None else monotonic_s) - self._t0

    # ---------------------------------------------------------------- telemetry
    def add_sample_listener(self, callback: SampleListener) -> None:
        """``callback(t_s, measured)`` at most every ``sample_interval_s`` (x, y, z, roll, pitch, yaw)."""
        self._listeners.append(callback)

    def _on_telemetry(self, tel: Telemetry) -> None:
        # link thread, possibly thousands of times per second: thin first, convert after
        self.samples_received += 1
        t = tel.received_monotonic_s - self._t0
        if t < self._next_sample_s:
            return
        self._next_sample_s = next_due(self._next_sample_s, t, self._interval_s)
        measured = np.empty(6)
        measured[0:3] = tel.est.pos_ned_m
        measured[3:6] = thesis_angles(np.asarray(tel.est.q_wxyz, dtype=float), self.heading_rad)
        for callback in list(self._listeners):
            callback(t, measured)


def _close_quietly(obj: Any) -> None:
    for name in ("close", "stop"):
        fn = getattr(obj, name, None)
        if callable(fn):
            with contextlib.suppress(OSError, LinkError):
                fn()
            return
