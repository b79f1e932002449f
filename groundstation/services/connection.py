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
        self._vehicle_listeners: list[Callable[[Vehicle | None], None]] = []
        self._interval_s = sample_interval_s
        #: the heading the plotted phi / psi are measured from (the flight's yaw set point; 0 when
        #: nothing is flown); set by the controller host on each tick
        self.heading_rad = 0.0
        self._next_sample_s = -math.inf
        self._t0 = time.monotonic()
        self.label = "no vehicle"
        self.url = ""
        """The URL the vehicle was opened with (what a flight log records; empty: none)."""
        self.backend = "pymavlink"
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
        url = f"sim:?{query}"
        vehicle = open_vehicle(url, telemetry_hz=telemetry_hz)
        try:
            vehicle.connect(timeout_s=10.0)
        except BaseException:
            _close_quietly(vehicle)
            raise
        label = f"simulated vehicle ({stand}, {speed:g}x)"
        self._attach(vehicle, getattr(vehicle, "server", None), label, url, "pymavlink")
        self.stand = stand
        self.lockstep = lockstep

    def connect(self, url: str, backend: str = "pymavlink", stand: str = "free") -> None:
        """Connect to a real (or external simulated) vehicle at ``url``; ``stand`` declares what
        it is mounted on (``free``: free flight), which gates the actuator test."""
        from flight.connect import open_vehicle

        vehicle = open_vehicle(url, backend=backend)
        try:
            vehicle.connect(timeout_s=10.0)
        except BaseException:
            _close_quietly(vehicle)
            raise
        self._attach(vehicle, None, url, url, backend)
        self.stand = stand
        self.lockstep = False

    def _attach(self, vehicle: Vehicle, server: Any, label: str, url: str, backend: str) -> None:
        self.close()
        with self._lock:
            self._vehicle = vehicle
            self._server = server
            self.label, self.url, self.backend = label, url, backend
            self._unsubscribe = vehicle.subscribe(self._on_telemetry)
        self._announce(vehicle)

    def close(self) -> None:
        with self._lock:
            vehicle, unsub = self._vehicle, self._unsubscribe
            self._vehicle, self._server, self._unsubscribe = None, None, None
            self.label, self.url = "no vehicle", ""
        if unsub is not None:
            unsub()
        if vehicle is not None:
            self._announce(None)
            _close_quietly(vehicle)

    def on_vehicle(self, callback: Callable[[Vehicle | None], None]) -> None:
        """Call ``callback(vehicle)`` after each connection and ``callback(None)`` before each
        close (the link inspector follows the vehicle this way)."""
        self._vehicle_listeners.append(callback)

    def _announce(self, vehicle: Vehicle | None) -> None:
        for callback in list(self._vehicle_listeners):
            callback(vehicle)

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
