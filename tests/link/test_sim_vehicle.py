"""The simulated PX4-like vehicle at the MAVLink level (real UDP on 127.0.0.1, free ports)."""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from flight.link import px4
from flight.link.link import open_link
from flight.link.vehicle import FlightMode
from flight.px4sim.vehicle import SimVehicleServer

from .conftest import RawClient
from .standin import StandInSimulator

CMD = mavlink2


def _heartbeat(client: RawClient, timeout_s: float = 2.5):
    return client.wait(
        lambda m: m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1, timeout_s
    )


def _set_mode(client: RawClient, mode: FlightMode):
    main, sub = px4.mode_to_main_sub(mode)
    return client.command(CMD.MAV_CMD_DO_SET_MODE, 1, main, sub)


def _stream_setpoints(client: RawClient, n: int, u1: float = 0.0, period_s: float = 0.02) -> None:
    for _ in range(n):
        client.send(
            client.mav.set_actuator_control_target_encode(0, 0, 1, 1, [0, 0, 0, u1, 0, 0, 0, 0])
        )
        time.sleep(period_s)


def test_heartbeat_is_px4_component_1(client: RawClient) -> None:
    hb = _heartbeat(client)
    assert hb is not None
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.autopilot == px4.MAV_AUTOPILOT_PX4
    assert hb.type == px4.MAV_TYPE_VTOL_TAILSITTER_QUADROTOR
    assert hb.base_mode & px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert px4.decode_custom_mode(hb.custom_mode) == FlightMode.HOLD


def test_mode_change_shows_in_the_very_next_heartbeat(client: RawClient) -> None:
    assert _heartbeat(client) is not None
    ack = _set_mode(client, FlightMode.POSCTL)
    assert ack is not None and ack.result == CMD.MAV_RESULT_ACCEPTED
    hb = _heartbeat(client, 1.0)
    assert px4.decode_custom_mode(hb.custom_mode) == FlightMode.POSCTL


def test_every_command_is_acknowledged_unknown_and_duplicates_too(client: RawClient) -> None:
    ack = client.command(31999, 1, 2, 3)
    assert ack is not None and ack.result == CMD.MAV_RESULT_UNSUPPORTED
    assert ack.target_system == 255 and ack.target_component == 190
    first = client.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    again = client.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1)  # a retry of the same command
    assert first.result == again.result == CMD.MAV_RESULT_ACCEPTED
    assert _heartbeat(client).base_mode & px4.MAV_MODE_FLAG_SAFETY_ARMED
    off = client.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 0)
    assert off.result == CMD.MAV_RESULT_ACCEPTED


def test_commands_to_component_0_are_accepted(client: RawClient) -> None:
    client.send(client.mav.command_long_encode(1, 0, 31998, 0, 0, 0, 0, 0, 0, 0, 0))
    assert client.wait_type("COMMAND_ACK", command=31998) is not None


