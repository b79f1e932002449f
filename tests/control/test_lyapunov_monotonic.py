"""Lyapunov-function monotonicity of every adaptive law on a matched-uncertainty plant.

For each law, V = e^T P e + tr(dK^T Gamma^-1 dK Lambda) must never increase along the exact
(continuous-time, tightly integrated) closed loop without disturbance. Each test is also run with
the sign of the law flipped (Gamma -> -Gamma): V must then grow, which shows the check can fail.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flight.control.adaptive import adaptive_rate
from flight.control.linalg import lyapunov_p
from flight.control.mrac import MracParams, MracState, mrac_control, mrac_derivatives
from flight.control.output_mrac import (
    OutputMracParams,
    OutputMracState,
    output_mrac_control,
    output_mrac_derivatives,
)
from flight.control.switched_mrac import (
    SwitchedMracParams,
    SwitchedMracState,
    switched_control,
    switched_derivatives,
)


def _max_rise(v: np.ndarray) -> float:
    return float(np.max(np.diff(v)) / v[0])


def _blowup(t: float, z: np.ndarray) -> float:
    return 1e4 - float(np.max(np.abs(z)))


_blowup.terminal = True  # type: ignore[attr-defined]


def _horizon(sign: float, t_end: float) -> float:
    # a flipped law diverges: a short horizon shows V rising without a stiff blow-up
    return t_end if sign > 0 else 1.5


def _tr(dk: np.ndarray, gamma: np.ndarray, lam: np.ndarray) -> float:
    return float(np.trace(dk.T @ np.linalg.solve(gamma, dk) @ lam))


# ---------------------------------------------------------------- classic MRAC, eq. 3.1-3.12
A = np.array([[0.0, 1.0], [-1.0, 0.5]])
B = np.array([[0.0], [1.0]])
LAM = np.array([[0.7]])
THETA = np.array([[0.8], [-0.5]])
A_REF = np.array([[0.0, 1.0], [-4.0, -2.8]])
B_REF = np.array([[0.0], [4.0]])


def _phi(x: np.ndarray) -> np.ndarray:
    return np.array([x[0], np.sin(x[1])])


def _classic_v_trace(sign: float) -> np.ndarray:
    g = np.diag([2.0, 1.0])
    params = MracParams.design(
        A_REF, B_REF, B, np.eye(2), sign * g, sign * np.eye(1), sign * 3.0 * np.eye(2)
    )
    kx_star = ((A_REF[1] - A[1]) / LAM[0, 0]).reshape(2, 1)
    kr_star = B_REF[1:] / LAM[0, 0]

    def unpack(z: np.ndarray) -> tuple[np.ndarray, MracState]:
        return z[:2], MracState(
            z[2:4], z[4:6].reshape(2, 1), z[6:7].reshape(1, 1), z[7:9].reshape(2, 1)
        )

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        x, st = unpack(z)
        r = np.array([np.sin(1.3 * t) + 0.5])
        u = mrac_control(st, x, r, _phi(x))
        xd = A @ x + B @ LAM @ (u + THETA.T @ _phi(x))
        d = mrac_derivatives(params, st, x, r, _phi(x))
        return np.concatenate([xd, d.x_ref, d.k_x.ravel(), d.k_r.ravel(), d.theta.ravel()])

    z0 = np.concatenate([[1.0, -0.5], [0.0, 0.0], np.zeros(2), np.zeros(1), np.zeros(2)])
    te = _horizon(sign, 8.0)
    sol = solve_ivp(
        rhs, (0, te), z0, rtol=1e-9, atol=1e-11, t_eval=np.linspace(0, te, 401), events=_blowup
    )
    v = []
    for z in sol.y.T:
        x, st = unpack(z)
        e = x - st.x_ref
        v.append(
            e @ params.p @ e
            + _tr(st.k_x - kx_star, g, LAM)
            + _tr(st.k_r - kr_star, np.eye(1), LAM)
            + _tr(st.theta - THETA, 3.0 * np.eye(2), LAM)
        )
    return np.array(v)


def test_classic_mrac_lyapunov_non_increasing() -> None:
    v = _classic_v_trace(+1.0)
    assert _max_rise(v) < 1e-6
    assert v[-1] < 0.9 * v[0]


def test_classic_mrac_flipped_sign_increases_v() -> None:
    v = _classic_v_trace(-1.0)
    assert _max_rise(v) > 1e-3


# ------------------------------------------------- output-tracking MRAC, eq. 3.13-3.19, 3.50-3.55
def _output_v_trace(sign: float) -> np.ndarray:
    a_p = np.array([[0.0, 1.0], [0.3, -0.2]])
    b_p = np.array([[0.0], [1.0]])
    c_p = np.array([[1.0, 0.0]])
    lam = np.array([[0.6]])
    theta = np.array([[0.4], [-0.3]])
    g_lqr, g_th = np.eye(1) * 2.0, np.eye(2) * 1.5
    params = OutputMracParams.design(
        a_p,
        b_p,
        c_p,
        np.eye(3),
        sign * g_lqr,
        sign * g_th,
        q_lqr=np.diag([4.0, 2.0, 1.0]),
        r_lqr=np.eye(1),
    )
    gamma_full = np.zeros((3, 3))
    gamma_full[:1, :1], gamma_full[1:, 1:] = g_lqr, g_th
    k_star = np.vstack([np.linalg.inv(lam) - np.eye(1), theta])

    def phi(x_p: np.ndarray) -> np.ndarray:
        return np.array([np.tanh(x_p[0]), x_p[1] * abs(x_p[1])])

    def unpack(z: np.ndarray) -> tuple[np.ndarray, OutputMracState]:
        return z[:2], OutputMracState(z[2:3], z[3:6], z[6:9].reshape(3, 1))

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        x_p, st = unpack(z)
        y_cmd = np.array([np.sin(0.9 * t)])
        u, _, _ = output_mrac_control(params, st, x_p, phi(x_p))
        xd = a_p @ x_p + b_p @ lam @ (u + theta.T @ phi(x_p))
        d = output_mrac_derivatives(params, st, x_p, y_cmd, phi(x_p))
        return np.concatenate([xd, d.e_yi, d.x_ref, d.k_tilde.ravel()])

    z0 = np.concatenate([[0.8, 0.0], [0.0], [0.0, 0.0, 0.0], np.zeros(3)])
    te = _horizon(sign, 8.0)
    sol = solve_ivp(
        rhs, (0, te), z0, rtol=1e-9, atol=1e-11, t_eval=np.linspace(0, te, 401), events=_blowup
    )
    v = []
    for z in sol.y.T:
        x_p, st = unpack(z)
        e = np.concatenate([st.e_yi, x_p]) - st.x_ref
        v.append(e @ params.p_y @ e + _tr(st.k_tilde - k_star, gamma_full, lam))
    return np.array(v)


def test_output_tracking_mrac_lyapunov_non_increasing() -> None:
    v = _output_v_trace(+1.0)
    assert _max_rise(v) < 1e-6
    assert v[-1] < v[0]


def test_output_tracking_mrac_flipped_sign_increases_v() -> None:
    assert _max_rise(_output_v_trace(-1.0)) > 1e-3


# ----------------------------------------------------------- switched MRAC, eq. 3.20-3.32
def _switched_v_trace(sign: float) -> np.ndarray:
    a_s = [np.array([[0.0, 1.0], [0.5, 0.0]]), np.array([[0.0, 1.0], [-0.5, 0.3]])]
    b_s = [np.array([[0.0], [1.0]]), np.array([[0.0], [2.0]])]
    a_ref = [np.array([[0.0, 1.0], [-4.0, -3.0]]), np.array([[0.0, 1.0], [-6.0, -3.5]])]
    b_ref = [np.array([[0.0], [4.0]]), np.array([[0.0], [6.0]])]
    theta = np.array([[0.5], [-0.4]])
    n_reg = 2 * (2 + 1) + 2
    gamma = np.eye(n_reg) * 2.0
    params = SwitchedMracParams.design(a_ref, b_ref, b_s, np.eye(2), sign * gamma)
    kx = [((a_ref[i][1] - a_s[i][1]) / b_s[i][1, 0]).reshape(2, 1) for i in range(2)]
    kr = [b_ref[i][1:] / b_s[i][1, 0] for i in range(2)]
    theta_star = np.vstack([kx[0], kx[1], kr[0], kr[1], theta])

    def phi(x: np.ndarray) -> np.ndarray:
        return np.array([np.sin(x[0]), x[1] ** 2 / (1 + x[1] ** 2)])

    def unpack(z: np.ndarray) -> tuple[np.ndarray, SwitchedMracState]:
        return z[:2], SwitchedMracState(z[2:4], z[4:].reshape(n_reg, 1))

    def make_rhs(mode: int):
        def rhs(t: float, z: np.ndarray) -> np.ndarray:
            x, st = unpack(z)
            r = np.array([np.cos(0.7 * t)])
            u = switched_control(st, params, mode, x, r, phi(x))
            s = mode - 1
            xd = a_s[s] @ x + b_s[s] @ (u + theta.T @ phi(x))
            d = switched_derivatives(params, st, mode, x, r, phi(x))
            return np.concatenate([xd, d.x_ref, d.theta.ravel()])

        return rhs

    z = np.concatenate([[1.0, 0.5], [0.0, 0.0], np.zeros(n_reg)])
    v = []
    te = _horizon(sign, 8.0)
    for k, (t0, t1) in enumerate(zip(np.arange(0, te, 0.5), np.arange(0.5, te + 0.5, 0.5))):
        sol = solve_ivp(
            make_rhs(1 + k % 2),
            (t0, t1),
            z,
            rtol=1e-9,
            atol=1e-11,
            events=_blowup,
            t_eval=np.linspace(t0, t1, 26),
        )
        for zz in sol.y.T:
            x, st = unpack(zz)
            e = x - st.x_ref
            v.append(e @ params.p @ e + _tr(st.theta - theta_star, gamma, np.eye(1)))
        z = sol.y[:, -1]
    return np.array(v)


def test_switched_mrac_lyapunov_non_increasing_across_switches() -> None:
    v = _switched_v_trace(+1.0)
    assert _max_rise(v) < 1e-6
    assert v[-1] < v[0]


def test_switched_mrac_flipped_sign_increases_v() -> None:
    assert _max_rise(_switched_v_trace(-1.0)) > 1e-3


# ----------------------------- the kernel in the shapes of eq. 3.69 (lateral y) and 3.87 (rates)
@pytest.mark.parametrize("law", ["eq3.69", "eq3.87"])
@pytest.mark.parametrize("sign", [+1.0, -1.0])
def test_lateral_laws_lyapunov(law: str, sign: float) -> None:
    """Eq. 3.69 (y channel, B = [0, 1/m]) and eq. 3.87 (rate loop, B = B_dyn) as used by
    :mod:`flight.control.lateral`: the same kernel, their own plants."""
    if law == "eq3.69":
        mass = 2.4
        a_ref = np.array([[0.0, 1.0], [-5.0, -1.5]])
        b = np.array([[0.0], [1.0 / mass]])
        a_plant = np.array([[0.0, 1.0], [0.0, 0.0]])
        true = np.array([[0.3], [-0.2], [0.1]])  # drag-like matched uncertainty
        lam = np.eye(1)

        def phi(x: np.ndarray) -> np.ndarray:
            return np.array([x[1] * abs(x[1]), np.sin(x[0]), x[1]])

        kb = np.hstack([-mass * np.array([[5.0, 1.5]])]).T  # baseline of eq. 3.66-3.68
        k_star = -true

        def plant_u(x: np.ndarray, k: np.ndarray) -> np.ndarray:
            return kb.T @ x + k.T @ phi(x) + true.T @ phi(x)
    else:
        a_ref = np.array([[-6.0, 0.5], [0.2, -4.0]])
        b = np.array([[20.0, 1.0], [1.0, 12.0]])
        a_plant = np.zeros((2, 2))
        true = np.linalg.solve(b, a_ref).T  # ideal K_dyn rows for [p, r]
        lam = np.eye(2)

        def phi(x: np.ndarray) -> np.ndarray:
            return x

        k_star = true

        def plant_u(x: np.ndarray, k: np.ndarray) -> np.ndarray:
            return k.T @ phi(x)

    n_reg = phi(np.ones(2)).size
    m = b.shape[1]
    gamma = np.eye(n_reg) * (20.0 if law == "eq3.69" else 0.5)
    p = lyapunov_p(a_ref, np.eye(2)).p

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        x, xr, k = z[:2], z[2:4], z[4:].reshape(n_reg, m)
        xd = a_plant @ x + b @ plant_u(x, k)
        kd = adaptive_rate(k, sign * gamma, phi(x), x - xr, p, b)
        return np.concatenate([xd, a_ref @ xr, kd.ravel()])

    z0 = np.concatenate([[0.5, -0.3], [0.0, 0.0], np.zeros(n_reg * m)])
    te = _horizon(sign, 5.0)
    sol = solve_ivp(
        rhs, (0, te), z0, rtol=1e-9, atol=1e-11, t_eval=np.linspace(0, te, 301), events=_blowup
    )
    v = []
    for z in sol.y.T:
        e = z[:2] - z[2:4]
        dk = z[4:].reshape(n_reg, m) - k_star
        v.append(e @ p @ e + _tr(dk, gamma, lam))
    v = np.array(v)
    if sign > 0:
        assert _max_rise(v) < 1e-6
    else:
        assert _max_rise(v) > 1e-3
