"""Live plots of commanded (red) against measured (black) in the layout of the thesis's Fig. 5.1-5.4.

Longitudinal (Fig. 5.1, 5.3): x, z, theta. Lateral (Fig. 5.2, 5.4): y, phi, psi. uPlot with a plain
numeric x axis (``scales={"x": {"time": False}}``; its default is Unix time). Every update resends
the arrays, so the points per series are bounded (``max_points``) and updates are skipped when no
new sample arrived: that bounds the bytes per browser whatever the flight length.
"""

from __future__ import annotations

import math
import threading
from typing import Any

import numpy as np
from viser import uplot

from groundstation.panels.common import ClientContext
from groundstation.services.telemetry import PlotSeries

#: (tab, [(channel, label, scale to display units)])
LAYOUT = (
    (
        "Longitudinal (Fig. 5.1/5.3)",
        (
            ("x", "x north (m)", 1.0),
            ("z", "z down (m)", 1.0),
            ("pitch", "θ pitch (deg)", 180 / math.pi),
        ),
    ),
    (
        "Lateral (Fig. 5.2/5.4)",
        (
            ("y", "y east (m)", 1.0),
            ("roll", "φ roll (deg)", 180 / math.pi),
            ("yaw", "ψ yaw (deg)", 180 / math.pi),
        ),
    ),
)
WINDOWS = {"last 30 s": 30.0, "last 2 min": 120.0, "whole flight": None}


def plot_data(
    series: PlotSeries, channel: str, scale: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, measured, commanded) arrays for one chart; at least 2 points (uPlot needs a range)."""
    if len(series) < 2:
        z = np.zeros(2)
        return np.array([0.0, 1.0]), z, np.full(2, np.nan)
    meas, cmd = series.channel(channel)
    return series.t_s, meas * scale, cmd * scale


def y_range(*arrays: np.ndarray) -> tuple[float, float]:
    """A padded y range over the finite values, rounded out to a 1-2-5 grid.

    The range is given to uPlot explicitly: its autoscale turns NaN (which marks "nothing
    commanded") into an empty chart. Rounding makes the range change rarely.
    """
    finite = np.concatenate([a[np.isfinite(a)] for a in arrays])
    if finite.size == 0:
        return (-1.0, 1.0)
    lo, hi = float(finite.min()), float(finite.max())
    span = max(hi - lo, 0.1 * max(abs(lo), abs(hi)), 0.2)
    raw = span / 4
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1.0, 2.0, 5.0, 10.0) if m * mag >= raw)
    return (
        math.floor((lo - 0.05 * span) / step) * step,
        math.ceil((hi + 0.05 * span) / step) * step,
    )


def needs_new_range(current: tuple[float, float], wanted: tuple[float, float]) -> bool:
    """Rebuild only when the data leaves the range or fills under a quarter of it."""
    outside = wanted[0] < current[0] or wanted[1] > current[1]
    too_wide = (wanted[1] - wanted[0]) < 0.25 * (current[1] - current[0])
    return outside or too_wide


AXIS: uplot.Axis = {
    "grid": {"show": True, "stroke": "#e6e6e6", "width": 1},
    "ticks": {"show": False},
}
"""uPlot's look (given axes replace its defaults): light grid lines, no tick marks."""

SERIES: tuple[uplot.Series, ...] = (
    {"label": "t (s)"},
    {"label": "measured", "stroke": "black", "width": 1.5},
    {"label": "commanded", "stroke": "red", "width": 1.5},
)


class Chart:
    """One uPlot chart; rebuilt (same place) when its y range must change, since changing
    ``scales`` of a live viser uPlot breaks its x axis (viser 1.1)."""

    def __init__(
        self,
        ctx: ClientContext,
        container: Any,
        channel: str,
        label: str,
        scale: float,
        order: float,
        data: Any,
    ) -> None:
        self.ctx, self.container, self.channel, self.label = ctx, container, channel, label
        self.scale, self.order = scale, order
        self.range = y_range(data[1], data[2])
        self.handle = self._add(data)

    def _add(self, data: Any) -> Any:
        with self.container:
            return self.ctx.client.gui.add_uplot(
                data=data,
                series=SERIES,
                title=self.label,
                scales={"x": {"time": False}, "y": {"auto": False, "range": list(self.range)}},
                # a y axis wide enough for "-0.025" (uPlot's default clips the minus sign)
                axes=({**AXIS, "scale": "x"}, {**AXIS, "scale": "y", "size": 60}),
                legend={"show": True},
                height=170,
                order=self.order,
            )

    def update(self, series: PlotSeries) -> None:
        data = plot_data(series, self.channel, self.scale)
        wanted = y_range(data[1], data[2])
        if needs_new_range(self.range, wanted):
            self.range = wanted
            self.handle.remove()
            self.handle = self._add(data)
        else:
            self.handle.data = data


class PlotsPanel:
    """The right-hand panel: a figure selector (Fig. 5.1/5.3 or 5.2/5.4), a window, three charts.

    Only the chosen figure's charts exist in the page: a hidden tab's charts would still be sent
    and redrawn 10 times a second (viser does not tell the server which tab is shown), which
    doubled the bytes per browser and the page's plotting work.
    """

    def __init__(self, ctx: ClientContext, max_points: int = 200) -> None:
        self.ctx = ctx
        self.max_points = max_points
        gui = ctx.client.gui
        self.panel = gui.add_panel()
        self.layouts = dict(LAYOUT)
        # a viser panel takes content through tabs only: one tab, the figure chosen inside it
        self.tab = self.panel.add_tab("Live plots")
        with self.tab:
            self.figure = gui.add_dropdown(
                "Figure", list(self.layouts), initial_value=LAYOUT[0][0], order=0
            )
            self.window = gui.add_dropdown(
                "Window", list(WINDOWS), initial_value="last 30 s", order=0.5
            )
        # docked and sized before the charts exist, so each is created at its final width
        self.panel.dock_right()
        self.panel.set_width(460)
        self.charts: list[Chart] = []
        self._revision = -1
        self._lock = threading.Lock()  # the figure callback and the update loop are two threads
        self._build_charts()
        self.figure.on_update(lambda _: self._build_charts())
        self.window.on_update(lambda _: self.update(force=True))

    def _build_charts(self) -> None:
        with self._lock:
            for chart in self.charts:
                chart.handle.remove()
            self.charts = self._new_charts()

    def _new_charts(self) -> list[Chart]:
        series = self.ctx.station.history.series(WINDOWS[self.window.value], self.max_points)
        return [
            Chart(
                self.ctx,
                self.tab,
                channel,
                label,
                scale,
                float(k + 1),
                plot_data(series, channel, scale),
            )
            for k, (channel, label, scale) in enumerate(self.layouts[self.figure.value])
        ]

    def update(self, force: bool = False) -> None:
        history = self.ctx.station.history
        if history.revision == self._revision and not force:
            return
        self._revision = history.revision
        series = history.series(WINDOWS[self.window.value], self.max_points)
        with self._lock, self.ctx.client.atomic():
            for chart in self.charts:
                chart.update(series)