def test_autopilot_version_and_home_on_request(client: RawClient) -> None:
    client.send(
        client.mav.command_long_encode(1, 1, CMD.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
    )
    version = client.wait_type("AUTOPILOT_VERSION")
    assert version is not None
    assert version.capabilities & CMD.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert version.capabilities & CMD.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert (version.flight_sw_version >> 24, (version.flight_sw_version >> 16) & 0xFF) == (1, 13)
    client.send(
        client.mav.command_long_encode(1, 1, CMD.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0)
    )
    msgs = client.collect(0.3)
    acks = [m for m in msgs if m.get_type() == "COMMAND_ACK"]
    assert acks and acks[0].result == CMD.MAV_RESULT_ACCEPTED
    home = next(m for m in msgs if m.get_type() == "HOME_POSITION")
    assert home.latitude == pytest.approx(47.397742e7, abs=1)


def test_ping_is_answered_only_when_it_is_a_request(client: RawClient) -> None:
    client.send(client.mav.ping_encode(123456, 7, 0, 0))
    reply = client.wait_type("PING", seq=7)
    assert reply is not None
    assert (reply.time_usec, reply.target_system, reply.target_component) == (123456, 255, 190)
    client.send(client.mav.ping_encode(999, 8, 1, 1))  # a reply to a ping of the vehicle's
    assert client.wait_type("PING", 0.4, seq=8) is None


def test_mavlink_ftp_gets_a_nak(client: RawClient) -> None:
    payload = bytearray(251)
    payload[0:2] = (41).to_bytes(2, "little")
    payload[3] = 4  # OpenFileRO
    client.send(client.mav.file_transfer_protocol_encode(0, 1, 1, list(payload)))
    reply = client.wait_type("FILE_TRANSFER_PROTOCOL")
    assert reply is not None
    data = bytes(reply.payload)
    assert int.from_bytes(data[0:2], "little") == 42
    assert data[3] == 129 and data[5] == 4  # NAK of OpenFileRO


def test_all_telemetry_streams_are_sent(client: RawClient) -> None:
    kinds = {m.get_type() for m in client.collect(1.2)}
    expected = {
        "HEARTBEAT", "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED",
        "GLOBAL_POSITION_INT", "ODOMETRY", "HIGHRES_IMU", "SYS_STATUS", "BATTERY_STATUS",
        "EXTENDED_SYS_STATE", "ACTUATOR_OUTPUT_STATUS", "ESC_STATUS",
    }  # fmt: skip
    assert expected <= kinds


def test_sys_status_reports_prearm_bit(client: RawClient) -> None:
    status = client.wait_type("SYS_STATUS")
    assert status.onboard_control_sensors_health & px4.SYS_STATUS_PREARM_CHECK
    assert status.onboard_control_sensors_present & px4.SYS_STATUS_PREARM_CHECK


def _rate(client: RawClient, kind: str, duration_s: float = 0.6) -> float:
    client.collect(0.05)
    msgs = [m for m in client.collect(duration_s) if m.get_type() == kind]
    return len(msgs) / duration_s


def test_set_message_interval_changes_and_stops_a_stream(client: RawClient) -> None:
    ack = client.command(
        CMD.MAV_CMD_SET_MESSAGE_INTERVAL, CMD.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10_000
    )
    assert ack.result == CMD.MAV_RESULT_ACCEPTED
    assert _rate(client, "GLOBAL_POSITION_INT") > 30  # default is 10 Hz
    client.command(CMD.MAV_CMD_SET_MESSAGE_INTERVAL, CMD.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, -1)
    assert _rate(client, "GLOBAL_POSITION_INT", 0.3) == 0
    ack = client.command(CMD.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 10_000)
    assert ack.result == CMD.MAV_RESULT_DENIED


def test_request_data_stream_only_raises_rates(client: RawClient) -> None:
    client.send(client.mav.request_data_stream_encode(1, 1, CMD.MAV_DATA_STREAM_ALL, 2, 1))
    time.sleep(0.1)
    assert _rate(client, "ODOMETRY") > 30  # default 100 Hz kept, not lowered to 2 Hz


def test_offboard_needs_a_setpoint_stream(client: RawClient) -> None:
    ack = _set_mode(client, FlightMode.OFFBOARD)
    assert ack.result == CMD.MAV_RESULT_DENIED
    _stream_setpoints(client, 5)
    assert _set_mode(client, FlightMode.OFFBOARD).result == CMD.MAV_RESULT_ACCEPTED
    assert px4.decode_custom_mode(_heartbeat(client, 1.0).custom_mode) == FlightMode.OFFBOARD


def _set_param(client: RawClient, name: str, value: float, param_type: int) -> None:
    wire = px4.int32_to_wire(int(value)) if param_type == px4.MAV_PARAM_TYPE_INT32 else value
    client.send(client.mav.param_set_encode(1, 1, name.encode(), wire, param_type))
    assert client.wait(
        lambda m: m.get_type() == "PARAM_VALUE" and px4.param_id_to_str(m.param_id) == name
    )


def test_offboard_loss_failsafe_lands_and_disarms(
    server: SimVehicleServer, client: RawClient
) -> None:
    _set_param(client, "COM_OF_LOSS_T", 0.3, px4.MAV_PARAM_TYPE_REAL32)
    _set_param(client, "COM_DISARM_LAND", 0.2, px4.MAV_PARAM_TYPE_REAL32)
    _stream_setpoints(client, 5, period_s=0.0)
    lost_at = time.monotonic()  # the stream stops here
    assert _set_mode(client, FlightMode.OFFBOARD).result == CMD.MAV_RESULT_ACCEPTED
    assert client.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == CMD.MAV_RESULT_ACCEPTED
    text = client.wait(lambda m: m.get_type() == "STATUSTEXT" and "offboard" in m.text, 2.0)
    assert text is not None
    assert 0.29 < time.monotonic() - lost_at < 3.0  # COM_OF_LOSS_T = 0.3 s (loaded CI: slack)
    hb = client.wait(
        lambda m: m.get_type() == "HEARTBEAT" and not m.base_mode & px4.MAV_MODE_FLAG_SAFETY_ARMED,
        2.0,
    )
    assert hb is not None and px4.decode_custom_mode(hb.custom_mode) == FlightMode.LAND
    assert not server.armed


def test_offboard_loss_action_is_configurable(server: SimVehicleServer, client: RawClient) -> None:
    _set_param(client, "COM_OF_LOSS_T", 0.2, px4.MAV_PARAM_TYPE_REAL32)
    _set_param(client, "COM_OBL_RC_ACT", 7, px4.MAV_PARAM_TYPE_INT32)  # disarm
    _stream_setpoints(client, 5)
    _set_mode(client, FlightMode.OFFBOARD)
    client.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    assert client.wait(lambda m: m.get_type() == "STATUSTEXT" and "Disarmed" in m.text, 2.0)
    assert not server.armed and server.mode == FlightMode.OFFBOARD


def test_preflight_auto_disarm(server: SimVehicleServer, client: RawClient) -> None:
    _set_param(client, "COM_DISARM_PRFLT", 0.4, px4.MAV_PARAM_TYPE_REAL32)
    armed_at = time.monotonic()  # before the command: the measured time can only be longer
    assert client.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == CMD.MAV_RESULT_ACCEPTED
    text = client.wait(lambda m: m.get_type() == "STATUSTEXT" and "no takeoff" in m.text, 2.0)
    assert text is not None and not server.armed
    assert 0.39 < time.monotonic() - armed_at < 3.0  # COM_DISARM_PRFLT = 0.4 s


def test_preflight_auto_disarm_off_with_minus_one(
    server: SimVehicleServer, client: RawClient
) -> None:
    _set_param(client, "COM_DISARM_PRFLT", -1, px4.MAV_PARAM_TYPE_REAL32)
    client.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    time.sleep(0.6)
    assert server.armed


def test_arming_denied_with_a_reason_when_prearm_fails(standin: StandInSimulator) -> None:
    standin.battery_v = lambda: 19.5  # type: ignore[method-assign]  # 3.25 V/cell: empty
    with SimVehicleServer(standin, ["udpin:127.0.0.1:0"]) as srv:
        c = RawClient(srv.ports[0])
        status = c.wait_type("SYS_STATUS")
        assert not status.onboard_control_sensors_health & px4.SYS_STATUS_PREARM_CHECK
        ack = c.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == CMD.MAV_RESULT_DENIED
        assert c.wait(lambda m: m.get_type() == "STATUSTEXT" and "battery" in m.text)
        forced = c.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1, 21196)
        assert forced.result == CMD.MAV_RESULT_ACCEPTED
        c.close()


