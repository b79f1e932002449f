"""What every Vehicle backend must do, against ``qrbp sim`` and (opt-in) real hardware."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from flight.errors import LinkError
from flight.link.errors import CommandDenied
from flight.link.vehicle import FlightMode, MissionItem, Telemetry
from flight.types import ActuatorInputs


def _eventually(check: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():
            return True
        time.sleep(0.02)
    return check()


def test_connected_with_a_fresh_heartbeat(vehicle: Any) -> None:
    health = vehicle.health()
    assert health.heartbeat_age_s < 2.0
    assert health.mode != FlightMode.UNKNOWN


def test_telemetry_streams_with_timestamps(vehicle: Any) -> None:
    samples: list[Telemetry] = []
    lock = threading.Lock()

    def keep(t: Telemetry) -> None:
        with lock:
            samples.append(t)

    unsubscribe = vehicle.subscribe(keep)
    time.sleep(0.6)
    unsubscribe()
    time.sleep(0.05)
    with lock:
        got = list(samples)
        n_after_unsubscribe = len(samples)
    time.sleep(0.2)
    assert len(samples) == n_after_unsubscribe  # unsubscribe works
    assert len(got) >= 15  # >= 25 Hz (100 Hz asked; slack for a loaded machine)
    vehicle_t = np.array([s.est.t_s for s in got])
    received = np.array([s.received_monotonic_s for s in got])
    assert np.all(np.diff(vehicle_t) > 0), "vehicle timestamps must increase"
    assert np.all(np.diff(received) >= 0)
    for s in got:
        assert np.linalg.norm(s.est.q_wxyz) == pytest.approx(1.0, abs=1e-3)
        assert np.all(np.isfinite(s.est.pos_ned_m)) and np.all(np.isfinite(s.est.vel_ned_m_s))
    latest = vehicle.latest()
    assert latest is not None and latest.est.t_s >= got[-1].est.t_s


def test_health_reports_prearm_sensors_battery(vehicle: Any) -> None:
    assert _eventually(lambda: vehicle.health().prearm_ok and vehicle.health().sensors_ok)
    health = vehicle.health()
    assert health.battery_v > 5.0
    assert 0.0 <= health.battery_remaining <= 1.0
    assert 0.0 < health.link_quality <= 1.0


def test_params_get_set_float_and_bytewise_int32(vehicle: Any) -> None:
    old_prflt = vehicle.get_param("COM_DISARM_PRFLT")
    old_mode = vehicle.get_param("COM_FLTMODE1")
    assert isinstance(old_mode, int)  # INT32 decoded from PX4's bytewise encoding
    try:
        vehicle.set_param("COM_DISARM_PRFLT", -1.0)
        assert vehicle.get_param("COM_DISARM_PRFLT") == pytest.approx(-1.0)
        vehicle.set_param("COM_FLTMODE1", -1)
        assert vehicle.get_param("COM_FLTMODE1") == -1  # a NaN bit pattern on the wire
        vehicle.set_param("COM_FLTMODE1", 5)
        assert vehicle.get_param("COM_FLTMODE1") == 5
    finally:
        vehicle.set_param("COM_DISARM_PRFLT", old_prflt)
        vehicle.set_param("COM_FLTMODE1", old_mode)
    assert vehicle.get_param("COM_FLTMODE1") == old_mode


def test_unknown_param_times_out(vehicle: Any) -> None:
    with pytest.raises(LinkError):
        vehicle.get_param("QRBP_NO_SUCH", timeout_s=1.0)


def test_arm_and_disarm_explicitly(vehicle: Any) -> None:
    assert _eventually(lambda: vehicle.health().prearm_ok)
    vehicle.arm()
    assert vehicle.health().armed
    assert vehicle.latest() is not None
    assert _eventually(lambda: vehicle.latest().armed, 2.0)  # samples carry the armed state
    vehicle.disarm()
    assert not vehicle.health().armed


def test_mode_changes_are_reported(vehicle: Any) -> None:
    vehicle.set_mode(FlightMode.POSCTL)
    assert vehicle.health().mode == FlightMode.POSCTL
    vehicle.set_mode(FlightMode.HOLD)
    assert vehicle.health().mode == FlightMode.HOLD


def test_offboard_with_actuator_controls(vehicle: Any, on_sim: bool) -> None:
    thrust = 0.62 if on_sim else 0.0  # on hardware: zero thrust (propellers off anyway)
    z0 = vehicle.latest().est.pos_ned_m[2]
    for _ in range(15):  # a setpoint stream > 2 Hz before the switch, as PX4 requires
        vehicle.send_actuator_controls(ActuatorInputs.zero())
        time.sleep(0.02)
    vehicle.set_mode(FlightMode.OFFBOARD)
    try:
        vehicle.arm()
        assert vehicle.health().mode == FlightMode.OFFBOARD
        end = time.monotonic() + 1.2
        while time.monotonic() < end:
            vehicle.send_actuator_controls(ActuatorInputs(thrust, 0.0, 0.0, 0.0))
            time.sleep(0.01)
        if on_sim:
            assert vehicle.latest().est.pos_ned_m[2] < z0 - 0.2  # it climbed on U1
    finally:
        vehicle.disarm(force=True)
        vehicle.set_mode(FlightMode.HOLD)  # leave OFFBOARD: PX4 refuses arming there unstreamed


def test_mission_upload_download_clear(vehicle: Any) -> None:
    items = [MissionItem(0.0, 0.0, -2.0), MissionItem(3.0, -1.5, -2.5, hold_s=1.0)]
    vehicle.upload_mission(items)
    back = vehicle.download_mission()
    assert len(back) == len(items)
    for a, b in zip(items, back, strict=True):
        assert abs(a.north_m - b.north_m) < 0.02 and abs(a.east_m - b.east_m) < 0.02
        assert a.down_m == pytest.approx(b.down_m, abs=1e-3)
        assert a.hold_s == pytest.approx(b.hold_s)
    vehicle.clear_mission()
    assert vehicle.download_mission() == []


def test_arming_refused_is_a_command_denied(vehicle: Any, on_sim: bool) -> None:
    if not on_sim:
        pytest.skip("needs a failing pre-arm check, provoked only on the simulated vehicle")
    vehicle.set_param("BAT_LOW_THR", 0.99)  # the battery is now "low"
    try:
        assert _eventually(lambda: not vehicle.health().prearm_ok)
        with pytest.raises(CommandDenied):
            vehicle.arm()
        assert not vehicle.health().armed
    finally:
        vehicle.set_param("BAT_LOW_THR", 0.15)
