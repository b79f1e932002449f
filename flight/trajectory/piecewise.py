"""Piecewise-linear position trajectories (constant-velocity segments and holds).

The thesis's flight profiles (Ch. 5, Fig. 5.1 and 5.3) are exactly this shape: climb at a constant
rate, hold, step, descend. Velocity is the segment slope (a feedforward term for the controllers);
acceleration is zero inside segments (the velocity steps at the knots are the thesis's own profile).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flight.errors import ConfigError
from flight.types import Setpoint

_ZERO3 = np.zeros(3)


@dataclass(frozen=True)
class PiecewiseLinearTrajectory:
    """Position knots ``pos_ned_m[i]`` at times ``t_s[i]``, linearly interpolated.

    Parameters
    ----------
    t_s : (N,) strictly increasing knot times, starting at 0.
    pos_ned_m : (N, 3) NED positions relative to the start point, metres.
    yaw_rad : heading held throughout.
    name : label for logs and plots.
    """

    t_s: NDArray[np.float64]
    pos_ned_m: NDArray[np.float64]
    yaw_rad: float = 0.0
    name: str = "piecewise"
    # Derived in __post_init__ (lookup tables for the per-tick sample).
    _knots_s: list[float] = field(init=False, repr=False, compare=False)
    _slopes: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=float)
        p = np.asarray(self.pos_ned_m, dtype=float)
        if t.ndim != 1 or t.size < 2:
            raise ConfigError(f"trajectory {self.name!r}: needs at least 2 knots, got {t.size}")
        if p.shape != (t.size, 3):
            raise ConfigError(
                f"trajectory {self.name!r}: positions must be ({t.size}, 3), got {p.shape}"
            )
        if not np.all(np.diff(t) > 0):
            raise ConfigError(f"trajectory {self.name!r}: knot times must strictly increase")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(p))):
            raise ConfigError(f"trajectory {self.name!r}: knots must be finite numbers")
        object.__setattr__(self, "t_s", t - t[0])
        object.__setattr__(self, "pos_ned_m", p)
        object.__setattr__(self, "_knots_s", (t - t[0]).tolist())
        object.__setattr__(self, "_slopes", np.diff(p, axis=0) / np.diff(t)[:, None])

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])

    def sample(self, t_s: float) -> Setpoint:
        # Called once per controller tick: scalar min/max and bisect, not numpy on scalars.
        duration_s = float(self.t_s[-1])
        t = min(max(float(t_s), 0.0), duration_s)
        last = self.t_s.size - 2
        i = min(max(bisect.bisect_right(self._knots_s, t) - 1, 0), last)
        t0 = self._knots_s[i]
        vel = self._slopes[i]
        pos = self.pos_ned_m[i] + vel * (t - t0)
        if t_s >= duration_s or t_s < 0.0:
            vel = _ZERO3
        return Setpoint(t_s=float(t_s), pos_ned_m=pos, vel_ned_m_s=vel.copy(), yaw_rad=self.yaw_rad)


def from_segments(
    start_ned_m: Sequence[float],
    segments: Sequence[tuple[float, Sequence[float]]],
    name: str,
    yaw_rad: float = 0.0,
) -> PiecewiseLinearTrajectory:
    """Build from ``(duration_s, end_pos_ned_m)`` segments following ``start_ned_m``.

    A zero-duration segment is a step: it is given 1 ms so the knots stay strictly increasing.
    """
    times = [0.0]
    points = [np.asarray(start_ned_m, dtype=float)]
    for duration_s, end in segments:
        if duration_s < 0:
            raise ConfigError(f"trajectory {name!r}: segment duration {duration_s} s is negative")
        times.append(times[-1] + max(float(duration_s), 1e-3))
        points.append(np.asarray(end, dtype=float))
    return PiecewiseLinearTrajectory(np.array(times), np.array(points), yaw_rad=yaw_rad, name=name)
