"""The controller tick of :func:`flight.control.controller.step`, compiled (numba, cached).

The same equations in the same order as the readable reference (each block names the function of
the reference it follows, which cites the thesis); parameters, state and measurement are flat
float64 vectors whose layout is the ``P_*``, ``S_*``, ``M_*`` and ``O_*`` offsets below (packed by
:mod:`flight.control.fast`). ``tests/control/test_fast_controller.py`` holds the two to the same
outputs tick by tick on every profile.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

QUAD = 2
BIPLANE = 1
GRAVITY = 9.80665
PITCH_ERROR_MAX_RAD = 0.35
ADAPT_RESUME_SPEED_M_S = 3.0
BIPLANE_THRUST_FLOOR = 0.1
QUAD_ATTITUDE_UP_FLOOR = 0.1
QUAD_BACK_TILT_MAX_RAD = 0.35
BIPLANE_PSI_MAX_RAD = 0.35
REGRESSOR_SPEED_SQ = 100.0
MAX_COEFS = 8

# ---- parameter vector P ----------------------------------------------------------------------
P_MASS = 0
P_RHO = 1
P_AREA = 2
P_CHORD = 3
P_TMAX = 4
P_LM = 5
P_ADAPT = 6
P_ROBUST = 7  # 8 entries: projection, bound, tolerance, dead_zone, e0, delta, e_mod, sigma
P_DYN_ROBUST = 15  # 8 entries, the rate loop's
P_MS = 23  # dwell, to_biplane_below, to_quad_above, min_speed, reset_rotational
P_LIM = 28  # pos_max, integral_band_m, integral_band_rad, h_acc, tilt_lo, tilt_hi, tilt_max,
#             brake, brake_max
P_MODEL = 37  # cl_alpha, cl_stall, cd0, cd90, cm0, cm_alpha
P_LONG = 43  # eps_x, eps_z, theta_max, split_theta_max
P_LAT = 47  # k_p_a, k_d_a, eps_y, dyn_biplane_regressor (0 off, 1 bias, 2 full)
P_RL_BIPLANE = 51  # k_p_phi, k_d_phi, k_p_psi, k_d_psi, a_dyn_ref (2x2)
P_RL_QUAD = 59
P_KX = 67  # (3, 9)
P_AREF = P_KX + 27  # (9, 9)
P_C = P_AREF + 81  # (3, 9)
P_B = P_C + 27  # (9, 3)
P_PY = P_B + 27  # (9, 9)
P_GAMMA = P_PY + 81  # (10, 10)
P_GAMMA_DIAG = P_GAMMA + 100  # 1: gamma was given as its diagonal
P_LAT_AREF = P_GAMMA_DIAG + 1  # (2, 2)
P_LAT_B = P_LAT_AREF + 4  # (2, 1)
P_LAT_P = P_LAT_B + 2  # (2, 2)
P_LAT_GAMMA = P_LAT_P + 4  # (4,) diagonal
P_LAT_THETA = P_LAT_GAMMA + 4  # (4,)
P_DYN_B = P_LAT_THETA + 4  # (2, 2)
P_DYN_BINV = P_DYN_B + 4  # (2, 2)
P_DYN_P = P_DYN_BINV + 4  # (2, 2)
P_DYN_GAMMA = P_DYN_P + 4  # (5,) diagonal
P_KPKIN = P_DYN_GAMMA + 5  # (2, 2)
P_MIXINV = P_KPKIN + 4  # (4, 4)
P_BKIN = P_MIXINV + 16  # 2 x (2, 2): modes 1, 2
P_MAPS = P_BKIN + 8  # 4 x (lo, hi, n, coefficients[MAX_COEFS])
MAP_STRIDE = 3 + MAX_COEFS
P_LONG_ROBUST = P_MAPS + 4 * MAP_STRIDE  # 8 entries, the longitudinal MRAC's
P_LAT_GAMMA_FULL = P_LONG_ROBUST + 8  # (4, 4) = diag(P_LAT_GAMMA)
P_DYN_GAMMA_FULL = P_LAT_GAMMA_FULL + 16  # (5, 5) = diag(P_DYN_GAMMA)
P_SIZE = P_DYN_GAMMA_FULL + 25

# ---- state vector S --------------------------------------------------------------------------
S_T = 0
S_EYI = 1  # (3,)
S_XREF = 4  # (9,)
S_KT = 13  # (10, 3)
S_THCMD = 43
S_LAT_EREF = 44  # (2,)
S_LAT_K = 46  # (4, 1)
S_RATE_REF = 50  # (2,)
S_KDYN = 52  # (5, 2)
S_MODE = 62
S_TIME_IN_MODE = 63
S_SWITCHES = 64
S_PHI_CMD = 65
S_PHI_RATE = 66
S_SIZE = 67

# ---- measurement vector M --------------------------------------------------------------------
M_T = 0
M_POS = 1
M_VEL = 4
M_Q = 7
M_OMEGA = 11
M_SP_POS = 14
M_SP_VEL = 17
M_SP_ACC = 20
M_YAW = 23
M_ATT_FLAG = 24
M_ATT = 25
M_SIZE = 28

# ---- output vector O -------------------------------------------------------------------------
O_U = 0  # (4,) clipped U1..U4
O_FLAGS = 4  # bits: 0-3 map U1..U4 clamped, 4-7 u1..u4 clipped, 8 rotor_thrust, 9 thrust_split
O_ERROR = 5  # 0, or 1 + index of a map whose input is not finite
O_ERROR_VALUE = 6
O_DIAG = 7
N_DIAG = 25
O_SIZE = O_DIAG + N_DIAG


# Arrays are built with np.empty and element stores: np.array([...]) of a list literal builds a
# list first (heap), which cost more than the arithmetic of the whole tick.
@njit(cache=True)
def _vec2(a, b):  # type: ignore[no-untyped-def]
    out = np.empty(2)
    out[0] = a
    out[1] = b
    return out


@njit(cache=True)
def _vec3(a, b, c):  # type: ignore[no-untyped-def]
    out = np.empty(3)
    out[0] = a
    out[1] = b
    out[2] = c
    return out


@njit(cache=True)
def _mat3(a, b, c, d, e, f, g, h, i):  # type: ignore[no-untyped-def]
    out = np.empty((3, 3))
    out[0, 0] = a
    out[0, 1] = b
    out[0, 2] = c
    out[1, 0] = d
    out[1, 1] = e
    out[1, 2] = f
    out[2, 0] = g
    out[2, 1] = h
    out[2, 2] = i
    return out


@njit(cache=True)
def _tmatmul(a, b):  # type: ignore[no-untyped-def]
    """a.T @ b."""
    k, n = a.shape
    m = b.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for t in range(k):
                s += a[t, i] * b[t, j]
            out[i, j] = s
    return out


@njit(cache=True)
def _clip(v: float, lo: float, hi: float) -> float:
    return max(lo, min(hi, v))


@njit(cache=True)
def _matvec(a, x):  # type: ignore[no-untyped-def]
    n, m = a.shape
    out = np.zeros(n)
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += a[i, j] * x[j]
        out[i] = s
    return out


@njit(cache=True)
def _tmatvec(a, x):  # type: ignore[no-untyped-def]
    """a.T @ x."""
    n, m = a.shape
    out = np.zeros(m)
    for j in range(m):
        s = 0.0
        for i in range(n):
            s += a[i, j] * x[i]
        out[j] = s
    return out


@njit(cache=True)
def _matmul(a, b):  # type: ignore[no-untyped-def]
    n, k = a.shape
    m = b.shape[1]
    out = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for t in range(k):
                s += a[i, t] * b[t, j]
            out[i, j] = s
    return out


@njit(cache=True)
def _dot(a, b):  # type: ignore[no-untyped-def]
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True)
def _norm(a):  # type: ignore[no-untyped-def]
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * a[i]
    return math.sqrt(s)


@njit(cache=True)
def _norm2(a):  # type: ignore[no-untyped-def]
    """Frobenius norm of a 2-D array."""
    s = 0.0
    for i in range(a.shape[0]):
        for j in range(a.shape[1]):
            s += a[i, j] * a[i, j]
    return math.sqrt(s)


@njit(cache=True)
def _wrap_pi(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(cache=True)
def _euler_zyx(roll, pitch, yaw):  # type: ignore[no-untyped-def]
    """flight.model.frames.euler_zyx_to_rotation (eq. 3.62)."""
    cph, sph = math.cos(roll), math.sin(roll)
    cth, sth = math.cos(pitch), math.sin(pitch)
    cps, sps = math.cos(yaw), math.sin(yaw)
    rz = _mat3(cps, -sps, 0.0, sps, cps, 0.0, 0.0, 0.0, 1.0)
    ry = _mat3(cth, 0.0, sth, 0.0, 1.0, 0.0, -sth, 0.0, cth)
    rx = _mat3(1.0, 0.0, 0.0, 0.0, cph, -sph, 0.0, sph, cph)
    return _matmul(_matmul(rz, ry), rx)


@njit(cache=True)
def _commanded_rotation(mode, theta_cmd, psi_cmd, phi_cmd, heading):  # type: ignore[no-untyped-def]
    """flight.control.attitude.commanded_rotation."""
    if mode == QUAD:
        r_p = _euler_zyx(psi_cmd, theta_cmd - math.pi / 2, heading - phi_cmd)
        c_p_from_j = _mat3(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0)
        return _matmul(r_p, c_p_from_j)
    return _euler_zyx(phi_cmd, theta_cmd, heading + psi_cmd)


@njit(cache=True)
def _rotation_error(r_cmd, r):  # type: ignore[no-untyped-def]
    """flight.control.attitude.rotation_error."""
    re = _tmatmul(r_cmd, r)
    cos_a = max(-1.0, min(1.0, 0.5 * (re[0, 0] + re[1, 1] + re[2, 2] - 1.0)))
    v = _vec3(0.5 * (re[2, 1] - re[1, 2]), 0.5 * (re[0, 2] - re[2, 0]), 0.5 * (re[1, 0] - re[0, 1]))
    sin_a = _norm(v)
    angle = math.atan2(sin_a, cos_a)
    if sin_a < 1e-9:
        if cos_a > 0:
            return v
        axis = np.empty(3)
        for i in range(3):
            axis[i] = math.sqrt(max(re[i, i] + 1.0, 0.0) / 2.0)
        return math.pi * axis
    return v * (angle / sin_a)


@njit(cache=True)
def _thrust_angles(mode, f_fwd, f_right, f_up):  # type: ignore[no-untyped-def]
    """flight.control.attitude.thrust_angles."""
    if mode == QUAD:
        return math.atan2(f_up, f_fwd), math.atan2(f_right, math.hypot(f_fwd, f_up))
    psi = math.atan2(f_right, max(f_fwd, 1e-9))
    psi = max(-BIPLANE_PSI_MAX_RAD, min(BIPLANE_PSI_MAX_RAD, psi))
    return math.atan2(f_up, math.hypot(f_fwd, f_right)), psi


@njit(cache=True)
def _lift_drag(p, alpha):  # type: ignore[no-untyped-def]
    """flight.control.longitudinal.lift_drag_coefficients."""
    cl_alpha, stall = p[P_MODEL], p[P_MODEL + 1]
    s = math.sin(alpha)
    cd = p[P_MODEL + 2] + p[P_MODEL + 3] * s * s
    a = math.atan2(math.sin(alpha), math.cos(alpha))
    sign = 1.0 if a >= 0 else -1.0
    a = abs(a)
    a = math.pi - a if a > 0.5 * math.pi else a
    if a <= stall:
        cl = cl_alpha * a
    else:
        taper = max(0.0, 1.0 - (a - stall) / 0.2)
        cl = max(0.5 * math.sin(2.0 * a), cl_alpha * stall * taper)
    if abs(math.atan2(math.sin(alpha), math.cos(alpha))) > 0.5 * math.pi:
        sign = -sign
    return sign * cl, cd


@njit(cache=True)
def _adaptive_rate(k, gamma, diag, phi, e, pm, b, p, ro):  # type: ignore[no-untyped-def]
    """flight.control.adaptive.adaptive_rate; ``ro`` the offset of the robust options in p.
    ``gamma`` is the full matrix; ``diag`` says it was given as its diagonal."""
    n_k, m = k.shape
    epb = _tmatvec(b, _tmatvec(pm, e))  # e @ P @ B
    rate = np.empty((n_k, m))
    if diag:
        for i in range(n_k):
            gp = gamma[i, i] * phi[i]
            for j in range(m):
                rate[i, j] = -gp * epb[j]
    else:
        for i in range(n_k):
            for j in range(m):
                s = 0.0
                for t in range(n_k):
                    s += gamma[i, t] * (phi[t] * epb[j])
                rate[i, j] = -s
    if p[ro + 6] != 0.0:  # e-modification
        g_k = _matmul(gamma, k)
        scale = p[ro + 7] * _norm(epb)
        for i in range(n_k):
            for j in range(m):
                rate[i, j] = rate[i, j] - scale * g_k[i, j]
    if p[ro + 3] != 0.0:  # dead zone
        e0, delta = p[ro + 4], p[ro + 5]
        f = _clip((_norm(e) - delta * e0) / ((1.0 - delta) * e0), 0.0, 1.0)
        for i in range(n_k):
            for j in range(m):
                rate[i, j] = rate[i, j] * f
    if p[ro] != 0.0:  # projection (flight.control.adaptive.project)
        bound, tol = p[ro + 1], p[ro + 2]
        denom = tol * bound**2
        for j in range(m):
            kj = k[:, j].copy()
            f = ((1.0 + tol) * _dot(kj, kj) - bound**2) / denom
            grad = 2.0 * (1.0 + tol) * kj / denom
            y = rate[:, j].copy()
            gy = _dot(grad, y)
            if f > 0 and gy > 0:
                g_grad = _matvec(gamma, grad)
                c = gy * f / _dot(grad, g_grad)
                for i in range(n_k):
                    rate[i, j] = y[i] - g_grad[i] * c
    return rate


@njit(cache=True)
def _integrate_gain(k, rate, dt, p, ro):  # type: ignore[no-untyped-def]
    """flight.control.adaptive.integrate_gain."""
    new = k + dt * rate
    if p[ro] != 0.0:
        bound = p[ro + 1]
        for j in range(new.shape[1]):
            norm = _norm(new[:, j])
            if norm > bound:
                for i in range(new.shape[0]):
                    new[i, j] *= bound / norm
    return new


@njit(cache=True)
def step(p, s, meas, dt, s_new, out):  # type: ignore[no-untyped-def]
    """One tick of flight.control.controller.step: state ``s`` -> ``s_new``, outputs in ``out``.

    Returns False (``out[O_ERROR]`` set, ``s_new`` unspecified) when a map's input is not finite.
    """
    adapt = p[P_ADAPT] != 0.0
    attitude_only = meas[M_ATT_FLAG] != 0.0
    # _frame
    q0, q1, q2, q3 = meas[M_Q], meas[M_Q + 1], meas[M_Q + 2], meas[M_Q + 3]
    qn = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    w, x, y, z = q0 / qn, q1 / qn, q2 / qn, q3 / qn
    rot = np.empty((3, 3))
    rot[0, 0] = 1 - 2 * (y * y + z * z)
    rot[0, 1] = 2 * (x * y - w * z)
    rot[0, 2] = 2 * (x * z + w * y)
    rot[1, 0] = 2 * (x * y + w * z)
    rot[1, 1] = 1 - 2 * (x * x + z * z)
    rot[1, 2] = 2 * (y * z - w * x)
    rot[2, 0] = 2 * (x * z - w * y)
    rot[2, 1] = 2 * (y * z + w * x)
    rot[2, 2] = 1 - 2 * (x * x + y * y)
    yaw = meas[M_YAW]
    ch, sh = math.cos(yaw), math.sin(yaw)
    h = _mat3(ch, -sh, 0.0, sh, ch, 0.0, 0.0, 0.0, 1.0)
    forward = rot[0, 0] * h[0, 0] + rot[1, 0] * h[1, 0]
    theta = math.atan2(-rot[2, 0], forward)
    pos_err = _tmatvec(h, meas[M_POS : M_POS + 3] - meas[M_SP_POS : M_SP_POS + 3])
    vel_err = _tmatvec(h, meas[M_VEL : M_VEL + 3] - meas[M_SP_VEL : M_SP_VEL + 3])
    acc_cmd = _tmatvec(h, meas[M_SP_ACC : M_SP_ACC + 3])
    vel_h = _tmatvec(h, meas[M_VEL : M_VEL + 3])
    om0, om1, om2 = meas[M_OMEGA], meas[M_OMEGA + 1], meas[M_OMEGA + 2]

    # 1. mode switch (flight.control.mode_switch.next_mode)
    speed = _norm(meas[M_SP_VEL : M_SP_VEL + 3])
    old_mode = int(s[S_MODE])
    old_switches = s[S_SWITCHES]
    mode, time_in_mode, switches = old_mode, s[S_TIME_IN_MODE] + dt, old_switches
    if time_in_mode >= p[P_MS]:
        fast = speed >= p[P_MS + 3]
        if old_mode == QUAD and theta < p[P_MS + 1] and fast:
            mode, time_in_mode, switches = BIPLANE, 0.0, old_switches + 1
        elif old_mode == BIPLANE and theta > p[P_MS + 2]:
            mode, time_in_mode, switches = QUAD, 0.0, old_switches + 1
    switched = switches != old_switches
    slow = _norm(meas[M_VEL : M_VEL + 3]) < ADAPT_RESUME_SPEED_M_S
    quad_adapt = mode == QUAD and (switches == 0 or slow)
    adapt_rates = adapt and (quad_adapt or p[P_LAT + 3] != 0.0)
    adapt = adapt and quad_adapt

    # 2. longitudinal MRAC (output_mrac_step)
    e_theta = _wrap_pi(theta - s[S_THCMD])
    e_theta = max(-PITCH_ERROR_MAX_RAD, min(PITCH_ERROR_MAX_RAD, e_theta))
    lim = p[P_LIM]
    pe = np.empty(3)
    for i in range(3):
        pe[i] = max(-lim, min(lim, pos_err[i]))
    x_p = np.zeros(6)
    x_p[0] = e_theta
    x_p[1] = om1
    if not attitude_only:
        x_p[2] = pe[0]
        x_p[3] = pe[2]
        x_p[4] = vel_err[0]
        x_p[5] = vel_err[2]
    band = p[P_LIM + 1]
    integ0 = abs(e_theta) <= p[P_LIM + 2]
    integ1 = abs(pos_err[0]) <= band
    integ2 = abs(pos_err[2]) <= band
    # air_data, regressor
    v_fwd, v_down = vel_h[0], vel_h[2]
    speed_sq = v_fwd * v_fwd + v_down * v_down
    gam = math.atan2(-v_down, v_fwd) if speed_sq > 1e-6 else 0.0
    alpha = (theta - gam + math.pi) % (2 * math.pi) - math.pi
    v2 = speed_sq / REGRESSOR_SPEED_SQ
    sg, cg = math.sin(gam), math.cos(gam)
    phi_long = np.empty(7)
    phi_long[0] = 1.0
    phi_long[1] = v2 * sg
    phi_long[2] = v2 * alpha * sg
    phi_long[3] = v2 * cg
    phi_long[4] = v2 * alpha * cg
    phi_long[5] = v2
    phi_long[6] = v2 * alpha
    kx = p[P_KX : P_KX + 27].reshape((3, 9))
    xx = np.empty(9)
    xx[:3] = s[S_EYI : S_EYI + 3]
    xx[3:] = x_p
    kx_x = _matvec(kx, xx)
    x_ref = s[S_XREF : S_XREF + 9]
    e_long = xx - x_ref
    k_tilde = s[S_KT : S_KT + 30].reshape((10, 3)).copy()
    if adapt:
        pi_vec = np.empty(10)
        pi_vec[:3] = -kx_x
        pi_vec[3:] = -phi_long
        u = -kx_x + _tmatvec(k_tilde, pi_vec)
        rate = _adaptive_rate(
            k_tilde,
            p[P_GAMMA : P_GAMMA + 100].reshape((10, 10)),
            p[P_GAMMA_DIAG] != 0.0,
            pi_vec,
            e_long,
            p[P_PY : P_PY + 81].reshape((9, 9)),
            p[P_B : P_B + 27].reshape((9, 3)),
            p,
            P_LONG_ROBUST,
        )
        k_tilde = _integrate_gain(k_tilde, rate, dt, p, P_LONG_ROBUST)
    else:
        u = -kx_x
    c_mat = p[P_C : P_C + 27].reshape((3, 9))
    e_yi_new = np.empty(3)
    integ = (integ0, integ1, integ2)
    for i in range(3):
        ey = 0.0
        for j in range(6):
            ey += c_mat[i, 3 + j] * x_p[j]
        ey = ey - 0.0
        if not integ[i]:
            ey = 0.0
        e_yi_new[i] = s[S_EYI + i] + dt * ey
    x_ref_new = x_ref + dt * _matvec(p[P_AREF : P_AREF + 81].reshape((9, 9)), x_ref)
    if mode != QUAD:
        x_ref_new[:3] = e_yi_new
        x_ref_new[3:] = x_p
    elif switched:
        k_tilde[:, :] = 0.0
    mass = p[P_MASS]
    f_h_max = mass * p[P_LIM + 3]
    # aero_compensation
    q_s = 0.5 * p[P_RHO] * speed_sq * p[P_AREA]
    cl, cd = _lift_drag(p, alpha)
    lift, drag = q_s * cl, q_s * cd
    fx_c = lift * sg + drag * cg
    mfz_c = lift * cg - drag * sg
    my_c = q_s * p[P_CHORD] * (p[P_MODEL + 4] + p[P_MODEL + 5] * alpha)
    weight = mass * GRAVITY
    moment_y = u[0] + my_c
    if attitude_only:
        f_x, f_up = 0.0, weight
    else:
        f_x = u[1] + mass * acc_cmd[0] + fx_c
        f_x = max(-f_h_max, min(f_h_max, f_x))
        f_up = -(u[2] + mass * (acc_cmd[2] - GRAVITY) + mfz_c)

    # 3. lateral y MRAC (eq. 3.59-3.70)
    e_y = _vec2(pe[1], vel_err[1])
    r_hb = _tmatmul(h, rot)
    v_body = _tmatvec(rot, meas[M_VEL : M_VEL + 3])
    vb = _norm(v_body)
    phi_y = np.ones(4)
    for i in range(3):
        phi_y[i] = vb * r_hb[1, i] * v_body[i]
    lat_k = s[S_LAT_K : S_LAT_K + 4].reshape((4, 1)).copy()
    lat_e_ref = s[S_LAT_EREF : S_LAT_EREF + 2].copy()
    if attitude_only:
        f_y = 0.0
    else:
        k_p_a, k_d_a = p[P_LAT], p[P_LAT + 1]
        f_y = mass * (-k_p_a * e_y[0] - k_d_a * e_y[1] + acc_cmd[1]) - _dot(
            p[P_LAT_THETA : P_LAT_THETA + 4], phi_y
        )
        f_y = f_y + (_dot(lat_k[:, 0], phi_y) if adapt else 0.0)
        f_y = max(-f_h_max, min(f_h_max, f_y))
        if adapt:
            rate_k = _adaptive_rate(
                lat_k,
                p[P_LAT_GAMMA_FULL : P_LAT_GAMMA_FULL + 16].reshape((4, 4)),
                True,
                phi_y,
                e_y - lat_e_ref,
                p[P_LAT_P : P_LAT_P + 4].reshape((2, 2)),
                p[P_LAT_B : P_LAT_B + 2].reshape((2, 1)),
                p,
                P_ROBUST,
            )
            lat_k = _integrate_gain(lat_k, rate_k, dt, p, P_ROBUST)
        lat_e_ref = lat_e_ref + dt * _matvec(
            p[P_LAT_AREF : P_LAT_AREF + 4].reshape((2, 2)), lat_e_ref
        )

    # tilt limit (controller._limit_tilt)
    if not attitude_only:
        lo, hi = p[P_LIM + 4], p[P_LIM + 5]
        frac = min(1.0, max(0.0, (math.sqrt(speed_sq) - lo) / (hi - lo)))
        tilt_max = p[P_LIM + 6] + frac * (0.5 * math.pi - p[P_LIM + 6])
        if not tilt_max >= 0.5 * math.pi - 1e-6:
            f_hz = math.hypot(f_x, f_y)
            allowed = max(f_up, 0.0) * math.tan(tilt_max)
            if not f_hz <= allowed:
                kk = allowed / f_hz
                f_x, f_y = f_x * kk, f_y * kk

    # 4. attitude command and thrust
    if attitude_only:
        phi_cmd, theta_cmd, psi_cmd = meas[M_ATT], meas[M_ATT + 1], meas[M_ATT + 2]
        f_fwd, f_right, f_upc = 0.0, 0.0, weight
    else:
        # longitudinal.condition_forces (eq. 3.46, 3.72)
        downward = weight - f_up >= p[P_LONG + 1]
        f_upc = max(f_up, 0.0)
        f_fwd = f_x if (abs(f_x) > p[P_LONG] or downward) else 0.0
        f_right = f_y if (abs(f_y) > p[P_LAT + 2] or downward) else 0.0
        if mode != QUAD:
            f_fwd = max(f_fwd, 0.0)
        if mode == QUAD:
            f_dir_up = max(f_upc, QUAD_ATTITUDE_UP_FLOOR * weight)
            theta_cmd, psi_cmd = _thrust_angles(mode, f_fwd, f_right, f_dir_up)
            theta_cmd = min(theta_cmd, 0.5 * math.pi + QUAD_BACK_TILT_MAX_RAD)
        else:
            theta_cmd, psi_cmd = _thrust_angles(mode, f_fwd, f_right, f_upc)
        phi_cmd = 0.0
        if mode != QUAD:
            v_cmd = _tmatvec(h, meas[M_SP_VEL : M_SP_VEL + 3])
            gamma_cmd = math.atan2(-v_cmd[2], v_cmd[0]) if v_cmd[0] > 1.0 else 0.0
            # controller._wing_borne_pitch
            q_sw = 0.5 * p[P_RHO] * max(speed_sq, 1.0) * p[P_AREA]
            a_req = (f_up + mfz_c) / (q_sw * max(p[P_MODEL], 1e-6))
            a_req = max(-0.05, min(0.9 * p[P_MODEL + 1], a_req))
            theta_cmd = gamma_cmd + a_req
            # controller._brake_pitch
            deficit = max(0.0, BIPLANE_THRUST_FLOOR * weight - f_x)
            theta_cmd += min(p[P_LIM + 8], p[P_LIM + 7] * deficit / weight)
    has_biplane_thrust = mode != QUAD and not attitude_only
    biplane_thrust = max(f_x, BIPLANE_THRUST_FLOOR * weight) if has_biplane_thrust else 0.0
    phi_rate_cmd = (phi_cmd - s[S_PHI_CMD]) / dt
    phi_acc_cmd = (phi_rate_cmd - s[S_PHI_RATE]) / dt
    r_cmd = _commanded_rotation(mode, theta_cmd, psi_cmd, phi_cmd, yaw)
    e_att = _rotation_error(r_cmd, rot)
    force_ned = _matvec(h, _vec3(f_fwd, f_right, -f_upc))
    force_norm = _norm(force_ned)
    if force_norm > 1e-9:
        cos_tilt = (
            rot[0, 0] * force_ned[0] + rot[1, 0] * force_ned[1] + rot[2, 0] * force_ned[2]
        ) / force_norm
        tilt_err = math.acos(max(-1.0, min(1.0, cos_tilt)))
    else:
        tilt_err = 0.0
    # longitudinal.thrust_magnitude (eq. 3.56)
    th_max = p[P_LONG + 2]
    c_t = math.cos(tilt_err)
    if abs(tilt_err) < th_max:
        thrust = force_norm / c_t
    else:
        thrust = force_norm * max(c_t, 0.0) / math.cos(th_max) ** 2
    if has_biplane_thrust:
        thrust = biplane_thrust

    # 5. rate loop (eq. 3.76-3.88)
    rl = P_RL_QUAD if mode == QUAD else P_RL_BIPLANE
    a_dyn_ref = p[rl + 4 : rl + 8].reshape((2, 2))
    bk_inv = p[P_BKIN + 4 * (mode - 1) : P_BKIN + 4 * mode].reshape((2, 2))
    k_p_kin = p[P_KPKIN : P_KPKIN + 4].reshape((2, 2))
    ang_err = _vec2(e_att[0], e_att[2])
    ang_rate_cmd = _vec2(phi_rate_cmd, 0.0)
    rates = _vec2(om0, om2)
    rate_cmd = _matvec(bk_inv, ang_rate_cmd - _matvec(k_p_kin, ang_err))
    rate_cmd_dot = _matvec(bk_inv, _vec2(phi_acc_cmd, 0.0) - _matvec(k_p_kin, rates - ang_rate_cmd))
    rho = _matvec(
        p[P_DYN_BINV : P_DYN_BINV + 4].reshape((2, 2)),
        _matvec(-a_dyn_ref, rate_cmd) + rate_cmd_dot,
    )
    omega_dyn = np.empty(5)
    omega_dyn[0] = rates[0]
    omega_dyn[1] = rates[1]
    omega_dyn[2] = rho[0]
    omega_dyn[3] = rho[1]
    omega_dyn[4] = 1.0
    if mode != QUAD and p[P_LAT + 3] == 1.0:
        omega_dyn[:4] = 0.0
    k_dyn = s[S_KDYN : S_KDYN + 10].reshape((5, 2)).copy()
    rate_ref = s[S_RATE_REF : S_RATE_REF + 2].copy()
    m_pd0 = -(p[rl] * ang_err[0] + p[rl + 1] * (rates[0] - rate_cmd[0]))
    m_pd1 = -(p[rl + 2] * ang_err[1] + p[rl + 3] * (rates[1] - rate_cmd[1]))
    if adapt_rates:
        m_ad = _tmatvec(k_dyn, omega_dyn)
    else:
        m_ad = np.zeros(2)
    mom_x = m_pd0 + m_ad[0]
    mom_z = m_pd1 + m_ad[1]
    dyn_b = p[P_DYN_B : P_DYN_B + 4].reshape((2, 2))
    if adapt_rates:
        rate_kd = _adaptive_rate(
            k_dyn,
            p[P_DYN_GAMMA_FULL : P_DYN_GAMMA_FULL + 25].reshape((5, 5)),
            True,
            omega_dyn,
            rates - rate_ref,
            p[P_DYN_P : P_DYN_P + 4].reshape((2, 2)),
            dyn_b,
            p,
            P_DYN_ROBUST,
        )
        k_dyn = _integrate_gain(k_dyn, rate_kd, dt, p, P_DYN_ROBUST)
    rate_ref = rate_ref + dt * (_matvec(a_dyn_ref, rate_ref) + _matvec(dyn_b, rho))
    if switched and p[P_MS + 4] != 0.0:
        k_dyn[:, :] = 0.0
        rate_ref = rates.copy()

    # 6. split (eq. 3.57-3.58), mixers (eq. 3.89, 4.1-4.2), maps (eq. 4.3-4.6)
    arm = p[P_LM]
    m_over_l = moment_y / arm
    if thrust < abs(m_over_l) or abs(-e_theta) > p[P_LONG + 3]:
        t_upper, t_lower, priority = max(-m_over_l, 0.0), max(m_over_l, 0.0), True
    else:
        t_upper = 0.5 * thrust - 0.5 * m_over_l
        t_lower = 0.5 * thrust + 0.5 * m_over_l
        priority = False
    wrench_j = np.empty(4)
    wrench_j[0] = t_upper
    wrench_j[1] = t_lower
    wrench_j[2] = mom_x
    wrench_j[3] = mom_z
    rotors = _matvec(p[P_MIXINV : P_MIXINV + 16].reshape((4, 4)), wrench_j)
    wrench_p = (t_upper + t_lower, mom_z, -arm * t_upper + arm * t_lower, -mom_x)
    flags = 0
    u_lo = (0.0, -0.5, -0.5, -0.5)
    u_hi = (1.0, 0.5, 0.5, 0.5)
    for i in range(4):
        o = P_MAPS + i * MAP_STRIDE
        xin = wrench_p[i]
        if not math.isfinite(xin):
            out[O_ERROR] = i + 1
            out[O_ERROR_VALUE] = xin
            return False
        lo_m, hi_m = p[o], p[o + 1]
        if not (lo_m <= xin <= hi_m):
            xin = lo_m if xin < lo_m else hi_m
            flags |= 1 << i
        acc = 0.0
        for c in range(int(p[o + 2]) - 1, -1, -1):
            acc = acc * xin + p[o + 3 + c]
        clipped = min(u_hi[i], max(u_lo[i], acc))
        if clipped != acc:
            flags |= 1 << (4 + i)
        out[O_U + i] = clipped
    if rotors.min() < 0.0 or rotors.max() > p[P_TMAX]:
        flags |= 1 << 8
    if priority:
        flags |= 1 << 9
    out[O_FLAGS] = flags
    out[O_ERROR] = 0.0

    # new state
    s_new[S_T] = meas[M_T]
    s_new[S_EYI : S_EYI + 3] = e_yi_new
    s_new[S_XREF : S_XREF + 9] = x_ref_new
    s_new[S_KT : S_KT + 30] = k_tilde.ravel()
    s_new[S_THCMD] = theta_cmd
    s_new[S_LAT_EREF : S_LAT_EREF + 2] = lat_e_ref
    s_new[S_LAT_K : S_LAT_K + 4] = lat_k.ravel()
    s_new[S_RATE_REF : S_RATE_REF + 2] = rate_ref
    s_new[S_KDYN : S_KDYN + 10] = k_dyn.ravel()
    s_new[S_MODE] = mode
    s_new[S_TIME_IN_MODE] = time_in_mode
    s_new[S_SWITCHES] = switches
    s_new[S_PHI_CMD] = phi_cmd
    s_new[S_PHI_RATE] = phi_rate_cmd

    # diagnostics, in the order of flight.control.fast.DIAGNOSTICS
    e_r = rates - rate_ref
    g_dyn = p[P_DYN_GAMMA : P_DYN_GAMMA + 5]
    kk_sum = 0.0
    for i in range(5):
        if g_dyn[i] > 0:
            for j in range(2):
                kk_sum += k_dyn[i, j] ** 2 / g_dyn[i]
    lyap = _dot(e_r, _matvec(p[P_DYN_P : P_DYN_P + 4].reshape((2, 2)), e_r)) + kk_sum
    d = O_DIAG
    out[d + 0] = mode
    out[d + 1] = switches
    out[d + 2] = theta
    out[d + 3] = theta_cmd
    out[d + 4] = psi_cmd
    out[d + 5] = phi_cmd
    out[d + 6] = e_att[0]
    out[d + 7] = e_att[1]
    out[d + 8] = e_att[2]
    out[d + 9] = f_x
    out[d + 10] = f_y
    out[d + 11] = f_up
    out[d + 12] = thrust
    out[d + 13] = mom_x
    out[d + 14] = moment_y
    out[d + 15] = mom_z
    out[d + 16] = t_upper
    out[d + 17] = t_lower
    out[d + 18] = _norm(e_long)
    out[d + 19] = _norm2(k_tilde)
    out[d + 20] = _norm2(lat_k)
    out[d + 21] = _norm2(k_dyn)
    out[d + 22] = m_ad[0]
    out[d + 23] = m_ad[1]
    out[d + 24] = lyap
    return True
