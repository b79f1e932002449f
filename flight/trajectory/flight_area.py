"""Flight-area limits a trajectory must respect before it is flown (pure; NED metres from the start).

The check itself is the one pre-flight check, :func:`flight.trajectory.preflight.check_trajectory`
(every front end before arming, and the ground station also when a trajectory is loaded), so a
file can be well formed and still be refused for asking for 300 m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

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

    @staticmethod
    def simulation() -> FlightArea:
        """No field around a simulated vehicle: only the ground and the duration limit hold
        (the vehicle's own limits stay, :class:`flight.trajectory.preflight.VehicleLimits`)."""
        return FlightArea(
            max_horizontal_m=math.inf, max_altitude_m=math.inf, max_speed_m_s=math.inf
        )


def sample_positions(traj: Trajectory, n_points: int) -> tuple[FloatArray, FloatArray]:
    """Times (n,) and positions (n, 3) evenly over the trajectory, for any ``Trajectory``."""
    times = np.linspace(0.0, traj.duration_s, max(n_points, 2))
    positions = getattr(traj, "positions", None)
    if callable(positions):
        return times, np.asarray(positions(times), dtype=float)
    return times, np.array([traj.sample(float(t)).pos_ned_m for t in times], dtype=float)
