"""MAV_CMD_ACTUATOR_TEST and the full parameter list, client and simulated PX4 together over
real MAVLink on 127.0.0.1 (the pymavlink backend against ``sim:``)."""

from __future__ import annotations

import math
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from flight.connect import open_vehicle
from flight.link.errors import CommandDenied
from flight.px4sim.params import PX4_PARAMS
from flight.px4sim.vehicle import MOTOR_TEST_MAX_S


def _open(stand: str) -> Any:
    vehicle = open_vehicle(f"sim:?stand={stand}&seed=1")
    vehicle.connect(timeout_s=20.0)
    return vehicle


@pytest.fixture(scope="module")
def stand_vehicle() -> Iterator[Any]:
    vehicle = _open("thrust")
    try:
        yield vehicle
    finally:
        vehicle.close()


def _outputs(vehicle: Any) -> np.ndarray:
    with vehicle.server.lock:
        return np.asarray(vehicle.server.simulator.motor_outputs(), dtype=float)


def _wait(predicate: Any, timeout_s: float) -> float:
    """Seconds until ``predicate()`` held (fails after ``timeout_s``)."""
    t0 = time.monotonic()
    while not predicate():
        if time.monotonic() - t0 > timeout_s:
            pytest.fail(f"condition not reached within {timeout_s} s")
        time.sleep(0.01)
    return time.monotonic() - t0


def test_actuator_test_spins_one_motor_for_its_timeout_then_stops(stand_vehicle: Any) -> None:
    v = stand_vehicle
    idle = _outputs(v)  # disarmed: what the mixer makes of U = 0
    assert float(np.max(idle)) < 0.15
    t0 = time.monotonic()
    v.actuator_test(3, 0.4, 1.0)  # accepted, or CommandDenied would be raised
    _wait(lambda: _outputs(v)[2] > 0.3, 2.0)
    out = _outputs(v)
    assert out[0] == out[1] == out[3] == 0.0 and out[2] == pytest.approx(0.4)  # only motor 3
    _wait(lambda: np.allclose(_outputs(v), idle), 4.0)
    elapsed = time.monotonic() - t0
    assert 0.9 <= elapsed <= 2.5, elapsed  # its 1 s timeout, on a loaded machine


def test_actuator_test_timeout_is_capped_and_nan_stops(stand_vehicle: Any) -> None:
    v = stand_vehicle
    v.actuator_test(1, 0.2, 60.0)
    _wait(lambda: _outputs(v)[0] > 0.1, 2.0)
    _, until = v.server._motor_test
    assert until - v.server.simulator.t_s <= MOTOR_TEST_MAX_S + 1e-6
    v.actuator_test(1, math.nan, 0.0)  # NaN with timeout 0: stop now
    assert _wait(lambda: v.server._motor_test is None, 2.0) < 1.0
    assert _outputs(v)[0] == 0.0


def test_actuator_test_refused_while_armed(stand_vehicle: Any) -> None:
    v = stand_vehicle
    v.arm()
    try:
        with pytest.raises(CommandDenied, match="DENIED") as err:
            v.actuator_test(1, 0.2, 0.5)
        assert err.value.result == mavlink2.MAV_RESULT_DENIED
        _wait(lambda: "Motor test denied: armed" in v.status_texts(), 2.0)
    finally:
        v.disarm(force=True)


def test_actuator_test_refused_when_disabled(stand_vehicle: Any) -> None:
    v = stand_vehicle
    v.set_param("COM_MOT_TEST_EN", 0)
    try:
        with pytest.raises(CommandDenied, match="DENIED"):
            v.actuator_test(2, 0.2, 0.5)
        _wait(lambda: "Motor test denied: COM_MOT_TEST_EN" in v.status_texts(), 2.0)
    finally:
        v.set_param("COM_MOT_TEST_EN", 1)


def test_actuator_test_refused_in_free_flight() -> None:
    v = _open("free")
    try:
        with pytest.raises(CommandDenied, match="DENIED"):
            v.actuator_test(1, 0.2, 0.5)
        _wait(lambda: "Motor test denied: not on a stand" in v.status_texts(), 2.0)
        time.sleep(0.3)
        assert v.server._motor_test is None and float(np.max(_outputs(v))) < 0.15
    finally:
        v.close()


def test_list_params_returns_every_parameter_with_its_type(stand_vehicle: Any) -> None:
    params = stand_vehicle.list_params(timeout_s=10.0)
    assert [p.name for p in params] == [s.name for s in PX4_PARAMS]
    by_name = {p.name: p for p in params}
    assert by_name["COM_FLTMODE1"].value == -1 and by_name["COM_FLTMODE1"].param_type == 6
    assert by_name["MPC_THR_HOVER"].param_type == 9
    assert by_name["MPC_THR_HOVER"].value == pytest.approx(0.48, rel=1e-6)


def test_list_params_recovers_lost_values(stand_vehicle: Any) -> None:
    """Drop every third PARAM_VALUE of the list burst at the server: the client reads the
    missing ones by index."""
    from flight.px4sim import vehicle as sim_vehicle

    server = stand_vehicle.server
    dropped: list[str] = []

    def lossy(srv: Any, link: Any, msg: Any) -> None:
        for i, name in enumerate(server.params.names()):
            if i % 3 == 0:
                dropped.append(name)
            else:
                link.send(server._param_value(name))

    handlers = sim_vehicle._HANDLERS
    saved = handlers["PARAM_REQUEST_LIST"]
    handlers["PARAM_REQUEST_LIST"] = lossy
    try:
        params = stand_vehicle.list_params(timeout_s=10.0)
    finally:
        handlers["PARAM_REQUEST_LIST"] = saved
    assert dropped  # the loss happened
    assert len(params) == len(PX4_PARAMS)
    assert {p.name for p in params} >= set(dropped)


def test_message_listener_sees_every_message(stand_vehicle: Any) -> None:
    seen: list[str] = []
    unsubscribe = stand_vehicle.add_message_listener(lambda m: seen.append(m.get_type()))
    time.sleep(1.5)
    unsubscribe()
    n = len(seen)
    assert {"HEARTBEAT", "ODOMETRY", "SYS_STATUS"} <= set(seen)
    time.sleep(0.3)
    assert len(seen) == n  # unsubscribed
