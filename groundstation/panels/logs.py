"""Logs panel: open logs, browse channels, plot with peak-keeping decimation, zoom, overlay two logs.

Thin over :class:`groundstation.services.log_library.LogLibrary` (one per browser: reviewing
is read-only, so it needs no control). Sources: the flights recorded by this ground station, a
path on the ground-station machine, or a file uploaded from the browser. Zooming re-asks the
library for the window, so the decimation (min/max by default, or LTTB) is redone at the new
scale and peaks stay visible at every zoom.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import viser
from viser import uplot

from flight.errors import QrbpError
from groundstation.panels.common import ClientContext
from groundstation.services.errors import ActionRefused
from groundstation.services.log_library import LogLibrary, Method, SeriesData

NONE = "(none)"
MAX_POINTS = 1500


def overlay_arrays(a: SeriesData, b: SeriesData | None) -> tuple[np.ndarray, ...]:
    """One shared x axis for uPlot: the union of both time bases; each series interpolated onto
    it inside its own span (the union keeps every decimated vertex, so peaks survive), NaN outside."""
    if b is None:
        return a.t_s, a.values
    t = np.union1d(a.t_s, b.t_s)
    out = [t]
    for s in (a, b):
        y = np.interp(t, s.t_s, s.values) if len(s.t_s) else np.full(len(t), np.nan)
        if len(s.t_s):
            y[(t < s.t_s[0]) | (t > s.t_s[-1])] = np.nan
        out.append(y)
    return tuple(out)


def value_range(*arrays: np.ndarray) -> list[float]:
    finite = np.concatenate([x[np.isfinite(x)] for x in arrays]) if arrays else np.zeros(0)
    if finite.size == 0:
        return [-1.0, 1.0]
    lo, hi = float(finite.min()), float(finite.max())
    pad = max(0.05 * (hi - lo), 1e-6 + 0.05 * max(abs(lo), abs(hi)))
    return [lo - pad, hi + pad]


class LogsPanel:
    def __init__(self, ctx: ClientContext) -> None:
        self.ctx = ctx
        self.library = LogLibrary(max_open=4)
        self._tmp = Path(tempfile.mkdtemp(prefix="qrbp-gcs-logs-"))
        gui = ctx.client.gui
        self.recent = gui.add_dropdown("Recorded", [NONE], initial_value=NONE)
        self.open_recent = gui.add_button("Open recorded flight", icon=viser.Icon.FOLDER_OPEN)
        self.path = gui.add_text(
            "Path", initial_value="", hint="a log file on the ground-station machine"
        )
        self.open_path = gui.add_button("Open path", icon=viser.Icon.FOLDER_OPEN)
        self.upload = gui.add_upload_button(
            "Upload a log", icon=viser.Icon.UPLOAD, hint="MCAP, PX4 ULog or lab log"
        )
        self.info = gui.add_markdown("")
        self.log_a = gui.add_dropdown("Log A", [NONE], initial_value=NONE)
        self.log_b = gui.add_dropdown("Overlay log B", [NONE], initial_value=NONE)
        self.channel = gui.add_dropdown("Channel", [NONE], initial_value=NONE)
        self.column = gui.add_dropdown("Column", [NONE], initial_value=NONE)
        self.method = gui.add_dropdown("Decimation", ["minmax", "lttb"], initial_value="minmax")
        self.t0 = gui.add_number("From (s)", 0.0, step=0.1)
        self.t1 = gui.add_number("To (s)", 0.0, step=0.1)
        self.plot_btn = gui.add_button("Plot / zoom to window", icon=viser.Icon.CHART_LINE)
        self.full_btn = gui.add_button("Whole log", icon=viser.Icon.ZOOM_OUT)
        self.folder = gui.add_folder("Log plot")
        self.chart: Any = None
        self.status = gui.add_markdown("")

        self.open_recent.on_click(
            lambda _: self._run("open log", lambda: self._open(self._recent_path()))
        )
        self.open_path.on_click(
            lambda _: self._run("open log", lambda: self._open(Path(str(self.path.value))))
        )
        self.upload.on_upload(lambda _: self._run("open log", self._open_upload))
        self.log_a.on_update(lambda _: self._run("browse", self._fill_channels))
        self.channel.on_update(lambda _: self._run("browse", self._fill_columns))
        self.plot_btn.on_click(lambda _: self._run("plot", self._plot))
        self.full_btn.on_click(lambda _: self._run("plot", self._plot_full))
        self.refresh_recorded()

    # ---------------------------------------------------------------- helpers
    def _run(self, action: str, fn: Any) -> None:
        def guarded() -> None:
            try:
                fn()
            except QrbpError as err:
                self.status.content = f"**Error:** {err}"
                raise
            except OSError as err:  # a path that cannot be read: one line, not a traceback
                self.status.content = f"**Error:** {err}"
                raise ActionRefused(str(err)) from err

        self.ctx.act(action, guarded, needs_control=False)

    def refresh_recorded(self) -> None:
        directory = self.ctx.station.recording.directory
        files = sorted(directory.glob("*.mcap"), reverse=True)[:30] if directory.is_dir() else []
        names = [f.name for f in files] or [NONE]
        if list(self.recent.options) != names:
            self.recent.options = names

    def _recent_path(self) -> Path:
        if self.recent.value == NONE:
            raise ActionRefused("no recorded flight yet; fly with recording on, or open a path")
        return self.ctx.station.recording.directory / self.recent.value

    def _open_upload(self) -> None:
        file = self.upload.value
        name = Path(file.name).name or "upload.log"
        target = self._tmp / name
        target.write_bytes(file.content)
        self._open(target)

    def _open(self, path: Path) -> None:
        info = self.library.open(path)
        ids = [f"{i.log_id}: {Path(i.path).name}" for i in self.library.logs()]
        self.log_a.options = ids
        self.log_b.options = [NONE, *ids]
        self.log_a.value = f"{info.log_id}: {Path(info.path).name}"  # type: ignore[misc]  # viser: settable
        rec = (
            f"; {info.recovery}"
            if info.recovery and "complete" not in info.recovery.lower()
            else ""
        )
        self.info.content = (
            f"**{Path(info.path).name}**: {info.format}, {info.duration_s:.1f} s{rec}"
        )
        self.status.content = ""
        self._fill_channels()

    @staticmethod
    def _id(label: str) -> str | None:
        return None if label == NONE else label.split(":", 1)[0]

    def _fill_channels(self) -> None:
        log_id = self._id(self.log_a.value)
        if log_id is None:
            return
        channels = [c for c in self.library.channels(log_id) if c.columns]
        names = [c.name for c in channels] or [NONE]
        self.channel.options = names
        preferred = next((n for n in ("norm:position", "/state") if n in names), names[0])
        self.channel.value = preferred  # type: ignore[misc]  # viser: settable
        self._fill_columns()
        info = next(i for i in self.library.logs() if i.log_id == log_id)
        self.t0.value, self.t1.value = 0.0, round(info.duration_s, 2)  # type: ignore[misc]  # viser: settable

    def _fill_columns(self) -> None:
        log_id = self._id(self.log_a.value)
        if log_id is None or self.channel.value == NONE:
            return
        cols = next(
            (c.columns for c in self.library.channels(log_id) if c.name == self.channel.value), ()
        )
        self.column.options = list(cols) or [NONE]
        self.column.value = self.column.options[0]  # type: ignore[misc]  # viser: settable

    # ---------------------------------------------------------------- plotting
    def _plot_full(self) -> None:
        self._plot(window=None)

    def _plot(self, window: tuple[float, float] | None | str = "inputs") -> None:
        a = self._id(self.log_a.value)
        if a is None or self.column.value == NONE:
            raise ActionRefused("open a log and choose a channel and column first")
        if window == "inputs":
            lo, hi = float(self.t0.value), float(self.t1.value)
            if not hi > lo:
                raise ActionRefused(f"window {lo:g}..{hi:g} s: 'To' must be after 'From'")
            window = (lo, hi)
        assert window is None or isinstance(window, tuple)
        b = self._id(self.log_b.value)
        method: Method = "lttb" if self.method.value == "lttb" else "minmax"
        channel, column = self.channel.value, self.column.value
        if b is not None and b != a:
            sa, sb = self.library.overlay(a, b, channel, column, window, MAX_POINTS, method)
        else:
            offset = next(i.start_s for i in self.library.logs() if i.log_id == a)
            sa, sb = (
                self.library.series(a, channel, column, window, MAX_POINTS, method, offset),
                None,
            )
        data = overlay_arrays(sa, sb)
        series: list[uplot.Series] = [
            {"label": "t (s)"},
            {"label": f"A {column}", "stroke": "black", "width": 1.2},
        ]
        if sb is not None:
            series.append({"label": f"B {column}", "stroke": "#1c7ed6", "width": 1.2})
        if len(data[0]) < 2:
            raise ActionRefused(f"{channel}/{column}: fewer than 2 samples in the window")
        if self.chart is not None:
            self.chart.remove()
        with self.folder:
            self.chart = self.ctx.client.gui.add_uplot(
                data=data,
                series=tuple(series),
                title=f"{channel} · {column}",
                scales={
                    "x": {"time": False},
                    "y": {"auto": False, "range": value_range(*data[1:])},
                },
                legend={"show": True},
                height=240,
            )
        shown = len(data[0])
        self.status.content = (
            f"{sa.source_points} samples in the window → {len(sa.t_s)} shown ({sa.method}, peaks kept)"
            + (f"; B: {sb.source_points} → {len(sb.t_s)}" if sb is not None else "")
            + f"; {shown} points sent"
        )
