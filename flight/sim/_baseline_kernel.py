"""Compiled core of :mod:`flight.sim.baseline` (numba; same math as its docstring)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# gains vector layout
G_POS_P = 0
G_VEL_P = 1
G_POS_I = 2
G_VMAX = 3
G_TILT = 4
G_ATT_P = 5
G_ATT_D = 6
G_YAW_P = 7
G_YAW_D = 8
G_INT_LIM = 9
G_DT = 10
G_MASS = 11
G_GRAV = 12
G_TMAX = 13
G_C0 = 14
G_C1 = 15
G_C2 = 16
G_POS_P_XY = 17
G_VEL_P_XY = 18
NG = 19


@njit(cache=True)
def _cross(a, b):
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


@njit(cache=True)
def baseline_step(
    g, inertia_p, maps, ranges, pos, vel, q, omega, sp_pos, sp_vel, sp_acc, yaw, integ, out
):
    """out: u1..u4 (0:4), saturation flags u1..u4 (4:8), thrust_n (8), e_R (9:12).
    ``integ`` (3) is updated in place."""
    e_p = sp_pos - pos
    kp = np.array([g[G_POS_P_XY], g[G_POS_P_XY], g[G_POS_P]])
    kv = np.array([g[G_VEL_P_XY], g[G_VEL_P_XY], g[G_VEL_P]])
    v_sat = kp * e_p
    n = math.sqrt(v_sat @ v_sat)
    if n > g[G_VMAX]:
        v_sat = v_sat * (g[G_VMAX] / n)
    v_cmd = sp_vel + v_sat
    for i in range(3):
        integ[i] = min(max(integ[i] + g[G_POS_I] * e_p[i] * g[G_DT], -g[G_INT_LIM]), g[G_INT_LIM])
    a_des = sp_acc + kv * (v_cmd - vel) + integ
    f = g[G_MASS] * a_des
    f[2] -= g[G_MASS] * g[G_GRAV]
    up = -f[2]
    if up <= 1e-3:
        f[0] = 0.0
        f[1] = 0.0
        f[2] = -1e-3
    else:
        horiz = math.hypot(f[0], f[1])
        lim = up * math.tan(g[G_TILT])
        if horiz > lim:
            f[0] *= lim / horiz
            f[1] *= lim / horiz
    w, x, y, z = q[0], q[1], q[2], q[3]
    # rotation body (J) -> NED
    r = np.empty((3, 3))
    r[0, 0] = 1 - 2 * (y * y + z * z)
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = 1 - 2 * (x * x + z * z)
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = 1 - 2 * (x * x + y * y)
    thrust = max(f[0] * r[0, 0] + f[1] * r[1, 0] + f[2] * r[2, 0], 0.0)
    # frame P columns: x^P = z^J, y^P = y^J, z^P = -x^J
    r_p = np.empty((3, 3))
    for i in range(3):
        r_p[i, 0] = r[i, 2]
        r_p[i, 1] = r[i, 1]
        r_p[i, 2] = -r[i, 0]
    b3 = -f / math.sqrt(f @ f)
    b1c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    b2 = _cross(b3, b1c)
    b2 = b2 / math.sqrt(b2 @ b2)
    b1 = _cross(b2, b3)
    r_d = np.empty((3, 3))
    for i in range(3):
        r_d[i, 0] = b1[i]
        r_d[i, 1] = b2[i]
        r_d[i, 2] = b3[i]
    e_mat = 0.5 * (r_d.T @ r_p - r_p.T @ r_d)
    e_r = np.array([e_mat[2, 1], e_mat[0, 2], e_mat[1, 0]])
    w_p = np.array([omega[2], omega[1], -omega[0]])
    ka = np.array([g[G_ATT_P], g[G_ATT_P], g[G_YAW_P]])
    kd = np.array([g[G_ATT_D], g[G_ATT_D], g[G_YAW_D]])
    moment = -(inertia_p @ (ka * e_r + kd * w_p)) + _cross(w_p, inertia_p @ w_p)
    t = min(thrust, g[G_TMAX])
    out[4] = 1.0 if thrust > g[G_TMAX] else 0.0
    out[0] = g[G_C0] + g[G_C1] * t + g[G_C2] * t * t if t > 0.0 else 0.0
    for j in range(3):
        mc = min(max(moment[j], ranges[j, 0]), ranges[j, 1])
        c = maps[j]
        u = c[0] + mc * (c[1] + mc * (c[2] + mc * c[3]))
        out[5 + j] = 1.0 if (mc != moment[j] or u < -0.5 or u > 0.5) else 0.0
        out[1 + j] = min(max(u, -0.5), 0.5)
    out[8] = thrust
    out[9] = e_r[0]
    out[10] = e_r[1]
    out[11] = e_r[2]
