"""Voxel maps, generators and the forward camera."""

from __future__ import annotations

import numpy as np
import pytest

from flight.guidance.camera import Camera, observe
from flight.guidance.maps import GENERATORS, make_map, random_boxes
from flight.guidance.voxmap import GuidanceError, VoxelMap


@pytest.mark.parametrize("name", sorted(GENERATORS))
def test_same_seed_same_map_and_other_seed_differs(name: str) -> None:
    a, b, c = make_map(name, 3), make_map(name, 3), make_map(name, 4)
    assert np.array_equal(a.occupied, b.occupied)
    assert not np.array_equal(a.occupied, c.occupied)
    assert a.voxel_m == pytest.approx(0.2)


def test_random_map_dimensions_and_fill() -> None:
    m = random_boxes(0, 0.3)
    assert m.shape == (100, 100, 30)  # 20 x 20 x 6 m in 0.2 m voxels
    assert 0.29 <= m.occupied.mean() <= 0.31
    assert not m.occupied[:5, :5, :5].any() and not m.occupied[-5:, -5:, :5].any()


def test_bad_map_name_and_fill_are_one_line_errors() -> None:
    with pytest.raises(GuidanceError, match="unknown map 'attic'"):
        make_map("attic", 0)
    with pytest.raises(GuidanceError, match="fill 0.5"):
        random_boxes(0, 0.5)


def test_house_has_two_floors_joined_by_the_stairwell() -> None:
    m = make_map("house", 0)
    slab = m.occupied[:, :, 14]  # z in [2.8, 3.0) m
    assert slab.mean() > 0.95 and not slab.all()  # a slab with an opening


def test_camera_sees_free_space_and_stops_at_walls() -> None:
    occ = np.zeros((40, 20, 10), dtype=bool)
    occ[20, :, :] = True  # a wall across x = 4 m
    truth = VoxelMap.from_occupied(occ, "wall")
    belief = VoxelMap.unknown(truth.shape, "belief")
    cam = Camera(range_m=7.0)
    n_new = observe(belief, truth, np.array([1.0, 2.0, 1.0]), 0.0, cam)
    assert n_new == int(belief.explored.sum()) > 100
    assert belief.explored[20].any()  # the wall itself is seen
    assert not belief.explored[21:].any()  # nothing behind it
    assert np.array_equal(belief.occupied, belief.occupied & occ)  # no false obstacle
    assert belief.occupied[20].any()
    # looking away (yaw = pi) the wall is not seen again, explored never shrinks
    before = belief.explored.copy()
    observe(belief, truth, np.array([1.0, 2.0, 1.0]), np.pi, cam)
    assert (belief.explored >= before).all()


def test_occupancy_needs_the_confidence_threshold() -> None:
    occ = np.zeros((20, 10, 5), dtype=bool)
    occ[10] = True
    truth = VoxelMap.from_occupied(occ, "wall")
    strict = VoxelMap.unknown(truth.shape, "b")
    strict.threshold = 0.95  # one hit (p = 0.9) is not enough
    observe(strict, truth, np.array([0.5, 1.0, 0.5]), 0.0, Camera())
    assert strict.explored[10].any() and not strict.occupied.any()
    observe(strict, truth, np.array([0.5, 1.0, 0.5]), 0.0, Camera())
    assert strict.occupied[10].any()
