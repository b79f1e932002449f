"""Seeded generators of the thesis's test maps (Sec. 2.2.4, 2.5.3, 2.6).

- ``random_boxes``: 20 x 20 x 6 m with randomly placed 1 m^3 obstacles up to a target occupied
  fraction (the octree and path benchmarks use up to 30 %);
- ``office``: one floor, 20 x 20 x 3 m, outer walls, a corridor, rooms with doors and desks;
- ``house``: two stories, 20 x 20 x 6 m, walls with doors on each floor, a slab between the
  floors, and a staircase whose stairwell connects them.

All return a fully known :class:`VoxelMap` (ground truth). The same seed gives the same map.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from flight.guidance.voxmap import VOXEL_M, GuidanceError, VoxelMap

Bool3 = NDArray[np.bool_]


def _vox(metres: float, voxel_m: float = VOXEL_M) -> int:
    return int(round(metres / voxel_m))


def _box(occ: Bool3, lo_m: tuple[float, float, float], hi_m: tuple[float, float, float]) -> None:
    """Fill the voxels of the box [lo, hi) given in metres."""
    lo = [max(_vox(v), 0) for v in lo_m]
    hi = [min(_vox(v), n) for v, n in zip(hi_m, occ.shape)]
    occ[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] = True


def _clear(occ: Bool3, lo_m: tuple[float, float, float], hi_m: tuple[float, float, float]) -> None:
    lo = [max(_vox(v), 0) for v in lo_m]
    hi = [min(_vox(v), n) for v, n in zip(hi_m, occ.shape)]
    occ[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] = False


def random_boxes(
    seed: int, fill: float = 0.3, size_m: tuple[float, float, float] = (20.0, 20.0, 6.0)
) -> VoxelMap:
    """1 m^3 cubes at random voxel positions until ``fill`` of the map is occupied.

    The two opposite lower corners (1 m cubes) are kept free: the path benchmarks plan between them.
    """
    if not 0.0 <= fill <= 0.3:
        raise GuidanceError(f"random map: fill {fill} must be in [0, 0.3] (thesis Sec. 2.2.4)")
    rng = np.random.default_rng(seed)
    shape = tuple(_vox(s) for s in size_m)
    occ = np.zeros(shape, dtype=bool)
    edge = _vox(1.0)
    target = fill * occ.size
    n_occ = 0
    while n_occ < target:
        i, j, k = (int(rng.integers(0, n - edge + 1)) for n in shape)
        block = occ[i : i + edge, j : j + edge, k : k + edge]
        n_occ += block.size - int(block.sum())
        block[...] = True
    _clear(occ, (0, 0, 0), (1, 1, 1))
    _clear(occ, (size_m[0] - 1, size_m[1] - 1, 0), (size_m[0], size_m[1], 1))
    return VoxelMap.from_occupied(occ, name=f"random{int(round(fill * 100))}")


def _walls_with_doors(occ: Bool3, z0: float, z1: float, rng: np.random.Generator) -> None:
    """Outer walls, a corridor along x at y in [9, 11] m and rooms each side with doors."""
    t = 0.2  # wall thickness
    sx, sy = occ.shape[0] * VOXEL_M, occ.shape[1] * VOXEL_M
    _box(occ, (0, 0, z0), (sx, t, z1))
    _box(occ, (0, sy - t, z0), (sx, sy, z1))
    _box(occ, (0, 0, z0), (t, sy, z1))
    _box(occ, (sx - t, 0, z0), (sx, sy, z1))
    door_h = min(2.0, z1 - z0 - 0.4)
    for y_wall in (9.0, 11.0):  # corridor walls, one door per room
        _box(occ, (0, y_wall - t / 2, z0), (sx, y_wall + t / 2, z1))
        for room_x in (0.0, 5.0, 10.0, 15.0):
            door_x = room_x + 1.0 + float(rng.integers(0, 3))
            _clear(occ, (door_x, y_wall - t, z0), (door_x + 1.0, y_wall + t, z0 + door_h))
    for x_wall in (5.0, 10.0, 15.0):  # walls between rooms, each with a connecting door
        for y0, y1 in ((0.0, 9.0), (11.0, sy)):
            _box(occ, (x_wall - t / 2, y0, z0), (x_wall + t / 2, y1, z1))
            door_y = y0 + 2.0 + float(rng.integers(0, 4))
            _clear(occ, (x_wall - t, door_y, z0), (x_wall + t, door_y + 1.0, z0 + door_h))


def _desks(occ: Bool3, z0: float, rng: np.random.Generator, per_room: int = 2) -> None:
    for room_x in (0.0, 5.0, 10.0, 15.0):
        for y0 in (1.0, 12.0):
            for _ in range(per_room):
                x = room_x + 0.6 + float(rng.uniform(0, 2.6))
                y = y0 + float(rng.uniform(0, 5.0))
                _box(occ, (x, y, z0), (x + 1.6, y + 0.8, z0 + 0.8))


def office(seed: int) -> VoxelMap:
    """One office floor, 20 x 20 x 3 m: corridor, eight rooms with doors, desks."""
    rng = np.random.default_rng(seed)
    occ = np.zeros((_vox(20.0), _vox(20.0), _vox(3.0)), dtype=bool)
    _walls_with_doors(occ, 0.0, 3.0, rng)
    _desks(occ, 0.0, rng)
    return VoxelMap.from_occupied(occ, name="office")


def house(seed: int) -> VoxelMap:
    """Two stories, 20 x 20 x 6 m: walls and doors on each floor, a slab at 3 m, a staircase.

    The staircase climbs along +x in the corridor (y in [9.2, 10.8] m) from x = 2 m: fifteen
    steps of 0.2 m rise and 0.4 m run, under a 2 x 1.6 m stairwell opening in the slab.
    """
    rng = np.random.default_rng(seed)
    occ = np.zeros((_vox(20.0), _vox(20.0), _vox(6.0)), dtype=bool)
    _walls_with_doors(occ, 0.0, 2.8, rng)
    _walls_with_doors(occ, 3.0, 6.0, rng)
    _box(occ, (0, 0, 2.8), (20.0, 20.0, 3.0))  # slab between the floors
    x0, rise, run = 2.0, 0.2, 0.4
    for s in range(14):
        _box(occ, (x0 + s * run, 9.2, 0.0), (x0 + (s + 1) * run, 10.8, (s + 1) * rise))
    _clear(occ, (x0 + 3.0, 9.2, 2.8), (x0 + 5.6, 10.8, 3.0))  # stairwell
    _desks(occ, 0.0, rng, per_room=1)
    _desks(occ, 3.0, rng, per_room=1)
    return VoxelMap.from_occupied(occ, name="house")


GENERATORS: dict[str, Callable[[int], VoxelMap]] = {
    "random30": lambda seed: random_boxes(seed, 0.3),
    "random10": lambda seed: random_boxes(seed, 0.1),
    "office": office,
    "house": house,
}


def make_map(name: str, seed: int) -> VoxelMap:
    """The map ``name`` (one of :data:`GENERATORS`) for ``seed``; one-line error for bad names."""
    try:
        gen = GENERATORS[name]
    except KeyError:
        raise GuidanceError(
            f"unknown map {name!r}; expected one of {', '.join(GENERATORS)}"
        ) from None
    return gen(seed)