def test_params_list_get_set_bytewise_and_unknown(client: RawClient) -> None:
    client.send(client.mav.param_request_list_encode(1, 1))
    values = {}
    deadline = time.monotonic() + 2
    while time.monotonic() < deadline:
        for m in client.link.recv(0.02):
            if m.get_type() == "PARAM_VALUE":
                values[px4.param_id_to_str(m.param_id)] = m
        if values and len(values) == next(iter(values.values())).param_count:
            break
    assert len(values) == values["COM_FLTMODE1"].param_count
    assert values["COM_FLTMODE1"].param_type == px4.MAV_PARAM_TYPE_INT32
    assert math.isnan(values["COM_FLTMODE1"].param_value)  # -1 bytewise is a NaN pattern
    assert px4.wire_to_int32(values["COM_FLTMODE1"].param_value) == -1
    _set_param(client, "COM_FLTMODE1", -5, px4.MAV_PARAM_TYPE_INT32)
    client.send(client.mav.param_request_read_encode(1, 1, b"COM_FLTMODE1", -1))
    got = client.wait_type("PARAM_VALUE")
    assert px4.wire_to_int32(got.param_value) == -5
    client.send(client.mav.param_request_read_encode(1, 1, b"NO_SUCH_PARAM", -1))
    assert client.wait_type("PARAM_VALUE", 0.4) is None  # unknown name: no reply, as PX4


