"""One polynomial map ``output(input)`` with its valid range, monotonic range and confidence band.

Pure math (numpy, scipy.stats): the calibration file format (:mod:`flight.control.calibration_file`) reads and
writes these, the bench fits them (:mod:`bench.fitting.polymap`), the controllers evaluate them
(:mod:`flight.control.thrust_maps`). Coefficients are in ascending powers of the input.

Decision (docs/thesis-decisions.md #3): a map is valid only on the range its data cover (``valid_range``) and
where it is monotonic (``monotonic_range``: the largest interval inside the valid range, around
the median of the data, on which the derivative keeps one sign). A map is evaluated only on the
intersection of both (:attr:`PolyMap.domain`); outside it the input is clamped to the nearest edge
and reported (:attr:`MapValue.clamped`), never extrapolated.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from flight.errors import CalibrationError


@dataclass(frozen=True, slots=True)
class MapValue:
    """One evaluation: the input actually used, the output, and whether it was clamped."""

    input_value: float
    u: float
    clamped: bool


@dataclass(frozen=True, slots=True)
class PolyMap:
    """``output = sum(coefficients[i] * input**i)`` with its ranges and fit statistics.

    ``covariance`` is the coefficient covariance of the least-squares fit (ascending order) and
    ``dof`` its residual degrees of freedom; together they give the confidence band. Maps from
    printed coefficients have no statistics (``n_points == 0``, ``r2`` and RMS NaN).
    """

    name: str
    input: str
    output: str
    coefficients: tuple[float, ...]
    valid_range: tuple[float, float]
    monotonic_range: tuple[float, float]
    residual_rms: float = math.nan
    r2: float = math.nan
    n_points: int = 0
    covariance: tuple[tuple[float, ...], ...] = ()
    dof: int = 0

    @property
    def degree(self) -> int:
        return len(self.coefficients) - 1

    @property
    def domain(self) -> tuple[float, float]:
        """Where the map may be used: valid_range intersected with monotonic_range."""
        return (
            max(self.valid_range[0], self.monotonic_range[0]),
            min(self.valid_range[1], self.monotonic_range[1]),
        )

    def __call__(self, x: ArrayLike) -> NDArray[np.float64]:
        """The polynomial itself, vectorized (no range handling)."""
        return np.polynomial.polynomial.polyval(np.asarray(x, dtype=float), self.coefficients)

    def raw(self, x: float) -> float:
        """The polynomial at one point (Horner; no range handling)."""
        acc = 0.0
        for c in reversed(self.coefficients):
            acc = acc * x + c
        return acc

    def evaluate(self, x: float, strict: bool = False) -> MapValue:
        """Map ``x``; outside :attr:`domain` clamp to its edge and report (or raise if strict)."""
        lo, hi = self.domain
        if not math.isfinite(x):
            raise CalibrationError(f"map {self.name}: input {self.input}={x} is not finite")
        if lo <= x <= hi:
            return MapValue(x, self.raw(x), False)
        if strict:
            raise CalibrationError(
                f"map {self.name}: {self.input}={x:.4g} outside its domain [{lo:.4g}, {hi:.4g}]"
            )
        edge = lo if x < lo else hi
        return MapValue(edge, self.raw(edge), True)

    def evaluate_clamped(self, x: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        """Vectorized :meth:`evaluate`: outputs with the input clamped, and which were clamped."""
        xa = np.asarray(x, dtype=float)
        lo, hi = self.domain
        return self(np.clip(xa, lo, hi)), (xa < lo) | (xa > hi)

    def inverse(self, u: float) -> float:
        """The input that gives ``u`` (clamped to the domain's image); for tests and models."""
        lo, hi = self.domain
        u_lo, u_hi = self.raw(lo), self.raw(hi)
        increasing = u_hi > u_lo
        if (u <= u_lo) == increasing:
            return lo
        if (u >= u_hi) == increasing:
            return hi
        a, b = lo, hi
        for _ in range(80):  # bisection: the map is strictly monotonic on the domain
            mid = 0.5 * (a + b)
            if (self.raw(mid) < u) == increasing:
                a = mid
            else:
                b = mid
        return 0.5 * (a + b)

    def is_monotonic_on(self, lo: float, hi: float, n: int = 401) -> bool:
        """Whether the derivative keeps one strict sign on ``[lo, hi]`` (sampled at ``n`` points)."""
        deriv = np.polynomial.Polynomial(self.coefficients).deriv()(np.linspace(lo, hi, n))
        return bool(np.all(deriv > 0) or np.all(deriv < 0))

    def band_halfwidth(self, x: ArrayLike, level: float = 0.95) -> NDArray[np.float64]:
        """Half-width of the pointwise confidence band of the fitted mean at ``x``."""
        if not self.covariance or self.dof <= 0:
            return np.full(np.shape(x), np.nan)
        xa = np.atleast_1d(np.asarray(x, dtype=float))
        vander = np.vander(xa, self.degree + 1, increasing=True)
        cov = np.asarray(self.covariance)
        var = np.einsum("ij,jk,ik->i", vander, cov, vander)
        from scipy import stats  # on demand: scipy.stats costs ~0.5 s to import

        t = stats.t.ppf(0.5 + level / 2.0, self.dof)
        return np.asarray(t * np.sqrt(np.maximum(var, 0.0))).reshape(np.shape(x))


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
    name: str,
    coefficients: Sequence[float],
    valid_range: tuple[float, float],
    input_name: str,
    output_name: str,
) -> PolyMap:
    """A map from printed coefficients (e.g. the thesis's eq. 4.3-4.6), without statistics."""
    coef = tuple(float(c) for c in coefficients)
    mid = 0.5 * (valid_range[0] + valid_range[1])
    return PolyMap(
        name=name,
        input=input_name,
        output=output_name,
        coefficients=coef,
        valid_range=valid_range,
        monotonic_range=monotonic_range(coef, valid_range, mid),
    )
