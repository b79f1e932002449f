"""Seeds of a study's runs, from the study's seed and the run's index only.

Run ``i`` of a study with seed ``s`` draws from ``numpy.random.SeedSequence([s, i])``: the same
numbers whichever executor runs it, on however many workers, in whatever order, and whether it
is flown inside the study or alone. Distinct indices give independent streams.
"""

from __future__ import annotations

import numpy as np

from flight.errors import ConfigError


def check_seed(seed: int, option: str = "--seed") -> int:
    if not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"{option} {seed}: expected an integer >= 0")
    return seed


def run_sequence(study_seed: int, index: int) -> np.random.SeedSequence:
    """The seed sequence of run ``index`` (``SeedSequence([study_seed, index])``)."""
    check_seed(study_seed)
    return np.random.SeedSequence([study_seed, index])


def run_seed(study_seed: int, index: int) -> int:
    """One 64-bit integer seed of run ``index`` (for an API that takes an int)."""
    return int(run_sequence(study_seed, index).generate_state(1, np.uint64)[0])


def run_rng(study_seed: int, index: int) -> np.random.Generator:
    """A generator of run ``index``."""
    return np.random.default_rng(run_sequence(study_seed, index))
