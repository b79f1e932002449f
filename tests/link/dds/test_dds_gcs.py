"""The ground station's connection service takes a ``dds:`` URL like any other link."""

from __future__ import annotations

import time

from groundstation.services.connection import VehicleConnection

from .conftest import DdsSim


def test_connection_service_over_dds(dds_sim: DdsSim) -> None:
    service = VehicleConnection()
    try:
        service.connect(dds_sim.url(setpoints="motors"))
        assert service.connected and service.label == dds_sim.url(setpoints="motors")
        deadline = time.monotonic() + 60.0
        while service.samples_received == 0:
            assert time.monotonic() < deadline, "no telemetry reached the ground station"
            time.sleep(0.05)
    finally:
        service.close()
    assert not service.connected
