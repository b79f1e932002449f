"""The station's tools over the DDS backend: topics seen by the inspector, the actuator test as
VehicleCommand 310, parameters over the MAVLink side link."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator

import pytest

from flight.link.dds_vehicle import DdsVehicle
from flight.link.errors import CommandDenied
from flight.px4sim.params import PX4_PARAMS
from groundstation.services.inspector import MessageInspector

from .conftest import DdsSim


@pytest.fixture
def stand_sim(domain: int) -> Iterator[DdsSim]:
    sim = DdsSim(domain, stand="thrust")
    try:
        yield sim
    finally:
        sim.stop()


def _wait(predicate: Callable[[], object], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, what
        time.sleep(0.02)


def test_inspector_actuator_test_and_parameters_over_dds(stand_sim: DdsSim) -> None:
    port = stand_sim.server.ports[0]
    vehicle = DdsVehicle(stand_sim.url(mavlink=f"udpout:127.0.0.1:{port}"))
    inspector = MessageInspector()
    try:
        vehicle.connect(timeout_s=60.0)
        inspector.attach(vehicle)
        assert inspector.source.startswith("DDS topics")
        _wait(lambda: inspector.rate_hz("vehicle_status") > 0, 30, "two vehicle_status samples")
        time.sleep(2.2)
        rows = {r.name: r for r in inspector.rows()}
        assert {"vehicle_odometry", "vehicle_status", "battery_status"} <= set(rows)
        assert all(r.source == "dds" for r in rows.values())
        assert rows["vehicle_odometry"].rate_hz > 20.0, rows["vehicle_odometry"]
        assert 3.0 <= rows["vehicle_status"].rate_hz <= 7.0, rows["vehicle_status"]  # PX4: 5 Hz
        assert "arming_state=" in rows["vehicle_status"].value

        vehicle.actuator_test(2, 0.3, 1.0)
        server = stand_sim.server
        _wait(lambda: server._motor_test is not None, 5, "the motor test")
        assert float(server._motor_test[0][1]) == pytest.approx(0.3)
        _wait(lambda: server._motor_test is None, 5, "the test's timeout")
        assert "vehicle_command_ack" in {r.name for r in inspector.rows()}

        params = vehicle.list_params(timeout_s=15.0)  # over the MAVLink side link
        assert len(params) == len(PX4_PARAMS)
    finally:
        inspector.detach()
        vehicle.close()


def test_actuator_test_over_dds_refused_in_free_flight(dds_sim: DdsSim) -> None:
    vehicle = DdsVehicle(dds_sim.url())
    try:
        vehicle.connect(timeout_s=60.0)
        with pytest.raises(CommandDenied, match="DENIED"):
            vehicle.actuator_test(1, 0.3, 1.0)
        assert dds_sim.server._motor_test is None
    finally:
        vehicle.close()
