"""Decimation for plotting long series without losing peaks (pure numpy).

* :func:`minmax` splits the window into ``n_buckets`` equal-count buckets and keeps the first
  minimum and maximum of each (in time order): every spike survives, and the drawn envelope is
  the true one. Output has at most ``2 * n_buckets`` points.
* :func:`lttb` is Largest-Triangle-Three-Buckets (Steinarsson 2013): ``n_out`` points chosen to keep
  the visual shape; smoother looking than min/max, but it may drop a peak inside a bucket.

Both keep the first and last sample, accept NaN (NaN samples are dropped first) and return the
input unchanged when it is already small enough. ``window`` crops to ``t0 <= t <= t1`` first
(zooming re-decimates the visible part only).
"""

from __future__ import annotations

import numpy as np


def _prepare(
    t: np.ndarray, y: np.ndarray, window: tuple[float, float] | None
) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.shape != y.shape:
        raise ValueError(f"t has shape {t.shape} but y has shape {y.shape}; expected equal")
    if window is not None:
        lo, hi = np.searchsorted(t, [window[0], window[1]], side="left")
        hi = np.searchsorted(t, window[1], side="right")
        t, y = t[lo:hi], y[lo:hi]
    good = np.isfinite(y)
    if not good.all():
        t, y = t[good], y[good]
    return t, y


def minmax(
    t: np.ndarray, y: np.ndarray, n_buckets: int, window: tuple[float, float] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Peak-keeping min/max decimation to at most ``2 * n_buckets`` points."""
    t, y = _prepare(t, y, window)
    n = len(t)
    if n <= 2 * n_buckets or n_buckets < 1:
        return t, y
    edges = np.linspace(0, n, n_buckets + 1).astype(np.int64)
    starts = edges[:-1]
    # reduceat over contiguous buckets: argmin/argmax through min/max values then first match
    mins = np.minimum.reduceat(y, starts)
    maxs = np.maximum.reduceat(y, starts)
    bucket = np.repeat(np.arange(n_buckets), np.diff(edges))
    is_min = y == mins[bucket]
    is_max = y == maxs[bucket]
    first_min = _first_true_per_bucket(is_min, bucket, n_buckets)
    first_max = _first_true_per_bucket(is_max, bucket, n_buckets)
    keep = np.unique(np.concatenate(([0, n - 1], first_min, first_max)))
    return t[keep], y[keep]


def _first_true_per_bucket(mask: np.ndarray, bucket: np.ndarray, n_buckets: int) -> np.ndarray:
    idx = np.flatnonzero(mask)
    b = bucket[idx]
    first = np.r_[True, b[1:] != b[:-1]]
    return idx[first]


def lttb(
    t: np.ndarray, y: np.ndarray, n_out: int, window: tuple[float, float] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Largest-Triangle-Three-Buckets down-sampling to ``n_out`` points (n_out >= 3)."""
    t, y = _prepare(t, y, window)
    n = len(t)
    if n <= n_out or n_out < 3:
        return t, y
    edges = np.linspace(1, n - 1, n_out - 1).astype(np.int64)  # n_out - 2 inner buckets
    keep = np.empty(n_out, dtype=np.int64)
    keep[0], keep[-1] = 0, n - 1
    a = 0
    for i in range(n_out - 2):
        lo, hi = edges[i], edges[i + 1]
        if i + 2 < len(edges):
            nlo, nhi = edges[i + 1], edges[i + 2]
            avg_t, avg_y = t[nlo:nhi].mean(), y[nlo:nhi].mean()
        else:
            avg_t, avg_y = t[-1], y[-1]
        bt, by = t[lo:hi], y[lo:hi]
        area = np.abs((t[a] - avg_t) * (by - y[a]) - (t[a] - bt) * (avg_y - y[a]))
        a = lo + int(np.argmax(area))
        keep[i + 1] = a
    return t[keep], y[keep]
