"""Flight-area limits a trajectory must respect before it is flown (pure; NED metres from the start).

Every front end checks them before arming (:mod:`flight.runner.session`), and the ground station
also when a trajectory is loaded, so a file can be well formed and still be refused for asking
for 300 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.errors import ConfigError
from flight.types import Trajectory

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class FlightArea:
    """Limits a trajectory must respect before it may be selected (NED metres from the start)."""

    max_horizontal_m: float = 50.0
    max_altitude_m: float = 30.0
    max_below_start_m: float = 0.05
    max_speed_m_s: float = 10.0
    max_duration_s: float = 1800.0


def sample_positions(traj: Trajectory, n_points: int) -> tuple[FloatArray, FloatArray]:
    """Times (n,) and positions (n, 3) evenly over the trajectory, for any ``Trajectory``."""
    times = np.linspace(0.0, traj.duration_s, max(n_points, 2))
    positions = getattr(traj, "positions", None)
    if callable(positions):
        return times, np.asarray(positions(times), dtype=float)
    return times, np.array([traj.sample(float(t)).pos_ned_m for t in times], dtype=float)


def check_flight_area(traj: Trajectory, name: str, area: FlightArea) -> str:
    """Raise ConfigError when ``traj`` leaves ``area``; return a one-line summary otherwise."""
    duration = float(traj.duration_s)
    if not (math.isfinite(duration) and 0 < duration <= area.max_duration_s):
        raise ConfigError(
            f"{name}: duration {duration:g} s; expected 0 < duration <= {area.max_duration_s:g} s"
        )
    times, pos = sample_positions(traj, 2000)
    if not np.all(np.isfinite(pos)):
        raise ConfigError(f"{name}: trajectory gives non-finite positions")
    horiz = float(np.max(np.hypot(pos[:, 0], pos[:, 1])))
    up = float(np.max(-pos[:, 2]))
    down = float(np.max(pos[:, 2]))
    speed = float(np.max(np.linalg.norm(np.diff(pos, axis=0), axis=1) / np.diff(times)))
    checks = [
        (horiz, area.max_horizontal_m, "horizontal distance", "m"),
        (up, area.max_altitude_m, "altitude", "m"),
        (down, area.max_below_start_m, "depth below the start point", "m"),
        (speed, area.max_speed_m_s, "speed", "m/s"),
    ]
    for value, limit, what, unit in checks:
        if value > limit:
            raise ConfigError(
                f"{name}: {what} {value:.2f} {unit} exceeds the flight-area limit {limit:g} {unit}"
            )
    return f"{duration:.1f} s, up to {up:.2f} m high, {horiz:.2f} m away, max {speed:.2f} m/s"
