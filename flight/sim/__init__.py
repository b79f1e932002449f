"""flight/sim: fixed-step simulator of the QRBP on its stands (see :mod:`flight.sim.simulator`).

Front ends build it with :func:`make_simulator` and offer the stands of :data:`STANDS`.
"""

from flight.sim.factory import PHYSICS_HZ, BenchSupply, make_simulator
from flight.sim.simulator import (
    BatchSimulator,
    EstimatorConfig,
    LoadCells,
    Simulator,
    TruthState,
)
from flight.sim.stands import FIXTURE_STANDS, STANDS

__all__ = [
    "FIXTURE_STANDS",
    "PHYSICS_HZ",
    "STANDS",
    "BatchSimulator",
    "BenchSupply",
    "EstimatorConfig",
    "LoadCells",
    "Simulator",
    "TruthState",
    "make_simulator",
]
