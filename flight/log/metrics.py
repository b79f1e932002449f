"""Summary figures of a :class:`~flight.log.table.LogTable`: rates, gaps, modes, tracking error.

Tracking RMS (decision, stated because the thesis reports figures without saying how): per axis,
``sqrt(mean((p - p_cmd)^2))`` over every sample of the measured position (normalized group
``position``) inside the span where the commanded position (``position_sp``) exists; the command
is linearly interpolated onto the measurement times when the two come from different topics. No
extra trimming of take-off or landing. For the laboratory's logs this means ``Position x/y/z [m]``
against ``User Position x/y/z [m]`` of ``controller_log.log`` over its whole span (for the hover
flight of 2024-07-23: 10.01 s to 24.00 s, 1400 ticks), which gives the README's 2.4 / 1.4 / 4.2 cm.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from flight.log.info_summary import assemble_summary
from flight.log.table import LogTable, mode_segments

#: a gap is a step between samples larger than this many median steps (and > GAP_MIN_S)
GAP_FACTOR = 5.0
GAP_MIN_S = 0.05
GAP_MIN_SAMPLES = 20


def _aligned(
    measured: pd.DataFrame,
    commanded: pd.DataFrame,
    cols: list[str],
    window_s: tuple[float, float] | None,
) -> tuple[np.ndarray, np.ndarray]:
    t_meas = measured.index.to_numpy(dtype=float)
    t_cmd = commanded.index.to_numpy(dtype=float)
    lo, hi = max(t_meas[0], t_cmd[0]), min(t_meas[-1], t_cmd[-1])
    if window_s is not None:
        lo, hi = max(lo, window_s[0]), min(hi, window_s[1])
    keep = (t_meas >= lo) & (t_meas <= hi)
    meas = measured[cols].to_numpy(dtype=float)[keep]
    if len(t_cmd) == len(t_meas) and np.array_equal(t_cmd, t_meas):
        cmd = commanded[cols].to_numpy(dtype=float)[keep]
    else:
        cmd = np.column_stack(
            [np.interp(t_meas[keep], t_cmd, commanded[c].to_numpy(dtype=float)) for c in cols]
        )
    return meas, cmd


def tracking_rms_m(
    log: LogTable, window_s: tuple[float, float] | None = None
) -> dict[str, float] | None:
    """RMS position tracking error per axis in metres, or None without commanded positions."""
    pos, sp = log.normalized("position"), log.normalized("position_sp")
    if pos is None or sp is None or pos.empty or sp.empty:
        return None
    sp = sp.dropna(how="all")
    if sp.empty:
        return None
    cols = [c for c in ("x_m", "y_m", "z_m") if c in pos.columns and c in sp.columns]
    meas, cmd = _aligned(pos, sp, cols, window_s)
    if len(meas) == 0:
        return None
    err = meas - cmd
    rms = np.sqrt(np.nanmean(err**2, axis=0))
    return {c[0]: float(v) for c, v in zip(cols, rms)}


def topic_rates_hz(log: LogTable) -> dict[str, float]:
    """Mean sample rate of each topic with at least two samples."""
    out = {}
    for name in log.topics:
        idx = log.times_s(name)
        if len(idx) >= 2 and idx[-1] > idx[0]:
            out[name] = float((len(idx) - 1) / (idx[-1] - idx[0]))
    return out


def topic_gaps(log: LogTable, limit: int = 10) -> dict[str, dict[str, Any]]:
    """Steps longer than GAP_FACTOR median steps: count, longest and the first ``limit``."""
    out: dict[str, dict[str, Any]] = {}
    for name in log.topics:
        idx = log.times_s(name)
        if len(idx) < GAP_MIN_SAMPLES:  # sporadic channels (events, mode changes) have no rate
            continue
        dt = np.diff(idx)
        med = float(np.median(dt))
        bad = np.flatnonzero((dt > GAP_FACTOR * med) & (dt > GAP_MIN_S))
        if bad.size:
            out[name] = {
                "count": int(bad.size),
                "longest_s": float(dt[bad].max()),
                "first": [{"t_s": float(idx[i]), "duration_s": float(dt[i])} for i in bad[:limit]],
            }
    return out


def modes(log: LogTable) -> list[dict[str, Any]]:
    """Flight-mode (and VTOL-state) segments, in time order."""
    _t0, t1 = log.time_span_s()
    out = []
    for group, col in (("mode", "mode"), ("vtol", "vtol_state")):
        frame = log.normalized(group)
        if frame is None or col not in frame.columns:
            continue
        for start, end, value in mode_segments(frame[col].dropna(), t1):
            out.append({"kind": group, "start_s": start, "end_s": end, "value": value})
    return out


def summary(log: LogTable) -> dict[str, Any]:
    """Everything ``qrbp log info`` prints (one JSON-able dict), by reading the messages."""
    t0, t1 = log.time_span_s()
    parts: dict[str, Any] = {
        "duration_s": float(log.duration_s),
        "start_s": t0,
        "end_s": t1,
        "channels": log.channels,
        "message_counts": {name: int(len(log.times_s(name))) for name in log.topics},
        "rates_hz": topic_rates_hz(log),
        "modes": modes(log),
        "gaps": topic_gaps(log),
        "normalized": log.normalized_groups(),
        "tracking_rms_m": tracking_rms_m(log),
    }
    recovery = {
        "complete": log.recovery.complete,
        "messages": log.recovery.messages,
        "bytes_used": log.recovery.bytes_used,
        "bytes_total": log.recovery.bytes_total,
        "detail": log.recovery.describe(),
    }
    info = assemble_summary(str(log.path), log.format, parts, recovery, log.metadata)
    if log.format == "ulog":
        info["software"] = {
            k: log.metadata["info"].get(k)
            for k in ("ver_sw", "ver_hw", "sys_name")
            if k in log.metadata["info"]
        }
        info["dropouts"] = len(log.metadata["dropouts"])
    return info
