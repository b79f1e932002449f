"""The simulator's plain controller, ``"cascaded"``.

Not the thesis's LQR baseline of eq. 3.50: that one is ``flight.control.build_controller("baseline")``.

Quadcopter-mode cascaded controller in the Pixhawk frame P (nose up, P level in hover):

- position: v_cmd = v_sp + sat(K_p e_p, v_max); a_des = a_sp + K_v (v_cmd - v) + K_i int(e_p),
  tilt limited; thrust vector F = m (a_des - g) in NED, magnitude projected on the thrust axis;
- attitude: geometric tracking on SO(3) of frame P (Lee et al. 2010): the desired z^P is -F/|F|,
  x^P towards the yaw set point; M^P = -I_P (K_R e_R + K_w e_w);
- inputs: U1 from eq. 4.3, U2..U4 from eq. 4.4-4.6 (the vehicle file's maps, each evaluated only on
  its monotonic branch and clamped there: docs/thesis-decisions.md #3), saturation reported.

Gains are hand-set for the default vehicle (position loop about 2 rad/s, attitude 12 rad/s, yaw
5 rad/s).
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
from flight.sim import _baseline_kernel as bk
from flight.types import ActuatorInputs, ControllerOutput, Setpoint, StateEstimate

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BaselineGains:
    pos_p: float = 2.0  # 1/s: vertical velocity command per metre of error
    vel_p: float = 7.0  # 1/s: vertical
    pos_p_xy: float = 1.0  # 1/s: horizontal (gentler: pitch authority is about 1.2 N m)
    vel_p_xy: float = 2.5  # 1/s: horizontal
    pos_i: float = 3.0  # 1/s^3 (absorbs mass / thrust-map errors)
    v_max_m_s: float = 2.0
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
        self._map_coeffs = np.ascontiguousarray(np.stack([m.coeffs for m in self._maps]))
        self._map_ranges = np.array([m.m_range for m in self._maps])
        self._g = self._gain_vector()
        self._out = np.zeros(12)

    def _gain_vector(self) -> Array:
        g = self.gains
        v = np.zeros(bk.NG)
        v[bk.G_POS_P], v[bk.G_VEL_P], v[bk.G_POS_I] = g.pos_p, g.vel_p, g.pos_i
        v[bk.G_POS_P_XY], v[bk.G_VEL_P_XY] = g.pos_p_xy, g.vel_p_xy
        v[bk.G_VMAX], v[bk.G_TILT] = g.v_max_m_s, g.tilt_max_rad
        v[bk.G_ATT_P], v[bk.G_ATT_D], v[bk.G_YAW_P], v[bk.G_YAW_D] = (
            g.att_p,
            g.att_d,
            g.yaw_p,
            g.yaw_d,
        )
        v[bk.G_INT_LIM], v[bk.G_DT] = g.int_limit_m_s2, 1.0 / self._rate_hz
        v[bk.G_MASS], v[bk.G_GRAV] = self.params.mass_kg, GRAVITY_M_S2
        rm = self.params.rotor_model
        v[bk.G_TMAX] = rm.total_thrust_max_n
        v[bk.G_C0], v[bk.G_C1], v[bk.G_C2] = rm.u1_of_total_thrust_coeffs
        return v

    @property
    def rate_hz(self) -> float:
        return self._rate_hz

    def reset(self, est: StateEstimate) -> None:
        self.state = BaselineState(t_last_s=est.t_s)

    def update(self, est: StateEstimate, sp: Setpoint) -> ControllerOutput:
        integ = np.array(self.state.int_pos)
        out = self._out
        bk.baseline_step(  # type: ignore[call-arg]
            self._g,
            self._inertia_p,
            self._map_coeffs,
            self._map_ranges,
            np.asarray(est.pos_ned_m, dtype=float),
            np.asarray(est.vel_ned_m_s, dtype=float),
            np.asarray(est.q_wxyz, dtype=float),
            np.asarray(est.omega_frd_rad_s, dtype=float),
            np.asarray(sp.pos_ned_m, dtype=float),
            np.asarray(sp.vel_ned_m_s, dtype=float),
            np.asarray(sp.acc_ned_m_s2, dtype=float),
            float(sp.yaw_rad),
            integ,
            out,
        )
        self.state = BaselineState((float(integ[0]), float(integ[1]), float(integ[2])), est.t_s)
        saturated = tuple(n for n, f in zip(("u1", "u2", "u3", "u4"), out[4:8]) if f)
        inputs = ActuatorInputs(float(out[0]), float(out[1]), float(out[2]), float(out[3]))
        diag = {
            "thrust_n": float(out[8]),
            "att_err_x_rad": float(out[9]),
            "att_err_y_rad": float(out[10]),
            "att_err_z_rad": float(out[11]),
        }
        return ControllerOutput(inputs, saturated, diag)


def build_baseline(
    rate_hz: float = 100.0, params: VehicleParams | None = None, **_: object
) -> BaselineController:
    """Factory used by ``qrbp simulate --controller cascaded`` and as ``qrbp fly``'s fallback."""
    return BaselineController(params=params, rate_hz=rate_hz)
