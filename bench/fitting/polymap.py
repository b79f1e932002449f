"""Polynomial maps with their valid range, monotonic range and fit statistics (pure numpy/scipy).

The thesis fits inverse maps U(quantity): quadratic U1(T) (eq. 4.3) and cubic U2(M_x), U3(M_y),
U4(M_z) (eq. 4.4-4.6). The same least-squares fit gives the forward maps quantity(U).

Decision (docs/thesis-decisions.md #3): a map is valid only on the range its data cover
(``valid_range``) and where it is monotonic (``monotonic_range``: the largest interval inside the
valid range, around the median of the data, on which the derivative keeps one sign). Users of a map
evaluate it on the intersection of both and clamp the input to its edges outside
(``PolyMap.evaluate_clamped``); never extrapolate. Eq. 4.4 evaluated this way stops at its peak near
M = 1 N m, and eq. 4.6 is only used where the U4 sweep reached.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import stats

from flight.errors import CalibrationError


@dataclass(frozen=True, slots=True)
class PolyMap:
    """``output = sum(coefficients[i] * input**i)`` with its ranges and fit statistics.

    ``covariance`` is the coefficient covariance of the least-squares fit (ascending order) and
    ``dof`` its residual degrees of freedom; together they give the confidence band.
    """

    input: str
    output: str
    degree: int
    coefficients: tuple[float, ...]
    valid_range: tuple[float, float]
    monotonic_range: tuple[float, float]
    residual_rms: float
    r2: float
    n_points: int
    covariance: tuple[tuple[float, ...], ...] = ()
    dof: int = 0

    def __call__(self, x: ArrayLike) -> NDArray[np.float64]:
        return np.polynomial.polynomial.polyval(np.asarray(x, dtype=float), self.coefficients)

    @property
    def usable_range(self) -> tuple[float, float]:
        """valid_range intersected with monotonic_range."""
        lo = max(self.valid_range[0], self.monotonic_range[0])
        hi = min(self.valid_range[1], self.monotonic_range[1])
        return (lo, hi)

    def evaluate_clamped(self, x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Evaluate with the input clamped to :attr:`usable_range`; also says which were clamped."""
        xa = np.asarray(x, dtype=float)
        lo, hi = self.usable_range
        out_of_range = (xa < lo) | (xa > hi)
        return self(np.clip(xa, lo, hi)), out_of_range

    def band_halfwidth(self, x: ArrayLike, level: float = 0.95) -> NDArray[np.float64]:
        """Half-width of the pointwise confidence band of the fitted mean at ``x``."""
        if not self.covariance or self.dof <= 0:
            return np.full(np.shape(x), np.nan)
        xa = np.atleast_1d(np.asarray(x, dtype=float))
        vander = np.vander(xa, self.degree + 1, increasing=True)
        cov = np.asarray(self.covariance)
        var = np.einsum("ij,jk,ik->i", vander, cov, vander)
        t = stats.t.ppf(0.5 + level / 2.0, self.dof)
        return np.asarray(t * np.sqrt(np.maximum(var, 0.0))).reshape(np.shape(x))


def fit_polymap(
    x: ArrayLike, y: ArrayLike, degree: int, input_name: str, output_name: str
) -> PolyMap:
    """Least-squares polynomial ``y(x)`` of ``degree`` with ranges and statistics.

    Raises
    ------
    CalibrationError
        Fewer points than coefficients + 1, non-finite data, or no spread in ``x``.
    """
    xa = np.asarray(x, dtype=float).ravel()
    ya = np.asarray(y, dtype=float).ravel()
    if xa.shape != ya.shape:
        raise CalibrationError(f"fit {output_name}({input_name}): x and y lengths differ")
    good = np.isfinite(xa) & np.isfinite(ya)
    xa, ya = xa[good], ya[good]
    n, p = xa.size, degree + 1
    if n < p + 1:
        raise CalibrationError(
            f"fit {output_name}({input_name}): {n} finite points, need at least {p + 1}"
        )
    if np.ptp(xa) <= 0.0:
        raise CalibrationError(f"fit {output_name}({input_name}): all inputs equal {xa[0]}")
    vander = np.vander(xa, p, increasing=True)
    coef, *_ = np.linalg.lstsq(vander, ya, rcond=None)
    resid = ya - vander @ coef
    dof = n - p
    ss_res = float(resid @ resid)
    ss_tot = float(((ya - ya.mean()) ** 2).sum())
    s2 = ss_res / dof
    cov = s2 * np.linalg.pinv(vander.T @ vander)
    valid = (float(xa.min()), float(xa.max()))
    return PolyMap(
        input=input_name,
        output=output_name,
        degree=degree,
        coefficients=tuple(float(c) for c in coef),
        valid_range=valid,
        monotonic_range=monotonic_range(coef, valid, float(np.median(xa))),
        residual_rms=float(np.sqrt(ss_res / n)),
        r2=1.0 - ss_res / ss_tot if ss_tot > 0 else 1.0,
        n_points=int(n),
        covariance=tuple(tuple(float(v) for v in row) for row in cov),
        dof=int(dof),
    )


