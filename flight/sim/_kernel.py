"""Compiled derivative and RK4 kernels of the flight model (numba, ``cache=True``).

Internal module: arrays are laid out by the index constants below, which are the only place the
layout is defined; :mod:`flight.sim.packing` builds them from :class:`VehicleParams` and
:mod:`flight.sim.simulator` turns them back into frozen dataclasses. Nothing outside ``flight.sim``
sees these arrays.

State of one vehicle (``NX`` floats): position NED (3), velocity NED (3), attitude quaternion
body->NED wxyz (4), body rates FRD (3), normalized rotor speeds n_i = sqrt(T_i / T_ref) (4),
battery charge 0..1 (1).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# ---- state layout
X_POS = 0
X_VEL = 3
X_Q = 6
X_W = 10
X_N = 13
X_CHARGE = 17
NX = 18

# ---- scalar parameters (per vehicle)
P_MASS = 0
P_INERTIA = 1  # 9, row-major
P_INERTIA_INV = 10  # 9
P_CT = 19  # torque-to-thrust ratio, m
P_TAU = 20  # rotor time constant, s
P_TREF = 21  # per-rotor full thrust at map voltage, N
P_C0 = 22  # eq. 4.3 coefficients (total thrust)
P_C1 = 23
P_C2 = 24
P_UFULL = 25
P_VMAP = 26
P_DISK = 27  # disk area, m^2
P_POWER_K = 28  # 1 / (FM * eta * sqrt(2 rho A))
P_RHO = 29
P_SLIP = 30
P_CELLS = 31
P_CAP_AH = 32
P_RINT = 33
P_CELL_FULL = 34
P_CELL_EMPTY = 35
P_GROUND_Z = 36
P_K_GROUND = 37
P_C_GROUND = 38
P_MU_GROUND = 39
P_STAND = 40
P_PIVOT = 41  # pivot point in body FRD (3)
P_FRIC_VISC = 44
P_FRIC_COULOMB = 45
P_CHORD = 46
P_GRAVITY = 47
P_AERO = 48  # multiplies all wing forces (uncertainty studies)
P_BODY_CDA = 49  # Cd*A per body axis (3), m^2
P_ROTOR_EFF = 52  # per-rotor thrust efficiency (4): true thrust / thrust the maps predict
P_WIND = 56  # wind velocity NED (3), m/s (the air moves; forces depend on the airspeed)
NP = 59

STAND_FREE = 0
STAND_CLAMPED = 1
STAND_GIMBAL_LONG = 2
STAND_GIMBAL_ROLLYAW = 3
STAND_PENDULUM = 4


@njit(cache=True, fastmath=False)
def quat_to_rot(q: np.ndarray, r: np.ndarray) -> None:
    w, x, y, z = q[0], q[1], q[2], q[3]
    r[0, 0] = 1 - 2 * (y * y + z * z)
    r[0, 1] = 2 * (x * y - w * z)
    r[0, 2] = 2 * (x * z + w * y)
    r[1, 0] = 2 * (x * y + w * z)
    r[1, 1] = 1 - 2 * (x * x + z * z)
    r[1, 2] = 2 * (y * z - w * x)
    r[2, 0] = 2 * (x * z - w * y)
    r[2, 1] = 2 * (y * z + w * x)
    r[2, 2] = 1 - 2 * (x * x + y * y)


@njit(cache=True)
def static_rotor_thrust(p: np.ndarray, u: float, v_bus: float) -> float:
    """Eq. 4.3 inverted for one rotor at command u, scaled by (V / V_map)^2."""
    c0 = p[P_C0]
    if u <= c0:
        return 0.0
    uc = min(u, p[P_UFULL])
    c1 = p[P_C1]
    c2 = p[P_C2]
    disc = max(c1 * c1 + 4.0 * c2 * (uc - c0), 0.0)
    t_total = (c1 - math.sqrt(disc)) / (-2.0 * c2)
    ratio = v_bus / p[P_VMAP]
    return 0.25 * t_total * ratio * ratio


@njit(cache=True)
def open_circuit_v(p: np.ndarray, charge: float) -> float:
    s = min(max(charge, 0.0), 1.0)
    shape = 0.6 * s + 0.4 * (1.0 - (1.0 - s) ** 8)
    return p[P_CELLS] * (p[P_CELL_EMPTY] + (p[P_CELL_FULL] - p[P_CELL_EMPTY]) * shape)


@njit(cache=True)
def bus_state(p: np.ndarray, x: np.ndarray) -> tuple[float, float]:
    """(bus voltage V, electrical power W) from the rotor speeds and the charge."""
    power = 0.0
    for i in range(4):
        n = x[X_N + i]
        t = p[P_TREF] * n * n
        power += t * math.sqrt(t) * p[P_POWER_K]
    v_oc = open_circuit_v(p, x[X_CHARGE])
    disc = max(v_oc * v_oc - 4.0 * p[P_RINT] * power, 0.0)
    return 0.5 * (v_oc + math.sqrt(disc)), power


@njit(cache=True)
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True)
def body_wrench(
    p: np.ndarray,
    x: np.ndarray,
    rot: np.ndarray,
    rotor_pos: np.ndarray,
    spins: np.ndarray,
    strips: np.ndarray,
    strip_rotor: np.ndarray,
    cl_tab: np.ndarray,
    cd_tab: np.ndarray,
    a0: float,
    da: float,
    out: np.ndarray,
    wash: np.ndarray,
) -> None:
    """Force (out[0:3]) and moment about the CG (out[3:6]) in body FRD: rotors, wings, ground.

    ``strips`` rows: x, y, z of the quarter-chord point, area, blown fraction.
    """
    for k in range(6):
        out[k] = 0.0
    # body airspeed: velocity relative to the moving air
    vn0 = x[X_VEL] - p[P_WIND]
    vn1 = x[X_VEL + 1] - p[P_WIND + 1]
    vn2 = x[X_VEL + 2] - p[P_WIND + 2]
    vb0 = rot[0, 0] * vn0 + rot[1, 0] * vn1 + rot[2, 0] * vn2
    vb1 = rot[0, 1] * vn0 + rot[1, 1] * vn1 + rot[2, 1] * vn2
    vb2 = rot[0, 2] * vn0 + rot[1, 2] * vn1 + rot[2, 2] * vn2
    w0, w1, w2 = x[X_W], x[X_W + 1], x[X_W + 2]
    rho = p[P_RHO]
    # rotors: thrust along +x at the hub, reaction torque -spin c_T T about x; wash speed
    for i in range(4):
        n = x[X_N + i]
        t = p[P_TREF] * n * n
        rx, ry, rz = rotor_pos[i, 0], rotor_pos[i, 1], rotor_pos[i, 2]
        out[0] += t
        mx, my, mz = _cross(rx, ry, rz, t, 0.0, 0.0)
        out[3] += mx - spins[i] * p[P_CT] * t
        out[4] += my
        out[5] += mz
        # axial inflow at the hub (body x velocity incl. rotation), momentum theory
        cx, _, _ = _cross(w0, w1, w2, rx, ry, rz)
        v_ax = vb0 + cx
        vh2 = t / (2.0 * rho * p[P_DISK])
        if v_ax > 0.0:
            vi = -0.5 * v_ax + math.sqrt(0.25 * v_ax * v_ax + vh2)
        else:
            vi = math.sqrt(vh2)
        wash[i] = 2.0 * vi * p[P_SLIP]
    # fuselage, pods and wing edges: quadratic drag per body axis (side drag of eq. 3.59-3.61)
    speed = math.sqrt(vb0 * vb0 + vb1 * vb1 + vb2 * vb2)
    hq = 0.5 * rho * speed * p[P_AERO]
    out[0] -= hq * p[P_BODY_CDA] * vb0
    out[1] -= hq * p[P_BODY_CDA + 1] * vb1
    out[2] -= hq * p[P_BODY_CDA + 2] * vb2
    # wing strips
    chord = p[P_CHORD]
    for s in range(strips.shape[0]):
        sx, sy, sz = strips[s, 0], strips[s, 1], strips[s, 2]
        cx, cy, cz = _cross(w0, w1, w2, sx, sy, sz)
        ux = vb0 + cx
        uz = vb2 + cz
        j = strip_rotor[s]
        if j >= 0:
            ux += strips[s, 4] * wash[j]
        vel2 = ux * ux + uz * uz
        if vel2 < 1e-8:
            continue
        vel = math.sqrt(vel2)
        alpha = math.atan2(uz, ux)
        fi = (alpha - a0) / da
        i0 = int(fi)
        if i0 >= cl_tab.shape[0] - 1:
            i0 = cl_tab.shape[0] - 2
        if i0 < 0:
            i0 = 0
        fr = fi - i0
        cl = cl_tab[i0] + fr * (cl_tab[i0 + 1] - cl_tab[i0])
        cd = cd_tab[i0] + fr * (cd_tab[i0 + 1] - cd_tab[i0])
        qs = 0.5 * rho * vel2 * strips[s, 3] * p[P_AERO]
        # lift normal to the local air velocity (in the x-z plane), drag along it
        fx = qs * (cl * uz - cd * ux) / vel
        fz = qs * (-cl * ux - cd * uz) / vel
        out[0] += fx
        out[2] += fz
        # centre of pressure: quarter chord attached, mid chord broadside, 3/4 chord reversed
        x_cp = sx - 0.25 * chord * (1.0 - ux / vel)  # cos(alpha) = ux / vel
        mx, my, mz = _cross(x_cp, sy, sz, fx, 0.0, fz)
        out[3] += mx
        out[4] += my
        out[5] += mz


@njit(cache=True)
def ground_wrench(
    p: np.ndarray, x: np.ndarray, rot: np.ndarray, feet: np.ndarray, out: np.ndarray
) -> None:
    """Adds spring-damper contact with Coulomb friction at the contact points (body frame)."""
    w0, w1, w2 = x[X_W], x[X_W + 1], x[X_W + 2]
    for f in range(feet.shape[0]):
        bx, by, bz = feet[f, 0], feet[f, 1], feet[f, 2]
        pz = x[X_POS + 2] + rot[2, 0] * bx + rot[2, 1] * by + rot[2, 2] * bz
        depth = pz - p[P_GROUND_Z]
        if depth <= 0.0:
            continue
        cx, cy, cz = _cross(w0, w1, w2, bx, by, bz)
        vfn0 = x[X_VEL] + rot[0, 0] * cx + rot[0, 1] * cy + rot[0, 2] * cz
        vfn1 = x[X_VEL + 1] + rot[1, 0] * cx + rot[1, 1] * cy + rot[1, 2] * cz
        vfn2 = x[X_VEL + 2] + rot[2, 0] * cx + rot[2, 1] * cy + rot[2, 2] * cz
        fn = p[P_K_GROUND] * depth + p[P_C_GROUND] * vfn2
        if fn <= 0.0:
            continue
        vt = math.sqrt(vfn0 * vfn0 + vfn1 * vfn1 + 0.0025)
        f0 = -p[P_MU_GROUND] * fn * vfn0 / vt
        f1 = -p[P_MU_GROUND] * fn * vfn1 / vt
        f2 = -fn
        # to body frame
        fb0 = rot[0, 0] * f0 + rot[1, 0] * f1 + rot[2, 0] * f2
        fb1 = rot[0, 1] * f0 + rot[1, 1] * f1 + rot[2, 1] * f2
        fb2 = rot[0, 2] * f0 + rot[1, 2] * f1 + rot[2, 2] * f2
        out[0] += fb0
        out[1] += fb1
        out[2] += fb2
        mx, my, mz = _cross(bx, by, bz, fb0, fb1, fb2)
        out[3] += mx
        out[4] += my
        out[5] += mz


@njit(cache=True)
def derivative(
    p, x, u_cmd, rotor_pos, spins, strips, strip_rotor, cl_tab, cd_tab, a0, da, feet, dx, work
) -> None:
    """dx/dt of one vehicle for motor commands ``u_cmd`` (held over the step).

    ``work`` (>= 19 floats) is scratch space: no allocation in the inner loop."""
    rot = work[0:9].reshape((3, 3))
    wr = work[9:15]
    wash = work[15:19]
    q = x[X_Q : X_Q + 4]
    quat_to_rot(q, rot)
    body_wrench(p, x, rot, rotor_pos, spins, strips, strip_rotor, cl_tab, cd_tab, a0, da, wr, wash)
    stand = int(p[P_STAND])
    if stand == STAND_FREE:
        ground_wrench(p, x, rot, feet, wr)
    v_bus, power = bus_state(p, x)
    # rotors: first-order lag of the normalized speed towards the static value
    for i in range(4):
        t_ss = p[P_ROTOR_EFF + i] * static_rotor_thrust(p, u_cmd[i], v_bus)
        n_ss = math.sqrt(t_ss / p[P_TREF])
        dx[X_N + i] = (n_ss - x[X_N + i]) / p[P_TAU]
    dx[X_CHARGE] = -power / (v_bus * 3600.0 * p[P_CAP_AH])
    w0, w1, w2 = x[X_W], x[X_W + 1], x[X_W + 2]
    # quaternion kinematics q_dot = 0.5 q * (0, w)
    qw, qx, qy, qz = q[0], q[1], q[2], q[3]
    dx[X_Q] = 0.5 * (-qx * w0 - qy * w1 - qz * w2)
    dx[X_Q + 1] = 0.5 * (qw * w0 + qy * w2 - qz * w1)
    dx[X_Q + 2] = 0.5 * (qw * w1 - qx * w2 + qz * w0)
    dx[X_Q + 3] = 0.5 * (qw * w2 + qx * w1 - qy * w0)
    m = p[P_MASS]
    g = p[P_GRAVITY]
    inertia = p[P_INERTIA : P_INERTIA + 9].reshape((3, 3))
    if stand == STAND_FREE:
        for k in range(3):
            dx[X_POS + k] = x[X_VEL + k]
            dx[X_VEL + k] = (rot[k, 0] * wr[0] + rot[k, 1] * wr[1] + rot[k, 2] * wr[2]) / m
        dx[X_VEL + 2] += g
        inv = p[P_INERTIA_INV : P_INERTIA_INV + 9].reshape((3, 3))
        _euler(inertia, inv, w0, w1, w2, wr[3], wr[4], wr[5], dx)
        return
    for k in range(3):
        dx[X_POS + k] = 0.0
        dx[X_VEL + k] = 0.0
    if stand == STAND_CLAMPED:
        for k in range(7):
            dx[X_Q + k] = 0.0
        return
    # joint friction (viscous + smoothed Coulomb) on the free rotations
    wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2 + 1e-4)
    for k in range(3):
        wk = x[X_W + k]
        wr[3 + k] -= p[P_FRIC_VISC] * wk + p[P_FRIC_COULOMB] * wk / wn
    if stand == STAND_PENDULUM:
        _pendulum(p, x, rot, wr, inertia, m, g, dx)
        return
    inv = p[P_INERTIA_INV : P_INERTIA_INV + 9].reshape((3, 3))
    _euler(inertia, inv, w0, w1, w2, wr[3], wr[4], wr[5], dx)
    if stand == STAND_GIMBAL_LONG:  # pitch about body y only
        dx[X_W] = 0.0
        dx[X_W + 1] = wr[4] / inertia[1, 1]
        dx[X_W + 2] = 0.0
    else:  # roll-yaw gimbal: rotations about body x and z, pitch locked
        hx = inertia[0, 0] * w0 + inertia[0, 2] * w2
        hz = inertia[2, 0] * w0 + inertia[2, 2] * w2
        # gyroscopic terms of w x I w restricted to the x and z axes (w_y = 0)
        gx = -(0.0 * hz - w2 * (inertia[1, 0] * w0 + inertia[1, 2] * w2))
        gz = -(w0 * (inertia[1, 0] * w0 + inertia[1, 2] * w2) - 0.0 * hx)
        mx = wr[3] + gx
        mz = wr[5] + gz
        det = inertia[0, 0] * inertia[2, 2] - inertia[0, 2] * inertia[2, 0]
        dx[X_W] = (inertia[2, 2] * mx - inertia[0, 2] * mz) / det
        dx[X_W + 1] = 0.0
        dx[X_W + 2] = (-inertia[2, 0] * mx + inertia[0, 0] * mz) / det


@njit(cache=True)
def _euler(inertia, inv, w0, w1, w2, m0, m1, m2, dx) -> None:
    h0 = inertia[0, 0] * w0 + inertia[0, 1] * w1 + inertia[0, 2] * w2
    h1 = inertia[1, 0] * w0 + inertia[1, 1] * w1 + inertia[1, 2] * w2
    h2 = inertia[2, 0] * w0 + inertia[2, 1] * w1 + inertia[2, 2] * w2
    c0, c1, c2 = _cross(w0, w1, w2, h0, h1, h2)
    r0, r1, r2 = m0 - c0, m1 - c1, m2 - c2
    for k in range(3):
        dx[X_W + k] = inv[k, 0] * r0 + inv[k, 1] * r1 + inv[k, 2] * r2


@njit(cache=True)
def _pendulum(p, x, rot, wr, inertia, m, g, dx) -> None:
    """Rotation about the fixed pivot (body point P_PIVOT): parallel-axis inertia, gravity moment."""
    px, py, pz = p[P_PIVOT], p[P_PIVOT + 1], p[P_PIVOT + 2]
    # moment about the pivot = moment about the CG + (CG - pivot) x F (F in body, without gravity)
    a0, a1, a2 = _cross(-px, -py, -pz, wr[0], wr[1], wr[2])
    # gravity in body: R^T (0, 0, m g)
    gb0, gb1, gb2 = rot[2, 0] * m * g, rot[2, 1] * m * g, rot[2, 2] * m * g
    b0, b1, b2 = _cross(-px, -py, -pz, gb0, gb1, gb2)
    m0 = wr[3] + a0 + b0
    m1 = wr[4] + a1 + b1
    m2 = wr[5] + a2 + b2
    r2 = px * px + py * py + pz * pz
    ip = np.empty((3, 3))
    rp = (px, py, pz)
    for i in range(3):
        for j in range(3):
            ip[i, j] = inertia[i, j] + m * ((r2 if i == j else 0.0) - rp[i] * rp[j])
    inv = np.linalg.inv(ip)
    _euler(ip, inv, x[X_W], x[X_W + 1], x[X_W + 2], m0, m1, m2, dx)
    # the CG moves on a sphere about the pivot: v = R (w x (-r_p))
    c0, c1, c2 = _cross(x[X_W], x[X_W + 1], x[X_W + 2], -px, -py, -pz)
    for k in range(3):
        dx[X_POS + k] = rot[k, 0] * c0 + rot[k, 1] * c1 + rot[k, 2] * c2


@njit(cache=True)
def _rk4_one(
    p, x, u_cmd, rotor_pos, spins, strips, strip_rotor, cl_tab, cd_tab, a0, da, feet, dt, buf
):
    """One RK4 step in place; ``buf`` (6, NX + 19) holds k1..k4, the trial state and scratch."""
    nx = x.shape[0]
    k1 = buf[0]
    k2 = buf[1]
    k3 = buf[2]
    k4 = buf[3]
    xt = buf[4]
    work = buf[5]
    derivative(
        p, x, u_cmd, rotor_pos, spins, strips, strip_rotor, cl_tab, cd_tab, a0, da, feet, k1, work
    )
    for k in range(nx):
        xt[k] = x[k] + 0.5 * dt * k1[k]
    derivative(
        p, xt, u_cmd, rotor_pos, spins, strips, strip_rotor, cl_tab, cd_tab, a0, da, feet, k2, work
    )
    for k in range(nx):
        xt[k] = x[k] + 0.5 * dt * k2[k]
    derivative(
        p, xt, u_cmd, rotor_pos, spins, strips, strip_rotor, cl_tab, cd_tab, a0, da, feet, k3, work
    )
    for k in range(nx):
        xt[k] = x[k] + dt * k3[k]
    derivative(
        p, xt, u_cmd, rotor_pos, spins, strips, strip_rotor, cl_tab, cd_tab, a0, da, feet, k4, work
    )
    for k in range(nx):
        x[k] += dt / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k])
    qn = math.sqrt(x[X_Q] ** 2 + x[X_Q + 1] ** 2 + x[X_Q + 2] ** 2 + x[X_Q + 3] ** 2)
    for k in range(4):
        x[X_Q + k] /= qn
    if int(p[P_STAND]) == STAND_PENDULUM:
        _pendulum_velocity(p, x, work[0:9].reshape((3, 3)))


@njit(cache=True)
def rk4_steps(
    p, x, u_cmd, rotor_pos, spins, strips, strip_rotor, cl_tab, cd_tab, a0, da, feet, dt, n_steps
) -> None:
    """Advance one vehicle ``n_steps`` RK4 steps of ``dt`` in place (commands held)."""
    buf = np.empty((6, x.shape[0] + 19))
    for _ in range(n_steps):
        _rk4_one(
            p,
            x,
            u_cmd,
            rotor_pos,
            spins,
            strips,
            strip_rotor,
            cl_tab,
            cd_tab,
            a0,
            da,
            feet,
            dt,
            buf,
        )


@njit(cache=True)
def rk4_steps_snap(
    p,
    x,
    u_cmd,
    rotor_pos,
    spins,
    strips,
    strip_rotor,
    cl_tab,
    cd_tab,
    a0,
    da,
    feet,
    dt,
    n_steps,
    step0,
    period,
    ring,
) -> None:
    """``rk4_steps`` that also copies the state into ``ring[(s // period) % len(ring)]`` after
    every global step s (counted from ``step0``) that is a multiple of ``period``."""
    buf = np.empty((6, x.shape[0] + 19))
    for i in range(n_steps):
        _rk4_one(
            p,
            x,
            u_cmd,
            rotor_pos,
            spins,
            strips,
            strip_rotor,
            cl_tab,
            cd_tab,
            a0,
            da,
            feet,
            dt,
            buf,
        )
        s = step0 + i + 1
        if s % period == 0:
            row = (s // period) % ring.shape[0]
            for j in range(x.shape[0]):
                ring[row, j] = x[j]


@njit(cache=True)
def _pendulum_velocity(p, x, rot) -> None:
    quat_to_rot(x[X_Q : X_Q + 4], rot)
    px, py, pz = p[P_PIVOT], p[P_PIVOT + 1], p[P_PIVOT + 2]
    c0, c1, c2 = _cross(x[X_W], x[X_W + 1], x[X_W + 2], -px, -py, -pz)
    for k in range(3):
        x[X_VEL + k] = rot[k, 0] * c0 + rot[k, 1] * c1 + rot[k, 2] * c2


@njit(cache=True, parallel=True)
def rk4_batch(
    p, x, u_cmd, rotor_pos, spins, strips, strip_rotor, cl_tab, cd_tab, a0, da, feet, dt, n_steps
) -> None:
    """``rk4_steps`` for N vehicles in parallel threads: p (N, NP), x (N, NX), u_cmd (N, 4)."""
    for v in prange(x.shape[0]):
        rk4_steps(
            p[v],
            x[v],
            u_cmd[v],
            rotor_pos,
            spins,
            strips,
            strip_rotor,
            cl_tab,
            cd_tab,
            a0,
            da,
            feet,
            dt,
            n_steps,
        )


# ---- the Pixhawk mixer, compiled (reference: flight.model.mixer.PixhawkMixer.mix_reference)
M_LINEAR = 0  # mixer scalars: 1 if the moment channels are linear
M_SLOPE = 1  # 3 slopes (U per N m) of the linear channels
M_TMAX = 4  # full thrust of one rotor, N
M_BOOST = 5  # yaw thrust boost, fraction of full thrust
NM = 6


@njit(cache=True)
def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else (hi if v > hi else v)


@njit(cache=True)
def _interp(xv: float, xs: np.ndarray, ys: np.ndarray) -> float:
    n = xs.shape[0]
    if xv <= xs[0]:
        return ys[0]
    if xv >= xs[n - 1]:
        return ys[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= xv:
            lo = mid
        else:
            hi = mid
    f = (xv - xs[lo]) / (xs[hi] - xs[lo])
    return ys[lo] + f * (ys[hi] - ys[lo])


@njit(cache=True)
def estimate_row(x, noise, scales, out) -> None:
    """PX4-like estimate from a snapshot: out = pos (3), vel (3), q (4), rates (3) with noise
    (``scales`` = pos, vel, att, rate sigmas; ``noise`` 12 standard normals)."""
    for i in range(3):
        out[i] = x[X_POS + i] + scales[0] * noise[i]
        out[3 + i] = x[X_VEL + i] + scales[1] * noise[3 + i]
        out[10 + i] = x[X_W + i] + scales[3] * noise[9 + i]
    # attitude noise: a small random rotation on the body side, q * (1, e / 2)
    e0 = 0.5 * scales[2] * noise[6]
    e1 = 0.5 * scales[2] * noise[7]
    e2 = 0.5 * scales[2] * noise[8]
    qw, qx, qy, qz = x[X_Q], x[X_Q + 1], x[X_Q + 2], x[X_Q + 3]
    a = qw - qx * e0 - qy * e1 - qz * e2
    b = qx + qw * e0 + qy * e2 - qz * e1
    c = qy + qw * e1 - qx * e2 + qz * e0
    d = qz + qw * e2 + qx * e1 - qy * e0
    n = math.sqrt(a * a + b * b + c * c + d * d)
    out[6] = a / n
    out[7] = b / n
    out[8] = c / n
    out[9] = d / n


@njit(cache=True)
def mix(p, ms, alloc, u_grids, m_grids, u_in, commands, thrust, flags) -> None:
    """U1..U4 -> motor commands (see flight.model.mixer for the chain and the saturation rules).

    flags: [roll_pitch saturated, yaw saturated]."""
    u1 = _clip(u_in[0], 0.0, 1.0)
    c0, c1, c2 = p[P_C0], p[P_C1], p[P_C2]
    uc = _clip(u1, c0, p[P_UFULL])
    t_total = (c1 - math.sqrt(max(c1 * c1 + 4.0 * c2 * (uc - c0), 0.0))) / (-2.0 * c2)
    mom = np.empty(3)
    for j in range(3):
        v = _clip(u_in[1 + j], -0.5, 0.5)
        if ms[M_LINEAR] > 0.5:
            mom[j] = v / ms[M_SLOPE + j]
        else:
            mom[j] = _interp(v, u_grids[j], m_grids[j])
    t_max = ms[M_TMAX]
    base = 0.25 * t_total
    t_rp = np.empty(4)
    t_y = np.empty(4)
    for i in range(4):
        t_rp[i] = alloc[i, 0] * t_total + alloc[i, 1] * mom[0] + alloc[i, 2] * mom[1]
        t_y[i] = alloc[i, 3] * mom[2]
    flags[0] = 0.0
    flags[1] = 0.0
    hi_v = t_rp.max()
    lo_v = t_rp.min()
    if hi_v - lo_v > t_max:
        sc = t_max / (hi_v - lo_v)
        for i in range(4):
            t_rp[i] = base + (t_rp[i] - base) * sc
        hi_v = t_rp.max()
        lo_v = t_rp.min()
    if hi_v > t_max:
        for i in range(4):
            t_rp[i] -= hi_v - t_max
        flags[0] = 1.0
    elif lo_v < 0.0:
        kk = base / max(base - lo_v, 1e-12)
        for i in range(4):
            t_rp[i] = base + (t_rp[i] - base) * kk
        flags[0] = 1.0
    lo_t = 1e300
    hi_t = -1e300
    for i in range(4):
        t = t_rp[i] + t_y[i]
        lo_t = min(lo_t, t)
        hi_t = max(hi_t, t)
    if lo_t >= 0.0 and hi_t <= t_max:
        for i in range(4):
            thrust[i] = t_rp[i] + t_y[i]
    else:
        flags[1] = 1.0
        boost = min(max(-lo_t, 0.0), ms[M_BOOST] * t_max, t_max - t_rp.max())
        boost = max(boost, 0.0)
        kk = 1.0
        for i in range(4):
            t_rp[i] += boost
            if t_y[i] > 0:
                kk = min(kk, (t_max - t_rp[i]) / t_y[i])
            elif t_y[i] < 0:
                kk = min(kk, -t_rp[i] / t_y[i])
        kk = max(kk, 0.0)
        for i in range(4):
            thrust[i] = _clip(t_rp[i] + kk * t_y[i], 0.0, t_max)
    idle = _clip(u_in[0], 0.0, c0)
    for i in range(4):
        if thrust[i] > 0.0:
            t4 = min(4.0 * thrust[i], 4.0 * t_max)
            commands[i] = c0 + c1 * t4 + c2 * t4 * t4
        else:
            commands[i] = idle


@njit(cache=True)
def mix_batch(p, ms, alloc, u_grids, m_grids, u_in, commands) -> None:
    """``mix`` for N vehicles (rows of p, u_in, commands); saturation flags are not kept."""
    thrust = np.empty(4)
    flags = np.empty(2)
    for v in range(u_in.shape[0]):
        mix(p[v], ms, alloc, u_grids, m_grids, u_in[v], commands[v], thrust, flags)
