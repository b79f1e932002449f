"""flight/sim: fixed-step simulator of the QRBP on its stands (see :mod:`flight.sim.simulator`)."""

from flight.sim.packing import STANDS
from flight.sim.simulator import (
    BatchSimulator,
    EstimatorConfig,
    LoadCells,
    Simulator,
    TruthState,
)

__all__ = ["STANDS", "BatchSimulator", "EstimatorConfig", "LoadCells", "Simulator", "TruthState"]
