"""Plot presets of a LogTable, rendered to PNG (matplotlib, Agg) or HTML (plotly).

Presets build a list of :class:`Panel` (pure data); the renderers draw them. Series are min/max
decimated to the figure width (peaks kept), so one-hour logs plot quickly.

* ``flight``: the layout of the thesis's Fig. 5.1-5.4: left column the longitudinal states in the
  order the controller outputs them (x, z, pitch, pitch rate q), right column the lateral states
  (y, roll, yaw, roll rate p, yaw rate r); measured black, commanded red. For PX4 ULog the
  ``flight`` preset is a Flight Review-like default set instead (altitude, roll/pitch/yaw and their
  rates vs setpoints, local position and velocity vs setpoints, actuator outputs, battery), every
  panel shaded by flight mode and hatched during VTOL transitions / fixed-wing; plus manual control
  inputs, vibration metrics, GPS accuracy and CPU/RAM when logged. Not drawn (yet): FFT and
  spectrogram of actuator controls and gyro.
* ``attitude``: roll/pitch/yaw and p/q/r, measured vs commanded.
* ``bench``: every numeric column of the ``/bench/*`` and ``/fixture/*`` channels (one panel per
  column, at most 16), plus actuators and battery when present.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from flight.errors import QrbpError
from flight.log.decimate import minmax
from flight.log.metrics import modes
from flight.log.table import LogTable

PRESETS = ("flight", "bench", "attitude")
_BUCKETS = 1200
MEASURED, COMMANDED = "black", "red"


@dataclass(frozen=True)
class Series:
    label: str
    t_s: np.ndarray
    values: np.ndarray
    color: str | None = None
    dash: bool = False


@dataclass(frozen=True)
class Panel:
    title: str
    ylabel: str
    series: tuple[Series, ...]
    column: int = 0


@dataclass(frozen=True)
class Figure:
    title: str
    panels: tuple[Panel, ...]
    columns: int
    shading: tuple[tuple[float, float, str, str], ...] = field(default_factory=tuple)
    x_range_s: tuple[float, float] | None = None  # None: the span of all series


def _series(
    frame: pd.DataFrame | None,
    col: str,
    label: str,
    color: str | None,
    scale: float = 1.0,
    dash: bool = False,
) -> list[Series]:
    if frame is None or col not in frame.columns:
        return []
    values = frame[col].to_numpy(dtype=float) * scale
    t, v = minmax(frame.index.to_numpy(dtype=float), values, _BUCKETS)
    return [Series(label, t, v, color, dash)]


def _pair(
    log: LogTable,
    group: str,
    col: str,
    title: str,
    ylabel: str,
    scale: float = 1.0,
    column: int = 0,
) -> Panel | None:
    meas = _series(log.normalized(group), col, "measured", MEASURED, scale)
    cmd = _series(log.normalized(group + "_sp"), col, "commanded", COMMANDED, scale)
    if not meas and not cmd:
        return None
    return Panel(title, ylabel, tuple(meas + cmd), column)


def _flight_thesis(log: LogTable) -> Figure:
    d = float(np.degrees(1.0))
    left = [
        _pair(log, "position", "x_m", "x", "m"),
        _pair(log, "position", "z_m", "z (NED, down +)", "m"),
        _pair(log, "attitude", "pitch_rad", "pitch θ", "deg", d),
        _pair(log, "rates", "q_rad_s", "pitch rate q", "deg/s", d),
    ]
    right = [
        _pair(log, "position", "y_m", "y", "m", column=1),
        _pair(log, "attitude", "roll_rad", "roll φ", "deg", d, column=1),
        _pair(log, "attitude", "yaw_rad", "yaw ψ", "deg", d, column=1),
        _pair(log, "rates", "p_rad_s", "roll rate p", "deg/s", d, column=1),
        _pair(log, "rates", "r_rad_s", "yaw rate r", "deg/s", d, column=1),
    ]
    panels = tuple(p for p in left + right if p is not None)
    return Figure(f"{log.path.name}: longitudinal (left) and lateral (right) states", panels, 2)


def _flight_review(log: LogTable) -> Figure:
    d = float(np.degrees(1.0))
    panels: list[Panel | None] = [
        _pair(log, "position", "z_m", "altitude (-z)", "m", -1.0),
        _pair(log, "attitude", "roll_rad", "roll angle", "deg", d),
        _pair(log, "attitude", "pitch_rad", "pitch angle", "deg", d),
        _pair(log, "attitude", "yaw_rad", "yaw angle", "deg", d),
        _pair(log, "rates", "p_rad_s", "roll rate", "deg/s", d),
        _pair(log, "rates", "q_rad_s", "pitch rate", "deg/s", d),
        _pair(log, "rates", "r_rad_s", "yaw rate", "deg/s", d),
        _pair(log, "position", "x_m", "local position x", "m"),
        _pair(log, "position", "y_m", "local position y", "m"),
        _pair(log, "velocity", "vx_m_s", "velocity x", "m/s"),
        _pair(log, "velocity", "vy_m_s", "velocity y", "m/s"),
        _pair(log, "velocity", "vz_m_s", "velocity z", "m/s"),
    ]
    act = log.normalized("actuators")
    if act is not None:
        series = [s for c in act.columns[:8] for s in _series(act, c, c, None)]
        panels.append(Panel("actuator outputs", "as recorded", tuple(series)))
    bat = log.normalized("battery")
    if bat is not None:
        series = _series(bat, "voltage_v", "voltage", "#1f77b4") + _series(
            bat, "current_a", "current", "#ff7f0e"
        )
        panels.append(Panel("battery", "V / A", tuple(series)))
    main = tuple(p for p in panels if p)
    # the time axis spans the estimator/controller topics: raw topics may hold stray samples
    # (e.g. a manual_control_setpoint stamped 0, i.e. long before the log's start)
    x_range = _x_range(Figure("", main, 2)) if main else None
    panels.extend(_raw_panels(log, _REVIEW_RAW))
    shading = tuple((m["start_s"], m["end_s"], m["value"], m["kind"]) for m in modes(log))
    return Figure(
        f"{log.path.name}: flight review", tuple(p for p in panels if p), 2, shading, x_range
    )


#: Flight Review panels taken straight from PX4 topics: (title, unit, topic, column candidates)
_REVIEW_RAW: tuple[tuple[str, str, str, tuple[str, ...]], ...] = (
    (
        "manual control inputs",
        "-1..1",
        "manual_control_setpoint",
        ("roll", "pitch", "yaw", "throttle", "x", "y", "z", "r"),
    ),
    (
        "vibration metrics",
        "",
        "vehicle_imu_status",
        ("accel_vibration_metric", "gyro_vibration_metric"),
    ),
    ("GPS accuracy", "m", "vehicle_gps_position", ("eph", "epv")),
    ("CPU and RAM", "fraction", "cpuload", ("load", "ram_usage")),
)
_PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f")


def _raw_panels(
    log: LogTable, specs: tuple[tuple[str, str, str, tuple[str, ...]], ...]
) -> list[Panel]:
    panels = []
    for title, unit, topic, candidates in specs:
        if topic not in log.topics:
            continue
        frame = log.topics[topic]
        cols = [c for c in candidates if c in frame.columns][:4]
        series = [s for i, c in enumerate(cols) for s in _series(frame, c, c, _PALETTE[i])]
        if series:
            panels.append(Panel(title, unit, tuple(series)))
    return panels


def _attitude(log: LogTable) -> Figure:
    d = float(np.degrees(1.0))
    panels = [
        _pair(log, "attitude", "roll_rad", "roll φ", "deg", d),
        _pair(log, "attitude", "pitch_rad", "pitch θ", "deg", d),
        _pair(log, "attitude", "yaw_rad", "yaw ψ", "deg", d),
        _pair(log, "rates", "p_rad_s", "roll rate p", "deg/s", d, column=1),
        _pair(log, "rates", "q_rad_s", "pitch rate q", "deg/s", d, column=1),
        _pair(log, "rates", "r_rad_s", "yaw rate r", "deg/s", d, column=1),
    ]
    shading = tuple((m["start_s"], m["end_s"], m["value"], m["kind"]) for m in modes(log))
    return Figure(f"{log.path.name}: attitude", tuple(p for p in panels if p), 2, shading)


def _bench(log: LogTable) -> Figure:
    panels: list[Panel] = []
    for name in log.topics:
        if not (name.startswith("/bench") or name.startswith("/fixture")):
            continue
        frame = log.topics[name]
        for col in frame.columns:
            if len(panels) >= 16:
                break
            if pd.api.types.is_numeric_dtype(frame[col]) and not pd.api.types.is_bool_dtype(
                frame[col]
            ):
                panels.append(Panel(f"{name} {col}", "", tuple(_series(frame, col, col, MEASURED))))
    act = log.normalized("actuators")
    if act is not None:
        series = [s for c in act.columns[:8] for s in _series(act, c, c, None)]
        panels.append(Panel("actuator outputs", "", tuple(series)))
    return Figure(f"{log.path.name}: bench run", tuple(panels), 2)


def build_figure(log: LogTable, preset: str) -> Figure:
    """Panels of ``preset`` for ``log``; QrbpError if the log holds nothing the preset shows."""
    if preset not in PRESETS:
        raise QrbpError(f"preset {preset!r}: expected one of {', '.join(PRESETS)}")
    if preset == "flight":
        fig = _flight_review(log) if log.format == "ulog" else _flight_thesis(log)
    elif preset == "attitude":
        fig = _attitude(log)
    else:
        fig = _bench(log)
    if not fig.panels:
        raise QrbpError(
            f"{log.path}: nothing to plot for preset {preset!r} (channels: {', '.join(log.channels[:12])})"
        )
    return fig


_SHADE_COLORS = (
    "#1f77b4",
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
)


def _mode_colors(fig: Figure) -> dict[str, str]:
    values = sorted({v for _a, _b, v, kind in fig.shading if kind == "mode"})
    return {v: _SHADE_COLORS[i % len(_SHADE_COLORS)] for i, v in enumerate(values)}


def _x_range(fig: Figure) -> tuple[float, float]:
    """Span of the plotted samples (shading may reach beyond, e.g. a late ULog message)."""
    if fig.x_range_s is not None:
        return fig.x_range_s
    lo = min((float(s.t_s[0]) for p in fig.panels for s in p.series if len(s.t_s)), default=0.0)
    hi = max((float(s.t_s[-1]) for p in fig.panels for s in p.series if len(s.t_s)), default=1.0)
    return lo, hi if hi > lo else lo + 1.0


def _layout(fig: Figure) -> list[list[Panel]]:
    cols: list[list[Panel]] = [[] for _ in range(fig.columns)]
    if all(p.column == 0 for p in fig.panels):
        for i, p in enumerate(fig.panels):  # fill column-major, balanced
            cols[i * fig.columns // len(fig.panels)].append(p)
    else:
        for p in fig.panels:
            cols[min(p.column, fig.columns - 1)].append(p)
    return cols


def render_png(fig: Figure, out: Path) -> None:
    """Draw with matplotlib's Agg backend and save atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    cols = _layout(fig)
    rows = max(len(c) for c in cols)
    mpl_fig, axes = plt.subplots(
        rows, fig.columns, figsize=(6.5 * fig.columns, 1.9 * rows + 0.8), squeeze=False, sharex=True
    )
    colors = _mode_colors(fig)
    x_range = _x_range(fig)
    for c, panels in enumerate(cols):
        for r in range(rows):
            ax = axes[r][c]
            if r >= len(panels):
                ax.set_visible(False)
                continue
            p = panels[r]
            for a, b, value, kind in fig.shading:
                if kind == "mode":
                    ax.axvspan(a, b, color=colors[value], alpha=0.12, lw=0)
                elif value != "MC":
                    ax.axvspan(a, b, fill=False, hatch="//", alpha=0.25, lw=0)
            for s in p.series:
                ax.plot(
                    s.t_s,
                    s.values,
                    color=s.color,
                    lw=0.9,
                    ls="--" if s.dash else "-",
                    label=s.label,
                )
            ax.set_title(p.title, fontsize=9, loc="left")
            ax.set_ylabel(p.ylabel, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(alpha=0.3)
            ax.set_xlim(*x_range)
            if len(p.series) > 1:
                ax.legend(fontsize=6, loc="upper right")
        last = axes[min(len(panels), rows) - 1][c] if panels else axes[-1][c]
        last.set_xlabel("t [s]", fontsize=8)
        last.tick_params(labelbottom=True)
    if colors:
        mpl_fig.legend(
            handles=[Patch(color=v, alpha=0.3, label=k) for k, v in colors.items()],
            loc="lower center",
            ncol=min(8, len(colors)),
            fontsize=7,
        )
    mpl_fig.suptitle(fig.title, fontsize=10)
    # fixed margins instead of tight_layout: tight_layout lays every tick label out once more,
    # which costs more than drawing the (decimated) data
    height_in = mpl_fig.get_figheight()
    mpl_fig.subplots_adjust(
        left=0.07,
        right=0.98,
        top=1.0 - 0.8 / height_in,
        bottom=(0.75 if colors else 0.5) / height_in,
        hspace=0.45,
        wspace=0.18,
    )
    tmp = out.with_name(out.name + ".tmp")
    mpl_fig.savefig(tmp, dpi=110, format="png")
    plt.close(mpl_fig)
    tmp.replace(out)


def render_html(fig: Figure, out: Path) -> None:
    """Interactive plotly page (self-contained) saved atomically.

    Traces and shapes are plain dicts written with ``validate=False``: plotly's per-property
    validation would otherwise dominate the time for long logs with many mode changes.
    """
    import plotly.io as pio
    from plotly.subplots import make_subplots

    cols = _layout(fig)
    rows = max(len(c) for c in cols)
    titles = [
        cols[c][r].title if r < len(cols[c]) else ""
        for r in range(rows)
        for c in range(fig.columns)
    ]
    layout = make_subplots(
        rows=rows, cols=fig.columns, shared_xaxes=True, subplot_titles=titles, vertical_spacing=0.03
    ).layout.to_plotly_json()
    data: list[dict[str, object]] = []
    for c, panels in enumerate(cols):
        for r, p in enumerate(panels):
            n = r * fig.columns + c + 1
            axis = "" if n == 1 else str(n)
            for s in p.series:
                data.append(
                    {
                        "type": "scattergl",
                        "x": s.t_s.tolist(),
                        "y": s.values.tolist(),
                        "name": f"{p.title}: {s.label}",
                        "line": {
                            "color": s.color,
                            "width": 1,
                            "dash": "dash" if s.dash else "solid",
                        },
                        "xaxis": f"x{axis}",
                        "yaxis": f"y{axis}",
                        "showlegend": False,
                    }
                )
            layout.setdefault(f"yaxis{axis}", {})["title"] = {"text": p.ylabel}
    colors = _mode_colors(fig)
    lo, hi = _x_range(fig)
    shapes = []
    for a, b, value, kind in fig.shading:
        if kind != "mode" or b <= lo or a >= hi:
            continue
        for c in range(fig.columns):  # one rectangle per column (each column has its x axis)
            shape: dict[str, object] = {
                "type": "rect",
                "xref": "x" if c == 0 else f"x{c + 1}",
                "yref": "paper",
                "x0": max(a, lo),
                "x1": min(b, hi),
                "y0": 0,
                "y1": 1,
                "fillcolor": colors[value],
                "opacity": 0.1,
                "line": {"width": 0},
            }
            if c == 0:
                shape["label"] = {"text": value, "textposition": "top left", "font": {"size": 9}}
            shapes.append(shape)
    for key in list(layout):
        if key.startswith("xaxis"):
            layout[key]["range"] = [lo, hi]
    layout.update(
        title={"text": fig.title},
        height=220 * rows + 120,
        template=pio.templates["plotly_white"].to_plotly_json(),
        shapes=shapes,
    )
    html = pio.to_html(
        {"data": data, "layout": layout}, include_plotlyjs=True, full_html=True, validate=False
    )
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(html)
    tmp.replace(out)


def write_figure(fig: Figure, out: Path) -> None:
    """Render ``fig`` to ``out`` (.png or .html, by the suffix); one-line QrbpError on failure."""
    suffix = out.suffix.lower()
    if suffix not in (".png", ".html"):
        raise QrbpError(f"--out {out}: expected a .png or .html file name")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        (render_png if suffix == ".png" else render_html)(fig, out)
    except OSError as err:
        raise QrbpError(f"--out {out}: cannot write the plot ({err.strerror or err})") from err


def plot(log: LogTable, preset: str, out: Path) -> Figure:
    """Build ``preset`` and write ``out`` (.png or .html)."""
    if out.suffix.lower() not in (".png", ".html"):
        raise QrbpError(f"--out {out}: expected a .png or .html file name")
    fig = build_figure(log, preset)
    write_figure(fig, out)
    return fig
