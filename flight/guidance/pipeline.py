"""From a path of voxels to a flyable trajectory: waypoints -> regions -> fMPC (Sec. 2.1)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.guidance import regions as R
from flight.guidance.fmpc import FmpcParams, Knots, plan_trajectory
from flight.guidance.voxmap import VoxelMap

F = NDArray[np.float64]


@dataclass(frozen=True)
class Plan:
    waypoints: F
    regions: list[R.Region]
    knots: Knots


def waypoints_of(path_vox: NDArray[np.int64], m: VoxelMap, spacing: int = 5) -> F:
    """Every ``spacing``-th voxel centre of the path, and its end."""
    idx = list(range(0, len(path_vox), spacing))
    if idx[-1] != len(path_vox) - 1:
        idx.append(len(path_vox) - 1)
    return m.centers(path_vox[idx])


def plan_along(
    m: VoxelMap,
    path_vox: NDArray[np.int64],
    distance_vox: NDArray[np.float64],
    params: FmpcParams,
    x0: F | None = None,
    yaw0: float = 0.0,
    spacing: int = 5,
    region_map: VoxelMap | None = None,
) -> Plan:
    """SFC regions on each waypoint pair (they contain the segment), the obstacle point nearest
    each waypoint (eq. 2.7's coasting point), and the fMPC trajectory through the waypoints.

    ``region_map`` (default ``m``) is the map the regions must keep clear of, e.g. one where
    unexplored voxels count as occupied."""
    wps = waypoints_of(path_vox, m, spacing)
    if x0 is not None:
        wps[0] = x0[:, 0]
    rm = m if region_map is None else region_map
    regs = [R.sfc(rm, wps[k], wps[k + 1]) for k in range(len(wps) - 1)]
    shelters: list[F | None] = []
    for k in range(len(wps) - 1):
        loc = R.local_obstacles(m, wps[k], 2.0)
        if len(loc.points):
            j = int(np.argmin(np.linalg.norm(loc.points - wps[k], axis=1)))
            shelters.append(loc.points[j])
        else:
            shelters.append(None)
    vox = np.clip(m.index_of(wps), 0, np.asarray(m.shape) - 1)
    clear = np.minimum(distance_vox[vox[:, 0], vox[:, 1], vox[:, 2]], 1e3) * m.voxel_m
    knots = plan_trajectory(wps, regs, shelters, clear, params, x0=x0, yaw0=yaw0)
    return Plan(wps, regs, knots)
