"""The DDS backend against the simulated PX4's bridge over loopback DDS: connect, telemetry
rates, commands and their acks, PX4's offboard rules, both setpoint paths."""

from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

from flight.connect import open_vehicle
from flight.errors import LinkError, LinkTimeout
from flight.link.dds.node import CLIENT_READER_QOS, DdsNode
from flight.link.dds_vehicle import DdsVehicle
from flight.link.errors import CommandDenied
from flight.link.vehicle import FlightMode
from flight.types import ActuatorInputs

from .conftest import DdsSim


def connected(url: str, **kw) -> DdsVehicle:
    v = open_vehicle(url, **kw)
    assert isinstance(v, DdsVehicle)
    v.connect(timeout_s=10.0)
    return v


def wait_for(check, timeout_s: float, what: str) -> float:
    t0 = time.monotonic()
    while not check():
        assert time.monotonic() - t0 < timeout_s, f"{what} not within {timeout_s} s"
        time.sleep(0.01)
    return time.monotonic() - t0


def stream(vehicle: DdsVehicle, u: ActuatorInputs, duration_s: float, rate_hz: float = 50.0):
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        vehicle.send_actuator_controls(u)
        time.sleep(1.0 / rate_hz)


def stream_until(vehicle: DdsVehicle, u: ActuatorInputs, check, timeout_s: float = 5.0) -> None:
    """Stream ``u`` until ``check()`` holds (the model steps at its own pace on a busy machine)."""
    end = time.monotonic() + timeout_s
    while not check():
        assert time.monotonic() < end, f"not reached within {timeout_s} s while streaming {u}"
        vehicle.send_actuator_controls(u)
        time.sleep(0.02)


def enter_offboard(vehicle: DdsVehicle, u: ActuatorInputs) -> None:
    """Stream ``u`` while asking for OFFBOARD (PX4 wants the stream first)."""
    stream(vehicle, u, 0.3)
    errors: list[BaseException] = []
    asker = threading.Thread(
        target=lambda: _catch(errors, vehicle.set_mode, FlightMode.OFFBOARD), daemon=True
    )
    asker.start()
    while asker.is_alive():
        vehicle.send_actuator_controls(u)
        time.sleep(0.02)
    assert not errors, errors


def _catch(errors, fn, *args):
    try:
        fn(*args)
    except BaseException as err:  # handed to the test thread
        errors.append(err)


def test_connect_and_px4_telemetry_rates(dds_sim: DdsSim) -> None:
    """Seen by an independent reader on the domain: PX4's topics at PX4's bridge rates (state
    topics per second of vehicle time, which a loaded machine may run slower than the wall;
    status and battery per wall second)."""
    stamps: dict[str, list[int]] = {}
    probe = DdsNode(dds_sim.domain)
    for name in ("vehicle_odometry", "vehicle_attitude", "vehicle_local_position",
                 "vehicle_status", "battery_status"):  # fmt: skip
        stamps[name] = []
        probe.reader(name, CLIENT_READER_QOS, lambda s, n=name: stamps[n].append(s.timestamp))
    vehicle = connected(dds_sim.url())
    try:
        wait_for(lambda: vehicle.latest() is not None, 60.0, "first odometry (model compile)")
        probe.start()
        time.sleep(0.2)
        for v in stamps.values():
            v.clear()
        time.sleep(3.0)
        counts = {k: len(v) for k, v in stamps.items()}
        for name, hz in (("vehicle_odometry", 100.0), ("vehicle_attitude", 50.0),
                         ("vehicle_local_position", 50.0)):  # fmt: skip
            ts = np.asarray(stamps[name], dtype=float) * 1e-6
            rate = (len(ts) - 1) / (ts[-1] - ts[0])
            assert 0.9 * hz <= rate <= 1.05 * hz, (name, rate)
            assert np.all(np.diff(ts) > 0), f"{name}: timestamps not increasing"
        assert 3.5 / 1 <= counts["vehicle_status"] / 3.0 <= 6.0, counts
        assert 0.6 <= counts["battery_status"] / 3.0 <= 1.4, counts
        health = vehicle.health()
        assert health.heartbeat_age_s < 0.5 and not health.armed
        assert health.mode is FlightMode.HOLD and health.prearm_ok
        assert 20.0 < health.battery_v < 26.0 and 0.5 < health.battery_remaining <= 1.0
        tel = vehicle.latest()
        assert tel is not None
        # frame J at the edge: standing nose up, as the MAVLink backends report it
        assert np.allclose(tel.est.q_wxyz, dds_sim.server.simulator.estimate().q_wxyz, atol=0.05)
    finally:
        vehicle.close()
        probe.close()


