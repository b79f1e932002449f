"""Compare two logs: a table of metrics and an overlay figure (A black, B blue).

Metrics (each for A, B and B - A): duration; position tracking RMS per axis (see
:mod:`flight.log.metrics`); RMS of attitude error against the attitude command per axis; peak
absolute roll/pitch/yaw; peak actuator output; fraction of samples with any normalized actuator
output at or above 0.99 (saturation; only for outputs in 0..1). Parameters that differ (ULog
parameters, laboratory gains, qrbp configuration metadata) are listed too.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flight.log.decimate import minmax
from flight.log.metrics import tracking_rms_m
from flight.log.plots import Figure, Panel, Series
from flight.log.table import LogTable

SATURATION_LEVEL = 0.99


def _attitude_rms(log: LogTable) -> dict[str, float]:
    att, sp = log.normalized("attitude"), log.normalized("attitude_sp")
    if att is None or sp is None or att.empty or sp.dropna().empty:
        return {}
    sp = sp.dropna()
    out = {}
    t = att.index.to_numpy(dtype=float)
    keep = (t >= sp.index[0]) & (t <= sp.index[-1])
    for col in att.columns:
        if col in sp.columns and keep.any():
            cmd = np.interp(t[keep], sp.index.to_numpy(dtype=float), sp[col].to_numpy(dtype=float))
            err = np.angle(np.exp(1j * (att[col].to_numpy(dtype=float)[keep] - cmd)))  # wrap
            out[col] = float(np.sqrt(np.nanmean(err**2)))
    return out


def metrics(log: LogTable) -> dict[str, float]:
    """Scalar metrics of one log (keys absent when the log lacks the states)."""
    out: dict[str, float] = {"duration_s": float(log.duration_s)}
    rms = tracking_rms_m(log)
    for axis, value in (rms or {}).items():
        out[f"tracking_rms_{axis}_m"] = value
    for col, value in _attitude_rms(log).items():
        out[f"attitude_rms_{col}"] = value
    att = log.normalized("attitude")
    if att is not None and not att.empty:
        for col in att.columns:
            out[f"peak_abs_{col}"] = float(np.nanmax(np.abs(att[col].to_numpy(dtype=float))))
    act = log.normalized("actuators")
    if act is not None and not act.empty:
        values = act.to_numpy(dtype=float)
        out["peak_actuator"] = float(np.nanmax(values))
        if np.nanmax(values) <= 1.0 + 1e-9:
            out["saturated_fraction"] = float(np.mean(np.any(values >= SATURATION_LEVEL, axis=1)))
    return out


def _flat_params(log: LogTable) -> dict[str, Any]:
    if log.format == "ulog":
        return dict(log.metadata.get("parameters", {}))
    if log.format == "acsl":
        return {k: v for k, v in log.metadata.get("gains", {}).items()}
    flat: dict[str, Any] = {}
    for name, record in log.metadata.items():
        if name in ("attachments", "message_counts", "mcap", "qrbp") or not isinstance(
            record, dict
        ):
            continue
        for key, value in record.items():
            flat[f"{name}.{key}"] = value
    return flat


def compare(a: LogTable, b: LogTable) -> dict[str, Any]:
    """Metrics table {name: {a, b, diff}} and changed parameters {name: (a, b)}."""
    ma, mb = metrics(a), metrics(b)
    table = {}
    for key in list(dict.fromkeys([*ma, *mb])):
        va, vb = ma.get(key), mb.get(key)
        table[key] = {
            "a": va,
            "b": vb,
            "diff": (vb - va) if va is not None and vb is not None else None,
        }
    pa, pb = _flat_params(a), _flat_params(b)
    changed = {
        k: (pa.get(k), pb.get(k)) for k in sorted(set(pa) | set(pb)) if pa.get(k) != pb.get(k)
    }
    return {
        "a": {"file": str(a.path), "format": a.format},
        "b": {"file": str(b.path), "format": b.format},
        "metrics": table,
        "parameters_changed": changed,
    }


_OVERLAY = [
    ("position", "x_m", "x", "m", 1.0),
    ("position", "y_m", "y", "m", 1.0),
    ("position", "z_m", "z (NED)", "m", 1.0),
    ("attitude", "roll_rad", "roll", "deg", float(np.degrees(1.0))),
    ("attitude", "pitch_rad", "pitch", "deg", float(np.degrees(1.0))),
    ("attitude", "yaw_rad", "yaw", "deg", float(np.degrees(1.0))),
]


def overlay_figure(a: LogTable, b: LogTable) -> Figure:
    """Both logs on shared panels (time from each log's start); commanded dashed."""
    panels = []
    for i, (group, col, title, unit, scale) in enumerate(_OVERLAY):
        series = []
        for log, color, tag in ((a, "black", "A"), (b, "#1f77b4", "B")):
            t_first = log.time_span_s()[0]
            for g, dash in ((group, False), (group + "_sp", True)):
                frame = log.normalized(g)
                if frame is None or col not in frame.columns:
                    continue
                t, v = minmax(
                    frame.index.to_numpy(dtype=float) - t_first,
                    frame[col].to_numpy(dtype=float) * scale,
                    1200,
                )
                series.append(Series(f"{tag}{' cmd' if dash else ''}", t, v, color, dash))
        if series:
            panels.append(Panel(title, unit, tuple(series), column=0 if i < 3 else 1))
    return Figure(f"A = {a.path.name} (black), B = {b.path.name} (blue)", tuple(panels), 2)
