"""The live plots' data preparation: relative x over a fixed range, runs split, latest values."""

from __future__ import annotations

import numpy as np

from groundstation.panels.plots import legend_text, plot_data, split_runs, x_range
from groundstation.services.telemetry import TelemetryHistory

NAN = np.nan


def test_split_runs_puts_consecutive_runs_in_different_series() -> None:
    cmd = np.array([1.0, 1.0, NAN, NAN, 2.0, 2.0, NAN, 3.0])
    first, second = split_runs(cmd)
    np.testing.assert_array_equal(first, [1.0, 1.0, NAN, NAN, NAN, NAN, NAN, 3.0])
    np.testing.assert_array_equal(second, [NAN, NAN, NAN, NAN, 2.0, 2.0, NAN, NAN])


def test_plot_data_is_relative_to_the_newest_sample_and_inside_the_range() -> None:
    history = TelemetryHistory()
    for k in range(200):
        history.append(1000.0 + 0.1 * k, np.full(6, 0.5), np.full(6, 1.0) if k > 100 else None)
    series = history.series(30.0, 300)
    t, meas, first, second = plot_data(series, "z", 1.0)
    assert t[-1] == 0.0 and abs(t[0] + 19.9) < 1e-9
    lo, hi = x_range(30.0, series.t_s)
    assert (lo, hi) == (-30.0, 0.0) and lo <= t.min() and t.max() <= hi
    assert np.all(np.isnan(second)) and np.isfinite(first[-1])


def test_whole_flight_range_grows_in_steps() -> None:
    assert x_range(None, np.array([0.0, 3.0])) == (-10.0, 0.0)
    assert x_range(None, np.array([0.0, 13.0])) == (-20.0, 0.0)
    assert x_range(None, np.array([5.0, 130.0])) == (-200.0, 0.0)


def test_legend_shows_the_latest_finite_values_with_units() -> None:
    data = (
        np.array([-1.0, 0.0]),
        np.array([0.25, 0.5]),
        np.array([1.0, NAN]),
        np.array([NAN, 2.0]),
    )
    assert legend_text("z down (m)", data) == (
        "latest: measured (black) **0.500 m**, commanded (red) **2.000 m**"
    )
    none = (np.array([-1.0, 0.0]), np.array([0.0, 0.0]), np.full(2, NAN), np.full(2, NAN))
    assert "commanded (red) **--**" in legend_text("θ pitch (deg)", none)