def test_params_are_saved_per_vehicle(tmp_path) -> None:
    path = tmp_path / "vehicle1" / "params.json"
    with SimVehicleServer(StandInSimulator(), ["udpin:127.0.0.1:0"], param_file=path) as srv:
        c = RawClient(srv.ports[0])
        _set_param(c, "COM_DISARM_PRFLT", -1.0, px4.MAV_PARAM_TYPE_REAL32)
        _set_param(c, "COM_OBL_RC_ACT", 3, px4.MAV_PARAM_TYPE_INT32)
        c.close()
    saved = json.loads(path.read_text())
    assert saved["COM_DISARM_PRFLT"] == -1.0 and saved["COM_OBL_RC_ACT"] == 3
    assert not list(path.parent.glob("*.tmp"))  # written atomically, no leftovers
    again = SimVehicleServer(StandInSimulator(), ["udpin:127.0.0.1:0"], param_file=path)
    assert again.params.get("COM_OBL_RC_ACT") == 3


def test_bad_param_file_is_a_one_line_config_error(tmp_path) -> None:
    from flight.errors import ConfigError

    path = tmp_path / "p.json"
    path.write_text('{"NOT_A_PARAM": 1}')
    with pytest.raises(ConfigError, match="NOT_A_PARAM"):
        SimVehicleServer(StandInSimulator(), ["udpin:127.0.0.1:0"], param_file=path)


def test_lockstep_each_actuator_setpoint_advances_one_period() -> None:
    sim = StandInSimulator()
    with SimVehicleServer(sim, ["udpin:127.0.0.1:0"], lockstep=True, lockstep_dt_s=0.01) as srv:
        c = RawClient(srv.ports[0])
        c.collect(0.2)
        t0 = sim.t_s
        stamps = []
        for _ in range(20):
            c.send(c.mav.set_actuator_control_target_encode(0, 0, 1, 1, [0, 0, 0, 0.2, 0, 0, 0, 0]))
            odo = c.wait_type("ODOMETRY", 1.0)
            stamps.append(odo.time_usec)
        assert sim.t_s == pytest.approx(t0 + 0.2, abs=1e-9)
        assert np.allclose(np.diff(stamps), 10_000)
        time.sleep(0.3)  # no setpoints: simulated time stands still
        assert sim.t_s == pytest.approx(t0 + 0.2, abs=1e-9)
        c.close()


