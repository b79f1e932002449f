"""Frames J / P / NED and THESIS_MAP decision #2 (rotor numbering, eq. 4.2 rows)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flight.model import frames
from flight.model.params import load_vehicle

angles = st.floats(-3.0, 3.0)


def test_p_frame_is_a_rotation() -> None:
    c = frames.C_P_FROM_J
    np.testing.assert_allclose(c @ c.T, np.eye(3))
    assert np.linalg.det(c) == pytest.approx(1.0)


def test_hover_is_nose_up_and_p_level() -> None:
    q = frames.hover_quat(0.3)
    r = frames.quat_to_rotation(q)
    np.testing.assert_allclose(r[:, 0], [0, 0, -1], atol=1e-12)  # thrust axis up
    assert frames.quat_to_euler_zyx(q)[1] == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(frames.quat_to_p_euler(q), (0.0, 0.0, 0.3), atol=1e-9)
    assert frames.tilt_from_hover_rad(q) == pytest.approx(0.0, abs=1e-7)
    assert frames.longitudinal_pitch_rad(q, 0.3) == pytest.approx(np.pi / 2)
    assert frames.longitudinal_pitch_rad(frames.euler_zyx_to_quat(0, 0.2, 0)) == pytest.approx(0.2)


@settings(max_examples=200, deadline=None)
@given(angles, st.floats(-1.5, 1.5), angles)
def test_quaternion_rotation_euler_round_trips(roll: float, pitch: float, yaw: float) -> None:
    r = frames.euler_zyx_to_rotation(roll, pitch, yaw)
    q = frames.rotation_to_quat(r)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    np.testing.assert_allclose(frames.quat_to_rotation(q), r, atol=1e-9)
    r2 = frames.euler_zyx_to_rotation(*frames.rotation_to_euler_zyx(r))
    np.testing.assert_allclose(r2, r, atol=1e-7)
    q2 = frames.p_euler_to_quat(roll, pitch, yaw)
    np.testing.assert_allclose(
        frames.quat_to_p_euler(q2), frames.rotation_to_euler_zyx(r), atol=1e-7
    )


def test_quat_multiply_composes_rotations() -> None:
    a = frames.euler_zyx_to_quat(0.1, 0.2, 0.3)
    b = frames.euler_zyx_to_quat(-0.4, 0.5, 1.0)
    np.testing.assert_allclose(
        frames.quat_to_rotation(frames.quat_multiply(a, b)),
        frames.quat_to_rotation(a) @ frames.quat_to_rotation(b),
        atol=1e-12,
    )


def _moments_p(thrusts: np.ndarray) -> np.ndarray:
    """Moment in P of rotor thrusts along +x body plus reaction torques, from the geometry."""
    p = load_vehicle()
    m_j = np.zeros(3)
    for rotor, t in zip(p.rotors, thrusts):
        f = np.array([t, 0.0, 0.0])
        m_j += np.cross(rotor.position_frd_m, f)
        m_j += -rotor.spin * p.rotor_model.torque_to_thrust_m * t * np.array([1.0, 0, 0])
    return frames.C_P_FROM_J @ m_j


def test_decision_2_rotor_numbering_matches_the_stand_sign_functions() -> None:
    """SIGN() of Alg. 4.2.2 (+1 for 2, 3), 4.2.3 (+1 for 1, 3), 4.2.4 (+1 for 1, 2)."""
    expected = {0: [-1, 1, 1, -1], 1: [1, -1, 1, -1], 2: [1, 1, -1, -1]}
    for axis, signs in expected.items():
        for i in range(4):
            t = np.zeros(4)
            t[i] = 1.0
            assert np.sign(_moments_p(t)[axis]) == signs[i], (axis, i)


def test_decision_2_mixer_rows_against_geometry() -> None:
    p = load_vehicle()
    l_x = p.wings.gap_m / 2
    # upper rotors are 2, 4 (z < 0), lower 1, 3
    t_u, t_l = 3.0, 5.0
    thrusts = np.array([t_l, t_u, t_l, t_u]) / 2
    m_p = _moments_p(thrusts)
    m_j = frames.C_P_FROM_J.T @ m_p
    out = frames.mixer_j_to_p(l_x) @ np.array([t_u, t_l, m_j[0], m_j[2]])
    assert out[0] == pytest.approx(t_u + t_l)
    np.testing.assert_allclose(out[1:], m_p, atol=1e-12)
    assert m_p[1] == pytest.approx(l_x * (t_l - t_u))  # eq. 3.41 with l = l_x
