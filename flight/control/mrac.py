"""Classic direct MRAC (thesis Sec. 3.2, eq. 3.1-3.12).

Plant (eq. 3.1) ``x' = A x + B Lambda (u + Theta^T Phi(x))`` with A, Lambda, Theta unknown;
reference model (eq. 3.2) ``x_ref' = A_ref x_ref + B_ref r``; control (eq. 3.6)
``u = Kx^T x + Kr^T r - Theta^T Phi``; adaptive laws eq. 3.9-3.11 with P from eq. 3.12.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from flight.control.adaptive import NO_ROBUST, RobustOptions, adaptive_rate, integrate_gain
from flight.control.linalg import lyapunov_p

Mat = NDArray[np.float64]


@dataclass(frozen=True)
class MracParams:
    """Design of a classic MRAC: reference model, P (eq. 3.12) and adaptive rates."""

    a_ref: Mat
    b_ref: Mat
    b: Mat
    p: Mat
    gamma_x: Mat
    gamma_r: Mat
    gamma_theta: Mat
    robust: RobustOptions = NO_ROBUST

    @staticmethod
    def design(
        a_ref: Mat,
        b_ref: Mat,
        b: Mat,
        q: Mat,
        gamma_x: Mat,
        gamma_r: Mat,
        gamma_theta: Mat,
        robust: RobustOptions = NO_ROBUST,
    ) -> MracParams:
        """Solve eq. 3.12 for P (checked) and bundle the design."""
        p = lyapunov_p(a_ref, q, "mrac").p
        return MracParams(
            np.asarray(a_ref, float),
            np.asarray(b_ref, float),
            np.asarray(b, float),
            p,
            np.asarray(gamma_x, float),
            np.asarray(gamma_r, float),
            np.asarray(gamma_theta, float),
            robust,
        )


@dataclass(frozen=True)
class MracState:
    """Reference-model state and the adaptive gains of eq. 3.6."""

    x_ref: Mat
    k_x: Mat
    k_r: Mat
    theta: Mat


def mrac_control(state: MracState, x: Mat, r: Mat, phi: Mat) -> Mat:
    """Eq. 3.6: ``u = Kx^T x + Kr^T r - Theta^T Phi``."""
    return np.asarray(state.k_x.T @ x + state.k_r.T @ r - state.theta.T @ phi, dtype=float)


def mrac_derivatives(params: MracParams, state: MracState, x: Mat, r: Mat, phi: Mat) -> MracState:
    """Time derivatives of the MRAC's own states (eq. 3.2, 3.9, 3.10, 3.11)."""
    e = x - state.x_ref
    rb = params.robust
    return MracState(
        x_ref=params.a_ref @ state.x_ref + params.b_ref @ r,  # eq. 3.2
        k_x=adaptive_rate(state.k_x, params.gamma_x, x, e, params.p, params.b, rb),  # eq. 3.9
        k_r=adaptive_rate(state.k_r, params.gamma_r, r, e, params.p, params.b, rb),  # eq. 3.10
        # eq. 3.11: +Gamma Phi e^T P B, i.e. the kernel with regressor -Phi (u has -Theta^T Phi)
        theta=adaptive_rate(state.theta, params.gamma_theta, -phi, e, params.p, params.b, rb),
    )


def mrac_step(
    params: MracParams, state: MracState, x: Mat, r: Mat, phi: Mat, dt_s: float
) -> tuple[MracState, Mat]:
    """Control for this tick and the states one tick later (one explicit step)."""
    u = mrac_control(state, x, r, phi)
    d = mrac_derivatives(params, state, x, r, phi)
    rb = params.robust
    new = replace(
        state,
        x_ref=state.x_ref + dt_s * d.x_ref,
        k_x=integrate_gain(state.k_x, d.k_x, dt_s, rb),
        k_r=integrate_gain(state.k_r, d.k_r, dt_s, rb),
        theta=integrate_gain(state.theta, d.theta, dt_s, rb),
    )
    return new, u
