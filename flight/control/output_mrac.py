"""MRAC with output tracking (thesis Sec. 3.3, eq. 3.13-3.19) in the LQR-baseline form of
Sec. 3.5.1 (eq. 3.50-3.55).

The plant state is augmented with the integral of the output error (eq. 3.15):
``x = [e_yI; x_p]``, ``A~ = [[0, C_p], [0, A_p]]``, ``B~ = [[D_p], [B_p]]``, ``B_ref = [-I; 0]``.
The baseline is the LQR gain ``K_x = R^-1 B~^T P_LQR`` (eq. 3.50); the reference model is the LQR
closed loop ``A~_ref = A~ - B~ K_x`` (eq. 3.51); the control is (eq. 3.52-3.53)
``u = -K_x x + K~^T pi`` with ``pi = [-(K_x x); -Phi(x_p)]`` and the adaptive law (eq. 3.54,
sign per :mod:`flight.control.adaptive`) ``K~' = -Gamma~ pi e~^T P_y B~``, P_y from eq. 3.55.

Decision (docs/thesis-decisions.md #6): eq. 3.52 sizes K~ as (n+m+N) x m and Gamma_LQR as (n+m) x
(n+m), but pi = [-(K_x x); -Phi] has m + N entries, and Appendix A lists exactly m = 3 LQR rates
(Gamma_theta, Gamma_x, Gamma_z) and N = 7 regressor rates: K~ is (m+N) x m and Gamma~ =
blockdiag(Gamma_LQR (m x m), Gamma_Theta (N x N)). D_p = 0 (the outputs are positions and the
pitch angle, which the inputs do not reach directly).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.control.adaptive import NO_ROBUST, RobustOptions, adaptive_rate, integrate_gain
from flight.control.linalg import DesignError, lqr, lyapunov_p, spectral_abscissa

Mat = NDArray[np.float64]


def augment(a_p: Mat, b_p: Mat, c_p: Mat, d_p: Mat | None = None) -> tuple[Mat, Mat, Mat, Mat]:
    """Eq. 3.15-3.16: ``(A~, B~, B_ref, C~)`` of the integral-augmented plant."""
    a_p, b_p, c_p = (np.asarray(v, dtype=float) for v in (a_p, b_p, c_p))
    m, n_p = c_p.shape
    d = np.zeros((m, b_p.shape[1])) if d_p is None else np.asarray(d_p, dtype=float)
    a = np.block([[np.zeros((m, m)), c_p], [np.zeros((n_p, m)), a_p]])
    b = np.vstack([d, b_p])
    b_ref = np.vstack([-np.eye(m), np.zeros((n_p, m))])
    c = np.hstack([np.zeros((m, m)), c_p])
    return a, b, b_ref, c


@dataclass(frozen=True)
class OutputMracParams:
    """Design of the output-tracking MRAC: baseline gain, reference model, P_y, rates."""

    a: Mat
    b: Mat
    b_ref: Mat
    c: Mat
    k_x: Mat
    """(m, n+m) baseline state feedback, ``u_baseline = -K_x x``."""
    a_ref: Mat
    p_y: Mat
    gamma: Mat
    """(m+N, m+N) = blockdiag(Gamma_LQR, Gamma_Theta), or its diagonal (m+N,) when diagonal."""
    robust: RobustOptions = NO_ROBUST

    @property
    def n_regressor(self) -> int:
        return self.gamma.shape[0] - self.k_x.shape[0]

    @staticmethod
    def design(
        a_p: Mat,
        b_p: Mat,
        c_p: Mat,
        q_y: Mat,
        gamma_lqr: Mat,
        gamma_theta: Mat,
        k_x: Mat | None = None,
        q_lqr: Mat | None = None,
        r_lqr: Mat | None = None,
        robust: RobustOptions = NO_ROBUST,
    ) -> OutputMracParams:
        """Either use the given baseline ``k_x`` (Appendix A) or compute it by LQR (eq. 3.50)."""
        a, b, b_ref, c = augment(a_p, b_p, c_p)
        if k_x is None:
            if q_lqr is None or r_lqr is None:
                raise DesignError("output MRAC: give k_x or both q_lqr and r_lqr")
            k = lqr(a, b, q_lqr, r_lqr, "longitudinal LQR").k
        else:
            k = np.asarray(k_x, dtype=float)
            if k.shape != (b.shape[1], a.shape[0]):
                raise DesignError(
                    f"output MRAC: k_x has shape {k.shape}, expected {(b.shape[1], a.shape[0])}"
                )
        a_ref = a - b @ k  # eq. 3.51
        if not spectral_abscissa(a_ref) < 0:
            raise DesignError("output MRAC: A~ - B~ K_x is not Hurwitz for this plant model")
        p_y = lyapunov_p(a_ref, q_y, "output MRAC P_y").p  # eq. 3.55
        m = b.shape[1]
        g_lqr = np.asarray(gamma_lqr, dtype=float)
        g_th = np.asarray(gamma_theta, dtype=float)
        n_reg = g_th.shape[0]
        gamma = np.zeros((m + n_reg, m + n_reg))
        gamma[:m, :m] = g_lqr
        gamma[m:, m:] = g_th
        if np.count_nonzero(gamma - np.diag(np.diag(gamma))) == 0:
            gamma = np.diag(gamma).copy()  # diagonal: kept as its diagonal (fast path)
        return OutputMracParams(a, b, b_ref, c, k, a_ref, p_y, gamma, robust)


@dataclass(frozen=True)
class OutputMracState:
    """Integral of the output error, reference-model state (augmented) and K~."""

    e_yi: Mat
    x_ref: Mat
    k_tilde: Mat


def initial_state(params: OutputMracParams, x_p: Mat) -> OutputMracState:
    """States at t0: zero integral, reference model started at the plant (eq. 3.51)."""
    m = params.k_x.shape[0]
    return OutputMracState(
        e_yi=np.zeros(m),
        x_ref=np.concatenate([np.zeros(m), np.asarray(x_p, dtype=float)]),
        k_tilde=np.zeros((m + params.n_regressor, m)),
    )


def feedback_vector(params: OutputMracParams, x: Mat, phi: Mat) -> Mat:
    """Eq. 3.53: ``pi = [-(K_x x); -Phi]``."""
    return np.concatenate([-(params.k_x @ x), -np.asarray(phi, dtype=float)])


def output_mrac_control(
    params: OutputMracParams, state: OutputMracState, x_p: Mat, phi: Mat, adaptive: bool = True
) -> tuple[Mat, Mat, Mat]:
    """Eq. 3.52. Returns ``(u, u_baseline, u_adaptive)``."""
    x = np.concatenate([state.e_yi, x_p])
    u_base = -(params.k_x @ x)
    u_ad = state.k_tilde.T @ feedback_vector(params, x, phi) if adaptive else np.zeros_like(u_base)
    return u_base + u_ad, u_base, u_ad


def output_mrac_derivatives(
    params: OutputMracParams,
    state: OutputMracState,
    x_p: Mat,
    y_cmd: Mat,
    phi: Mat,
    adaptive: bool = True,
    integrate: Mat | None = None,
) -> OutputMracState:
    """Time derivatives of the controller's states (eq. 3.51, 3.54 and the output integral).

    ``integrate`` (m booleans, default all) freezes the output integral of the outputs marked
    False (anti-windup while the caller limits that output's error).
    """
    x = np.concatenate([state.e_yi, x_p])
    m = params.k_x.shape[0]
    e = x - state.x_ref
    if adaptive:
        k_dot = adaptive_rate(  # eq. 3.54 (sign: see module docstring of adaptive)
            state.k_tilde,
            params.gamma,
            feedback_vector(params, x, phi),
            e,
            params.p_y,
            params.b,
            params.robust,
        )
    else:
        k_dot = np.zeros_like(state.k_tilde)
    e_y_dot = params.c[:, m:] @ x_p - y_cmd
    if integrate is not None:
        e_y_dot = np.where(integrate, e_y_dot, 0.0)
    return OutputMracState(
        e_yi=e_y_dot,
        x_ref=params.a_ref @ state.x_ref + params.b_ref @ y_cmd,  # eq. 3.51
        k_tilde=k_dot,
    )


def output_mrac_step(
    params: OutputMracParams,
    state: OutputMracState,
    x_p: Mat,
    y_cmd: Mat,
    phi: Mat,
    dt_s: float,
    adaptive: bool = True,
    integrate: Mat | None = None,
) -> tuple[OutputMracState, Mat, Mat]:
    """Control of this tick and the states one tick later. Returns ``(state, u, e~)``.

    Same equations as :func:`output_mrac_control` + :func:`output_mrac_derivatives` with one
    explicit step (the augmented state and pi computed once: this runs every tick).
    """
    m = params.k_x.shape[0]
    x = np.concatenate([state.e_yi, x_p])
    kx_x = params.k_x @ x
    e = x - state.x_ref
    if adaptive:
        pi = np.concatenate([-kx_x, -np.asarray(phi, dtype=float)])  # eq. 3.53
        u = -kx_x + state.k_tilde.T @ pi  # eq. 3.52
        rate = adaptive_rate(
            state.k_tilde, params.gamma, pi, e, params.p_y, params.b, params.robust
        )  # eq. 3.54
        k_tilde = integrate_gain(state.k_tilde, rate, dt_s, params.robust)
    else:
        u = -kx_x
        k_tilde = state.k_tilde
    e_y_dot = params.c[:, m:] @ x_p - y_cmd
    if integrate is not None:
        e_y_dot = np.where(integrate, e_y_dot, 0.0)
    new = OutputMracState(
        e_yi=state.e_yi + dt_s * e_y_dot,
        x_ref=state.x_ref + dt_s * (params.a_ref @ state.x_ref + params.b_ref @ y_cmd),  # 3.51
        k_tilde=k_tilde,
    )
    return new, u, e
