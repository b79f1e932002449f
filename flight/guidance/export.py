"""Planned trajectories in the laboratory's JSON trajectory format (read by
``flight.trajectory.files``): 7th-order segments between knots, highest power first, NED.

Each interval is the unique 7th-order polynomial with the knots' position, velocity, acceleration
and jerk at both ends (C3 across knots). The map frame is x north, y east, z up; NED is
``(x, y, -z)``, relative to the first knot so that the vehicle flies it from where it stands.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from flight.guidance.fmpc import Knots

F = NDArray[np.float64]
_NED = np.array([1.0, 1.0, -1.0])


def hermite7(T: float, start: F, end: F) -> F:
    """Coefficients (8,) highest power first of the polynomial on [0, T] with
    ``start = [p, v, a, j]`` at 0 and ``end`` at T."""
    c_low = np.array([start[0], start[1], start[2] / 2, start[3] / 6])
    # rows: value, 1st, 2nd, 3rd derivative at T of t^4..t^7
    M = np.array(
        [
            [T**4, T**5, T**6, T**7],
            [4 * T**3, 5 * T**4, 6 * T**5, 7 * T**6],
            [12 * T**2, 20 * T**3, 30 * T**4, 42 * T**5],
            [24 * T, 60 * T**2, 120 * T**3, 210 * T**4],
        ]
    )
    low = np.array(
        [
            [1, T, T**2, T**3],
            [0, 1, 2 * T, 3 * T**2],
            [0, 0, 2, 6 * T],
            [0, 0, 0, 6],
        ]
    )
    c_high = np.linalg.solve(M, end - low @ c_low)
    return np.r_[c_low, c_high][::-1]


def lab_json(knots: Knots, relative: bool = True) -> dict[str, Any]:
    """The document (``waypoints`` 3 x N, ``waypoint_times``, coefficients 3 (N - 1) x 8)."""
    origin = knots.pos[0] if relative else np.zeros(3)
    series = [(knots.pos - origin) * _NED, knots.vel * _NED, knots.acc * _NED, knots.jerk * _NED]
    rows = []
    for k in range(len(knots.t_s) - 1):
        T = float(knots.t_s[k + 1] - knots.t_s[k])
        for a in range(3):
            start = np.array([s[k, a] for s in series])
            end = np.array([s[k + 1, a] for s in series])
            rows.append(hermite7(T, start, end).tolist())
    return {
        "waypoints": series[0].T.tolist(),
        "waypoint_times": (knots.t_s - knots.t_s[0]).tolist(),
        "piecewise_polynomial_coefficients": rows,
    }
