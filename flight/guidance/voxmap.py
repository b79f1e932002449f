"""Voxel map: explored / occupied voxels with an occupancy confidence (thesis Sec. 2.2.1).

A voxel is *explored* once the camera has seen it and *occupied* when the confidence that its
interior is occupied reaches a user threshold. Confidence is kept as log-odds so repeated
observations accumulate; unknown voxels start at even odds, i.e. unexplored and unoccupied (the
thesis's default, which encourages the more aggressive behaviour).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from flight.errors import QrbpError

VOXEL_M = 0.2
"""Edge of one voxel (thesis Sec. 2.2.4)."""
LOGODDS_HIT = 2.2
"""Log-odds added by a ray ending in a voxel (p = 0.9)."""
LOGODDS_MISS = -0.85
"""Log-odds added by a ray passing through a voxel (p = 0.3)."""
LOGODDS_CLAMP = 10.0
"""Bound of the log-odds, so a voxel can change its state after enough contrary observations."""


class GuidanceError(QrbpError, ValueError):
    """A bad map, an unreachable goal, a goal inside an obstacle, or an infeasible plan."""


def logit(p: float) -> float:
    return float(np.log(p / (1.0 - p)))


@dataclass
class VoxelMap:
    """Occupancy log-odds and explored flags on a regular grid of ``voxel_m`` cubes.

    Parameters
    ----------
    logodds : (nx, ny, nz) float32 array
        Confidence that each voxel is occupied, as log-odds (0 = unknown).
    explored : (nx, ny, nz) bool array
        Whether the camera has seen the voxel.
    voxel_m : float
        Voxel edge in metres.
    threshold : float
        Occupied when the probability reaches this value (in (0.5, 1)).
    name : str
        Which generator made it (shown in reports).
    """

    logodds: NDArray[np.float32]
    explored: NDArray[np.bool_]
    voxel_m: float = VOXEL_M
    threshold: float = 0.7
    name: str = ""
    _occupied: NDArray[np.bool_] | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.logodds.ndim != 3 or min(self.logodds.shape) < 1:
            raise GuidanceError(
                f"map {self.name!r}: logodds must be a 3-D array, got {self.logodds.shape}"
            )
        if self.explored.shape != self.logodds.shape:
            raise GuidanceError(
                f"map {self.name!r}: explored {self.explored.shape} and logodds "
                f"{self.logodds.shape} differ in shape"
            )
        if not 0.5 < self.threshold < 1.0:
            raise GuidanceError(
                f"map {self.name!r}: threshold {self.threshold} must be in (0.5, 1)"
            )
        if not self.voxel_m > 0:
            raise GuidanceError(f"map {self.name!r}: voxel_m {self.voxel_m} must be positive")

    @classmethod
    def from_occupied(
        cls, occupied: NDArray[np.bool_], name: str, voxel_m: float = VOXEL_M
    ) -> VoxelMap:
        """A fully known map (ground truth): occupied voxels at the clamp, free ones at -clamp."""
        lo = np.where(occupied, LOGODDS_CLAMP, -LOGODDS_CLAMP).astype(np.float32)
        return cls(lo, np.ones(occupied.shape, dtype=bool), voxel_m=voxel_m, name=name)

    @classmethod
    def unknown(cls, shape: tuple[int, int, int], name: str, voxel_m: float = VOXEL_M) -> VoxelMap:
        """A map nothing of which has been seen."""
        return cls(np.zeros(shape, np.float32), np.zeros(shape, bool), voxel_m=voxel_m, name=name)

    @property
    def shape(self) -> tuple[int, int, int]:
        s = self.logodds.shape
        return (int(s[0]), int(s[1]), int(s[2]))

    @property
    def size_m(self) -> NDArray[np.float64]:
        return np.asarray(self.shape, dtype=float) * self.voxel_m

    @property
    def occupied(self) -> NDArray[np.bool_]:
        """Voxels whose occupancy confidence reached the threshold (cached until the next update)."""
        if self._occupied is None:
            self._occupied = self.logodds >= logit(self.threshold)
        return self._occupied

    def touch(self) -> None:
        """Forget cached derived arrays after ``logodds`` was changed in place."""
        self._occupied = None

    def copy(self) -> VoxelMap:
        return VoxelMap(
            self.logodds.copy(), self.explored.copy(), self.voxel_m, self.threshold, self.name
        )

    def centers(self, idx: NDArray[np.int64]) -> NDArray[np.float64]:
        """Centres (n, 3) in metres of voxel indices (n, 3)."""
        return (np.asarray(idx, dtype=float) + 0.5) * self.voxel_m

    def index_of(self, pos_m: NDArray[np.float64]) -> NDArray[np.int64]:
        """Voxel indices of positions (..., 3) in metres (not clipped)."""
        return np.floor(np.asarray(pos_m, dtype=float) / self.voxel_m).astype(np.int64)

    def inside(self, idx: NDArray[np.int64]) -> NDArray[np.bool_]:
        """Whether voxel indices (..., 3) lie in the map."""
        idx = np.asarray(idx)
        return np.all((idx >= 0) & (idx < np.asarray(self.shape)), axis=-1)

    def flat(self, idx: tuple[int, int, int]) -> int:
        nx, ny, nz = self.shape
        return (idx[0] * ny + idx[1]) * nz + idx[2]

    def unflat(self, n: int) -> tuple[int, int, int]:
        _, ny, nz = self.shape
        return (n // (ny * nz), (n // nz) % ny, n % nz)

    def check_voxel(self, idx: tuple[int, int, int], what: str) -> None:
        """Raise a one-line error if ``idx`` is outside the map or occupied."""
        if not bool(self.inside(np.asarray(idx))):
            raise GuidanceError(
                f"{what} {tuple(idx)} is outside the map {self.name!r} of {self.shape} voxels"
            )
        if bool(self.occupied[idx]):
            raise GuidanceError(f"{what} {tuple(idx)} is inside an obstacle of map {self.name!r}")

    def explored_fraction(self, relevant: NDArray[np.bool_] | None = None) -> float:
        """Explored share of ``relevant`` voxels (all voxels if None)."""
        if relevant is None:
            return float(self.explored.mean())
        n = int(relevant.sum())
        return float((self.explored & relevant).sum() / n) if n else 1.0
