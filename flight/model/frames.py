"""Reference frames: the ONE place mapping the thesis's frames to NED / FRD.

Frames
------
- Inertial ``I`` of the thesis (eq. 3.33-3.34: x forward, z along gravity) **is NED** (north, east,
  down); positions in qrbp are NED metres relative to the start point.
- Vehicle frame ``J`` of the thesis **is body FRD** as PX4 uses it for a fixed-wing: ``x`` along the
  nose, i.e. along the thrust of all four rotors (eq. 3.35-3.36: F_x = T cos(theta),
  F_z = T sin(theta) with -F_Z in eq. 3.34); ``y`` along the right wing; ``z`` completing FRD,
  towards the lower wing (T_upper are the rotors on the -z side, Sec. 4.2.1). Attitude ``q_wxyz``
  rotates FRD -> NED; eq. 3.62 is the standard Z-Y-X Euler rotation R_J^I(phi, theta, psi).
  **Hover is nose up: pitch theta = +90 deg**, where Euler angles of J are singular.
- Micro-controller frame ``P`` (Pixhawk, Fig. 4.3) is mounted as a multicopter's in hover:
  ``x^P = z^J`` (horizontal in hover, towards the lower wing), ``y^P = y^J``, ``z^P = -x^J`` (down in
  hover). Its Euler angles are regular in hover (all about 0) and are the "quadcopter mode" angles.

Rotor numbering (docs/thesis-decisions.md #2)
----------------------------------------
The SIGN() functions of Alg. 4.2.2-4.2.4 fix the numbering: +M_x^P for rotors 2, 3 (left in P:
y < 0), +M_y^P for rotors 1, 3 (front in P: x^P > 0, i.e. the lower wing), +M_z^P (reaction torque)
for rotors 1, 2. That is exactly PX4's Quad X order in frame P: 1 front-right, 2 rear-left,
3 front-left, 4 rear-right; 1 and 2 turn counter-clockwise seen from above in hover (seen from the
nose), i.e. clockwise seen from behind, as thesis Fig. 3.4 says of upper-left (2) and lower-right (1).
In J: 1 lower-right, 2 upper-left, 3 lower-left, 4 upper-right.

The moment of a thrust along -z^P at y^P produces roll about x^P with arm |y| (the spanwise
position, called l_y in J), and pitch about y^P with arm |x^P| = |z^J| = gap/2 (called l_x in
eq. 4.2, = l of eq. 3.41). Alg. 4.2.2 and 4.2.3 swap the names l_x / l_y; we use the geometry.
Eq. 4.2 is then, in terms of the J quantities (decision #2, tested in tests/model/test_frames.py):

    T       = T_upper + T_lower
    M_x^P   =  M_z^J                     (row 2 of eq. 4.2, as printed)
    M_y^P   =  l_x (T_lower - T_upper)   (row 3 printed [-l_x, -l_x, 0, 0]: sign of T_lower fixed)
    M_z^P   = -M_x^J                     (row 4 printed +1: z^P = -x^J flips the sign)
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

#: Rotation taking vectors from J (= body FRD) to P (Pixhawk): v_P = C_P_FROM_J @ v_J.
C_P_FROM_J: Array = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
#: Rows of eq. 4.2 after decision #2, as a function of l_x: see :func:`mixer_j_to_p`.


def mixer_j_to_p(l_x_m: float) -> Array:
    """Eq. 4.1-4.2 with decision #2: [T, M_x^P, M_y^P, M_z^P] = M @ [T_u, T_l, M_x^J, M_z^J]."""
    return np.array(
        [
            [1.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [-l_x_m, l_x_m, 0.0, 0.0],  # eq. 4.2 prints -l_x, -l_x: cannot make a pitch moment
            [0.0, 0.0, -1.0, 0.0],  # eq. 4.2 prints +1; z^P = -x^J
        ]
    )


def quat_normalize(q_wxyz: Array) -> Array:
    q = np.asarray(q_wxyz, dtype=float)
    return q / np.linalg.norm(q)


def quat_multiply(a: Array, b: Array) -> Array:
    """Hamilton product a * b (wxyz)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_conjugate(q: Array) -> Array:
    return np.array([q[0], -q[1], -q[2], -q[3]])


def quat_to_rotation(q_wxyz: Array) -> Array:
    """Rotation matrix R (body -> NED) of a unit quaternion: v_ned = R @ v_body."""
    w, x, y, z = quat_normalize(q_wxyz)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rotation_to_quat(r: Array) -> Array:
    """Unit quaternion (wxyz, w >= 0) of a rotation matrix (Shepperd's method, no singularity)."""
    r = np.asarray(r, dtype=float)
    tr = np.trace(r)
    cands = np.array([tr, r[0, 0], r[1, 1], r[2, 2]])
    i = int(np.argmax(cands))
    if i == 0:
        s = 2.0 * np.sqrt(1.0 + tr)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif i == 1:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif i == 2:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    qa = np.array(q)
    return qa if qa[0] >= 0 else -qa


def euler_zyx_to_rotation(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Array:
    """R_J^I of eq. 3.62: Rz(psi) Ry(theta) Rx(phi)."""
    cph, sph = np.cos(roll_rad), np.sin(roll_rad)
    cth, sth = np.cos(pitch_rad), np.sin(pitch_rad)
    cps, sps = np.cos(yaw_rad), np.sin(yaw_rad)
    rz = np.array([[cps, -sps, 0.0], [sps, cps, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cth, 0.0, sth], [0.0, 1.0, 0.0], [-sth, 0.0, cth]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cph, -sph], [0.0, sph, cph]])
    return rz @ ry @ rx


def euler_zyx_to_quat(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Array:
    return rotation_to_quat(euler_zyx_to_rotation(roll_rad, pitch_rad, yaw_rad))


def rotation_to_euler_zyx(r: Array) -> tuple[float, float, float]:
    """(roll, pitch, yaw) of eq. 3.62, pitch in [-pi/2, pi/2]. Singular at pitch = +-90 deg
    (hover for J): there roll and yaw are not separable and roll is returned as 0."""
    r = np.asarray(r, dtype=float)
    pitch = float(np.arcsin(np.clip(-r[2, 0], -1.0, 1.0)))
    if abs(r[2, 0]) > 1.0 - 1e-9:
        yaw = float(np.arctan2(-r[0, 1], r[1, 1]))
        return 0.0, pitch, yaw
    return float(np.arctan2(r[2, 1], r[2, 2])), pitch, float(np.arctan2(r[1, 0], r[0, 0]))


def quat_to_euler_zyx(q_wxyz: Array) -> tuple[float, float, float]:
    """Thesis angles (phi, theta, psi) of frame J (biplane-mode angles)."""
    return rotation_to_euler_zyx(quat_to_rotation(q_wxyz))


def rotation_p_to_ned(q_wxyz: Array) -> Array:
    """R_P^I: attitude of the Pixhawk frame P (vectors P -> NED)."""
    return quat_to_rotation(q_wxyz) @ C_P_FROM_J.T


def quat_to_p_euler(q_wxyz: Array) -> tuple[float, float, float]:
    """Z-Y-X Euler angles of frame P ("quadcopter mode" angles): all about 0 in hover."""
    return rotation_to_euler_zyx(rotation_p_to_ned(q_wxyz))


def p_euler_to_quat(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Array:
    """Body (J/FRD) attitude quaternion whose frame P has the given Z-Y-X Euler angles."""
    r_p = euler_zyx_to_rotation(roll_rad, pitch_rad, yaw_rad)
    return rotation_to_quat(r_p @ C_P_FROM_J)


def hover_quat(yaw_rad: float = 0.0) -> Array:
    """Nose-up hover attitude facing ``yaw_rad``: J pitch +90 deg; the lower wing faces north when
    yaw = 0 (x^P = z^J points along the heading)."""
    return p_euler_to_quat(0.0, 0.0, yaw_rad)


def tilt_from_hover_rad(q_wxyz: Array) -> float:
    """Angle between the thrust axis (x body) and straight up, in [0, pi]."""
    r = quat_to_rotation(q_wxyz)
    return float(np.arccos(np.clip(-r[2, 0], -1.0, 1.0)))


def longitudinal_pitch_rad(q_wxyz: Array, heading_rad: float = 0.0) -> float:
    """Pitch of the nose in the vertical plane of ``heading_rad`` (eq. 3.33-3.41), in (-pi, pi].

    Unlike Euler pitch it is not limited to (-pi/2, pi/2): 0 in biplane mode (nose along the
    heading), +pi/2 in hover, beyond pi/2 when the nose tips over backwards.
    """
    nose = quat_to_rotation(q_wxyz)[:, 0]
    forward = nose[0] * np.cos(heading_rad) + nose[1] * np.sin(heading_rad)
    return float(np.arctan2(-nose[2], forward))


#: Above this nose pitch the vehicle is treated as a quadcopter when nothing else says so (the
#: controllers switch with hysteresis around it, flight/control/mode_switch.py).
QUAD_MODE_ABOVE_PITCH_RAD = np.pi / 4


def wrap_pi(a: float) -> float:
    """An angle wrapped into [-pi, pi)."""
    return float((a + np.pi) % (2.0 * np.pi) - np.pi)


def thesis_angles(
    q_wxyz: Array, heading_rad: float = 0.0, quad_mode: bool | None = None
) -> tuple[float, float, float]:
    """The thesis's (phi, theta, psi) of Sec. 3.5, regular in both flight modes, for display.

    Same parametrization as the controllers' commands (decision in flight/control/attitude.py):
    theta is the nose pitch in the heading's vertical plane (+pi/2 in hover, not capped there);
    phi is about x^J (the thrust axis), psi about z^J. In quadcopter mode they come from the
    Pixhawk-frame Euler angles (phi = heading - yaw^P, psi = roll^P), because the Euler angles of J
    (eq. 3.62) are singular in hover and would jump by +-180 deg on estimator noise; in biplane
    mode from eq. 3.62 (phi = roll^J, psi = yaw^J - heading). ``quad_mode`` None: decided by theta.
    """
    theta = longitudinal_pitch_rad(q_wxyz, heading_rad)
    if quad_mode is None:
        quad_mode = theta > QUAD_MODE_ABOVE_PITCH_RAD
    if quad_mode:
        roll_p, _, yaw_p = quat_to_p_euler(q_wxyz)
        return wrap_pi(heading_rad - yaw_p), theta, roll_p
    roll, _, yaw = quat_to_euler_zyx(q_wxyz)
    return roll, theta, wrap_pi(yaw - heading_rad)
