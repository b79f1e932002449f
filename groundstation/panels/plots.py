"""Live plots of commanded (red) against measured (black) in the layout of the thesis's Fig. 5.1-5.4.

Longitudinal (Fig. 5.1, 5.3): x, z, theta. Lateral (Fig. 5.2, 5.4): y, phi, psi. uPlot with a plain
numeric x axis (``"time": False``; its default is Unix time) in seconds before the newest sample,
over a fixed range. Every update resends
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


def split_runs(cmd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The commanded trace as two series, alternate runs (finite stretches) in each.

    uPlot joins a line across NaN (only ``null`` breaks it, and viser sends float64 arrays), so a
    trace with NaN between two flights is drawn as a straight line across the gap
    (docs/facts.md "uPlot draws across NaN"). With consecutive runs in different series nothing
    joins them; both are drawn alike.
    """
    finite = np.isfinite(cmd)
    starts = finite & ~np.concatenate(([False], finite[:-1]))
    run = np.cumsum(starts)  # 1, 2, 3 ... over each finite stretch
    odd = finite & (run % 2 == 1)
    even = finite & (run % 2 == 0)
    return np.where(odd, cmd, np.nan), np.where(even, cmd, np.nan)


def plot_data(series: PlotSeries, channel: str, scale: float) -> tuple[np.ndarray, ...]:
    """(t, measured, commanded, commanded of alternate runs) arrays for one chart, t in seconds
    before the newest sample.

    At least 2 points (uPlot needs a range). The x axis is relative (the newest sample at 0) so a
    fixed x range (:func:`x_range`) always holds the data: see :class:`Chart` for why the range is
    fixed.
    """
    if len(series) < 2:
        z = np.zeros(2)
        return np.array([-1.0, 0.0]), z, np.full(2, np.nan), np.full(2, np.nan)
    meas, cmd = series.channel(channel)
    first, second = split_runs(cmd * scale)
    return series.t_s - series.t_s[-1], meas * scale, first, second


def x_range(window_s: float | None, t: np.ndarray) -> tuple[float, float]:
    """The chart's fixed x range: the window, or for the whole flight the span rounded up on a
    1-2-5 grid (at least 10 s), so the chart is rebuilt only when the flight outgrows it."""
    if window_s is not None:
        return (-window_s, 0.0)
    span = max(float(t[-1] - t[0]) if t.size else 0.0, 10.0)
    mag = 10.0 ** math.floor(math.log10(span))
    nice = next(m * mag for m in (1.0, 2.0, 5.0, 10.0) if m * mag >= span)
    return (-nice, 0.0)


def legend_text(label: str, data: tuple[np.ndarray, ...]) -> str:
    """The latest values under a chart ("--" for a series with no value yet)."""
    unit = label[label.rfind("(") + 1 : -1] if label.endswith(")") else ""

    def last(a: np.ndarray) -> str:
        finite = a[np.isfinite(a)]
        return f"{finite[-1]:.3f} {unit}".rstrip() if finite.size else "--"

    commanded = np.fmax(data[2], data[3])  # one of the two is NaN at every point
    return f"latest: measured (black) **{last(data[1])}**, commanded (red) **{last(commanded)}**"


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
    {"label": "t − now (s)"},
    {"label": "measured", "stroke": "black", "width": 1.5},
    {"label": "commanded", "stroke": "red", "width": 1.5},
    {"label": "(next run)", "stroke": "red", "width": 1.5},
)


class Chart:
    """One uPlot chart with a legend line of the latest values under it.

    Both axes have fixed ranges given in ``scales``; the chart is rebuilt (same place) when a range
    must change, since changing ``scales`` of a live viser uPlot breaks its x axis (viser 1.1).
    The x range is fixed (and the data relative to the newest sample) because viser 1.1.1's
    automatic x range can stay beside the data for good: docs/facts.md "viser uPlot stale x range".
    uPlot's own legend shows values only under the pointer ("--" otherwise), so it shows the
    labels alone (``live: False``) and the markdown line the latest values.
    """

    def __init__(
        self,
        ctx: ClientContext,
        container: Any,
        channel: str,
        label: str,
        scale: float,
        order: float,
        data: Any,
        window_s: float | None = 30.0,
    ) -> None:
        self.ctx, self.container, self.channel, self.label = ctx, container, channel, label
        self.scale, self.order, self.window_s = scale, order, window_s
        self.range = y_range(data[1], data[2], data[3])
        self.xrange = x_range(window_s, data[0])
        self.handle = self._add(data)
        with container:
            self.legend = ctx.client.gui.add_markdown(legend_text(label, data), order=order + 0.5)

    def _add(self, data: Any) -> Any:
        with self.container:
            return self.ctx.client.gui.add_uplot(
                data=data,
                series=SERIES,
                title=self.label,
                scales={
                    "x": {"time": False, "auto": False, "range": list(self.xrange)},
                    "y": {"auto": False, "range": list(self.range)},
                },
                # a y axis wide enough for "-0.025" (uPlot's default clips the minus sign)
                axes=({**AXIS, "scale": "x"}, {**AXIS, "scale": "y", "size": 60}),
                legend={"show": True, "live": False},
                height=170,
                order=self.order,
            )

    def update(self, series: PlotSeries) -> None:
        data = plot_data(series, self.channel, self.scale)
        wanted = y_range(data[1], data[2], data[3])
        wanted_x = x_range(self.window_s, series.t_s)
        if needs_new_range(self.range, wanted) or wanted_x != self.xrange:
            self.range, self.xrange = wanted, wanted_x
            self.handle.remove()
            self.handle = self._add(data)
        else:
            self.handle.data = data
        text = legend_text(self.label, data)
        if self.legend.content != text:
            self.legend.content = text

    def remove(self) -> None:
        self.handle.remove()
        self.legend.remove()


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
                chart.remove()
            self.charts = self._new_charts()

    def _new_charts(self) -> list[Chart]:
        window_s = WINDOWS[self.window.value]
        series = self.ctx.station.history.series(window_s, self.max_points)
        return [
            Chart(
                self.ctx,
                self.tab,
                channel,
                label,
                scale,
                float(k + 1),
                plot_data(series, channel, scale),
                window_s,
            )
            for k, (channel, label, scale) in enumerate(self.layouts[self.figure.value])
        ]

    def update(self, force: bool = False) -> None:
        history = self.ctx.station.history
        if history.revision == self._revision and not force:
            return
        self._revision = history.revision
        window_s = WINDOWS[self.window.value]
        series = history.series(window_s, self.max_points)
        with self._lock, self.ctx.client.atomic():
            for chart in self.charts:
                chart.window_s = window_s
                chart.update(series)
