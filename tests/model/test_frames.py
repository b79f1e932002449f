"""Frames J / P / NED and docs/thesis-decisions.md #2 (rotor numbering, eq. 4.2 rows)."""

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


def _about_body_axis(q_wxyz: np.ndarray, axis: int, angle_rad: float) -> np.ndarray:
    """``q`` followed by a rotation about one of its own (body J) axes."""
    e = np.zeros(3)
    e[axis] = np.sin(angle_rad / 2)
    return frames.quat_multiply(q_wxyz, np.array([np.cos(angle_rad / 2), *e]))


@pytest.mark.parametrize("heading", [0.0, 0.7])
def test_thesis_angles_in_hover_are_rotations_about_the_body_axes(heading: float) -> None:
    hover = frames.hover_quat(heading)
    phi, theta, psi = frames.thesis_angles(hover, heading)
    assert (phi, psi) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert theta == pytest.approx(np.pi / 2)
    for axis, index in ((0, 0), (2, 2)):  # about x^J: phi; about z^J: psi
        angles = frames.thesis_angles(_about_body_axis(hover, axis, 0.1), heading)
        expected = [0.0, np.pi / 2, 0.0]
        expected[index] = 0.1
        np.testing.assert_allclose(angles, expected, atol=1e-9)
    # about y^J: theta beyond 90 deg (tipping backwards) is not folded back below 90
    assert frames.thesis_angles(_about_body_axis(hover, 1, 0.1), heading)[1] == pytest.approx(
        np.pi / 2 + 0.1
    )


def test_thesis_angles_do_not_jump_on_hover_noise() -> None:
    """The symptom they fix: Euler angles of J jump by up to 180 deg around hover."""
    rng = np.random.default_rng(3)
    hover = frames.hover_quat(0.0)
    euler_j, thesis = [], []
    for _ in range(200):
        q = hover
        for axis in range(3):
            q = _about_body_axis(q, axis, rng.normal(0.0, 0.005))
        euler_j.append(frames.quat_to_euler_zyx(q))
        thesis.append(frames.thesis_angles(q))
    euler_j_arr, thesis_arr = np.array(euler_j), np.array(thesis)
    assert np.ptp(euler_j_arr[:, 2]) > 1.0  # yaw of J: all over the place
    assert np.max(np.abs(thesis_arr[:, [0, 2]])) < 0.03  # phi, psi: the noise, ~5 mrad
    assert np.max(np.abs(thesis_arr[:, 1] - np.pi / 2)) < 0.03


def test_thesis_angles_in_biplane_mode_are_euler_angles_of_j() -> None:
    level = frames.euler_zyx_to_quat(0.2, 0.1, 0.5)
    phi, theta, psi = frames.thesis_angles(level, heading_rad=0.4)
    assert phi == pytest.approx(0.2)
    # the nose pitch in the heading's plane: the 0.1 rad yaw off the heading adds 0.0005 rad
    assert theta == pytest.approx(np.arctan2(np.sin(0.1), np.cos(0.1) ** 2), abs=1e-12)
    assert psi == pytest.approx(0.1)  # yaw relative to the heading