def test_no_vehicle_on_the_domain_times_out_naming_the_topic(domain: int) -> None:
    vehicle = open_vehicle(f"dds:{domain}?ns=/px4_9")
    with pytest.raises(LinkTimeout, match=r"rt/px4_9/fmu/out/vehicle_status on DDS domain"):
        vehicle.connect(timeout_s=0.5)
    vehicle.close()


def test_arm_refused_on_failed_prearm_then_armed_and_disarmed(dds_sim: DdsSim) -> None:
    vehicle = connected(dds_sim.url())
    try:
        wait_for(lambda: vehicle.latest() is not None, 60.0, "first odometry")
        dds_sim.server.params.set("BAT_LOW_THR", 0.99)  # battery "low": pre-arm check fails
        wait_for(lambda: not vehicle.health().prearm_ok, 3.0, "pre-arm failure reported")
        with pytest.raises(CommandDenied, match="command 400 refused \\(DENIED\\)"):
            vehicle.arm()
        assert not dds_sim.server.armed
        dds_sim.server.params.set("BAT_LOW_THR", 0.15)
        wait_for(lambda: vehicle.health().prearm_ok, 3.0, "pre-arm ok")
        vehicle.arm()
        assert dds_sim.server.armed and vehicle.health().armed
        vehicle.disarm()
        assert not dds_sim.server.armed and not vehicle.health().armed
    finally:
        vehicle.close()


def test_unknown_command_is_acked_unsupported(dds_sim: DdsSim) -> None:
    vehicle = connected(dds_sim.url())
    try:
        with pytest.raises(CommandDenied, match="UNSUPPORTED"):
            vehicle._command(31000, [0.0], 2.0)
    finally:
        vehicle.close()


def test_offboard_needs_a_fresh_mode_stream_and_leaves_after_com_of_loss_t(
    dds_sim: DdsSim,
) -> None:
    vehicle = connected(dds_sim.url())
    try:
        wait_for(lambda: vehicle.latest() is not None, 60.0, "first odometry")
        vehicle.arm()
        time.sleep(0.6)  # no stream now
        with pytest.raises(CommandDenied, match="DENIED"):
            vehicle.set_mode(FlightMode.OFFBOARD)
        enter_offboard(vehicle, ActuatorInputs(0.2, 0.0, 0.0, 0.0))
        assert dds_sim.server.mode is FlightMode.OFFBOARD
        stream(vehicle, ActuatorInputs(0.2, 0.0, 0.0, 0.0), 1.0)
        assert dds_sim.server.mode is FlightMode.OFFBOARD  # a live stream keeps it
        loss_t = dds_sim.server.params.get_float("COM_OF_LOSS_T")
        t_left = wait_for(lambda: vehicle.health().mode is not FlightMode.OFFBOARD, 5.0, "left")
        # not before COM_OF_LOSS_T; after it by at most the sim loop and the status stream's delay,
        # which on a loaded 2-core machine reached 1.0 s
        assert loss_t - 0.05 <= t_left <= loss_t + 2.0
        assert vehicle.health().mode is FlightMode.LAND  # COM_OBL_RC_ACT 4
        vehicle.disarm(force=True)
    finally:
        vehicle.close()