def _lockstep_flight(seed_u: float) -> list[float]:
    sim = StandInSimulator()
    with SimVehicleServer(sim, ["udpin:127.0.0.1:0"], lockstep=True) as srv:
        c = RawClient(srv.ports[0])
        for _ in range(5):
            c.send(c.mav.set_actuator_control_target_encode(0, 0, 1, 1, [0, 0, 0, 0, 0, 0, 0, 0]))
            odo = c.wait_type("ODOMETRY", 1.0)
        assert _set_mode(c, FlightMode.OFFBOARD).result == CMD.MAV_RESULT_ACCEPTED
        assert c.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == CMD.MAV_RESULT_ACCEPTED
        z = []
        for _ in range(100):  # closed loop: climb to 1 m with a P controller on ODOMETRY
            u1 = min(max(seed_u + 0.3 * (odo.z + 1.0) - 0.2 * odo.vz, 0.0), 1.0)
            c.send(c.mav.set_actuator_control_target_encode(0, 0, 1, 1, [0, 0, 0, u1, 0, 0, 0, 0]))
            odo = c.wait_type("ODOMETRY", 1.0)
            z.append(odo.z)
        c.close()
    return z


def test_lockstep_closed_loop_is_deterministic() -> None:
    a = _lockstep_flight(0.5)
    b = _lockstep_flight(0.5)
    assert a == b
    assert a[-1] < -0.2  # it did climb


def test_signing_refuses_unsigned_and_wrongly_signed_commands() -> None:
    key = bytes(range(32))
    with SimVehicleServer(StandInSimulator(), ["udpin:127.0.0.1:0"], signing_key=key) as srv:
        port = srv.ports[0]
        unsigned = RawClient(port)
        assert unsigned.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=0.5) is None
        wrong = RawClient(port, signing_key=bytes(32))
        assert wrong.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1, timeout_s=0.5) is None
        assert not srv.armed
        good = RawClient(port, signing_key=key)
        ack = good.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack is not None and ack.result == CMD.MAV_RESULT_ACCEPTED
        assert srv.armed
        hb = _heartbeat(good)
        assert hb is not None  # and the vehicle's own messages verify with the key
        for c in (unsigned, wrong, good):
            c.close()


def test_several_clients_px4_sitl_style() -> None:
    """The vehicle sends to two udpin listeners (like 14540 and 14550); both can command it."""
    gcs = open_link("udpin:127.0.0.1:0")
    api = open_link("udpin:127.0.0.1:0")
    urls = [f"udpout:127.0.0.1:{gcs.transport.port}", f"udpout:127.0.0.1:{api.transport.port}"]
    with SimVehicleServer(StandInSimulator(), urls) as srv:
        assert srv.urls == tuple(urls)
        for link in (gcs, api):
            deadline = time.monotonic() + 2
            seen = False
            while not seen and time.monotonic() < deadline:
                seen = any(m.get_type() == "HEARTBEAT" for m in link.recv(0.05))
            assert seen
        api.send(api.mav.command_long_encode(1, 1, 31997, 0, 0, 0, 0, 0, 0, 0, 0))
        deadline = time.monotonic() + 2
        ack = None
        while ack is None and time.monotonic() < deadline:
            ack = next((m for m in api.recv(0.05) if m.get_type() == "COMMAND_ACK"), None)
        assert ack is not None and ack.command == 31997
    gcs.close()
    api.close()


def test_tcp_server_endpoint() -> None:
    with SimVehicleServer(StandInSimulator(), ["tcpin:127.0.0.1:0"]) as srv:
        link = open_link(f"tcp:127.0.0.1:{srv.ports[0]}")
        deadline = time.monotonic() + 2
        kinds: set[str] = set()
        while "HEARTBEAT" not in kinds and time.monotonic() < deadline:
            kinds |= {m.get_type() for m in link.recv(0.05)}
        assert "HEARTBEAT" in kinds
        link.close()


def test_stand_is_passed_through_and_never_airborne() -> None:
    sim = StandInSimulator(stand="thrust")
    with SimVehicleServer(sim, ["udpin:127.0.0.1:0"]) as srv:
        assert srv.stand == "thrust"
        c = RawClient(srv.ports[0])
        state = c.wait_type("EXTENDED_SYS_STATE")
        assert state.landed_state == CMD.MAV_LANDED_STATE_ON_GROUND
        c.close()


