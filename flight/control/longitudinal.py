"""Longitudinal control pieces (thesis Sec. 3.5.1, eq. 3.33-3.58) as pure functions.

The output-tracking MRAC itself is :mod:`flight.control.output_mrac`; this module holds the plant
model of eq. 3.42-3.49 used for the design, the regressor (Appendix B), the aerodynamic
compensation of eq. 3.43-3.44 and 3.48, the pitch command (eq. 3.46), the thrust magnitude
(eq. 3.56) and the upper/lower thrust split (eq. 3.57-3.58), each with the decision taken where
the text is inconsistent (docs/thesis-decisions.md #5, #6).

Conventions: forward x_A and down z_A in the heading frame (the thesis's inertial frame I is NED);
``F_X`` forward, ``F_Z`` the *upward* force demand (eq. 3.34: ``z'' = (-F_Z + m g ...) / m``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.control.gains import ModelEstimate

Mat = NDArray[np.float64]
GRAVITY_M_S2 = 9.80665
N_REGRESSOR = 7
REGRESSOR_SPEED_SQ = 100.0
"""(10 m/s)^2: normalization of the |v|^2 entries of the longitudinal regressor."""


def plant_matrices(mass_kg: float, i_y_kgm2: float) -> tuple[Mat, Mat, Mat]:
    """``(A_p, B_p, C_p)`` of the combined plant x_p = [theta, q, x, z, xdot, zdot] (eq. 3.42-3.49).

    u = [u_inner (pitch moment), u_outer,1 (forward force), u_outer,2 (-F_Z, down force)];
    y = [theta, x, z]. This ordering matches the columns of Appendix A's K_x (3 x 9).
    """
    a_p = np.zeros((6, 6))
    a_p[0, 1] = 1.0  # A_inner
    a_p[2, 4] = a_p[3, 5] = 1.0  # A_outer
    b_p = np.zeros((6, 3))
    b_p[1, 0] = 1.0 / i_y_kgm2  # B_inner
    b_p[4, 1] = b_p[5, 2] = 1.0 / mass_kg  # B_outer
    c_p = np.zeros((3, 6))
    c_p[0, 0] = c_p[1, 2] = c_p[2, 3] = 1.0
    return a_p, b_p, c_p


@dataclass(frozen=True)
class AirData:
    """Airspeed-derived quantities (no wind: air velocity = ground velocity)."""

    speed_sq: float
    alpha_rad: float
    """angle of attack: nose angle above the velocity."""
    gamma_rad: float
    """flight-path angle (climb positive)."""


def air_data(v_fwd: float, v_down: float, theta_rad: float) -> AirData:
    """Decision: eq. 3.39 calls ``atan2(z', x')`` the angle of attack and ``theta - alpha`` the
    flight-path angle; physically atan2(-z', x') is the flight-path angle gamma and the angle of
    attack is theta - gamma (this is what the lift and drag of eq. 3.37-3.38 depend on)."""
    speed_sq = v_fwd * v_fwd + v_down * v_down
    gamma = math.atan2(-v_down, v_fwd) if speed_sq > 1e-6 else 0.0
    alpha = (theta_rad - gamma + math.pi) % (2 * math.pi) - math.pi
    return AirData(speed_sq, alpha, gamma)


def regressor(air: AirData) -> Mat:
    """Phi of the longitudinal MRAC, 7 entries (Appendix B lists 7; decision #6).

    ``[1, |v|^2 sin(g), |v|^2 a sin(g), |v|^2 cos(g), |v|^2 a cos(g), |v|^2, |v|^2 a]``: the
    constant (weight and trim errors), the four lift/drag terms of eq. 3.42 (linear C_l, C_d in
    alpha) and the two pitch-moment terms of eq. 3.47 (C_m,0, C_m,alpha). Theta_outer (5 x 2) of
    Sec. 3.5.1 is the block of the first five entries on the two outer channels.

    |v|^2 is taken relative to :data:`REGRESSOR_SPEED_SQ` (10 m/s squared): Appendix A's rates
    were set at hover speeds; with raw |v|^2 (about 250 m^2/s^2 wing-borne) the same rates adapt
    60 times faster and, in simulation, the transition's speed runs away.
    """
    v2, a, g = air.speed_sq / REGRESSOR_SPEED_SQ, air.alpha_rad, air.gamma_rad
    sg, cg = math.sin(g), math.cos(g)
    return np.array([1.0, v2 * sg, v2 * a * sg, v2 * cg, v2 * a * cg, v2, v2 * a])


def lift_drag_coefficients(model: ModelEstimate, alpha_rad: float) -> tuple[float, float]:
    """The controller's C_l, C_d at any angle of attack (hats of eq. 3.37-3.38).

    Decision: the linear C_l = C_l,alpha alpha of eq. 3.42 is meaningless at the 90 deg of hover
    and transition. The controller uses C_l,alpha alpha up to the stall angle, then a lift that
    decays over 0.2 rad to the flat plate's 0.5 sin(2 alpha) (deliberately low: an over-estimated
    lift makes the controller cut the thrust that still carries the vehicle through the stalled
    part of the transition); ``C_d = C_d0 + C_d90 sin^2(a)``. Odd in alpha, period pi.
    """
    s = math.sin(alpha_rad)
    cd = model.cd0 + model.cd90 * s * s
    a = math.atan2(math.sin(alpha_rad), math.cos(alpha_rad))  # (-pi, pi]
    sign = 1.0 if a >= 0 else -1.0
    a = abs(a)
    a = math.pi - a if a > 0.5 * math.pi else a  # lift of a plate is symmetric about 90 deg
    stall = model.cl_stall_rad
    if a <= stall:
        cl = model.cl_alpha_per_rad * a
    else:
        taper = max(0.0, 1.0 - (a - stall) / 0.2)
        cl = max(0.5 * math.sin(2.0 * a), model.cl_alpha_per_rad * stall * taper)
    if abs(math.atan2(math.sin(alpha_rad), math.cos(alpha_rad))) > 0.5 * math.pi:
        sign = -sign
    return sign * cl, cd


def aero_compensation(
    model: ModelEstimate, air: AirData, rho_kg_m3: float, area_m2: float, chord_m: float
) -> tuple[float, float, float]:
    """Estimated aerodynamic terms cancelled by eq. 3.43, 3.44 and 3.48.

    Returns ``(fx, minus_fz, my)``: added to u_outer,1, to u_outer,2 (the -F_Z channel) and to
    u_inner. Decision: eq. 3.44 cancels only the drag's vertical part and leaves the lift to
    adaptation; the lift carries the vehicle in biplane mode, so both are cancelled here (the
    estimate's error is what the regressor terms adapt to).
    """
    q_s = 0.5 * rho_kg_m3 * air.speed_sq * area_m2
    cl, cd = lift_drag_coefficients(model, air.alpha_rad)
    lift, drag = q_s * cl, q_s * cd
    sg, cg = math.sin(air.gamma_rad), math.cos(air.gamma_rad)
    fx = lift * sg + drag * cg  # eq. 3.43
    minus_fz = lift * cg - drag * sg  # eq. 3.44 (+ lift, decision above)
    my = q_s * chord_m * (model.cm0 + model.cm_alpha_per_rad * air.alpha_rad)  # eq. 3.48
    return fx, minus_fz, my


def condition_forces(
    f_x: float, f_y: float, f_z: float, weight_n: float, eps_x: float, eps_y: float, eps_z: float
) -> tuple[float, float, float]:
    """The case analysis of eq. 3.46 (pitch) and 3.72 (yaw), made total (decision #5).

    Rows 5-6 of eq. 3.46 (rows 5-6 of eq. 3.72): a forward (lateral) force ``|F_X| <= eps_X``
    (``|F_Y| <= eps_Y``) is ignored, the command stays at pi/2 (0), unless a downward thrust is
    demanded (``m g - F_Z >= eps_Z``, row 4, where the small force is kept). The rows leave
    ``m g - F_Z = eps_Z`` uncovered (rows 1 and 3 are strict) and rows 4 and 6 overlap at
    equality: every boundary belongs to the "downward" branch here.

    Row 1 uses the signed F_Z when a downward force is demanded, i.e. it points the nose below
    the horizon to thrust downwards; for a tail-sitter at speed that is a dive into the ground
    (in simulation it flips the vehicle as soon as the lift estimate exceeds the weight). Rows 2-3
    use |F_Z|, which thrusts *up* when down is asked for. Decision: the upward force is clamped
    at 0 (the thrust cannot pull down; less lift is obtained by less thrust and pitch), which is
    continuous where the printed rows are not.
    """
    downward = weight_n - f_z >= eps_z
    f_up = max(f_z, 0.0)
    fx = f_x if (abs(f_x) > eps_x or downward) else 0.0
    fy = f_y if (abs(f_y) > eps_y or downward) else 0.0
    return fx, fy, f_up


def thrust_magnitude(force_norm_n: float, tilt_error_rad: float, theta_max_rad: float) -> float:
    """Eq. 3.56 with decision #5.

    The printed cases pick ``|F_X| / cos`` when F_Z > 0, which is about zero thrust in hover;
    the cases differ only by the sign of F_Z, which does not change the thrust needed. Used: while
    the tilt error is below theta_max, ``||F|| / cos(error)`` (the thrust's component along the
    demanded direction is then ||F||, as printed); beyond it the printed "otherwise ||F||"
    thrusts at full magnitude in the wrong direction (in biplane mode, with the nose forward and
    an upward force demanded, it accelerates the vehicle without bound in simulation), so the
    thrust is the demand's projection on the thrust axis, scaled to be continuous at theta_max:
    ``||F|| max(cos(error), 0) / cos^2(theta_max)``.
    """
    c = math.cos(tilt_error_rad)
    if abs(tilt_error_rad) < theta_max_rad:
        return force_norm_n / c
    return force_norm_n * max(c, 0.0) / math.cos(theta_max_rad) ** 2


def thrust_split(
    thrust_n: float, moment_y_nm: float, arm_m: float, pitch_error_rad: float, theta_max_rad: float
) -> tuple[float, float, bool]:
    """Eq. 3.57-3.58: ``(T_upper, T_lower, moment_priority)`` realizing thrust and pitch moment.

    ``pitch_error_rad`` is theta_cmd - theta. Decision #5: when the thrust cannot carry the moment
    (``T < |M_y| / l``, rows 1-2) or the pitch error exceeds theta_max (rows 4-5) only the moment
    is produced, by the one pair that gives its sign (rows 4-5 as printed give T_lower = |M_y| / l
    also for a negative M_y, i.e. the wrong sign); otherwise (row 3) the even split.
    """
    m_over_l = moment_y_nm / arm_m
    if thrust_n < abs(m_over_l) or abs(pitch_error_rad) > theta_max_rad:
        return max(-m_over_l, 0.0), max(m_over_l, 0.0), True
    return 0.5 * thrust_n - 0.5 * m_over_l, 0.5 * thrust_n + 0.5 * m_over_l, False
