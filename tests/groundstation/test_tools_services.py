"""The station's tools without a browser: parameters (.params files, checks, diffs, restore,
change log), the link inspector's rates, and the actuator test's interlocks, against the real
simulated vehicle over MAVLink on 127.0.0.1."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from gcs_helpers import wait_until

from flight.errors import ConfigError
from flight.px4sim.params import PX4_PARAMS
from groundstation.services.actuator_test import (
    COMMAND_TIMEOUT_S,
    MAX_DURATION_S,
    ActuatorTestRequest,
    motors_from_choice,
)
from groundstation.services.errors import ActionRefused, NotInControl
from groundstation.services.inspector import MessageInspector
from groundstation.services.parameters import (
    ParamFileEntry,
    format_params_file,
    parse_params_file,
    read_params_file,
)
from groundstation.services.station import Station, StationConfig

# ----------------------------------------------------------------------------- .params format

QGC_SAMPLE = (
    "# Onboard parameters for Vehicle 1\n"
    "#\n"
    "# Stack: PX4 Pro\n"
    "# Vehicle: Multi-Rotor\n"
    "# Version: 1.13.3 dev\n"
    "# Git Revision: 0000000000000000\n"
    "#\n"
    "# Vehicle-Id Component-Id Name Value Type\n"
    "1\t1\tCOM_FLTMODE1\t-1\t6\n"
    "1\t1\tMPC_THR_HOVER\t0.479999989271163940\t9\n"
    "1\t1\tSYS_AUTOSTART\t4020\t6\n"
)


def test_params_file_reads_qgroundcontrol_lines() -> None:
    entries = parse_params_file(QGC_SAMPLE)
    assert [(e.name, e.value, e.param_type) for e in entries] == [
        ("COM_FLTMODE1", -1, 6),
        ("MPC_THR_HOVER", pytest.approx(0.48, rel=1e-7), 9),
        ("SYS_AUTOSTART", 4020, 6),
    ]
    assert isinstance(entries[0].value, int) and isinstance(entries[1].value, float)
    assert all((e.vehicle_id, e.component_id) == (1, 1) for e in entries)


def test_params_file_round_trip_is_bit_exact_for_real32() -> None:
    values = [0.48, 0.1, 1e-7, 35.0, -1.0 / 3.0, 123456.789]
    entries = [ParamFileEntry(1, 1, f"P{i}", v, 9) for i, v in enumerate(values)]
    entries += [
        ParamFileEntry(1, 1, "NEG", -2147483648, 6),
        ParamFileEntry(1, 1, "BIG", 2**31 - 1, 6),
    ]
    text = format_params_file(entries)
    assert text.startswith("# Onboard parameters for Vehicle 1\n#\n")
    assert "# Vehicle-Id Component-Id Name Value Type\n" in text
    assert "1\t1\tP0\t0.479999989271163940\t9\n" in text  # 18 decimals, as QGroundControl
    assert "1\t1\tNEG\t-2147483648\t6\n" in text
    back = parse_params_file(text)
    for e, b in zip(entries, back, strict=True):
        assert b.name == e.name and b.param_type == e.param_type
        if e.param_type == 9:
            assert np.float32(b.value) == np.float32(e.value)
        else:
            assert b.value == e.value
    assert format_params_file(back) == text  # a second round trip changes nothing


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("1\t1\tX\t1.5\t6", "line 2: X = 1.5: expected a whole number (INT32)"),
        ("1\t1\tX\tabc\t9", "line 2: X = 'abc': expected a number"),
        ("1\t1\tX\t1", "line 2: expected 5 tab-separated fields"),
        ("1\t1\tX\t1\t42", "line 2: type 42: expected a MAV_PARAM_TYPE 1..10"),
        ("1\t1\tX\t300\t1", "line 2: X = 300: outside UINT8 (0..255)"),
        ("1\t1\tX\tnan\t9", "line 2: X = 'nan': expected a finite number"),
    ],
)
def test_params_file_bad_line_is_named(line: str, message: str) -> None:
    with pytest.raises(
        ConfigError, match="f.params: " + message.replace("(", r"\(").replace(")", r"\)")
    ):
        parse_params_file("# header\n" + line + "\n", "f.params")


def test_params_file_duplicate_name_is_refused() -> None:
    with pytest.raises(ConfigError, match="line 3: A appears twice"):
        parse_params_file("#\n1\t1\tA\t1\t6\n1\t1\tA\t2\t6\n")


# ----------------------------------------------------------------------------- with a vehicle


@pytest.fixture(scope="module")
def station(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Station]:
    s = Station(StationConfig(record_dir=tmp_path_factory.mktemp("flights"), stand="thrust"))
    s.open_vehicle()
    try:
        yield s
    finally:
        s.close()


def test_parameters_listed_with_metadata(station: Station) -> None:
    params = station.parameters
    assert params.refresh() == len(PX4_PARAMS)
    rows = {r.name: r for r in params.rows()}
    hover = rows["MPC_THR_HOVER"]
    assert hover.type_name == "REAL32" and hover.range_text() == "0.1..0.8 norm"
    assert hover.is_default
    # the name or the description ("... 6/7 disarm" is COM_OBL_RC_ACT's)
    assert [r.name for r in params.rows("disarm")] == [
        "COM_DISARM_LAND",
        "COM_DISARM_PRFLT",
        "COM_OBL_RC_ACT",
    ]
    assert [r.name for r in params.rows("mpc_t")] == ["MPC_THR_HOVER", "MPC_TILTMAX_AIR"]


def test_out_of_range_and_wrong_type_are_refused_before_sending(station: Station) -> None:
    params = station.parameters
    server = station.connection.server
    with pytest.raises(
        ConfigError, match=r"^parameter MPC_THR_HOVER = 0.95: out of range; expected 0.1..0.8 norm$"
    ):
        params.set("MPC_THR_HOVER", "0.95")
    with pytest.raises(
        ConfigError, match=r"parameter BAT_N_CELLS = 6.5: expected a whole number \(INT32\)"
    ):
        params.set("BAT_N_CELLS", "6.5")
    with pytest.raises(ConfigError, match="parameter COM_OF_LOSS_T = 'soon': expected a number"):
        params.set("COM_OF_LOSS_T", "soon")
    with pytest.raises(ConfigError, match="the vehicle has no such parameter"):
        params.set("NO_SUCH_PARAM", "1")
    assert server.params.get("MPC_THR_HOVER") == pytest.approx(0.48)
    assert server.params.get("BAT_N_CELLS") == 6


def test_edit_diff_save_change_restore(station: Station, tmp_path: Path) -> None:
    params = station.parameters
    server = station.connection.server
    before = len(params.changes())
    assert params.set("MPC_THR_HOVER", "0.5", client_id=7) == 0.5
    assert server.params.get("MPC_THR_HOVER") == pytest.approx(0.5)  # on the vehicle
    assert [d.name for d in params.diff_defaults()] == ["MPC_THR_HOVER"]
    path = tmp_path / "bench.params"
    assert params.save(path) == len(PX4_PARAMS)
    saved = {e.name: e for e in read_params_file(path)}
    assert (
        saved["MPC_THR_HOVER"].value == pytest.approx(0.5)
        and saved["MPC_THR_HOVER"].param_type == 9
    )
    assert saved["COM_FLTMODE1"].value == -1 and saved["COM_FLTMODE1"].param_type == 6
    params.set("MPC_THR_HOVER", "0.6", client_id=7)
    params.set("COM_OBL_RC_ACT", "2", client_id=7)
    assert {d.name: (d.current, d.reference) for d in params.diff_file(path)} == {
        "MPC_THR_HOVER": (pytest.approx(0.6), pytest.approx(0.5)),
        "COM_OBL_RC_ACT": (2, 4),
    }
    changed = params.restore(path, client_id=7)
    assert sorted(changed) == ["COM_OBL_RC_ACT", "MPC_THR_HOVER"]
    assert server.params.get("MPC_THR_HOVER") == pytest.approx(0.5)
    assert server.params.get("COM_OBL_RC_ACT") == 4
    assert params.diff_file(path) == []
    log = params.changes()[before:]
    assert [(c["name"], c["source"].split()[0]) for c in log] == [
        ("MPC_THR_HOVER", "edit"),
        ("MPC_THR_HOVER", "edit"),
        ("COM_OBL_RC_ACT", "edit"),
        ("COM_OBL_RC_ACT", "restore"),
        ("MPC_THR_HOVER", "restore"),
    ]
    assert log[0]["old"] == pytest.approx(0.48) and log[0]["new"] == 0.5 and log[0]["browser"] == 7
    json.dumps(log)  # plain JSON records
    params.set("MPC_THR_HOVER", "0.48")


def test_restore_with_a_bad_value_sends_nothing(station: Station, tmp_path: Path) -> None:
    params = station.parameters
    server = station.connection.server
    path = tmp_path / "bad.params"
    path.write_text(
        "# Vehicle-Id Component-Id Name Value Type\n"
        "1\t1\tCOM_OBL_RC_ACT\t2\t6\n"
        "1\t1\tMPC_THR_HOVER\t0.9\t9\n"  # out of range
    )
    with pytest.raises(
        ConfigError, match=r"bad.params: MPC_THR_HOVER = 0.9: out of range; expected 0.1..0.8 norm$"
    ):
        params.restore(path)
    assert server.params.get("COM_OBL_RC_ACT") == 4  # the good line was not sent either


def test_inspector_rates_from_the_simulated_vehicle(station: Station) -> None:
    inspector = station.inspector
    assert inspector.source == "MAVLink messages"
    wait_until(lambda: inspector.rate_hz("HEARTBEAT") > 0, 10, "two heartbeats")
    time.sleep(2.5)  # one full window
    rows = {(r.name, r.source): r for r in inspector.rows()}
    odometry = rows[("ODOMETRY", "1/1")]
    heartbeat = rows[("HEARTBEAT", "1/1")]
    # asked for 100 Hz at connect; the vehicle streams on its 250 Hz physics clock
    assert 70.0 <= odometry.rate_hz <= 130.0, odometry
    assert 0.7 <= heartbeat.rate_hz <= 1.3, heartbeat
    assert "x=" in odometry.value and "q=[" in odometry.value
    assert heartbeat.age_s < 1.5
    assert [r.name for r in inspector.rows("odom")] == ["ODOMETRY"]


def test_inspector_rate_decays_when_a_message_stops() -> None:
    now = [0.0]
    inspector = MessageInspector(window_s=2.0, clock=lambda: now[0])
    for i in range(50):  # 50 Hz for 1 s
        now[0] = i * 0.02
        inspector.on_topic(("vehicle_status", {"n": i}))
    assert inspector.rate_hz("vehicle_status") == pytest.approx(50.0)
    now[0] = 3.5  # the last sample left the window
    (row,) = inspector.rows()
    assert row.rate_hz == 0.0 and row.count == 50 and row.source == "dds"


# ----------------------------------------------------------------------------- actuator test


def _outputs(station: Station) -> np.ndarray:
    server = station.connection.server
    with server.lock:
        return np.asarray(server.simulator.motor_outputs(), dtype=float)


def _request(**kw: Any) -> ActuatorTestRequest:
    base: dict[str, Any] = {"motors": (2,), "value": 0.3, "duration_s": 0.8, "propellers_off": True}
    return ActuatorTestRequest(**{**base, **kw})


@pytest.fixture
def holder(station: Station) -> Iterator[int]:
    station.session.join(1)
    station.session.join(2)
    station.session.take(1)
    try:
        yield 1
    finally:
        station.actuator_test.stop()
        station.session.leave(1)
        station.session.leave(2)


def test_actuator_test_interlocks(station: Station, holder: int) -> None:
    test = station.actuator_test
    with pytest.raises(NotInControl, match="browser #1 holds control"):
        test.start(2, _request())
    with pytest.raises(ActionRefused, match="propellers are off"):
        test.start(holder, _request(propellers_off=False))
    with pytest.raises(ConfigError, match="at most 3 s"):
        test.start(holder, _request(duration_s=MAX_DURATION_S + 0.5))
    with pytest.raises(ConfigError, match="value 1.5: expected 0..1"):
        test.start(holder, _request(value=1.5))
    with pytest.raises(ConfigError, match="expected 1..4"):
        test.start(holder, _request(motors=(5,)))
    assert not test.status().running
    assert motors_from_choice("all") == (1, 2, 3, 4) and motors_from_choice("3") == (3,)


def test_actuator_test_refused_while_armed(station: Station, holder: int) -> None:
    vehicle = station.connection.vehicle
    vehicle.arm()
    try:
        with pytest.raises(ActionRefused, match="armed; disarm first"):
            station.actuator_test.start(holder, _request())
    finally:
        vehicle.disarm(force=True)


def test_actuator_test_times_out_on_a_stand(station: Station, holder: int) -> None:
    test = station.actuator_test
    t0 = time.monotonic()
    test.start(holder, _request(motors=(2,), value=0.3, duration_s=0.8))
    assert test.status().running
    wait_until(lambda: _outputs(station)[1] == pytest.approx(0.3), 3, "motor 2 spinning")
    wait_until(lambda: not test.status().running, 5, "the timeout")
    assert 0.75 <= time.monotonic() - t0 <= 3.0
    assert test.status().last == "Timed out after 0.8 s; motors stopped."
    wait_until(lambda: station.connection.server._motor_test is None, 3, "the vehicle stopped")
    assert _outputs(station)[1] == 0.0


def test_anyone_may_stop_the_actuator_test(station: Station, holder: int) -> None:
    test = station.actuator_test
    test.start(holder, _request(motors=(1, 2, 3, 4), value=0.2, duration_s=3.0))
    wait_until(lambda: bool(np.all(_outputs(station) > 0.15)), 3, "all four spinning")
    test.stop(client_id=2)  # browser 2 does not hold control
    assert not test.status().running and test.status().last == "Stopped by browser #2."
    wait_until(lambda: station.connection.server._motor_test is None, 2, "the vehicle stopped")


def test_actuator_test_is_held_past_one_command_timeout(station: Station, holder: int) -> None:
    """A 2.6 s test outlives one command (1.5 s timeout): the re-sent commands hold it; it
    still ends at its duration."""
    test = station.actuator_test
    server = station.connection.server
    t0 = time.monotonic()
    test.start(holder, _request(motors=(4,), value=0.25, duration_s=2.6))
    assert COMMAND_TIMEOUT_S < 2.6
    wait_until(lambda: time.monotonic() - t0 > COMMAND_TIMEOUT_S + 0.5, 5, "past one timeout")
    assert server._motor_test is not None and _outputs(station)[3] == pytest.approx(0.25)
    wait_until(lambda: not test.status().running, 5, "the end of the test")
    wait_until(lambda: server._motor_test is None, 3, "the vehicle stopped")
    assert 2.5 <= time.monotonic() - t0 <= 5.0
    assert test.status().last == "Timed out after 2.6 s; motors stopped."


def test_actuator_test_refused_in_free_flight(tmp_path: Path) -> None:
    station = Station(StationConfig(record_dir=tmp_path, stand="free"))
    station.open_vehicle()
    try:
        station.session.join(1)
        station.session.take(1)
        with pytest.raises(ActionRefused, match=r"free flight \(stand: free\)"):
            station.actuator_test.start(1, _request())
        # the simulated vehicle refuses too, if asked directly
        vehicle = station.connection.vehicle
        from flight.link.errors import CommandDenied

        with pytest.raises(CommandDenied):
            vehicle.actuator_test(1, 0.2, 0.5)
        assert station.connection.server._motor_test is None
        assert math.isfinite(float(np.max(_outputs(station))))
    finally:
        station.close()
