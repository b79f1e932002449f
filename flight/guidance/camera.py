"""Forward-facing camera: marks the voxels it sees as explored, by ray casting (Sec. 2.1).

The camera looks along the vehicle's roll axis (heading ``yaw`` in the horizontal plane, x north,
y east, z up, yaw counter-clockwise from x). Rays fan out over the field of view and are sampled
every half voxel up to the range; a ray stops at the first occupied voxel of the *true* map, which
it marks explored and observed occupied, after marking every voxel it crossed explored and
observed free. Everything is vectorised over rays and samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.guidance.voxmap import LOGODDS_CLAMP, LOGODDS_HIT, LOGODDS_MISS, VoxelMap


@dataclass(frozen=True)
class Camera:
    """Field of view (rad), range (m) and ray spacing (rad) of the forward camera."""

    h_fov_rad: float = np.deg2rad(90.0)
    v_fov_rad: float = np.deg2rad(60.0)
    range_m: float = 4.0
    ray_step_rad: float = np.deg2rad(2.5)

    def directions(self, yaw_rad: float) -> NDArray[np.float64]:
        """Unit ray directions (n_rays, 3) in the map frame."""
        az = np.arange(-self.h_fov_rad / 2, self.h_fov_rad / 2 + 1e-9, self.ray_step_rad) + yaw_rad
        el = np.arange(-self.v_fov_rad / 2, self.v_fov_rad / 2 + 1e-9, self.ray_step_rad)
        a, e = np.meshgrid(az, el, indexing="ij")
        return np.stack([np.cos(a) * np.cos(e), np.sin(a) * np.cos(e), np.sin(e)], axis=-1).reshape(
            -1, 3
        )


def observe(
    belief: VoxelMap, truth: VoxelMap, pos_m: NDArray[np.float64], yaw_rad: float, camera: Camera
) -> int:
    """Cast the camera's rays from ``pos_m`` on ``truth`` and update ``belief``.

    Returns the number of voxels newly marked explored.
    """
    dirs = camera.directions(yaw_rad).astype(np.float32)
    step_m = belief.voxel_m / 2
    dist = (np.arange(1, int(camera.range_m / step_m) + 1) * step_m).astype(np.float32)
    origin = np.asarray(pos_m, np.float32) / np.float32(belief.voxel_m)
    scaled = dirs / np.float32(belief.voxel_m)
    nx, ny, nz = belief.shape
    inside = np.ones((len(dirs), len(dist)), dtype=bool)
    flat = np.zeros((len(dirs), len(dist)), dtype=np.int64)
    for axis, n in enumerate((nx, ny, nz)):
        a = np.floor(origin[axis] + scaled[:, axis, None] * dist[None, :]).astype(np.int64)
        inside &= (a >= 0) & (a < n)
        flat = flat * n + np.clip(a, 0, n - 1)
    hit = truth.occupied.reshape(-1)[flat] & inside
    stop = hit | ~inside
    # first stopping sample of each ray (n_samples if none): the samples before it were crossed
    first = np.where(stop.any(axis=1), stop.argmax(axis=1), stop.shape[1])
    sample = np.arange(stop.shape[1])[None, :]
    free_flat = flat[sample < first[:, None]]
    hit_flat = flat[hit & (sample == first[:, None])]
    lo = belief.logodds.reshape(-1)
    ex = belief.explored.reshape(-1)
    before = int(np.count_nonzero(ex))
    # fancy assignment with repeated indices writes once: a voxel crossed by several rays of one
    # frame gets one observation
    hit_prior = lo[hit_flat]
    lo[free_flat] = np.maximum(lo[free_flat] + LOGODDS_MISS, -LOGODDS_CLAMP)
    lo[hit_flat] = np.minimum(hit_prior + LOGODDS_HIT, LOGODDS_CLAMP)
    ex[free_flat] = True
    ex[hit_flat] = True
    belief.touch()
    return int(np.count_nonzero(ex)) - before
