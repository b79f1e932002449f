"""Monte-Carlo study of a profile: fly many vehicles that differ from the controller's model.

``qrbp simulate --monte-carlo N`` and scripts call :func:`run_monte_carlo`; the sampling box and
the statistics are those of :mod:`flight.control.studies`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from flight.control.studies import Uncertainty, monte_carlo, sample_vehicles
from flight.simulate import run_simulation


def run_monte_carlo(
    n: int,
    *,
    profile: str = "hover",
    controller: str | None = None,
    seed: int = 0,
    stand: str = "free",
    controller_rate_hz: float = 100.0,
    physics_hz: float = 1000.0,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Fly ``n`` sampled vehicles (seeds ``seed``, ``seed + 1``, ...); one JSON-able report."""
    vehicles = sample_vehicles(n, seed)

    def fly(unc: Uncertainty, vehicle_seed: int) -> dict[str, Any]:
        result = run_simulation(
            profile=profile,
            controller=controller,
            seed=vehicle_seed,
            stand=stand,
            controller_rate_hz=controller_rate_hz,
            physics_hz=physics_hz,
            mass_scale=unc.mass_scale,
            inertia_scale=unc.inertia_scale,
            aero_scale=unc.aero_scale,
        )
        return result.summary()

    report = monte_carlo(fly, vehicles, seed, progress=progress)
    report.update(profile=profile, controller=controller, stand=stand)
    return report
