"""The adaptive-law kernel shared by every MRAC of Ch. 3, with the robust options.

Every adaptive law of the thesis has the form ``dK/dt = -Gamma phi (e^T P B)`` once the sign of
the regressor is folded in (``u = K^T phi``): eq. 3.9, 3.10, 3.11 (regressor ``-Phi``), 3.28,
3.54, 3.69 and 3.87. :func:`adaptive_rate` computes it and applies the robust modifications of
Lavretsky & Wise (ch. 11) that the thesis does not use, each off by default:

- projection (Proj operator, one convex ball per column of K),
- dead-zone (continuous modulation of the rate by the tracking-error norm),
- e-modification (leakage ``-sigma ||e^T P B|| Gamma K``).

Decision (docs/thesis-decisions.md #7, and eq. 3.54): eq. 3.54 prints ``+Gamma pi e^T P B`` with
``u = -K_x x + K^T pi``; with the thesis's own ``e = x - x_ref`` that sign makes the Lyapunov
function grow (``tests/control/test_lyapunov_monotonic.py`` shows it). All laws here use the sign
that makes ``V = e^T P e + tr(dK^T Gamma^-1 dK Lambda)`` non-increasing. Eq. 3.87's ``Gamma^-1`` is
read as ``Gamma`` like every other law (Appendix A lists rates, not inverse rates).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.errors import ConfigError

Mat = NDArray[np.float64]


@dataclass(frozen=True)
class RobustOptions:
    """Robustness modifications of the adaptive laws (all off by default).

    Parameters
    ----------
    projection : bool
        Proj operator keeping each column of every adaptive gain in the ball of radius
        ``projection_bound`` (the operator starts acting at ``projection_bound / sqrt(1 +
        projection_tolerance)``).
    dead_zone : bool
        Stop adaptation for tracking errors ``||e|| <= dead_zone_delta * dead_zone_e0`` and ramp it
        in continuously up to ``||e|| = dead_zone_e0``.
    e_modification : bool
        Leakage term ``-sigma ||e^T P B|| Gamma K``.
    """

    projection: bool = False
    projection_bound: float = 50.0
    projection_tolerance: float = 0.2
    dead_zone: bool = False
    dead_zone_e0: float = 0.02
    dead_zone_delta: float = 0.5
    e_modification: bool = False
    e_mod_sigma: float = 0.5

    def __post_init__(self) -> None:
        if not self.projection_bound > 0:
            raise ConfigError(f"robust.projection_bound must be > 0, got {self.projection_bound}")
        if not self.projection_tolerance > 0:
            raise ConfigError(
                f"robust.projection_tolerance must be > 0, got {self.projection_tolerance}"
            )
        if not self.dead_zone_e0 > 0:
            raise ConfigError(f"robust.dead_zone_e0 must be > 0, got {self.dead_zone_e0}")
        if not 0 <= self.dead_zone_delta < 1:
            raise ConfigError(
                f"robust.dead_zone_delta must be in [0, 1), got {self.dead_zone_delta}"
            )
        if not self.e_mod_sigma >= 0:
            raise ConfigError(f"robust.e_mod_sigma must be >= 0, got {self.e_mod_sigma}")

    @property
    def any(self) -> bool:
        return self.projection or self.dead_zone or self.e_modification


NO_ROBUST = RobustOptions()


def dead_zone_factor(e_norm: float, e0: float, delta: float) -> float:
    """Continuous dead-zone modulation in [0, 1] (0 below ``delta e0``, 1 above ``e0``)."""
    return float(np.clip((e_norm - delta * e0) / ((1.0 - delta) * e0), 0.0, 1.0))


def projection_function(k_col: Mat, bound: float, tolerance: float) -> tuple[float, Mat]:
    """Convex function f(k) = ((1+eps)||k||^2 - kmax^2) / (eps kmax^2) and its gradient."""
    denom = tolerance * bound**2
    f = ((1.0 + tolerance) * float(k_col @ k_col) - bound**2) / denom
    grad = 2.0 * (1.0 + tolerance) * k_col / denom
    return f, grad


def project(k: Mat, rate: Mat, gamma: Mat, bound: float, tolerance: float) -> Mat:
    """Proj operator (Lavretsky & Wise, def. 11.3), applied column by column.

    ``rate`` is the unprojected ``dK/dt`` (already multiplied by Gamma); the result keeps
    ``f(K_j) <= 1``, i.e. ``||K_j|| <= bound``, for the continuous-time flow.
    """
    out = np.array(rate, dtype=float, copy=True)
    for j in range(k.shape[1]):
        f, grad = projection_function(k[:, j], bound, tolerance)
        y = out[:, j]
        if f > 0 and float(grad @ y) > 0:
            g_grad = gamma @ grad
            out[:, j] = y - g_grad * (float(grad @ y) * f / float(grad @ g_grad))
    return out


def adaptive_rate(
    k: Mat,
    gamma: Mat,
    phi: Mat,
    e: Mat,
    p: Mat,
    b: Mat,
    robust: RobustOptions = NO_ROBUST,
) -> Mat:
    """``dK/dt = -Gamma phi e^T P B`` with the robust options applied.

    Shapes: k (N, m), gamma (N, N) or its diagonal (N,), phi (N,), e (n,), p (n, n), b (n, m).
    The control law using K must be ``u = K^T phi`` (+ terms that do not depend on K).
    """
    epb = e @ p @ b  # (m,)
    if gamma.ndim == 1:  # diagonal Gamma given as its diagonal (the controllers' fast path)
        rate = -(gamma * phi)[:, None] * epb[None, :]
    else:
        rate = -gamma @ np.outer(phi, epb)
    if robust.e_modification:
        g_k = gamma[:, None] * k if gamma.ndim == 1 else gamma @ k
        rate = rate - robust.e_mod_sigma * float(np.linalg.norm(epb)) * g_k
    if robust.dead_zone:
        rate = rate * dead_zone_factor(
            float(np.linalg.norm(e)), robust.dead_zone_e0, robust.dead_zone_delta
        )
    if robust.projection:
        g_full = np.diag(gamma) if gamma.ndim == 1 else gamma
        rate = project(k, rate, g_full, robust.projection_bound, robust.projection_tolerance)
    return np.asarray(rate, dtype=float)


def integrate_gain(k: Mat, rate: Mat, dt_s: float, robust: RobustOptions = NO_ROBUST) -> Mat:
    """One explicit step of an adaptive gain; with projection on, the discrete step is also
    kept inside the outer ball ``||K_j|| <= bound`` (the continuous Proj guarantee does not
    survive a finite step by itself)."""
    new = k + dt_s * rate
    if robust.projection:
        for j in range(new.shape[1]):
            norm = float(np.linalg.norm(new[:, j]))
            if norm > robust.projection_bound:
                new[:, j] *= robust.projection_bound / norm
    return new
