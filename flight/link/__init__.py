"""The vehicle link: transports, MAVLink framing and signing, the ``Vehicle`` protocol and its
client backends (pymavlink, MAVSDK).

Vehicles are opened by URL with :func:`flight.connect.open_vehicle`, which also starts the
simulated PX4 (:mod:`flight.px4sim`) for ``sim:`` URLs; the link itself never imports the
simulated vehicle (see :mod:`flight.connect` for why).
"""

from __future__ import annotations

from flight.link.vehicle import FlightMode, Health, MissionItem, Telemetry, Vehicle

__all__ = [
    "FlightMode",
    "Health",
    "MissionItem",
    "Telemetry",
    "Vehicle",
]
