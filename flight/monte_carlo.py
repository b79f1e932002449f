"""Monte-Carlo study of a profile: fly many vehicles that differ from the controller's model.

``qrbp simulate --monte-carlo N`` and scripts call :func:`run_monte_carlo`; the sampling box and
the statistics are those of :mod:`flight.control.studies`, the execution (local processes or a
Dask cluster, journal, resume) that of :mod:`flight.study.executor`.

Vehicle ``i`` of a study with seed ``s`` is drawn from its own seed sequence
``SeedSequence([s, i])`` (:func:`vehicle`) and flies with sensor-noise seed ``s + i``
(the report's ``seed``): it is the same vehicle whichever executor flies it, and
:func:`fly_vehicle` flies it alone. Its mass, inertia and wing-force scales are the box's sample
times those of ``model_error``; every other error of ``model_error`` (rotor efficiency, CG offset,
payload, wind, gust) is the same for every vehicle.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from flight.control.studies import Uncertainty, monte_carlo, sample_vehicles
from flight.errors import ConfigError
from flight.sim.model_error import NOMINAL_VEHICLE, ModelError
from flight.study.executor import StudyOptions, run_study
from flight.study.journal import open_study_journal
from flight.study.seeds import check_seed, run_seed

if TYPE_CHECKING:
    from flight.types import Trajectory

TIMING_KEYS = ("wall_s", "realtime_factor", "controller_tick_us")
"""Summary fields that measure this machine, not the flight: left out of a vehicle's result."""


@dataclass(frozen=True)
class MonteCarloStudy:
    """Everything every vehicle of the study shares (pickled once per chunk to the workers)."""

    profile: str | Trajectory = "hover"
    """A profile's name or a trajectory (which must pickle)."""
    controller: str | None = None
    seed: int = 0
    stand: str = "free"
    controller_rate_hz: float = 100.0
    physics_hz: float = 1000.0
    model_error: ModelError = NOMINAL_VEHICLE
    controller_options: dict[str, Any] = field(default_factory=dict)

    @property
    def profile_name(self) -> str:
        if isinstance(self.profile, str):
            return self.profile
        return str(getattr(self.profile, "name", type(self.profile).__name__))

    def header(self, n: int) -> dict[str, Any]:
        """The journal header: the study's parameters (the calibration goes in by the caller)."""
        return {
            "kind": "monte-carlo",
            "n": n,
            "profile": self.profile_name,
            "controller": self.controller,
            "seed": self.seed,
            "stand": self.stand,
            "controller_rate_hz": self.controller_rate_hz,
            "physics_hz": self.physics_hz,
            "model_error": _error_json(self.model_error),
            "sampling": "SeedSequence([seed, index])",
        }


def _error_json(err: ModelError) -> dict[str, Any]:
    from dataclasses import asdict

    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(err).items()}


def vehicle(seed: int, index: int) -> Uncertainty:
    """Vehicle ``index`` of the study with seed ``seed`` (uniform in the Monte-Carlo box)."""
    return sample_vehicles(1, run_seed(seed, index))[0]


def fly_vehicle(study: MonteCarloStudy, index: int) -> dict[str, Any]:
    """Fly vehicle ``index`` alone: the summary of ``qrbp simulate`` without the timing fields."""
    from flight.simulate import run_simulation

    unc = vehicle(study.seed, index)
    result = run_simulation(
        profile=study.profile,
        controller=study.controller,
        seed=study.seed + index,
        stand=study.stand,
        controller_rate_hz=study.controller_rate_hz,
        physics_hz=study.physics_hz,
        mass_scale=unc.mass_scale,
        inertia_scale=unc.inertia_scale,
        aero_scale=unc.aero_scale,
        model_error=study.model_error,
        controller_options=dict(study.controller_options) or None,
    )
    summary = result.summary()
    for key in TIMING_KEYS:
        summary.pop(key, None)
    return summary


def run_monte_carlo(
    n: int,
    *,
    profile: str | Trajectory = "hover",
    controller: str | None = None,
    seed: int = 0,
    stand: str = "free",
    controller_rate_hz: float = 100.0,
    physics_hz: float = 1000.0,
    model_error: ModelError | None = None,
    controller_options: dict[str, Any] | None = None,
    options: StudyOptions = StudyOptions(workers=1),  # noqa: B008 (frozen)
    journal: bool = False,
    header_extra: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Fly ``n`` sampled vehicles; one JSON-able report (identical for every executor).

    ``controller_options`` go to every vehicle's controller (e.g. the calibration it flies);
    ``journal`` (or ``options.resume`` / ``options.journal``) journals the vehicles as they
    finish, with ``header_extra`` (e.g. the calibration's hash) in the journal's header."""
    check_seed(seed)
    if n < 1:
        raise ConfigError(f"--monte-carlo {n}: expected at least 1 vehicle")
    study = MonteCarloStudy(
        profile,
        controller,
        seed,
        stand,
        controller_rate_hz,
        physics_hz,
        model_error or NOMINAL_VEHICLE,
        dict(controller_options or {}),
    )
    book = None
    if journal or options.resume or options.journal is not None:
        header = {**study.header(n), **(header_extra or {})}
        book = open_study_journal(options.journal, header, options.resume)
    try:
        summaries = run_study(
            functools.partial(fly_vehicle, study),
            range(n),
            options,
            journal=book,
            describe=lambda i, _: {"vehicle": i},
            label=f"monte carlo {study.profile_name}",
        )
        if book is not None:
            book.finish()
    finally:
        if book is not None:
            book.close()
    vehicles = [vehicle(seed, i) for i in range(n)]
    report = monte_carlo(lambda _unc, s: summaries[s - seed], vehicles, seed)
    report.update(profile=study.profile_name, controller=controller, stand=stand)
    report["model_error"] = study.model_error.as_dict()
    return report
