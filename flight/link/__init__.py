"""The vehicle link: transports, the ``Vehicle`` protocol and its backends, the simulated vehicle.

``open_vehicle(url, backend)`` is the one entry point plans, runners and the UI use::

    vehicle = open_vehicle("sim:?lockstep=1")           # in-process simulated PX4 on loopback
    vehicle = open_vehicle("udpin:0.0.0.0:14540")       # PX4 SITL / companion computer port
    vehicle = open_vehicle("/dev/ttyACM0:921600", backend="mavsdk")
    vehicle = open_vehicle("dds:0?setpoints=motors")     # PX4 v1.15+ over its uXRCE-DDS bridge
    vehicle.connect()

Backends are imported lazily (a name -> module table), so using pymavlink never loads MAVSDK.
"""

from __future__ import annotations

import importlib
from typing import Any

from flight.errors import ConfigError
from flight.link.urls import LinkUrl, parse_url
from flight.link.vehicle import FlightMode, Health, MissionItem, Telemetry, Vehicle

BACKENDS: dict[str, tuple[str, str]] = {
    "pymavlink": ("flight.link.pymavlink_vehicle", "PymavlinkVehicle"),
    "mavsdk": ("flight.link.mavsdk_vehicle", "MavsdkVehicle"),
    "dds": ("flight.link.dds_vehicle", "DdsVehicle"),
}
DDS_BACKEND = "dds"
"""``dds:`` URLs always use the DDS backend (MAVLink backends do not speak DDS)."""

__all__ = [
    "BACKENDS",
    "FlightMode",
    "Health",
    "MissionItem",
    "Telemetry",
    "Vehicle",
    "open_vehicle",
]


def open_vehicle(
    url: str | LinkUrl,
    backend: str = "pymavlink",
    *,
    simulator: Any = None,
    signing_key: bytes | None = None,
    telemetry_hz: float = 100.0,
    setpoints: str | None = None,
) -> Vehicle:
    """A :class:`Vehicle` for ``url`` (not yet connected: call ``connect()``).

    Parameters
    ----------
    url:
        Link URL (see :mod:`flight.link.urls`). ``sim:[?stand=..&lockstep=1&speed=..&seed=..]``
        starts a simulated vehicle on a free loopback port; the returned vehicle's ``server``
        attribute is that :class:`~flight.link.sim_vehicle.SimVehicleServer` (stopped on close).
    backend:
        ``"pymavlink"`` or ``"mavsdk"`` (MAVSDK 4.x; no MAVLink signing).
    simulator:
        For ``sim:`` only: a flight model to serve instead of a new ``flight.sim.Simulator``.
    signing_key:
        32-byte MAVLink 2 signing key (pymavlink backend only). For ``sim:`` URLs with
        ``signing_key=HEX`` the client uses the server's key unless one is given here.
    telemetry_hz:
        ODOMETRY rate asked of the vehicle.
    setpoints:
        For ``dds:`` only: ``thrust-torque`` or ``motors`` (overrides the URL's ``setpoints=``).
    """
    if backend not in BACKENDS:
        raise ConfigError(f"backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    parsed = parse_url(url) if isinstance(url, str) else url
    if parsed.scheme == "dds":
        if simulator is not None or signing_key is not None:
            raise ConfigError(f"link URL {parsed}: no simulator or signing key on a dds: link")
        module_name, class_name = BACKENDS[DDS_BACKEND]
        dds_cls = getattr(importlib.import_module(module_name), class_name)
        return dds_cls(parsed, setpoints=setpoints, telemetry_hz=telemetry_hz)  # type: ignore[no-any-return]
    if setpoints is not None:
        raise ConfigError(f"link URL {parsed}: --setpoints applies to dds: links only")
    module_name, class_name = BACKENDS[backend]
    vehicle_cls = getattr(importlib.import_module(module_name), class_name)
    if parsed.scheme != "sim":
        if simulator is not None:
            raise ConfigError(f"link URL {parsed}: a simulator can only be given for sim: URLs")
        return vehicle_cls(parsed, signing_key=signing_key, telemetry_hz=telemetry_hz)  # type: ignore[no-any-return]
    from flight.link.sim_url import sim_options, start_sim_server

    opts = sim_options(parsed)
    server = start_sim_server(opts, simulator)
    client_url = parse_url(f"udpout:127.0.0.1:{server.ports[0]}")
    try:
        vehicle = vehicle_cls(
            client_url,
            signing_key=signing_key if signing_key is not None else opts.signing_key,
            telemetry_hz=telemetry_hz,
            on_close=server.stop,
        )
    except BaseException:
        server.stop()
        raise
    vehicle.server = server
    return vehicle  # type: ignore[no-any-return]
