"""Dense primal-dual interior-point QP solver (Mehrotra predictor-corrector).

Solves ``min 1/2 z' H z + c' z  s.t.  E z = e,  G z <= h`` for the small condensed problems of
the fMPC planner (a few hundred variables and up to a few thousand inequality rows), in the
spirit of Wang and Boyd's fast MPC: a fixed small number of Newton steps on the KKT system, each
one dense factorisation of ``H + G' W G`` (W the slack/dual ratio).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F = NDArray[np.float64]


@dataclass(frozen=True)
class QPResult:
    z: F
    iterations: int
    converged: bool
    max_violation: float


def solve_qp(H: F, c: F, E: F, e: F, G: F, h: F, tol: float = 1e-6, max_iter: int = 40) -> QPResult:
    """Mehrotra's predictor-corrector on the KKT conditions; equality rows via a Schur step."""
    n, m, p = len(c), len(h), len(e)
    z = np.zeros(n)
    s = np.maximum(h - G @ z, 1.0)
    lam = np.ones(m)
    y = np.zeros(p)
    converged = False
    it = 0
    for it in range(1, max_iter + 1):  # noqa: B007 (the count is returned)
        r_d = H @ z + c + G.T @ lam + E.T @ y
        r_e = E @ z - e
        r_i = G @ z + s - h
        mu = float(s @ lam) / max(m, 1)
        if (
            max(np.abs(r_d).max(), np.abs(r_e).max(initial=0), np.abs(r_i).max(initial=0)) < tol
            and mu < tol
        ):
            converged = True
            break
        w = lam / s
        M = H + G.T @ (w[:, None] * G)
        try:
            # the KKT matrix is small and dense: one inverse serves both Newton solves
            Minv = np.linalg.inv(np.linalg.cholesky(M + 1e-10 * np.trace(M) / n * np.eye(n)))
            Minv = Minv.T @ Minv
        except np.linalg.LinAlgError:
            # the barrier's scaling outgrew double precision: the iterate is as good as it gets
            converged = mu < 1e3 * tol
            break

        # predictor (affine scaling), then the centring-corrector step
        kkt = _Kkt(Minv, G, E, w, s, lam, r_d, r_e, r_i)
        dz, ds, dlam, dy = kkt.newton(-s * lam)
        a = _step(s, ds, lam, dlam, 1.0)
        mu_aff = float((s + a * ds) @ (lam + a * dlam)) / max(m, 1)
        sigma = (mu_aff / mu) ** 3 if mu > 0 else 0.0
        dz, ds, dlam, dy = kkt.newton(-s * lam - ds * dlam + sigma * mu)
        a = _step(s, ds, lam, dlam, 0.99)
        z += a * dz
        s += a * ds
        lam += a * dlam
        y += a * dy
    viol = max(float(np.max(G @ z - h, initial=0.0)), float(np.max(np.abs(E @ z - e), initial=0.0)))
    return QPResult(z, it, converged, viol)


@dataclass(frozen=True)
class _Kkt:
    """The Newton system of one iteration (``Minv`` = (H + G' W G)^-1)."""

    Minv: F
    G: F
    E: F
    w: F
    s: F
    lam: F
    r_d: F
    r_e: F
    r_i: F

    def newton(self, r_c: F) -> tuple[F, F, F, F]:
        """Steps (dz, ds, dlam, dy) for the complementarity right-hand side ``r_c``."""
        # eliminate ds, dlam: M dz + E^T dy = -r_d - G^T (w r_i + r_c / s)
        rhs = -self.r_d - self.G.T @ (self.w * self.r_i + r_c / self.s)
        Minv_rhs = self.Minv @ rhs
        dy = np.zeros(0)
        dz = Minv_rhs
        if len(self.r_e):
            Minv_Et = self.Minv @ self.E.T
            dy = np.asarray(np.linalg.solve(self.E @ Minv_Et, self.E @ Minv_rhs + self.r_e), float)
            dz = Minv_rhs - Minv_Et @ dy
        ds = -self.r_i - self.G @ dz
        dlam = (r_c - self.lam * ds) / self.s
        return dz, ds, dlam, dy


def _step(s: F, ds: F, lam: F, dlam: F, frac: float) -> float:
    a = 1.0
    neg = ds < 0
    if neg.any():
        a = min(a, float(np.min(-s[neg] / ds[neg])))
    neg = dlam < 0
    if neg.any():
        a = min(a, float(np.min(-lam[neg] / dlam[neg])))
    return frac * a
