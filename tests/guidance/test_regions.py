"""Convex regions: each contains its point or segment and excludes every obstacle voxel."""

from __future__ import annotations

import numpy as np
import pytest

from flight.guidance import paths, regions
from flight.guidance.costs import RECKLESS, entry_costs, obstacle_distance_vox
from flight.guidance.maps import house
from flight.guidance.voxmap import GuidanceError, VoxelMap


@pytest.fixture(scope="module")
def house_path() -> tuple[VoxelMap, np.ndarray]:
    m = house(0)
    pen = entry_costs(obstacle_distance_vox(m.occupied), RECKLESS)
    res = paths.astar(pen, (10, 10, 3), (90, 80, 20))  # ground floor to the upper floor
    return m, m.centers(res.path)


@pytest.mark.parametrize("method", regions.METHODS)
def test_region_contains_seed_and_excludes_every_obstacle(
    method: str, house_path: tuple[VoxelMap, np.ndarray]
) -> None:
    m, path = house_path
    obstacles = m.centers(np.argwhere(m.occupied))
    step = 9 if method == "iris" else 4
    for i in range(0, len(path) - 1, step):
        r = regions.region_for(method, m, path, i)
        assert r.contains(r.seed).all(), f"{method} at {i}: seed outside"
        inside = r.contains(obstacles, tol=0.0)
        assert not inside.any(), f"{method} at {i}: {inside.sum()} obstacle voxels inside"
        assert r.volume_m3() > 0
    if method == "sfc":
        assert r.seed.shape == (2, 3)  # a segment


def test_region_volumes_are_measured_exactly() -> None:
    """An empty map: SFC's region is the local box (a known volume); MDCA's the polytope of its
    tangent planes on a sphere of radius rho, which lies between the sphere and the box."""
    m = VoxelMap.from_occupied(np.zeros((30, 30, 30), bool), "empty")
    p = np.array([3.0, 3.0, 3.0])
    r = regions.sfc(m, p, p, rho_m=1.0)
    assert r.volume_m3() == pytest.approx(8.0, rel=1e-6)
    assert not r.bounded_by_obstacles()
    v = regions.mdca(m, p, rho_m=1.0).volume_m3()
    assert 4 / 3 * np.pi < v < 8.0


def test_iris_grows_beyond_the_first_sphere() -> None:
    occ = np.zeros((40, 40, 20), bool)
    occ[:, 18, :] = True  # two walls 1.4 m apart
    occ[:, 25, :] = True
    m = VoxelMap.from_occupied(occ, "corridor")
    p = np.array([4.0, 4.3, 2.0])
    r = regions.iris(m, p, rho_m=2.0)
    r_mdca = regions.mdca(m, p, rho_m=2.0)
    assert r.volume_m3() > r_mdca.volume_m3()
    obstacles = m.centers(np.argwhere(occ))
    assert not r.contains(obstacles, tol=0.0).any()


def test_unknown_method_is_a_one_line_error() -> None:
    m = VoxelMap.from_occupied(np.zeros((10, 10, 10), bool), "empty")
    with pytest.raises(GuidanceError, match="unknown region method 'voronoi'"):
        regions.region_for("voronoi", m, np.zeros((2, 3)) + 1.0, 0)
