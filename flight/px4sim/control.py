"""The simulated autopilot's own controllers (what PX4's position and attitude loops do).

Used for SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED and the autonomous modes (hold, take-off,
land, RTL, missions). Deliberately simple: a PD attitude loop producing the moment inputs U2..U4 and
a PID position loop producing a thrust vector, turned into an attitude and U1 with the hover-thrust
feed-forward MPC_THR_HOVER (as PX4's multicopter position controller). They are not the thesis's
controllers (those run on the companion computer and send U1..U4 directly). Pure numpy.

Frames: these loops run in the Pixhawk frame P (:mod:`flight.model.frames`), level in hover with
the thrust along -z^P, where positive U2, U3, U4 are positive moments about x^P, y^P, z^P (PX4's
actuator-controls group 0). Callers convert the estimate with :func:`flight.link.geo.to_p_frame`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flight.link.geo import quat_conjugate, quat_multiply, rotation_to_quat
from flight.types import U_MOMENT_RANGE, ActuatorInputs, StateEstimate

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True, slots=True)
class InternalGains:
    """Gains of the internal loops (normalized inputs per SI error)."""

    # tuned on the QRBP model: U2/U3 give ~16 rad/s^2 per unit, U4 ~3.6 rad/s^2 per unit, so the
    # attitude loop has about 6 rad/s bandwidth, well below the 20 ms rotor lag
    att_p: float = 2.2  # U per rad
    rate_d: float = 0.5  # U per rad/s
    yaw_p: float = 2.5
    yaw_rate_d: float = 1.3
    pos_p: float = 1.0  # m/s^2 per m
    vel_d: float = 1.8  # m/s^2 per m/s
    z_i: float = 0.05  # U1 per (m s) of altitude error
    z_i_max: float = 0.15
    acc_z_max_m_s2: float = 4.0


@dataclass(frozen=True, slots=True)
class PositionTarget:
    """Where the internal position loop steers: NED position, feed-forward velocity, yaw."""

    pos_ned_m: NDArray[np.float64]
    vel_ned_m_s: NDArray[np.float64] = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = 0.0
    vel_only: bool = False  # True: track vel_ned_m_s, ignore the position error


@dataclass(frozen=True, slots=True)
class PositionLoopState:
    """Integral of the altitude error (absorbs a wrong MPC_THR_HOVER)."""

    z_integral: float = 0.0


def _clip_moment(value: float) -> float:
    lo, hi = U_MOMENT_RANGE
    return float(min(max(value, lo), hi))


def attitude_control(
    est: StateEstimate,
    q_target_wxyz: NDArray[np.float64],
    u1: float,
    gains: InternalGains,
    rate_ff_frd_rad_s: NDArray[np.float64] | None = None,
) -> ActuatorInputs:
    """PD on the quaternion error (body axes) -> U2..U4; U1 passed through, clipped to [0, 1]."""
    q_err = quat_multiply(quat_conjugate(np.asarray(est.q_wxyz)), np.asarray(q_target_wxyz))
    axis_err = 2.0 * math.copysign(1.0, float(q_err[0])) * q_err[1:]
    rate_ff = np.zeros(3) if rate_ff_frd_rad_s is None else rate_ff_frd_rad_s
    rate_err = rate_ff - np.asarray(est.omega_frd_rad_s)
    p = np.array([gains.att_p, gains.att_p, gains.yaw_p])
    d = np.array([gains.rate_d, gains.rate_d, gains.yaw_rate_d])
    u = p * axis_err + d * rate_err
    return ActuatorInputs(
        float(min(max(u1, 0.0), 1.0)),
        _clip_moment(u[0]),
        _clip_moment(u[1]),
        _clip_moment(u[2]),
    )


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """3-vector cross product (``np.cross`` costs ~0.5 ms per call here: it dominated a step)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def _norm(v: NDArray[np.float64]) -> float:
    return math.sqrt(float(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]))


def thrust_to_attitude(thrust_ned: NDArray[np.float64], yaw_rad: float) -> NDArray[np.float64]:
    """Attitude whose body -z axis points along ``thrust_ned`` with heading ``yaw_rad``."""
    z_b = -thrust_ned / max(_norm(thrust_ned), 1e-9)
    x_c = np.array([math.cos(yaw_rad), math.sin(yaw_rad), 0.0])
    y_b = _cross(z_b, x_c)
    if _norm(y_b) < 1e-6:  # thrust horizontal along the heading: pick any y
        y_b = np.array([-math.sin(yaw_rad), math.cos(yaw_rad), 0.0])
    y_b = y_b / _norm(y_b)
    x_b = _cross(y_b, z_b)
    return rotation_to_quat(np.column_stack([x_b, y_b, z_b]))


def position_control(
    est: StateEstimate,
    target: PositionTarget,
    state: PositionLoopState,
    hover_u1: float,
    tilt_max_rad: float,
    dt_s: float,
    gains: InternalGains,
) -> tuple[ActuatorInputs, PositionLoopState]:
    """Cascaded PID position loop -> thrust vector -> attitude loop -> U1..U4."""
    pos_err = np.asarray(target.pos_ned_m) - np.asarray(est.pos_ned_m)
    if target.vel_only:
        pos_err = np.zeros(3)
    vel_err = np.asarray(target.vel_ned_m_s) - np.asarray(est.vel_ned_m_s)
    acc = gains.pos_p * pos_err + gains.vel_d * vel_err
    acc_xy_max = GRAVITY_M_S2 * math.tan(tilt_max_rad)
    norm_xy = float(np.hypot(acc[0], acc[1]))
    if norm_xy > acc_xy_max:
        acc[:2] *= acc_xy_max / norm_xy
    acc[2] = min(max(acc[2], -gains.acc_z_max_m_s2), gains.acc_z_max_m_s2)
    thrust_ned = acc - np.array([0.0, 0.0, GRAVITY_M_S2])  # specific force the rotors must give
    # integrate only near the target (conditional anti-windup: a long climb must not wind it up)
    near = not target.vel_only and abs(pos_err[2]) < 0.5 and abs(vel_err[2]) < 0.5
    z_int = state.z_integral + (gains.z_i * -pos_err[2] * dt_s if near else 0.0)
    z_int = min(max(z_int, -gains.z_i_max), gains.z_i_max)
    # below the target -> positive integral -> more thrust; U1 scales the hover thrust by |f| / g (linear thrust model, as PX4's MPC_THR_HOVER)
    u1 = (hover_u1 + z_int) * _norm(thrust_ned) / GRAVITY_M_S2
    q_target = thrust_to_attitude(thrust_ned, target.yaw_rad)
    return attitude_control(est, q_target, u1, gains), PositionLoopState(z_int)