@pytest.mark.parametrize("path", ["thrust-torque", "motors"])
def test_setpoints_reach_the_motors_and_nan_stops_them(dds_sim: DdsSim, path: str) -> None:
    """Armed on a stand-still vehicle in OFFBOARD: the motor commands follow the setpoints."""
    dds_sim.server.params.set("THR_MDL_FAC", 0.0 if path == "motors" else 0.3)
    vehicle = connected(dds_sim.url(setpoints=path))
    model = dds_sim.server.simulator
    try:
        wait_for(lambda: vehicle.latest() is not None, 60.0, "first odometry")
        vehicle.arm()
        enter_offboard(vehicle, ActuatorInputs(0.3, 0.0, 0.0, 0.0))
        hover = ActuatorInputs(0.3, 0.0, 0.0, 0.0)
        stream_until(vehicle, hover, lambda: np.all(np.asarray(model.motor_outputs()) > 0.05))
        level = np.asarray(model.motor_outputs())
        assert np.ptp(level) < 1e-6, level
        roll = ActuatorInputs(0.3, 0.1, 0.0, 0.0)
        stream_until(vehicle, roll, lambda: np.ptp(np.asarray(model.motor_outputs())) > 0.02)
        rolled = np.asarray(model.motor_outputs())
        assert rolled.mean() == pytest.approx(level.mean(), abs=0.03)
        # positive roll torque: the rotors on the left (-y in frame P) push harder
        left = [i for i, r in enumerate(dds_sim.bridge.allocator.rotors) if r.position_frd_m[1] < 0]
        assert all(rolled[i] > level[i] for i in left), (rolled, level)
        if path == "motors":
            vehicle.send_motor_commands([math.nan, 0.4, 0.4, 0.4])
            wait_for(lambda: model.motor_outputs()[0] == 0.0, 3.0, "motor 1 stopped by NaN")
            assert model.motor_outputs()[1] == pytest.approx(0.4, abs=1e-6)
        else:
            with pytest.raises(LinkError, match="setpoints=motors"):
                vehicle.send_motor_commands([0.1] * 4)
        vehicle.disarm(force=True)
        time.sleep(0.1)
        assert not dds_sim.server.armed
        assert dds_sim.bridge.motor_commands() is None or not np.any(
            dds_sim.bridge.motor_commands()
        )
    finally:
        vehicle.close()


def test_mavlink_only_features_say_so(dds_sim: DdsSim) -> None:
    vehicle = connected(dds_sim.url())
    try:
        with pytest.raises(LinkError, match="parameters are not on PX4 v1.15's DDS bridge"):
            vehicle.get_param("THR_MDL_FAC")
        with pytest.raises(LinkError, match="missions"):
            vehicle.download_mission()
    finally:
        vehicle.close()


def test_parameters_over_a_mavlink_link_beside_the_bridge(dds_sim: DdsSim) -> None:
    port = dds_sim.server.ports[0]
    vehicle = connected(dds_sim.url(mavlink=f"udpout:127.0.0.1:{port}"))
    try:
        vehicle.set_param("THR_MDL_FAC", 0.0)
        assert vehicle.get_param("THR_MDL_FAC") == 0.0
        assert dds_sim.server.params.get_float("THR_MDL_FAC") == 0.0
    finally:
        vehicle.close()


def test_px4_v116_topics_and_a_namespace(domain: int, capsys) -> None:
    """A v1.16 vehicle in a namespace: a v1.16 client flies it; a v1.15 link check is told why
    it sees nothing it knows (vehicle_status_v1)."""
    from qrbp.cli import main as qrbp_main

    sim = DdsSim(domain, px4_version="1.16", namespace="/px4_2")
    try:
        assert qrbp_main(["link", "check", f"dds:{domain}?ns=/px4_2", "--duration", "1"]) == 1
        out = capsys.readouterr().out
        assert "rt/px4_2/fmu/out/vehicle_status_v1" in out and "try px4=1.16" in out
        vehicle = connected(f"dds:{domain}?ns=/px4_2&px4=1.16")
        try:
            wait_for(lambda: vehicle.latest() is not None, 60.0, "first odometry")
            vehicle.arm()
            assert sim.server.armed
            vehicle.disarm()
            assert not sim.server.armed
        finally:
            vehicle.close()
    finally:
        sim.stop()
