"""Plain baseline flight controller for the simulator (until CONTROL's MRAC is the default).

Quadcopter-mode cascaded controller in the Pixhawk frame P (nose up, P level in hover):

- position: v_cmd = v_sp + sat(K_p e_p, v_max); a_des = a_sp + K_v (v_cmd - v) + K_i int(e_p),
  tilt limited; thrust vector F = m (a_des - g) in NED, magnitude projected on the thrust axis;
- attitude: geometric tracking on SO(3) of frame P (Lee et al. 2010): the desired z^P is -F/|F|,
  x^P towards the yaw set point; M^P = -I_P (K_R e_R + K_w e_w);
- inputs: U1 from eq. 4.3, U2..U4 from eq. 4.4-4.6 (the vehicle file's maps, each evaluated only on
  its monotonic branch and clamped there: decision #3), saturation reported.

Gains are hand-set for the default vehicle (position 1.8 rad/s, attitude 12 rad/s, yaw 5 rad/s).
It flies the hover and forward profiles in quadcopter mode; it does not transition.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.model.frames import C_P_FROM_J
from flight.model.mixer import MomentChannel
from flight.model.params import GRAVITY_M_S2, VehicleParams, load_vehicle
from flight.sim import _kernel as k
from flight.types import ActuatorInputs, ControllerOutput, Setpoint, StateEstimate

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BaselineGains:
    pos_p: float = 1.2  # 1/s: velocity command per metre of error
    vel_p: float = 3.0  # 1/s
    pos_i: float = 0.6  # 1/s^2 (absorbs mass / thrust-map errors)
    v_max_m_s: float = 2.5
    tilt_max_rad: float = math.radians(35.0)
    att_p: float = 144.0  # rad/s^2 per rad (12 rad/s)
    att_d: float = 19.2  # 1/s (damping 0.8)
    yaw_p: float = 25.0
    yaw_d: float = 8.0
    int_limit_m_s2: float = 3.0


@dataclass(frozen=True)
class BaselineState:
    """Explicit controller state: the position-error integral (NED) and the last tick time."""

    int_pos: tuple[float, float, float] = (0.0, 0.0, 0.0)
    t_last_s: float | None = None


class BaselineController:
    """Implements :class:`flight.types.FlightController`."""

    def __init__(
        self,
        params: VehicleParams | None = None,
        rate_hz: float = 100.0,
        gains: BaselineGains | None = None,
    ) -> None:
        self.params = params if params is not None else load_vehicle()
        self._rate_hz = float(rate_hz)
        self.gains = gains or BaselineGains()
        self.state = BaselineState()
        self._inertia_p = C_P_FROM_J @ self.params.inertia_kgm2 @ C_P_FROM_J.T
        px = self.params.pixhawk
        self._maps = tuple(
            MomentChannel(c, linear=False)
            for c in (px.u2_of_moment_x_coeffs, px.u3_of_moment_y_coeffs, px.u4_of_moment_z_coeffs)
        )
        self._u_coeffs = self.params.rotor_model.u1_of_total_thrust_coeffs
        self._t_max = self.params.rotor_model.total_thrust_max_n

    @property
    def rate_hz(self) -> float:
        return self._rate_hz

    def reset(self, est: StateEstimate) -> None:
        self.state = BaselineState(t_last_s=est.t_s)

    def update(self, est: StateEstimate, sp: Setpoint) -> ControllerOutput:
        g = self.gains
        st = self.state
        dt = 1.0 / self._rate_hz
        m = self.params.mass_kg
        e_p = np.asarray(sp.pos_ned_m, dtype=float) - est.pos_ned_m
        v_cmd = np.asarray(sp.vel_ned_m_s, dtype=float) + _sat(g.pos_p * e_p, g.v_max_m_s)
        integ = np.asarray(st.int_pos) + g.pos_i * e_p * dt
        integ = np.clip(integ, -g.int_limit_m_s2, g.int_limit_m_s2)
        a_des = (
            np.asarray(sp.acc_ned_m_s2, dtype=float) + g.vel_p * (v_cmd - est.vel_ned_m_s) + integ
        )
        f = m * (a_des - np.array([0.0, 0.0, GRAVITY_M_S2]))
        f = _limit_tilt(f, g.tilt_max_rad)
        rot = np.empty((3, 3))
        k.quat_to_rot(np.ascontiguousarray(est.q_wxyz, dtype=float), rot)
        thrust_axis = rot[:, 0]  # x body = x^J in NED
        thrust = max(float(f @ thrust_axis), 0.0)
        # attitude of frame P: z^P = -x^J must point along -F
        r_p = rot @ C_P_FROM_J.T
        b3 = -f / np.linalg.norm(f)
        yaw = sp.yaw_rad
        b1c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        b2 = np.cross(b3, b1c)
        b2 /= np.linalg.norm(b2)
        r_d = np.column_stack([np.cross(b2, b3), b2, b3])
        e_mat = 0.5 * (r_d.T @ r_p - r_p.T @ r_d)
        e_r = np.array([e_mat[2, 1], e_mat[0, 2], e_mat[1, 0]])
        w_p = C_P_FROM_J @ est.omega_frd_rad_s
        kp = np.array([g.att_p, g.att_p, g.yaw_p])
        kd = np.array([g.att_d, g.att_d, g.yaw_d])
        moment_p = -self._inertia_p @ (kp * e_r + kd * w_p) + np.cross(w_p, self._inertia_p @ w_p)
        self.state = BaselineState(tuple(integ), est.t_s)
        return self._inputs(thrust, moment_p, e_r)

    def _inputs(self, thrust_n: float, moment_p: Array, e_r: Array) -> ControllerOutput:
        c0, c1, c2 = self._u_coeffs
        t = min(thrust_n, self._t_max)
        saturated = ["u1"] if thrust_n > self._t_max else []
        u1 = c0 + c1 * t + c2 * t * t if t > 0 else 0.0
        us = []
        for name, ch, mom in zip(("u2", "u3", "u4"), self._maps, moment_p):
            lo, hi = ch.m_range
            mc = min(max(float(mom), lo), hi)
            u = float(np.polynomial.polynomial.polyval(mc, ch.coeffs))
            if mc != mom or not -0.5 <= u <= 0.5:
                saturated.append(name)
            us.append(min(max(u, -0.5), 0.5))
        inputs = ActuatorInputs(float(u1), us[0], us[1], us[2])
        diag = {
            "thrust_n": float(thrust_n),
            "att_err_x_rad": float(e_r[0]),
            "att_err_y_rad": float(e_r[1]),
            "att_err_z_rad": float(e_r[2]),
        }
        return ControllerOutput(inputs, tuple(saturated), diag)


def _sat(v: Array, limit: float) -> Array:
    n = float(np.linalg.norm(v))
    return v if n <= limit else v * (limit / n)


def _limit_tilt(f: Array, tilt_max: float) -> Array:
    """Keep the thrust vector within ``tilt_max`` of straight up (NED: up is -z)."""
    up = -f[2]
    if up <= 0.0:
        return np.array([0.0, 0.0, f[2]]) if f[2] < 0 else np.array([0.0, 0.0, -1e-3])
    horiz = math.hypot(f[0], f[1])
    limit = up * math.tan(tilt_max)
    if horiz <= limit:
        return f
    s = limit / horiz
    return np.array([f[0] * s, f[1] * s, f[2]])


def build_baseline(
    rate_hz: float = 100.0, params: VehicleParams | None = None, **_: object
) -> BaselineController:
    """Factory used by ``qrbp simulate --controller baseline`` and ``qrbp fly``."""
    return BaselineController(params=params, rate_hz=rate_hz)