def test_motor_test_drives_one_motor_disarmed_for_a_bounded_time() -> None:
    from flight.sim import Simulator

    with SimVehicleServer(Simulator(stand="thrust"), ["udpin:127.0.0.1:0"]) as srv:
        c = RawClient(srv.ports[0])
        ack = c.command(CMD.MAV_CMD_DO_MOTOR_TEST, 2, CMD.MOTOR_TEST_THROTTLE_PERCENT, 30, 0.4)
        assert ack.result == CMD.MAV_RESULT_ACCEPTED
        out = c.wait(
            lambda m: m.get_type() == "ACTUATOR_OUTPUT_STATUS" and m.actuator[1] > 0.29, 2.0
        )
        assert out is not None and max(out.actuator[0], out.actuator[2], out.actuator[3]) == 0.0
        off = c.wait(
            lambda m: m.get_type() == "ACTUATOR_OUTPUT_STATUS" and m.actuator[1] == 0.0, 3.0
        )
        assert off is not None  # stopped by its own timeout
        c.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        denied = c.command(CMD.MAV_CMD_ACTUATOR_TEST, 0.5, 1.0, 0, 0, 1)
        assert denied.result == CMD.MAV_RESULT_DENIED  # never while armed
        c.close()


def _offboard_with(client: RawClient, send_setpoint, sim: StandInSimulator, sim_s: float) -> None:
    """Stream setpoints in OFFBOARD, armed, for ``sim_s`` of simulated time (wall-bounded)."""
    for _ in range(5):
        send_setpoint()
        time.sleep(0.02)
    assert _set_mode(client, FlightMode.OFFBOARD).result == CMD.MAV_RESULT_ACCEPTED
    assert client.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == CMD.MAV_RESULT_ACCEPTED
    end_sim, end_wall = sim.t_s + sim_s, time.monotonic() + 30.0
    while sim.t_s < end_sim and time.monotonic() < end_wall:
        send_setpoint()
        time.sleep(0.03)


def test_position_target_is_flown_by_the_internal_controller() -> None:
    sim = StandInSimulator(physics_hz=250.0)
    with SimVehicleServer(sim, ["udpin:127.0.0.1:0"], speed=4.0) as srv:
        c = RawClient(srv.ports[0])
        mask = 0b110111111000  # position only, yaw ignored

        def setpoint() -> None:
            c.send(c.mav.set_position_target_local_ned_encode(
                0, 1, 1, CMD.MAV_FRAME_LOCAL_NED, mask, 0.5, 0.0, -1.0, 0, 0, 0, 0, 0, 0, 0, 0))  # fmt: skip

        _offboard_with(c, setpoint, sim, 12.0)
        assert np.allclose(sim.pos, [0.5, 0.0, -1.0], atol=0.15)
        c.close()


def test_attitude_target_with_thrust_climbs_level() -> None:
    sim = StandInSimulator(physics_hz=250.0)
    with SimVehicleServer(sim, ["udpin:127.0.0.1:0"], speed=2.0) as srv:
        c = RawClient(srv.ports[0])
        level_p = [1.0, 0.0, 0.0, 0.0]  # PX4 attitude targets are in frame P: level = hover

        def setpoint() -> None:
            c.send(c.mav.set_attitude_target_encode(0, 1, 1, 0b111, level_p, 0, 0, 0, 0.6))

        _offboard_with(c, setpoint, sim, 1.5)
        assert sim.pos[2] < -0.3  # climbed
        assert abs(sim.pos[0]) < 0.1 and abs(sim.pos[1]) < 0.1  # and stayed level
        c.close()


