"""Built-in flight profiles and the registry ``get_profile(name, **params)``.

- ``hover`` (thesis Ch. 5, Fig. 5.1): ascend at 0.5 m/s to 1 m, hold 10 s, descend at 0.5 m/s.
- ``forward`` (thesis Ch. 5, Fig. 5.3): ascend at 0.5 m/s to 1 m, hold 5 s, step x to 6 m, hold
  12 s, descend at 0.5 m/s. The thesis steps ``x_cmd``; ``x_ramp_s`` > 0 replaces the step by a
  ramp (0 keeps the thesis's step).

Positions are NED metres relative to the start point (up is negative down). Other modules add
profiles with :func:`register_profile` (the fixture and transition profiles live in
``fixture_profiles.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from flight.errors import ConfigError
from flight.trajectory.fixture_profiles import FIXTURE_PROFILES
from flight.trajectory.piecewise import PiecewiseLinearTrajectory, from_segments
from flight.types import Trajectory


def hover_profile(
    altitude_m: float = 1.0, climb_rate_m_s: float = 0.5, hold_s: float = 10.0
) -> PiecewiseLinearTrajectory:
    """Thesis hover flight (Fig. 5.1)."""
    _check_positive(altitude_m=altitude_m, climb_rate_m_s=climb_rate_m_s)
    _check_non_negative(hold_s=hold_s)
    climb_s = altitude_m / climb_rate_m_s
    up = [0.0, 0.0, -altitude_m]
    return from_segments(
        [0.0, 0.0, 0.0],
        [(climb_s, up), (hold_s, up), (climb_s, [0.0, 0.0, 0.0])],
        name="hover",
    )


def forward_profile(
    altitude_m: float = 1.0,
    climb_rate_m_s: float = 0.5,
    pre_hold_s: float = 5.0,
    distance_m: float = 6.0,
    x_ramp_s: float = 0.0,
    hold_s: float = 12.0,
) -> PiecewiseLinearTrajectory:
    """Thesis forward flight (Fig. 5.3): a step of ``distance_m`` along north (x)."""
    _check_positive(altitude_m=altitude_m, climb_rate_m_s=climb_rate_m_s)
    _check_non_negative(pre_hold_s=pre_hold_s, x_ramp_s=x_ramp_s, hold_s=hold_s)
    climb_s = altitude_m / climb_rate_m_s
    up = [0.0, 0.0, -altitude_m]
    there = [distance_m, 0.0, -altitude_m]
    return from_segments(
        [0.0, 0.0, 0.0],
        [
            (climb_s, up),
            (pre_hold_s, up),
            (x_ramp_s, there),
            (hold_s, there),
            (climb_s, [distance_m, 0.0, 0.0]),
        ],
        name="forward",
    )


@dataclass(frozen=True)
class ProfileSpec:
    """A named profile: its builder (keyword parameters with defaults) and a one-line help."""

    builder: Callable[..., Trajectory]
    help: str


_REGISTRY: dict[str, ProfileSpec] = {
    "hover": ProfileSpec(hover_profile, "ascend 0.5 m/s to 1 m, hold 10 s, descend (Fig. 5.1)"),
    "forward": ProfileSpec(
        forward_profile, "ascend to 1 m, hold 5 s, step x to 6 m, hold 12 s, descend (Fig. 5.3)"
    ),
    **{name: ProfileSpec(builder, text) for name, (builder, text) in FIXTURE_PROFILES.items()},
}


def register_profile(name: str, builder: Callable[..., Trajectory], help_text: str) -> None:
    """Add a profile to the registry (used by other trajectory modules at import)."""
    _REGISTRY[name] = ProfileSpec(builder, help_text)


def profile_names() -> list[str]:
    return sorted(_REGISTRY)


def profile_help() -> dict[str, str]:
    return {name: spec.help for name, spec in sorted(_REGISTRY.items())}


def get_profile(name: str, **params: Any) -> Trajectory:
    """Build the profile ``name`` with keyword ``params`` overriding its defaults."""
    spec = _REGISTRY.get(name)
    if spec is None:
        raise ConfigError(
            f"unknown profile {name!r}; expected one of {', '.join(sorted(_REGISTRY))}"
        )
    try:
        return spec.builder(**params)
    except TypeError as err:
        raise ConfigError(f"profile {name!r}: bad parameters {sorted(params)}: {err}") from err


def _check_positive(**values: float) -> None:
    for key, value in values.items():
        if not value > 0:
            raise ConfigError(f"profile parameter {key} must be > 0, got {value}")


def _check_non_negative(**values: float) -> None:
    for key, value in values.items():
        if not value >= 0:
            raise ConfigError(f"profile parameter {key} must be >= 0, got {value}")
