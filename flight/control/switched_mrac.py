"""Switched MRAC (thesis Sec. 3.4, eq. 3.20-3.32, Theorem 3.1).

Plant (eq. 3.22) ``x' = A_s x + B_s [u + Theta^T Phi_s(x)]`` with s = sigma(t) in {1..S};
switched reference model (eq. 3.23); one P for every mode (eq. 3.26, from
:func:`flight.control.linalg.common_lyapunov_p`); control (eq. 3.27) ``u = Theta^^T Phi~_s`` with
the indicator-function regressor (eq. 3.29-3.30)
``Phi~_s = [I(s) (x) x; I(s) (x) r; -Phi_s]`` and the adaptive law (eq. 3.28)
``Theta^' = -Gamma Phi~_s e^T P B_s``. Modes are numbered from 1 as in the thesis.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.control.adaptive import NO_ROBUST, RobustOptions, adaptive_rate, integrate_gain
from flight.control.linalg import common_lyapunov_p

Mat = NDArray[np.float64]


def indicator(mode: int, n_modes: int) -> Mat:
    """Eq. 3.30: the one-hot vector of ``mode`` (1-based)."""
    if not 1 <= mode <= n_modes:
        raise ValueError(f"mode {mode} not in 1..{n_modes}")
    out = np.zeros(n_modes)
    out[mode - 1] = 1.0
    return out


def switched_regressor(mode: int, n_modes: int, x: Mat, r: Mat, phi: Mat) -> Mat:
    """Eq. 3.29: ``[I(s) (x) x; I(s) (x) r; -Phi_s]``."""
    ind = indicator(mode, n_modes)
    return np.concatenate([np.kron(ind, x), np.kron(ind, r), -np.asarray(phi, dtype=float)])


@dataclass(frozen=True)
class SwitchedMracParams:
    a_refs: tuple[Mat, ...]
    b_refs: tuple[Mat, ...]
    bs: tuple[Mat, ...]
    p: Mat
    gamma: Mat
    robust: RobustOptions = NO_ROBUST

    @property
    def n_modes(self) -> int:
        return len(self.a_refs)

    @staticmethod
    def design(
        a_refs: Sequence[Mat],
        b_refs: Sequence[Mat],
        bs: Sequence[Mat],
        q: Mat,
        gamma: Mat,
        robust: RobustOptions = NO_ROBUST,
    ) -> SwitchedMracParams:
        p = common_lyapunov_p(a_refs, q, "switched MRAC")  # eq. 3.26
        return SwitchedMracParams(
            tuple(np.asarray(a, float) for a in a_refs),
            tuple(np.asarray(b, float) for b in b_refs),
            tuple(np.asarray(b, float) for b in bs),
            p,
            np.asarray(gamma, float),
            robust,
        )


@dataclass(frozen=True)
class SwitchedMracState:
    x_ref: Mat
    theta: Mat
    """(S (n + m) + N, m) stacked gains of eq. 3.31."""


def switched_control(
    state: SwitchedMracState, params: SwitchedMracParams, mode: int, x: Mat, r: Mat, phi: Mat
) -> Mat:
    """Eq. 3.27: ``u = Theta^^T Phi~_s``."""
    return np.asarray(state.theta.T @ switched_regressor(mode, params.n_modes, x, r, phi))


def switched_derivatives(
    params: SwitchedMracParams, state: SwitchedMracState, mode: int, x: Mat, r: Mat, phi: Mat
) -> SwitchedMracState:
    """Time derivatives of the reference model (eq. 3.23) and the gains (eq. 3.28)."""
    phi_t = switched_regressor(mode, params.n_modes, x, r, phi)
    s = mode - 1
    e = x - state.x_ref
    rate = adaptive_rate(state.theta, params.gamma, phi_t, e, params.p, params.bs[s], params.robust)
    return SwitchedMracState(params.a_refs[s] @ state.x_ref + params.b_refs[s] @ r, rate)


def switched_step(
    params: SwitchedMracParams,
    state: SwitchedMracState,
    mode: int,
    x: Mat,
    r: Mat,
    phi: Mat,
    dt_s: float,
) -> tuple[SwitchedMracState, Mat]:
    """Control of this tick (eq. 3.27) and the states one tick later."""
    u = switched_control(state, params, mode, x, r, phi)
    d = switched_derivatives(params, state, mode, x, r, phi)
    new = SwitchedMracState(
        state.x_ref + dt_s * d.x_ref,
        integrate_gain(state.theta, d.theta, dt_s, params.robust),
    )
    return new, u
