"""The ForceSensor protocol: what the runner sees of load cells (real CAN cells or simulated)."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Protocol

from bench.rig import LoadCell
from flight.errors import SafetyError


class SensorFault(SafetyError):
    """A load cell reports an error, overload or a storm of garbled frames."""


class SensorStale(SensorFault):
    """A load cell has been silent (no valid frame) for longer than the rig allows."""


@dataclass(frozen=True, slots=True)
class CellReading:
    """One valid frame, converted: ``quantity`` is thrust (N) or torque (N m) at the rotor."""

    cell: str
    rotor: int
    axis: str
    t_s: float
    counts: int
    force_n: float
    quantity: float
    temperature_c: float


@dataclass(frozen=True, slots=True)
class CellHealth:
    """Frame statistics of one cell since the sensor opened."""

    cell: str
    frames: int
    garbled: int
    missing: int
    out_of_sequence: int
    status_errors: int
    age_s: float


class ForceSensor(Protocol):
    @property
    def cells(self) -> tuple[LoadCell, ...]: ...

    def poll(self) -> list[CellReading]:
        """All valid readings received since the last call (non-blocking)."""
        ...

    def check(self, cells: Iterable[str] | None = None) -> None:
        """Raise :class:`SensorStale` / :class:`SensorFault` if a cell (of ``cells``) is bad."""
        ...

    def health(self) -> list[CellHealth]: ...

    def set_calibration(self, cell: LoadCell) -> None:
        """Replace the counts-to-force calibration of the cell with the same name."""
        ...

    def clear_faults(self) -> None:
        """Forget latched faults (a new run starts fresh; within a run they stay latched)."""
        ...

    def close(self) -> None: ...
