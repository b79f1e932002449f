"""The summary of a flown run, with the same keys as ``qrbp simulate --json`` (pure).

Keys: ``sim_s`` (flight time flown, trajectory clock), ``wall_s``, ``status``, ``rms_m`` {x, y, z}
(tracking error estimate - reference over the ticks the controller flew), ``max_abs_pitch_deg``,
``final_pos_m`` [3] (NED, relative to the start point), ``controller_tick_us`` {p50, p99}
(controller ``update`` compute time). The runner adds ``termination``, ``reason``, ``disarmed``,
``outputs_zeroed`` and ``tick_lateness_us`` {p50, p99, max}.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from flight.runner.ticklog import TickRecord

FLOWN_STATES = ("RUNNING", "HOLDING", "LANDING")


def pitch_rad(q_wxyz: np.ndarray) -> float:
    """Pitch of the ZYX (yaw-pitch-roll) Euler angles of ``q_wxyz`` (body FRD -> NED)."""
    w, x, y, z = (float(c) for c in q_wxyz)
    return math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))


def summarize(
    ticks: Sequence[TickRecord],
    status: str,
    wall_s: float,
    origin_ned_m: Sequence[float] | np.ndarray,
) -> dict[str, Any]:
    """Summary dict of the ticks in which the controller flew (see module docstring).

    ``origin_ned_m`` is the start point (where OFFBOARD began); ``final_pos_m`` is relative to it.
    """
    flown = [t for t in ticks if t.state in FLOWN_STATES and t.est is not None]
    nan = float("nan")
    if not flown:
        return {
            "sim_s": 0.0,
            "wall_s": wall_s,
            "status": status,
            "rms_m": {"x": nan, "y": nan, "z": nan},
            "max_abs_pitch_deg": nan,
            "final_pos_m": [nan, nan, nan],
            "controller_tick_us": {"p50": nan, "p99": nan},
        }
    pos = np.array([t.est.pos_ned_m for t in flown if t.est is not None], dtype=float)
    ref = np.array([t.setpoint.pos_ned_m for t in flown], dtype=float)
    err = pos - ref
    rms = np.sqrt(np.mean(err**2, axis=0))
    origin = np.asarray(origin_ned_m, dtype=float)
    pitch = [abs(pitch_rad(np.asarray(t.est.q_wxyz))) for t in flown if t.est is not None]
    compute_us = np.array([t.compute_s for t in flown if t.compute_s > 0], dtype=float) * 1e6
    return {
        "sim_s": float(flown[-1].t_s),
        "wall_s": wall_s,
        "status": status,
        "rms_m": {"x": float(rms[0]), "y": float(rms[1]), "z": float(rms[2])},
        "max_abs_pitch_deg": math.degrees(max(pitch)),
        "final_pos_m": [float(v) for v in pos[-1] - origin],
        "controller_tick_us": {
            "p50": float(np.percentile(compute_us, 50)) if compute_us.size else nan,
            "p99": float(np.percentile(compute_us, 99)) if compute_us.size else nan,
        },
    }


def lateness_us(ticks: Sequence[TickRecord]) -> dict[str, float]:
    """Tick lateness percentiles over all ticks (microseconds)."""
    late = np.array([t.lateness_s for t in ticks], dtype=float) * 1e6
    if not late.size:
        return {"p50": float("nan"), "p99": float("nan"), "max": float("nan")}
    return {
        "p50": float(np.percentile(late, 50)),
        "p99": float(np.percentile(late, 99)),
        "max": float(late.max()),
    }
