"""The summary of a flown run, with the same keys as ``qrbp simulate --json`` (pure).

Keys and definitions as :meth:`flight.simulate.SimResult.summary`: ``sim_s`` (flight time flown,
trajectory clock), ``wall_s``, ``status`` (``completed`` or the termination in lower case),
``rms_m`` {x, y, z} (position minus reference over the ticks the controller flew; over MAVLink the
position is the vehicle's estimate, since truth is not sent), ``max_abs_pitch_deg`` (|theta - 90
deg| of the nose from the nose-up hover attitude, theta = longitudinal pitch of eq. 3.33-3.41),
``max_tilt_deg``, ``final_pos_m`` {x, y, z} (NED, relative to the start point),
``controller_tick_us`` {p50, p99} (controller ``update`` compute time). The CLI adds the runner's
own keys (termination, tick lateness, safety flags).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from flight.model.frames import longitudinal_pitch_rad, tilt_from_hover_rad
from flight.runner.ticklog import TickRecord

FLOWN_STATES = ("RUNNING", "HOLDING", "LANDING")


def pitch_from_hover_deg(q_wxyz: np.ndarray) -> float:
    """|theta - 90 deg|: the nose's deviation from nose-up hover (as ``qrbp simulate``)."""
    return abs(math.degrees(longitudinal_pitch_rad(np.asarray(q_wxyz, dtype=float)) - math.pi / 2))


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
            "max_tilt_deg": nan,
            "final_pos_m": {"x": nan, "y": nan, "z": nan},
            "controller_tick_us": {"p50": nan, "p99": nan},
        }
    pos = np.array([t.est.pos_ned_m for t in flown if t.est is not None], dtype=float)
    ref = np.array([t.setpoint.pos_ned_m for t in flown], dtype=float)
    err = pos - ref
    rms = np.sqrt(np.mean(err**2, axis=0))
    origin = np.asarray(origin_ned_m, dtype=float)
    quats = [np.asarray(t.est.q_wxyz, dtype=float) for t in flown if t.est is not None]
    final = pos[-1] - origin
    compute_us = np.array([t.compute_s for t in flown if t.compute_s > 0], dtype=float) * 1e6
    return {
        "sim_s": float(flown[-1].t_s),
        "wall_s": wall_s,
        "status": status,
        "rms_m": {"x": float(rms[0]), "y": float(rms[1]), "z": float(rms[2])},
        "max_abs_pitch_deg": max(pitch_from_hover_deg(q) for q in quats),
        "max_tilt_deg": max(math.degrees(tilt_from_hover_rad(q)) for q in quats),
        "final_pos_m": {"x": float(final[0]), "y": float(final[1]), "z": float(final[2])},
        "controller_tick_us": {
            "p50": float(np.percentile(compute_us, 50)) if compute_us.size else nan,
            "p99": float(np.percentile(compute_us, 99)) if compute_us.size else nan,
        },
    }


def flight_outcome(
    ticks: Sequence[TickRecord],
    origin_ned_m: Sequence[float] | np.ndarray,
    profile: str,
    all_ticks: bool = True,
) -> str | None:
    """Why a flight that landed did not do what it was for (:func:`flight.outcome.judge`, the
    rule of ``qrbp simulate``, on the vehicle's estimate), or None. ``all_ticks`` False: the
    ticks are only the newest part of the flight (the climb is then not judged)."""
    from flight.outcome import judge

    flown = [t for t in ticks if t.state in FLOWN_STATES and t.est is not None]
    if not flown:
        return "the controller never flew (no tick in RUNNING, HOLDING or LANDING)"
    origin = np.asarray(origin_ned_m, dtype=float)
    pos = np.array([t.est.pos_ned_m for t in flown if t.est is not None], dtype=float) - origin
    ref = np.array([t.setpoint.pos_ned_m for t in flown], dtype=float) - origin
    return judge(profile, "free", pos, ref, None, climb_known=all_ticks)
