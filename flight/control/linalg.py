"""Lyapunov and Riccati solutions for the MRAC designs, each returned with its checks.

The solvers are python-control's (``control.lyap``, ``control.care``), wrapped so that every
solution carries its residual, the smallest eigenvalue of P and the closed-loop spectral abscissa,
and a solution that fails a check raises :class:`DesignError` instead of flying.

Sign trap (docs/facts.md): ``control.lyap(A, Q)`` solves ``A X + X A^T + Q = 0``; the MRAC matrix P
of eq. 3.12 (``P A_ref + A_ref^T P = -Q``) is therefore ``control.lyap(A_ref.T, Q)``.

Start-up: importing python-control (it brings scipy.signal and matplotlib) costs about 2 s, more
than a whole hover simulation. The solvers' raw outputs are therefore kept in a small disk cache
keyed by the SHA-256 of the solver's name and its input arrays (:func:`_solved`); the checks below
run on every solution, cached or not, so a stale or damaged entry is refused and solved again.
``QRBP_CACHE_DIR`` names the cache folder (default ``$XDG_CACHE_HOME/qrbp`` or ``~/.cache/qrbp``);
``QRBP_CACHE_DIR=off`` turns the cache off.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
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


def _cache_dir() -> Path | None:
    env = os.environ.get("QRBP_CACHE_DIR")
    if env is not None:
        return None if env.strip().lower() in ("", "off", "0") else Path(env) / "designs"
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "qrbp" / "designs"


def _solved(kind: str, inputs: Sequence[Mat], solve: Callable[[], Sequence[Mat]]) -> list[Mat]:
    """``solve()``'s arrays, from the disk cache when the same ``kind`` and ``inputs`` were solved
    before (module docstring). A cache that cannot be read or written is passed by silently."""
    digest = hashlib.sha256(kind.encode())
    for a in inputs:
        arr = np.ascontiguousarray(a, dtype=np.float64)
        digest.update(repr(arr.shape).encode())
        digest.update(arr.tobytes())
    folder = _cache_dir()
    path = folder / f"{kind}-{digest.hexdigest()[:32]}.npz" if folder is not None else None
    if path is not None:
        try:
            with np.load(path, allow_pickle=False) as data:
                return [
                    np.asarray(data[f"arr_{i}"], dtype=np.float64) for i in range(len(data.files))
                ]
        except (OSError, ValueError, KeyError):
            pass
    out = [np.asarray(a, dtype=np.float64) for a in solve()]
    if path is not None:
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
            with os.fdopen(fd, "wb") as fh:
                np.savez(fh, *out)  # stored as arr_0, arr_1, ...
            os.replace(tmp, path)
        except OSError:
            pass
    return out


def _lyap(a_t: Mat, q: Mat) -> Mat:
    """``control.lyap(a_t, q)`` (solves ``a_t X + X a_t^T + q = 0``), cached."""

    def solve() -> list[Mat]:
        import control

        return [np.asarray(control.lyap(a_t, q), dtype=float)]

    return _solved("lyap", (a_t, q), solve)[0]


def _care(a: Mat, b: Mat, q: Mat, r: Mat) -> tuple[Mat, Mat]:
    """``(P, K)`` of ``control.care(a, b, q, r)``, cached."""

    def solve() -> list[Mat]:
        import control

        p, _, k = control.care(a, b, q, r)
        return [np.asarray(p, dtype=float), np.asarray(k, dtype=float)]

    p, k = _solved("care", (a, b, q, r), solve)
    return p, k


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
    p = _lyap(a.T, qq)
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
    p, k = _care(aa, bb, qq, rr)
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

    import scipy.optimize

    start = np.linalg.cholesky(np.sum(own, axis=0))[tril]
    best = scipy.optimize.minimize(cost, start, method="Nelder-Mead", options={"maxiter": 20000})
    p = unpack(best.x)
    margin = lyapunov_margin(mats, p, qq)
    if not margin < 0:
        raise DesignError(f"{name}: no common Lyapunov matrix found (margin {margin:.3g})")
    return p