def monotonic_range(
    coefficients: Sequence[float], valid: tuple[float, float], anchor: float
) -> tuple[float, float]:
    """Largest interval inside ``valid`` containing ``anchor`` where the polynomial is monotonic.

    The derivative's real roots inside ``valid`` split it; the piece holding ``anchor`` wins.
    """
    deriv = np.polynomial.polynomial.polyder(np.asarray(coefficients, dtype=float))
    lo, hi = valid
    cuts = [lo, hi]
    if deriv.size and np.any(deriv != 0):
        for r in np.polynomial.polynomial.polyroots(deriv):
            if abs(r.imag) < 1e-12 and lo < r.real < hi:
                cuts.append(float(r.real))
    cuts.sort()
    anchor = min(max(anchor, lo), hi)
    # stop just short of an extremum so the derivative is strictly of one sign on the range
    eps = 1e-6 * (hi - lo)
    for a, b in zip(cuts[:-1], cuts[1:]):
        if a <= anchor <= b:
            return (a + eps if a > lo else a, b - eps if b < hi else b)
    return (lo, hi)


def from_coefficients(
    coefficients: Sequence[float],
    valid_range: tuple[float, float],
    input_name: str,
    output_name: str,
) -> PolyMap:
    """A map from printed coefficients (e.g. the thesis's eq. 4.3-4.6), without statistics."""
    coef = tuple(float(c) for c in coefficients)
    mid = 0.5 * (valid_range[0] + valid_range[1])
    return PolyMap(
        input=input_name,
        output=output_name,
        degree=len(coef) - 1,
        coefficients=coef,
        valid_range=valid_range,
        monotonic_range=monotonic_range(coef, valid_range, mid),
        residual_rms=float("nan"),
        r2=float("nan"),
        n_points=0,
    )


THESIS_MAPS: dict[str, PolyMap] = {
    # eq. 4.3: U1(T), T in [0, 71] N
    "U1": from_coefficients((0.0982, 0.0195, -0.000111), (0.0, 71.0), "thrust_n", "u1"),
    # eq. 4.4: U2(M_x^P), M in [-1.5, 1.5] N m
    "U2": from_coefficients((-0.00515, 0.737, 0.00581, -0.237), (-1.5, 1.5), "moment_x_nm", "u2"),
    # eq. 4.5: U3(M_y^P), M in [-1.5, 1.5] N m
    "U3": from_coefficients((-0.0284, 0.588, 0.0173, -0.119), (-1.5, 1.5), "moment_y_nm", "u3"),
    # eq. 4.6: U4(M_z^P), M in [-0.6, 0.6] N m; printed "6.7110^{-3}" is 6.71e-3
    # (docs/thesis-decisions.md #4)
    "U4": from_coefficients((6.71e-3, 1.56, -0.0624, -0.435), (-0.6, 0.6), "moment_z_nm", "u4"),
}
"""The thesis's maps, eq. 4.3-4.6 (the numbers the simulated stand must reproduce)."""


def anchored_at_origin(m: PolyMap) -> PolyMap:
    """The map shifted along its input so that it passes through (0, 0).

    Decision (docs/thesis-decisions.md #1, constants of eq. 4.4-4.6): Alg. 4.2.2-4.2.4 measure the
    *net* moment against the same U1 with the moment input at zero, so every run of them gives
    M(U = 0) = 0 and an inverse map through the origin. The printed constants (-0.00515, -0.0284,
    6.71e-3) are biases of the thesis's hand readings; the flight model (``flight/model/mixer.py``)
    therefore makes zero input give zero moment, with its moment maps = the thesis's shifted along M
    to pass through the origin. This is that shift: ``p_new(x) = p(x + x0)`` with ``p(x0) = 0``;
    comparisons with the thesis use it for U2..U4 (and report the unshifted difference too).
    """
    poly = np.polynomial.Polynomial(m.coefficients)
    roots = [float(r.real) for r in np.asarray(poly.roots(), dtype=complex) if abs(r.imag) < 1e-9]
    lo, hi = m.usable_range
    inside = [r for r in roots if lo <= r <= hi] or roots
    x0 = min(inside, key=abs)
    shifted = poly(np.polynomial.Polynomial([x0, 1.0]))
    coef = tuple(float(c) for c in shifted.coef) + (0.0,) * (m.degree + 1 - len(shifted.coef))
    rng = (m.valid_range[0] - x0, m.valid_range[1] - x0)
    return from_coefficients(coef, rng, m.input, m.output)
