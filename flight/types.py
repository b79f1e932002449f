"""Data types shared by the model, the controllers, the link, the runner and the UI.

Frames (see ``flight/model/frames.py`` for the thesis frames J and P):
- inertial: NED (north, east, down), metres, as PX4's LOCAL_POSITION_NED;
- body: FRD (forward, right, down) as PX4 uses it; attitude ``q_wxyz`` rotates body FRD -> NED.
Units are in the field names; angles are radians.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

Vec3 = NDArray[np.float64]

U1_RANGE = (0.0, 1.0)
"""Normalized total thrust input U1 (thesis Ch. 4.2)."""
U_MOMENT_RANGE = (-0.5, 0.5)
"""Normalized moment inputs U2 (roll), U3 (pitch), U4 (yaw) in frame P (thesis Ch. 4.2)."""


@dataclass(frozen=True, slots=True)
class ActuatorInputs:
    """The thesis's normalized Pixhawk inputs U1..U4 (frame P), = PX4 actuator controls group 0.

    u1: total thrust in [0, 1]; u2, u3, u4: roll, pitch, yaw moment in [-0.5, 0.5].
    """

    u1: float
    u2: float
    u3: float
    u4: float

    @staticmethod
    def zero() -> ActuatorInputs:
        return ActuatorInputs(0.0, 0.0, 0.0, 0.0)

    def as_array(self) -> NDArray[np.float64]:
        return np.array([self.u1, self.u2, self.u3, self.u4], dtype=float)

    def is_finite(self) -> bool:
        return bool(np.all(np.isfinite(self.as_array())))

    def clipped(self) -> ActuatorInputs:
        """Inputs clipped to their ranges (callers report saturation themselves)."""
        # Plain min/max: called every tick, np.clip on scalars costs microseconds each.
        lo, hi = U_MOMENT_RANGE
        return ActuatorInputs(
            min(max(float(self.u1), U1_RANGE[0]), U1_RANGE[1]),
            min(max(float(self.u2), lo), hi),
            min(max(float(self.u3), lo), hi),
            min(max(float(self.u4), lo), hi),
        )


@dataclass(frozen=True, slots=True)
class StateEstimate:
    """Vehicle state as the autopilot estimates it (what a controller sees).

    ``t_s`` is the time of validity on the vehicle's clock.
    """

    t_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    q_wxyz: NDArray[np.float64]
    omega_frd_rad_s: Vec3


@dataclass(frozen=True, slots=True)
class Setpoint:
    """One sample of a reference trajectory (NED, relative to the start point).

    ``attitude_cmd_rad`` (roll, pitch, yaw in the thesis's angle convention) is set only by fixture
    protocols that disable position control and command the attitude directly (Ch. 4.3.4).
    """

    t_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3 = field(default_factory=lambda: np.zeros(3))
    acc_ned_m_s2: Vec3 = field(default_factory=lambda: np.zeros(3))
    yaw_rad: float = 0.0
    attitude_cmd_rad: tuple[float, float, float] | None = None


class Trajectory(Protocol):
    """A time-parameterized reference: ``sample(t_s)`` for t in [0, duration_s]."""

    @property
    def duration_s(self) -> float: ...

    def sample(self, t_s: float) -> Setpoint: ...


@dataclass(frozen=True, slots=True)
class ControllerOutput:
    """What a flight controller returns each tick.

    ``saturated`` names the inputs that were clipped (reported, never silently clipped);
    ``diagnostics`` holds named internals (errors, adaptive gain norms, mode) for logging.
    """

    inputs: ActuatorInputs
    saturated: tuple[str, ...] = ()
    diagnostics: dict[str, float] = field(default_factory=dict)


class FlightController(Protocol):
    """A controller as the simulator, the runner and the ground station drive it.

    Implementations keep their explicit, named state in a frozen dataclass and advance it with a
    pure step function; this object only holds the current state between ticks.
    """

    @property
    def rate_hz(self) -> float: ...

    def reset(self, est: StateEstimate) -> None: ...

    def update(self, est: StateEstimate, sp: Setpoint) -> ControllerOutput: ...
