"""Live plots of commanded (red) against measured (black) in the layout of the thesis's Fig. 5.1-5.4.

Longitudinal (Fig. 5.1, 5.3): x, z, theta. Lateral (Fig. 5.2, 5.4): y, phi, psi. uPlot with a plain
numeric x axis (``scales={"x": {"time": False}}``; its default is Unix time). Every update resends
the arrays, so the points per series are bounded (``max_points``) and updates are skipped when no
new sample arrived: that bounds the bytes per browser whatever the flight length.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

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


class PlotsPanel:
    def __init__(self, ctx: ClientContext, max_points: int = 200) -> None:
        self.ctx = ctx
        self.max_points = max_points
        gui = ctx.client.gui
        self.panel = gui.add_panel()
        self.charts: list[tuple[str, float, Any]] = []
        self._revision = -1
        series = ctx.station.history.series(30.0, max_points)
        for i, (tab_label, charts) in enumerate(LAYOUT):
            with self.panel.add_tab(tab_label):
                if i == 0:
                    self.window = gui.add_dropdown(
                        "Window", list(WINDOWS), initial_value="last 30 s"
                    )
                for channel, label, scale in charts:
                    handle = gui.add_uplot(
                        data=plot_data(series, channel, scale),
                        series=(
                            {"label": "t (s)"},
                            {"label": "measured", "stroke": "black", "width": 1.5},
                            {"label": "commanded", "stroke": "red", "width": 1.5},
                        ),
                        title=label,
                        scales={"x": {"time": False}},
                        legend={"show": True},
                        height=170,
                    )
                    self.charts.append((channel, scale, handle))
        self.panel.dock_right()
        self.panel.set_width(460)
        self.window.on_update(lambda _: self.update(force=True))

    def update(self, force: bool = False) -> None:
        history = self.ctx.station.history
        if history.revision == self._revision and not force:
            return
        self._revision = history.revision
        series = history.series(WINDOWS[self.window.value], self.max_points)
        with self.ctx.client.atomic():
            for channel, scale, handle in self.charts:
                handle.data = plot_data(series, channel, scale)
