"""URL parsing, PX4 encodings and the flat-earth helpers (pure)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from flight.errors import ConfigError
from flight.link import px4
from flight.link.geo import PX4_SITL_HOME, euler_to_quat, quat_to_euler
from flight.link.link import parse_signing_key
from flight.link.mission_items import from_wire, to_wire
from flight.link.urls import parse_url
from flight.link.vehicle import FlightMode, MissionItem
from flight.px4sim.url import sim_options


@pytest.mark.parametrize(
    ("url", "scheme", "host", "port"),
    [
        ("udpin:0.0.0.0:14540", "udpin", "0.0.0.0", 14540),
        ("udpout:127.0.0.1:14550", "udpout", "127.0.0.1", 14550),
        ("udpin://:14540", "udpin", "0.0.0.0", 14540),
        ("tcp:localhost:5760", "tcp", "localhost", 5760),
        ("tcpin:127.0.0.1:0", "tcpin", "127.0.0.1", 0),
    ],
)
def test_network_urls(url: str, scheme: str, host: str, port: int) -> None:
    parsed = parse_url(url)
    assert (parsed.scheme, parsed.host, parsed.port) == (scheme, host, port)


@pytest.mark.parametrize(
    ("url", "device", "baud"),
    [
        ("/dev/ttyACM0", "/dev/ttyACM0", 57600),
        ("/dev/ttyACM0:921600", "/dev/ttyACM0", 921600),
        ("/dev/ttyUSB1,115200", "/dev/ttyUSB1", 115200),
        ("serial:/dev/ttyS0:57600", "/dev/ttyS0", 57600),
        ("/dev/ttyACM0?baud=460800", "/dev/ttyACM0", 460800),
    ],
)
def test_serial_urls(url: str, device: str, baud: int) -> None:
    parsed = parse_url(url)
    assert (parsed.scheme, parsed.device, parsed.baud) == ("serial", device, baud)


@pytest.mark.parametrize("bad", ["udp:1.2.3.4:5", "udpin:host", "udpin:1.2.3.4:99999", "nonsense"])
def test_bad_urls_name_the_url(bad: str) -> None:
    with pytest.raises(ConfigError, match="link URL"):
        parse_url(bad)


def test_sim_url_options_round_trip() -> None:
    parsed = parse_url("sim:?stand=thrust&lockstep=1&speed=2.5&seed=7")
    opts = sim_options(parse_url(str(parsed)))
    assert (opts.stand, opts.lockstep, opts.speed, opts.seed) == ("thrust", True, 2.5, 7)
    with pytest.raises(ConfigError, match="stand="):
        sim_options(parse_url("sim:?stand=table"))
    with pytest.raises(ConfigError, match="unknown option"):
        sim_options(parse_url("sim:?sped=2"))


def test_signing_key_parsing() -> None:
    assert parse_signing_key("ab" * 32) == bytes([0xAB]) * 32
    with pytest.raises(ConfigError, match="64 hex"):
        parse_signing_key("xyz")
    with pytest.raises(ConfigError, match="32 bytes"):
        parse_signing_key("ab" * 16)


@pytest.mark.parametrize("mode", [m for m in FlightMode if m != FlightMode.UNKNOWN])
def test_px4_mode_round_trip(mode: FlightMode) -> None:
    assert px4.decode_custom_mode(px4.encode_custom_mode(mode)) == mode


def test_px4_mode_numbers_match_px4() -> None:
    assert px4.encode_custom_mode(FlightMode.OFFBOARD) == 6 << 16
    assert px4.encode_custom_mode(FlightMode.MISSION) == (4 << 16) | (4 << 24)
    assert px4.encode_custom_mode(FlightMode.HOLD) == (4 << 16) | (3 << 24)


@given(st.integers(min_value=-(2**31), max_value=2**31 - 1))
def test_int32_bytewise_round_trip(value: int) -> None:
    # PX4 puts the int's bytes into the float; -5 is a NaN bit pattern and must survive
    if (
        0x7F800001 <= (value & 0xFFFFFFFF) <= 0x7FBFFFFF
        or 0xFF800001 <= (value & 0xFFFFFFFF) <= 0xFFBFFFFF
    ):
        return  # signalling-NaN patterns are quieted by float conversion (x86); PX4 has no such params
    assert px4.wire_to_int32(px4.int32_to_wire(value)) == value


def test_negative_int_is_nan_on_the_wire() -> None:
    assert math.isnan(px4.int32_to_wire(-5))
    assert px4.wire_to_int32(px4.int32_to_wire(-1)) == -1


@given(st.floats(-3.0, 3.0), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1))
def test_euler_quaternion_round_trip(roll: float, pitch: float, yaw: float) -> None:
    r, p, y = quat_to_euler(euler_to_quat(roll, pitch, yaw))
    assert np.allclose([r, p, y], [roll, pitch, yaw], atol=1e-6)


def test_mission_items_round_trip_within_a_centimetre() -> None:
    items = [MissionItem(1.0, 2.0, -3.0, 0.5), MissionItem(-20.0, 35.0, -10.0)]
    back = [from_wire(w, PX4_SITL_HOME) for w in to_wire(items, PX4_SITL_HOME)]
    for a, b in zip(items, back, strict=True):
        assert abs(a.north_m - b.north_m) < 0.01
        assert abs(a.east_m - b.east_m) < 0.01
        assert a.down_m == pytest.approx(b.down_m)
        assert a.hold_s == b.hold_s


@given(
    st.floats(-3.0, 3.0), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1),
    st.lists(st.floats(-5, 5), min_size=6, max_size=6),
)  # fmt: skip
def test_frame_p_on_the_wire_round_trips_to_frame_j(
    roll: float, pitch: float, yaw: float, vw: list[float]
) -> None:
    from flight.link.geo import estimate_from_wire, quat_to_rotation, to_p_frame
    from flight.types import StateEstimate

    q = euler_to_quat(roll, pitch, yaw)
    est = StateEstimate(0.5, np.zeros(3), np.array(vw[:3]), q, np.array(vw[3:]))
    wire = to_p_frame(est)  # what the simulated Pixhawk sends
    v_body_p = quat_to_rotation(wire.q_wxyz).T @ wire.vel_ned_m_s
    back = estimate_from_wire(0.5, wire.pos_ned_m, wire.q_wxyz, v_body_p, wire.omega_frd_rad_s)
    assert np.allclose(quat_to_rotation(back.q_wxyz), quat_to_rotation(q), atol=1e-9)
    assert np.allclose(back.vel_ned_m_s, est.vel_ned_m_s, atol=1e-9)
    assert np.allclose(back.omega_frd_rad_s, est.omega_frd_rad_s, atol=1e-9)


def test_hover_is_level_in_frame_p() -> None:
    from flight.link.geo import quat_j_to_p
    from flight.model.frames import hover_quat

    assert np.allclose(quat_j_to_p(hover_quat()), [1.0, 0.0, 0.0, 0.0])
