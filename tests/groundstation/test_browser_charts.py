"""In real Chromium: the live charts are never blank while data arrives, over many page loads.

Each chart is read from the page itself: the uPlot instance viser registers for tests
(``window.__viserTestpoints.uplots``: its x scale and data) and the pixels of its canvas inside the
plotting area (the measured trace is drawn black on a light grid).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterator
from typing import Any

import numpy as np
import pytest
from gcs_helpers import serving, wait_until

from groundstation.panels.app import GcsServer
from groundstation.services.station import Station, StationConfig

pytestmark = [pytest.mark.browser, pytest.mark.slow]

PAGE_LOADS = 20

#: Per chart: its x scale, the x range of its data, how many measured points fall inside both
#: scales, and how many dark pixels its canvas has inside the plotting area.
READ_CHARTS = """() => Object.values((window.__viserTestpoints || {}).uplots || {}).map(tp => {
  const u = tp.chart, x = u.data[0], y = u.data[1];
  const sx = u.scales.x, sy = u.scales.y;
  let inside = 0;
  for (let i = 0; i < x.length; i++) {
    if (Number.isFinite(y[i]) && x[i] >= sx.min && x[i] <= sx.max && y[i] >= sy.min && y[i] <= sy.max) inside++;
  }
  const b = u.bbox;
  const img = u.ctx.getImageData(b.left, b.top, b.width, b.height).data;
  let dark = 0;
  for (let i = 0; i < img.length; i += 4) {
    if (img[i + 3] > 128 && img[i] < 90 && img[i + 1] < 90 && img[i + 2] < 90) dark++;
  }
  return {title: u.root.querySelector('.u-title')?.textContent || '', xmin: sx.min, xmax: sx.max,
          x0: x[0], x1: x[x.length - 1], n: x.length, inside: inside, dark: dark,
          bbox: [b.left, b.top, b.width, b.height], canvas: [u.ctx.canvas.width, u.ctx.canvas.height]};
})"""


@pytest.fixture(scope="module")
def gcs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    """The embedded simulated vehicle streams its (disarmed) state: data arrives all the time."""
    with serving(Station(StationConfig(record_dir=tmp_path_factory.mktemp("flights")))) as server:
        yield server


def blank_charts(charts: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Charts whose x scale misses the data, or with no measured point or line drawn."""
    return [
        c
        for c in charts
        if c["xmin"] is None
        or c["xmax"] is None
        or c["xmax"] < c["x0"]
        or c["xmin"] > c["x1"]
        or c["inside"] < 2
        or c["dark"] < 20
    ]


@pytest.mark.timeout(1200)  # 20 page loads of software-rendered WebGL on a loaded 2-core machine
def test_no_chart_is_blank_over_many_page_loads(browser: Any, gcs: GcsServer) -> None:
    history = gcs.station.history
    wait_until(lambda: len(history) > 10, 30, "telemetry samples from the simulated vehicle")
    failures = []
    for load in range(PAGE_LOADS):
        page = browser.new_page(viewport={"width": 1280, "height": 800})
        try:
            page.set_default_timeout(60_000)
            page.goto(gcs.url)
            page.wait_for_function(
                "() => Object.keys((window.__viserTestpoints || {}).uplots || {}).length >= 3",
                timeout=90_000,
            )
            before = history.revision
            time.sleep(1.5)  # several plot updates (10 Hz) reach the page
            assert history.revision > before, "no data arrived while the page was open"
            # a chart rebuilt for a new y range is blank until its first draw: blank means blank
            # in each of three reads 0.3 s apart (the fault this guards against lasts for good)
            reads = []
            for _ in range(3):
                charts = page.evaluate(READ_CHARTS)
                assert len(charts) == 3, charts
                reads.append(blank_charts(charts))
                time.sleep(0.3)
            blank = reads[-1] if all(reads) else []
            if any(reads):
                print(f"page load {load}: blank in some reads: {reads}", file=sys.stderr)
            if blank:
                failures.append((load, blank))
            print(f"page load {load}: {len(blank)} blank chart(s)", file=sys.stderr)
        finally:
            page.close()
    assert not failures, f"{len(failures)}/{PAGE_LOADS} page loads had a blank chart: {failures}"


@pytest.fixture(scope="module")
def quiet_gcs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    """No vehicle: the test writes the history itself (two runs with a gap between them)."""
    station = Station(StationConfig(record_dir=tmp_path_factory.mktemp("flights")))
    with serving(station, vehicle=False) as server:
        yield server


#: Red (commanded) pixels per chart in the plotting-area columns of the given x values.
RED_COLUMNS = """(xs) => Object.values(window.__viserTestpoints.uplots).map(tp => {
  const u = tp.chart, b = u.bbox;
  return [u.root.querySelector('.u-title')?.textContent || '', xs.map(xv => {
    const px = Math.round(u.valToPos(xv, 'x', true));
    const img = u.ctx.getImageData(px, b.top, 1, b.height).data;
    let red = 0;
    for (let i = 0; i < img.length; i += 4) {
      if (img[i + 3] > 128 && img[i] > 180 && img[i + 1] < 110 && img[i + 2] < 110) red++;
    }
    return red;
  })];
})"""


def test_commanded_trace_breaks_between_runs_and_legends_show_latest(
    browser: Any, quiet_gcs: GcsServer
) -> None:
    history = quiet_gcs.station.history
    # 30 s at 50 Hz: a run commanding z = -1 m (0-10 s), nothing commanded (10-20 s), a run
    # commanding z = -0.5 m (20-30 s); the vehicle measured at z = -0.2 m throughout
    for k in range(1501):
        t = k * 0.02
        measured = np.array([0.0, 0.0, -0.2, 0.0, 0.0, 0.0])
        commanded = None
        if t < 10.0 or t >= 20.0:
            commanded = np.array([0.0, 0.0, -1.0 if t < 10.0 else -0.5, 0.0, 0.0, 0.0])
        history.append(t, measured, commanded)
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    try:
        page.set_default_timeout(60_000)
        page.goto(quiet_gcs.url)
        page.wait_for_function(
            "() => Object.keys((window.__viserTestpoints || {}).uplots || {}).length >= 3",
            timeout=90_000,
        )
        # the z chart's legend line: the newest measured and commanded values
        legend = page.locator("p", has_text="latest: measured (black)").nth(1)
        wait_until(
            lambda: "-0.200 m" in legend.inner_text() and "-0.500 m" in legend.inner_text(),
            30,
            lambda: f"the z legend with the latest values: {legend.inner_text()!r}",
        )
        time.sleep(0.5)
        # x is seconds before the newest sample (t = 30 s): run 1 at -30..-20, gap -20..-10
        columns = dict(page.evaluate(RED_COLUMNS, [-25.0, -17.0, -15.0, -13.0, -5.0]))
        z = columns["z down (m)"]
        assert z[0] > 0 and z[4] > 0, f"both runs drawn: {z}"
        assert z[1:4] == [0, 0, 0], f"nothing red across the gap between the runs: {z}"
    finally:
        page.close()
