"""Lyapunov and Riccati solutions for the MRAC designs, each returned with its checks.

The solvers are python-control's (``control.lyap``, ``control.care``), wrapped so that every
solution carries its residual, the smallest eigenvalue of P and the closed-loop spectral abscissa,
and a solution that fails a check raises :class:`DesignError` instead of flying.

Sign trap (docs/facts.md): ``control.lyap(A, Q)`` solves ``A X + X A^T + Q = 0``; the MRAC matrix P
of eq. 3.12 (``P A_ref + A_ref^T P = -Q``) is therefore ``control.lyap(A_ref.T, Q)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import control
import numpy as np
import scipy.optimize
from numpy.typing import NDArray

from flight.errors import QrbpError

Mat = NDArray[np.float64]

#: relative residual above which a solution is refused
RESIDUAL_TOL = 1e-8


class DesignError(QrbpError, ValueError):
    """A controller design (Lyapunov / Riccati / matching) failed one of its checks."""


@dataclass(frozen=True)
class LyapunovSolution:
    """P with ``A^T P + P A = -Q`` (eq. 3.12, 3.55, 3.70) and its checks."""

    p: Mat
    residual: float
    """Frobenius norm of ``A^T P + P A + Q`` relative to ``||Q||``."""
    min_eig_p: float
    spectral_abscissa: float
    """max Re(eig(A)); negative means A is Hurwitz."""


@dataclass(frozen=True)
class LqrSolution:
    """LQR gain ``K = R^-1 B^T P`` from the algebraic Riccati equation (eq. 3.50)."""

    k: Mat
    p: Mat
    residual: float
    min_eig_p: float
    closed_loop_abscissa: float
    """max Re(eig(A - B K)); negative means the closed loop is Hurwitz."""


def spectral_abscissa(a: Mat) -> float:
    """Largest real part of the eigenvalues of ``a``."""
    return float(np.max(np.linalg.eigvals(np.asarray(a, dtype=float)).real))


def _symmetric_pd_check(p: Mat, name: str) -> float:
    if not np.allclose(p, p.T, atol=1e-9 * max(1.0, float(np.abs(p).max()))):
        raise DesignError(f"{name}: solution is not symmetric")
    min_eig = float(np.min(np.linalg.eigvalsh(0.5 * (p + p.T))))
    if not min_eig > 0:
        raise DesignError(f"{name}: P is not positive definite (min eigenvalue {min_eig:.3g})")
    return min_eig


def lyapunov_p(a_ref: Mat, q: Mat, name: str = "lyapunov") -> LyapunovSolution:
    """Solve ``A_ref^T P + P A_ref = -Q`` (eq. 3.12) and check it.

    Raises
    ------
    DesignError
        if A_ref is not Hurwitz, Q is not symmetric positive definite, P is not positive
        definite or the residual exceeds :data:`RESIDUAL_TOL`.
    """
    a = np.asarray(a_ref, dtype=float)
    qq = np.asarray(q, dtype=float)
    abscissa = spectral_abscissa(a)
    if not abscissa < 0:
        raise DesignError(f"{name}: A_ref is not Hurwitz (max real eigenvalue {abscissa:.3g})")
    _symmetric_pd_check(qq, f"{name} Q")
    # control.lyap(A, Q) solves A X + X A^T + Q = 0: pass A_ref^T (docs/facts.md sign trap).
    p = np.asarray(control.lyap(a.T, qq), dtype=float)
    p = 0.5 * (p + p.T)
    residual = float(np.linalg.norm(a.T @ p + p @ a + qq) / np.linalg.norm(qq))
    if residual > RESIDUAL_TOL:
        raise DesignError(f"{name}: Lyapunov residual {residual:.3g} > {RESIDUAL_TOL}")
    min_eig = _symmetric_pd_check(p, name)
    return LyapunovSolution(p, residual, min_eig, abscissa)


def lqr(a: Mat, b: Mat, q: Mat, r: Mat, name: str = "lqr") -> LqrSolution:
    """LQR design by the algebraic Riccati equation (eq. 3.50), with its checks."""
    aa, bb = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    qq, rr = np.asarray(q, dtype=float), np.asarray(r, dtype=float)
    p, _, k = control.care(aa, bb, qq, rr)
    p = np.asarray(p, dtype=float)
    k = np.asarray(k, dtype=float)
    res = aa.T @ p + p @ aa + qq - p @ bb @ np.linalg.solve(rr, bb.T) @ p
    residual = float(np.linalg.norm(res)) / max(float(np.linalg.norm(qq)), 1e-300)
    if residual > 1e-6:
        raise DesignError(f"{name}: Riccati residual {residual:.3g} > 1e-6")
    min_eig = _symmetric_pd_check(p, name)
    abscissa = spectral_abscissa(aa - bb @ k)
    if not abscissa < 0:
        raise DesignError(f"{name}: closed loop A - B K is not Hurwitz ({abscissa:.3g})")
    return LqrSolution(k, p, residual, min_eig, abscissa)


def lyapunov_margin(a_refs: Sequence[Mat], p: Mat, q: Mat) -> float:
    """Largest eigenvalue over modes of ``A_s^T P + P A_s + Q`` (negative: eq. 3.26 holds)."""
    return max(
        float(np.max(np.linalg.eigvalsh(a.T @ p + p @ a + q))) for a in map(np.asarray, a_refs)
    )


def common_lyapunov_p(a_refs: Sequence[Mat], q: Mat, name: str = "switched") -> Mat:
    """One P for all modes: ``A_ref,s^T P + P A_ref,s < -Q`` for every s (eq. 3.26, 3.88).

    Candidates are tried in order (each mode's own Lyapunov solution with a scaled Q, their
    sum); if none satisfies every inequality, P = L L^T is searched numerically to make the
    worst mode's margin negative. The returned P always satisfies :func:`lyapunov_margin` < 0.
    """
    mats = [np.asarray(a, dtype=float) for a in a_refs]
    qq = np.asarray(q, dtype=float)
    n = qq.shape[0]
    for a in mats:
        if not spectral_abscissa(a) < 0:
            raise DesignError(f"{name}: a mode's reference matrix is not Hurwitz")
    candidates: list[Mat] = []
    own = [lyapunov_p(a, qq, name).p for a in mats]
    for scale in (1.0, 2.0, 4.0, 10.0):
        candidates.extend(scale * p for p in own)
        candidates.append(scale * np.sum(own, axis=0))
    for p in candidates:
        if lyapunov_margin(mats, p, qq) < 0:
            return p

    tril = np.tril_indices(n)

    def unpack(v: NDArray[np.float64]) -> Mat:
        low = np.zeros((n, n))
        low[tril] = v
        return low @ low.T + 1e-9 * np.eye(n)

    def cost(v: NDArray[np.float64]) -> float:
        p = unpack(v)
        return lyapunov_margin(mats, p, qq) + 1e-3 * float(np.trace(p))

    start = np.linalg.cholesky(np.sum(own, axis=0))[tril]
    best = scipy.optimize.minimize(cost, start, method="Nelder-Mead", options={"maxiter": 20000})
    p = unpack(best.x)
    margin = lyapunov_margin(mats, p, qq)
    if not margin < 0:
        raise DesignError(f"{name}: no common Lyapunov matrix found (margin {margin:.3g})")
    return p
