"""The HTML flight review renders in real headless Chromium: no page errors, sane time axis."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from flight.log import read_log
from flight.log.plots import plot


@pytest.mark.browser
@pytest.mark.slow
def test_ulog_review_html_renders(browser: Any, data_dir: Path, tmp_path: Path) -> None:
    log = read_log(data_dir / "ulog" / "sample_px4_events.ulg")
    out = tmp_path / "review.html"
    fig = plot(log, "flight", out)
    page = browser.new_page()
    try:
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(out.as_uri())
        page.wait_for_function(
            "document.querySelector('.js-plotly-plot')?._fullLayout", timeout=120_000
        )
        traces = page.evaluate("document.querySelector('.js-plotly-plot').data.length")
        x_range = page.evaluate("document.querySelector('.js-plotly-plot')._fullLayout.xaxis.range")
        shapes = page.evaluate(
            "document.querySelector('.js-plotly-plot')._fullLayout.shapes.length"
        )
    finally:
        page.close()
    assert errors == []
    assert traces == sum(len(panel.series) for panel in fig.panels)
    # the log's main topics span about 0..31 s (a stray ULog sample stamped 0 must not stretch it)
    assert -1.0 < x_range[0] < 1.0 and 30.0 < x_range[1] < 32.0
    assert shapes >= 2 * 3  # flight-mode shading on both columns