def test_takeoff_command_climbs_to_the_takeoff_altitude_and_holds() -> None:
    sim = StandInSimulator(physics_hz=250.0)
    with SimVehicleServer(sim, ["udpin:127.0.0.1:0"], speed=4.0) as srv:
        c = RawClient(srv.ports[0])
        _set_param(c, "MIS_TAKEOFF_ALT", 1.0, px4.MAV_PARAM_TYPE_REAL32)
        c.command(CMD.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        nan = float("nan")
        ack = c.command(CMD.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, nan, nan, nan, nan)
        assert ack.result == CMD.MAV_RESULT_ACCEPTED
        hb = c.wait(
            lambda m: (
                m.get_type() == "HEARTBEAT"
                and px4.decode_custom_mode(m.custom_mode) == FlightMode.HOLD
            ),
            10.0,
        )
        assert hb is not None
        assert sim.pos[2] == pytest.approx(-1.0, abs=0.35)
        c.close()


def test_mission_upload_is_vehicle_driven_and_re_requests_a_lost_item(client: RawClient) -> None:
    mtype = CMD.MAV_MISSION_TYPE_MISSION
    client.send(client.mav.mission_count_encode(1, 1, 2, mtype))
    first = client.wait_type("MISSION_REQUEST_INT", seq=0)
    assert first is not None
    t_first = time.monotonic()
    again = client.wait_type("MISSION_REQUEST_INT", 2.0, seq=0)  # we "lost" the request
    assert again is not None and time.monotonic() - t_first >= 0.2
    for seq in (0, 0, 1):  # item 0 twice: a duplicate is answered by asking for item 1 again
        client.send(client.mav.mission_item_int_encode(
            1, 1, seq, CMD.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, CMD.MAV_CMD_NAV_WAYPOINT, 0, 1,
            0, 0, 0, float("nan"), 473977420 + seq, 85455940, 2.0, mtype))  # fmt: skip
        if seq == 0:
            assert client.wait_type("MISSION_REQUEST_INT", 1.0, seq=1) is not None
    ack = client.wait_type("MISSION_ACK")
    assert ack is not None and ack.type == CMD.MAV_MISSION_ACCEPTED
    client.send(client.mav.mission_request_list_encode(1, 1, mtype))
    assert client.wait_type("MISSION_COUNT").count == 2


def test_mission_with_a_local_frame_is_refused(client: RawClient) -> None:
    mtype = CMD.MAV_MISSION_TYPE_MISSION
    client.send(client.mav.mission_count_encode(1, 1, 1, mtype))
    assert client.wait_type("MISSION_REQUEST_INT", seq=0) is not None
    client.send(client.mav.mission_item_int_encode(
        1, 1, 0, CMD.MAV_FRAME_LOCAL_NED, CMD.MAV_CMD_NAV_WAYPOINT, 0, 1,
        0, 0, 0, 0, 1, 2, -3.0, mtype))  # fmt: skip
    ack = client.wait_type("MISSION_ACK")
    assert ack is not None and ack.type == CMD.MAV_MISSION_UNSUPPORTED_FRAME


def test_request_message_of_an_unknown_id_is_denied(client: RawClient) -> None:
    ack = client.command(CMD.MAV_CMD_REQUEST_MESSAGE, 397)  # COMPONENT_METADATA: not served
    assert ack is not None and ack.result == CMD.MAV_RESULT_DENIED


def test_a_finer_physics_step_gives_400_hz_odometry() -> None:
    with SimVehicleServer(
        StandInSimulator(physics_hz=2000.0), ["udpin:127.0.0.1:0"], step_s=0.0025
    ) as srv:
        c = RawClient(srv.ports[0])
        c.command(CMD.MAV_CMD_SET_MESSAGE_INTERVAL, CMD.MAVLINK_MSG_ID_ODOMETRY, 2500)
        c.collect(0.2)
        stamps = [m.time_usec for m in c.collect(0.5) if m.get_type() == "ODOMETRY"]
        assert len(stamps) > 40
        assert np.median(np.diff(stamps)) == pytest.approx(2500, abs=1)  # one per 2.5 ms step
        c.close()
