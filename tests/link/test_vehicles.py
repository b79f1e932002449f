"""Vehicle-level behaviour beyond the contract: signing, missions flown, lockstep, transports."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from flight.connect import open_link, open_vehicle
from flight.errors import ConfigError, LinkError, LinkTimeout
from flight.link.vehicle import FlightMode, MissionItem, Telemetry
from flight.px4sim.vehicle import SimVehicleServer
from flight.types import ActuatorInputs

from .standin import StandInSimulator

KEY_HEX = "0123456789abcdef" * 4


def test_pymavlink_vehicle_with_the_key_commands_a_signed_vehicle() -> None:
    with open_vehicle(f"sim:?signing_key={KEY_HEX}", simulator=StandInSimulator()) as v:
        v.connect(timeout_s=5)
        v.arm()
        assert v.health().armed
        v.disarm()


def test_without_the_key_commands_time_out() -> None:
    with open_vehicle(
        f"sim:?signing_key={KEY_HEX}", simulator=StandInSimulator(), signing_key=bytes(32)
    ) as v:
        with pytest.raises(LinkTimeout):
            v.connect(timeout_s=1.5)  # heartbeats verify only with the right key
        assert not v.server.armed


@pytest.mark.slow
def test_mavsdk_against_a_signed_vehicle_sees_it_but_cannot_command_it() -> None:
    server = SimVehicleServer(
        StandInSimulator(), ["udpin:127.0.0.1:0"], signing_key=bytes.fromhex(KEY_HEX)
    ).start()
    try:
        with open_vehicle(f"udpout:127.0.0.1:{server.ports[0]}", backend="mavsdk") as v:
            v.connect(timeout_s=10)  # MAVSDK parses signed messages without checking them
            assert v.latest() is not None
            with pytest.raises(LinkError):
                v.arm(timeout_s=6)
            assert not server.armed
    finally:
        server.stop()


def test_mavsdk_refuses_a_signing_key() -> None:
    with pytest.raises(ConfigError, match="signing"):
        open_vehicle("udpin:127.0.0.1:0", backend="mavsdk", signing_key=bytes(32))


def test_unknown_backend_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="backend"):
        open_vehicle("sim:", backend="grpc")


def test_a_waypoint_mission_is_flown_with_the_internal_controller() -> None:
    sim = StandInSimulator(physics_hz=250.0)
    with open_vehicle("sim:?speed=4", simulator=sim) as v:
        v.connect(timeout_s=5)
        v.set_param("COM_DISARM_LAND", 0.1)
        mission = [MissionItem(0.0, 0.0, -0.8, hold_s=0.2), MissionItem(1.0, 0.5, -0.8)]
        v.upload_mission(mission)
        v.arm()
        v.start_mission()
        deadline = time.monotonic() + 30
        while v.health().mode == FlightMode.MISSION and time.monotonic() < deadline:
            time.sleep(0.05)
        assert v.health().mode == FlightMode.HOLD, "the mission should end in HOLD"
        assert any("Mission finished" in t for t in v.status_texts())
        pos = v.latest().est.pos_ned_m
        assert np.allclose(pos, [1.0, 0.5, -0.8], atol=0.35)  # NAV_ACC_RAD 0.3 m
        v.set_mode(FlightMode.LAND)
        assert _wait(lambda: not v.health().armed, 15.0), "LAND should end disarmed"


def _wait(check, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():
            return True
        time.sleep(0.05)
    return False


def _lockstep_hover(seed: int) -> list[tuple[float, float]]:
    """Closed loop over real MAVLink in lockstep: one setpoint per received sample."""
    from flight.sim import Simulator

    out: list[tuple[float, float]] = []
    got = threading.Event()
    with open_vehicle("sim:?lockstep=1", simulator=Simulator(seed=seed)) as v:
        v.connect(timeout_s=10)
        for _ in range(5):  # the stream before OFFBOARD (each advances 10 ms while disarmed)
            v.send_actuator_controls(ActuatorInputs.zero())
            time.sleep(0.01)
        v.set_mode(FlightMode.OFFBOARD)
        v.arm()
        samples: list[Telemetry] = []

        def on_sample(t: Telemetry) -> None:
            samples.append(t)
            got.set()

        unsubscribe = v.subscribe(on_sample)
        est = v.latest().est
        for _ in range(150):
            u1 = float(
                np.clip(0.5 + 0.15 * (est.pos_ned_m[2] + 1.0) - 0.1 * est.vel_ned_m_s[2], 0, 1)
            )
            got.clear()
            n = len(samples)
            v.send_actuator_controls(ActuatorInputs(u1, 0.0, 0.0, 0.0))
            assert got.wait(2.0)
            while len(samples) == n:
                time.sleep(0.0005)
            est = samples[-1].est
            out.append((round(est.t_s, 6), float(est.pos_ned_m[2])))
        unsubscribe()
        v.disarm(force=True)
    return out


@pytest.mark.slow
def test_lockstep_closed_loop_over_mavlink_is_deterministic_with_the_real_model() -> None:
    a = _lockstep_hover(seed=4)
    b = _lockstep_hover(seed=4)
    assert a == b
    steps = np.diff([t for t, _ in a])
    # one 10 ms period per setpoint; the estimate is published on the model's 4 ms grid
    assert np.mean(steps) == pytest.approx(0.01, abs=1e-4)
    assert np.all(np.abs(steps - 0.01) <= 0.004 + 1e-9)
    assert a[-1][1] < -0.1  # and it flew


def test_open_link_sim_starts_and_stops_a_vehicle() -> None:
    link = open_link("sim:?speed=2")
    try:
        link.send(link.mav.heartbeat_encode(6, 8, 0, 0, 4))
        deadline = time.monotonic() + 10
        kinds: set[str] = set()
        while "HEARTBEAT" not in kinds and time.monotonic() < deadline:
            kinds |= {m.get_type() for m in link.recv(0.05)}
        assert "HEARTBEAT" in kinds
        server = link.server
        assert server is not None and server.speed == 2.0
    finally:
        link.close()
    assert server.links == []  # stopped with the link


def test_the_link_layer_alone_opens_no_simulated_vehicle() -> None:
    from flight.link.link import open_link as open_transport_link

    with pytest.raises(ConfigError, match=r"sim:.*flight\.connect"):
        open_transport_link("sim:")


def test_a_simulator_is_refused_for_a_transport_url() -> None:
    with pytest.raises(ConfigError, match="only be given for sim: URLs"):
        open_vehicle("udpin:127.0.0.1:0", simulator=StandInSimulator())


def test_a_client_that_cannot_be_built_stops_the_vehicle_it_started(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from flight import connect

    started: list[connect.Served] = []

    def serve_and_keep(url, simulator):  # type: ignore[no-untyped-def]
        started.append(connect.serve_sim(url, simulator))
        return started[-1]

    monkeypatch.setitem(connect.SERVED, "sim", serve_and_keep)
    # MAVSDK has no signing: the client is refused after the signed vehicle was started
    with pytest.raises(ConfigError, match="no MAVLink 2 signing"):
        open_vehicle(f"sim:?signing_key={KEY_HEX}", backend="mavsdk", simulator=StandInSimulator())
    assert len(started) == 1
    assert started[0].server.links == []  # stopped: no links, no threads


def test_vehicle_over_tcp() -> None:
    with SimVehicleServer(StandInSimulator(), ["tcpin:127.0.0.1:0"]) as server:
        v = open_vehicle(f"tcp:127.0.0.1:{server.ports[0]}")
        try:
            v.connect(timeout_s=5)
            assert v.get_param("MAV_SYS_ID") == 1
        finally:
            v.close()


def test_connect_to_nothing_times_out_quickly() -> None:
    with open_vehicle("udpin:127.0.0.1:0") as v:
        t0 = time.monotonic()
        with pytest.raises(LinkTimeout):
            v.connect(timeout_s=0.5)
        assert time.monotonic() - t0 < 2.0


def test_non_finite_inputs_are_never_sent() -> None:
    from flight.errors import SafetyError

    with open_vehicle("sim:", simulator=StandInSimulator()) as v:
        v.connect(timeout_s=5)
        with pytest.raises(SafetyError):
            v.send_actuator_controls(ActuatorInputs(float("nan"), 0.0, 0.0, 0.0))


def _free_udp_port() -> int:
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.mark.parametrize("backend", ["pymavlink", "mavsdk"])
def test_px4_sitl_style_vehicle_sends_first_and_the_client_listens(backend: str) -> None:
    """`qrbp sim` defaults: the vehicle sends to the client's udpin port (like 14540)."""
    port = _free_udp_port()
    with SimVehicleServer(StandInSimulator(), [f"udpout:127.0.0.1:{port}"]) as server:
        v = open_vehicle(f"udpin:127.0.0.1:{port}", backend=backend)
        try:
            v.connect(timeout_s=10)
            assert v.get_param("COM_OBL_RC_ACT") == 4
            v.arm()
            assert server.armed
            v.disarm()
        finally:
            v.close()


def test_mavsdk_starts_a_mission_and_reads_status_texts() -> None:
    sim = StandInSimulator(physics_hz=250.0)
    with open_vehicle("sim:?speed=2", backend="mavsdk", simulator=sim) as v:
        v.connect(timeout_s=10)
        v.upload_mission([MissionItem(0.0, 0.0, -0.5)])
        v.arm()
        v.start_mission()
        assert v.health().mode == FlightMode.MISSION
        assert _wait(lambda: any("Armed" in t for t in v.status_texts()), 3.0)
        v.set_mode(FlightMode.LAND)
