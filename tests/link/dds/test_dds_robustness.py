"""Hostile traffic on the bridge topics: truncated and wrongly-typed samples, nonsense values and
floods from another participant neither crash the simulated vehicle nor the client backend."""

from __future__ import annotations

import math
import time

import pytest
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import make_idl_struct
from cyclonedds.idl import types as idl
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic

from flight.connect import open_vehicle
from flight.link.dds import conventions as cv
from flight.link.dds.node import CLIENT_STREAM_QOS, DdsNode
from flight.link.dds.types import zero_sample
from flight.link.dds_vehicle import DdsVehicle

from .conftest import DdsSim

Truncated = make_idl_struct(
    "VehicleCommandShort_", "px4_msgs::msg::dds_::VehicleCommand_", {"timestamp": idl.uint64}
)
WrongType = make_idl_struct("Text_", "std_msgs::msg::dds_::String_", {"data": str})
TruncatedOdometry = make_idl_struct(
    "VehicleOdometryShort_", "px4_msgs::msg::dds_::VehicleOdometry_", {"timestamp": idl.uint32}
)


def _writer(participant: DomainParticipant, topic: str, cls: type) -> DataWriter:
    return DataWriter(participant, Topic(participant, topic, cls), qos=CLIENT_STREAM_QOS)


def _connected(sim: DdsSim) -> DdsVehicle:
    v = open_vehicle(sim.url())
    assert isinstance(v, DdsVehicle)
    v.connect(timeout_s=10.0)
    deadline = time.monotonic() + 60.0
    while v.latest() is None:
        assert time.monotonic() < deadline
        time.sleep(0.05)
    return v


def test_hostile_samples_and_a_flood_do_not_crash_the_simulated_vehicle(dds_sim: DdsSim) -> None:
    vehicle = _connected(dds_sim)
    hostile = DomainParticipant(dds_sim.domain)
    attacker = DdsNode(dds_sim.domain)  # well-typed but nonsensical samples
    try:
        for topic, cls in (("rt/fmu/in/vehicle_command", Truncated),
                           ("rt/fmu/in/actuator_motors", WrongType)):  # fmt: skip
            w = _writer(hostile, topic, cls)
            for _ in range(50):
                w.write(cls(timestamp=1) if cls is Truncated else cls(data="x" * 300))
        cmd = attacker.writer("vehicle_command", CLIENT_STREAM_QOS)
        mode = attacker.writer("offboard_control_mode", CLIENT_STREAM_QOS)
        motors = attacker.writer("actuator_motors", CLIENT_STREAM_QOS)
        torque = attacker.writer("vehicle_torque_setpoint", CLIENT_STREAM_QOS)
        t0 = time.monotonic()
        n = 0
        while time.monotonic() - t0 < 2.0:  # flood: as fast as one writer can go
            cmd.write(cv.command_sample(31000 + n % 500, [math.nan, math.inf, -1e30],
                                        timestamp_us=n, target_system=n % 3))  # fmt: skip
            cmd.write(cv.command_sample(cv.CMD_ARM_DISARM, [1.0], timestamp_us=n, target_system=99))
            mode.write(zero_sample("OffboardControlMode", timestamp=n))
            motors.write(zero_sample("ActuatorMotors", timestamp=n, control=[math.inf] * 12))
            torque.write(zero_sample("VehicleTorqueSetpoint", timestamp=n, xyz=[math.nan] * 3))
            n += 1
        assert n > 50  # five topics per pass: hundreds of samples a second from one writer
        time.sleep(0.5)
        assert not dds_sim.server.armed  # nothing in it was an arm command for system 1
        assert dds_sim.bridge.commands_received > 100
        # still serving: a real client arms and disarms it
        vehicle.arm(timeout_s=10.0)
        assert dds_sim.server.armed
        vehicle.disarm(timeout_s=10.0)
        assert not dds_sim.server.armed
        assert dds_sim.bridge._node._thread is not None and dds_sim.bridge._node._thread.is_alive()
        assert dds_sim.bridge.publish_errors == 0
    finally:
        vehicle.close()
        attacker.close()
        del hostile


def test_hostile_telemetry_does_not_crash_the_client(dds_sim: DdsSim) -> None:
    vehicle = _connected(dds_sim)
    hostile = DomainParticipant(dds_sim.domain)
    attacker = DdsNode(dds_sim.domain)
    try:
        short = _writer(hostile, "rt/fmu/out/vehicle_odometry", TruncatedOdometry)
        status = _writer(hostile, "rt/fmu/out/vehicle_status", WrongType)
        odometry = attacker.writer("vehicle_odometry", CLIENT_STREAM_QOS)
        acks = attacker.writer("vehicle_command_ack", CLIENT_STREAM_QOS)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.5:
            short.write(TruncatedOdometry(timestamp=5))
            status.write(WrongType(data="armed"))
            odometry.write(zero_sample("VehicleOdometry", q=[math.nan] * 4, velocity_frame=7,
                                       position=[1e30, -1e30, math.nan]))  # fmt: skip
            acks.write(zero_sample("VehicleCommandAck", command=400, result=250, target_system=7))
        received = vehicle.samples_received
        time.sleep(0.5)
        assert vehicle.samples_received > received  # the real vehicle's odometry still arrives
        assert vehicle.health().heartbeat_age_s < 1.0
        assert vehicle._node is not None and vehicle._node._thread is not None
        assert vehicle._node._thread.is_alive()
        vehicle.arm(timeout_s=10.0)  # acks for another system did not answer ours
        vehicle.disarm(timeout_s=10.0)
    finally:
        vehicle.close()
        attacker.close()
        del hostile


def test_a_bad_interface_or_domain_is_a_one_line_error(domain: int) -> None:
    from flight.errors import ConfigError

    with pytest.raises(ConfigError, match="DDS interface 'eth0;rm'"):
        DdsNode(domain, interface="eth0;rm")
    with pytest.raises(ConfigError, match="expected dds:DOMAIN with DOMAIN 0..232"):
        open_vehicle("dds:300")
