"""Peak-keeping decimation (min/max) and LTTB."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from flight.log.decimate import lttb, minmax


@settings(max_examples=60, deadline=None)
@given(arrays(np.float64, st.integers(5, 3000), elements=st.floats(-1e6, 1e6)), st.integers(1, 200))
def test_minmax_keeps_every_bucket_extreme(y: np.ndarray, n_buckets: int) -> None:
    t = np.arange(len(y), dtype=float)
    td, yd = minmax(t, y, n_buckets)
    assert len(td) <= max(len(y), 2 * n_buckets + 2)
    assert np.all(np.diff(td) > 0)  # time order, no duplicates
    assert yd.max() == y.max() and yd.min() == y.min()
    assert td[0] == 0 and td[-1] == len(y) - 1
    if len(y) > 2 * n_buckets:
        edges = np.linspace(0, len(y), n_buckets + 1).astype(int)
        for a, b in zip(edges[:-1], edges[1:]):
            inside = yd[(td >= a) & (td < b)]
            assert y[a:b].max() in inside and y[a:b].min() in inside


def test_minmax_keeps_a_single_spike_in_a_long_series() -> None:
    t = np.linspace(0, 3600, 360_001)
    y = np.sin(t / 100)
    y[123_457] = 50.0
    y[200_000] = np.nan
    td, yd = minmax(t, y, 500)
    assert len(td) <= 1002 and 50.0 in yd and np.isfinite(yd).all()
    tw, yw = minmax(t, y, 100, window=(1000.0, 1500.0))
    assert tw[0] >= 1000.0 and tw[-1] <= 1500.0 and len(tw) <= 202


def test_lttb_size_and_endpoints() -> None:
    t = np.linspace(0, 10, 10_000)
    y = np.sin(3 * t) + 0.01 * np.cos(200 * t)
    td, yd = lttb(t, y, 300)
    assert len(td) == 300 and td[0] == 0 and td[-1] == 10
    assert np.all(np.diff(td) > 0)
    # the shape is kept: interpolated decimated curve follows the original closely
    assert np.max(np.abs(np.interp(t, td, yd) - y)) < 0.15
    small_t, small_y = lttb(t[:50], y[:50], 300)
    assert len(small_t) == 50  # returned unchanged
