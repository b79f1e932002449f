"""Closed-loop studies of the controllers on the flight simulator: default uncertainty, the gain set
of each profile, Monte Carlo over uncertain vehicles.

The real vehicle differed from its model (docs/facts.md: the commanded hover thrust showed a 14 %
mass error), so by default ``qrbp simulate`` flies a vehicle that differs from the controller's
model: :data:`DEFAULT_UNCERTAINTY` (mass +15 %, inertia +30 %, wing forces -20 %; the simulator
adds sensor noise and a 5 ms estimator delay). :func:`monte_carlo` samples vehicles in the box
mass x [1.0, 1.15], inertia x [0.7, 1.3], wing forces x [0.8, 1.2] with distinct noise seeds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from flight.errors import ConfigError


@dataclass(frozen=True)
class Uncertainty:
    """True vehicle / controller model ratios."""

    mass_scale: float = 1.15
    inertia_scale: float = 1.3
    aero_scale: float = 0.8

    def as_dict(self) -> dict[str, float]:
        return {
            "mass_scale": self.mass_scale,
            "inertia_scale": self.inertia_scale,
            "aero_scale": self.aero_scale,
        }


DEFAULT_UNCERTAINTY = Uncertainty()
NOMINAL = Uncertainty(1.0, 1.0, 1.0)
MONTE_CARLO_BOX = {"mass_scale": (1.0, 1.15), "inertia_scale": (0.7, 1.3), "aero_scale": (0.8, 1.2)}

#: gain set flown on each profile (the thesis used its forward set for the forward flight)
PROFILE_GAIN_SETS = {
    "forward": "forward",
    "pendulum-balance": "pendulum",
    "pendulum-sine": "pendulum",
    "transition": "transition",
}


def gain_set_for_profile(profile: str) -> str:
    """The gain set a profile is flown with by default (``hover`` for any other profile)."""
    return PROFILE_GAIN_SETS.get(profile, "hover")


def sample_vehicles(n: int, seed: int = 0) -> list[Uncertainty]:
    """``n`` vehicles drawn uniformly from :data:`MONTE_CARLO_BOX` (reproducible by seed)."""
    if n < 1:
        raise ConfigError(f"--monte-carlo {n}: expected at least 1 vehicle")
    rng = np.random.default_rng(seed)
    return [
        Uncertainty(*(float(rng.uniform(*MONTE_CARLO_BOX[k])) for k in MONTE_CARLO_BOX))
        for _ in range(n)
    ]


def _distribution(values: Sequence[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=float)
    return {
        "min": round(float(v.min()), 5),
        "p50": round(float(np.percentile(v, 50)), 5),
        "p90": round(float(np.percentile(v, 90)), 5),
        "max": round(float(v.max()), 5),
        "mean": round(float(v.mean()), 5),
    }


def monte_carlo(
    run: Callable[[Uncertainty, int], dict[str, Any]],
    vehicles: Sequence[Uncertainty],
    seed: int = 0,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, Any]:
    """Fly every vehicle (``run(uncertainty, seed) -> summary dict`` of ``qrbp simulate``).

    Returns one JSON-able object: the fraction that completed the profile (``stable``: status
    "completed"), the distribution of each RMS, and the worst vehicle.
    """
    summaries = []
    for i, unc in enumerate(vehicles):
        summaries.append(run(unc, seed + i))
        if progress is not None:
            progress(i + 1, len(vehicles))
    stable = [s["status"] == "completed" for s in summaries]
    out: dict[str, Any] = {
        "n": len(summaries),
        "fraction_stable": round(sum(stable) / len(summaries), 4),
        "n_unstable": len(summaries) - sum(stable),
        "rms_m": {
            axis: _distribution([s["rms_m"][axis] for s in summaries]) for axis in ("x", "y", "z")
        },
        "rms_deg": {
            axis: _distribution([s["rms_deg"][axis] for s in summaries])
            for axis in ("roll", "pitch", "yaw")
        },
        "box": {k: list(v) for k, v in MONTE_CARLO_BOX.items()},
    }
    worst = int(np.argmax([max(s["rms_m"].values()) for s in summaries]))
    out["worst"] = {
        "vehicle": vehicles[worst].as_dict(),
        "seed": seed + worst,
        "status": summaries[worst]["status"],
        "rms_m": summaries[worst]["rms_m"],
    }
    unstable = [
        {"vehicle": vehicles[i].as_dict(), "seed": seed + i, "reason": summaries[i]["reason"]}
        for i, ok in enumerate(stable)
        if not ok
    ]
    out["unstable"] = unstable[:10]
    return out
