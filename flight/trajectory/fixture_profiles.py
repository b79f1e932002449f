"""Profiles of the attitude fixtures (thesis Sec. 4.3.4) and the full transition.

- ``pendulum-balance`` (eq. 4.7): phi_cmd = 0, theta_cmd = pi/2, psi_cmd = 0, position control off.
- ``pendulum-sine`` (eq. 4.8): phi_cmd = A sin(B t), A = 1.0472 rad (60 deg), B = 0.6283 rad/s
  (10 s period), theta_cmd = pi/2, psi_cmd = 0.
- ``transition``: climb to ``altitude_m``, hover, accelerate north along a raised-cosine velocity
  profile to ``cruise_m_s`` (the controller pitches over into biplane mode as the wings take the
  weight), cruise ``cruise_s`` wing-borne, decelerate back to hover (back to quadcopter mode), hold,
  descend. The thesis never reached this (its forward flight stopped at about 30 deg of pitch).

Angles are the thesis's (phi about x^J, theta the pitch, psi about z^J). Listed in
:data:`FIXTURE_PROFILES`, which :mod:`flight.trajectory.profiles` adds to its registry.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from flight.errors import ConfigError
from flight.types import Setpoint, Trajectory

#: eq. 4.8
SINE_AMPLITUDE_RAD = 1.0472
SINE_RATE_RAD_S = 0.6283


def _check(**values: float) -> None:
    for key, value in values.items():
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"profile parameter {key} must be > 0, got {value}")


@dataclass(frozen=True)
class AttitudeProfile:
    """Attitude commanded directly (position control off): eq. 4.7 / 4.8."""

    duration_s: float
    amplitude_rad: float = 0.0
    rate_rad_s: float = SINE_RATE_RAD_S
    name: str = "pendulum-balance"

    def sample(self, t_s: float) -> Setpoint:
        t = min(max(t_s, 0.0), self.duration_s)
        phi = self.amplitude_rad * math.sin(self.rate_rad_s * t)
        return Setpoint(t_s=t, pos_ned_m=np.zeros(3), attitude_cmd_rad=(phi, 0.5 * math.pi, 0.0))


def pendulum_balance(duration_s: float = 20.0) -> AttitudeProfile:
    """Eq. 4.7 (Fig. 4.10)."""
    _check(duration_s=duration_s)
    return AttitudeProfile(duration_s, 0.0, SINE_RATE_RAD_S, "pendulum-balance")


def pendulum_sine(
    duration_s: float = 30.0,
    amplitude_rad: float = SINE_AMPLITUDE_RAD,
    rate_rad_s: float = SINE_RATE_RAD_S,
) -> AttitudeProfile:
    """Eq. 4.8 (Fig. 4.11): three periods by default."""
    _check(duration_s=duration_s, amplitude_rad=amplitude_rad, rate_rad_s=rate_rad_s)
    return AttitudeProfile(duration_s, amplitude_rad, rate_rad_s, "pendulum-sine")


@dataclass(frozen=True)
class _Segment:
    t0_s: float
    duration_s: float
    x0_m: float
    v0_m_s: float
    v1_m_s: float

    def state(self, t_s: float) -> tuple[float, float, float]:
        """(x, v, a) along a raised-cosine velocity change from v0 to v1 (constant if equal)."""
        tau = min(max(t_s - self.t0_s, 0.0), self.duration_s)
        dv, big_t = self.v1_m_s - self.v0_m_s, self.duration_s
        w = math.pi / big_t
        v = self.v0_m_s + 0.5 * dv * (1.0 - math.cos(w * tau))
        x = self.x0_m + self.v0_m_s * tau + 0.5 * dv * (tau - math.sin(w * tau) / w)
        a = 0.5 * dv * w * math.sin(w * tau) if tau < big_t else 0.0
        return x, v, a

    @property
    def x1_m(self) -> float:
        return self.state(self.t0_s + self.duration_s)[0]


@dataclass(frozen=True)
class TransitionProfile:
    """Quadcopter -> biplane -> quadcopter along north at constant altitude (see module doc)."""

    altitude_m: float
    climb_rate_m_s: float
    hover_s: float
    accel_s: float
    cruise_m_s: float
    cruise_s: float
    hold_s: float
    name: str = "transition"

    @property
    def _climb_s(self) -> float:
        return self.altitude_m / self.climb_rate_m_s

    @property
    def _segments(self) -> tuple[_Segment, _Segment, _Segment]:
        t0 = self._climb_s + self.hover_s
        acc = _Segment(t0, self.accel_s, 0.0, 0.0, self.cruise_m_s)
        cru = _Segment(t0 + self.accel_s, self.cruise_s, acc.x1_m, self.cruise_m_s, self.cruise_m_s)
        dec = _Segment(cru.t0_s + self.cruise_s, self.accel_s, cru.x1_m, self.cruise_m_s, 0.0)
        return acc, cru, dec

    @property
    def wing_borne_window_s(self) -> tuple[float, float]:
        """Start and end of the constant-speed cruise."""
        _, cru, _ = self._segments
        return cru.t0_s, cru.t0_s + cru.duration_s

    @property
    def extent_m(self) -> float:
        """Largest horizontal distance from the start (for the simulator's divergence check)."""
        return self._segments[2].x1_m

    @property
    def duration_s(self) -> float:
        dec = self._segments[2]
        return dec.t0_s + dec.duration_s + self.hold_s + self._climb_s

    def sample(self, t_s: float) -> Setpoint:
        t = min(max(t_s, 0.0), self.duration_s)
        climb = self._climb_s
        acc, cru, dec = self._segments
        x, vx, ax = 0.0, 0.0, 0.0
        for seg in (acc, cru, dec):
            if t >= seg.t0_s:
                x, vx, ax = seg.state(t)
        land_t0 = dec.t0_s + dec.duration_s + self.hold_s
        if t < climb:
            z, vz = -self.climb_rate_m_s * t, -self.climb_rate_m_s
        elif t < land_t0:
            z, vz = -self.altitude_m, 0.0
        else:
            z = -self.altitude_m + self.climb_rate_m_s * (t - land_t0)
            vz = self.climb_rate_m_s if z < 0 else 0.0
            z = min(z, 0.0)
        return Setpoint(
            t_s=t,
            pos_ned_m=np.array([x, 0.0, z]),
            vel_ned_m_s=np.array([vx, 0.0, vz]),
            acc_ned_m_s2=np.array([ax, 0.0, 0.0]),
        )


def transition(
    altitude_m: float = 10.0,
    climb_rate_m_s: float = 1.0,
    hover_s: float = 3.0,
    accel_s: float = 12.0,
    cruise_m_s: float = 16.0,
    cruise_s: float = 14.0,
    hold_s: float = 5.0,
) -> TransitionProfile:
    """Full transition and back (see module docstring)."""
    _check(
        altitude_m=altitude_m,
        climb_rate_m_s=climb_rate_m_s,
        accel_s=accel_s,
        cruise_m_s=cruise_m_s,
        cruise_s=cruise_s,
    )
    if hover_s < 0 or hold_s < 0:
        raise ConfigError(
            f"profile parameters hover_s, hold_s must be >= 0, got {hover_s}, {hold_s}"
        )
    return TransitionProfile(
        altitude_m, climb_rate_m_s, hover_s, accel_s, cruise_m_s, cruise_s, hold_s
    )


#: name -> (builder, one-line help); :mod:`flight.trajectory.profiles` adds them to its registry.
FIXTURE_PROFILES: dict[str, tuple[Callable[..., Trajectory], str]] = {
    "pendulum-balance": (
        pendulum_balance,
        "stand: balance at theta = pi/2, position off (eq. 4.7)",
    ),
    "pendulum-sine": (
        pendulum_sine,
        "stand: phi = 60 deg sin(0.628 t), theta = pi/2 (eq. 4.8)",
    ),
    "transition": (
        transition,
        "climb 10 m, quad -> biplane, 14 s wing-borne at 16 m/s, back, land",
    ),
}
