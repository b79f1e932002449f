"""Octree partition (Alg. 2.2.1) and goal selection."""

from __future__ import annotations

import numpy as np
import pytest

from flight.guidance.camera import Camera, observe
from flight.guidance.maps import random_boxes
from flight.guidance.octree import (
    OctreeParams,
    goal_in_bin,
    partition,
    rank_bins,
    summed_area,
)
from flight.guidance.voxmap import GuidanceError, VoxelMap


def explored_map(seed: int) -> VoxelMap:
    truth = random_boxes(seed, 0.2)
    belief = VoxelMap.unknown(truth.shape, "belief")
    rng = np.random.default_rng(seed)
    for _ in range(6):
        observe(belief, truth, rng.uniform([1, 1, 1], [19, 19, 5]), rng.uniform(0, 6.3), Camera())
    return belief


PARAMS = [
    OctreeParams(0.35, 0.2, 4, 0.0),
    OctreeParams(0.9, 0.2, 4, 0.0),
    OctreeParams(0.9, 2.4, 160, 0.3),
    OctreeParams(0.6, 0.4, 20, 0.1),
]


@pytest.mark.parametrize("params", PARAMS)
def test_leaves_partition_the_map_exactly(params: OctreeParams) -> None:
    m = explored_map(1)
    bins = partition(m, params)
    cover = np.zeros(m.shape, np.int32)
    for lo, hi in zip(bins.lo, bins.hi):
        cover[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] += 1
    assert (cover == 1).all(), "every voxel in exactly one leaf"
    for b in range(0, len(bins), max(len(bins) // 50, 1)):
        lo, hi = bins.lo[b], bins.hi[b]
        box = (slice(lo[0], hi[0]), slice(lo[1], hi[1]), slice(lo[2], hi[2]))
        assert bins.n_explored[b] == m.explored[box].sum()
        assert bins.n_occupied[b] == m.occupied[box].sum()


def test_split_rule_of_alg_2_2_1() -> None:
    """A leaf that is not 1 voxel deep satisfies none of the division conditions' conjunction."""
    m = explored_map(2)
    p = OctreeParams(0.6, 0.4, 20, 0.1)
    bins = partition(m, p)
    assert len(bins) > 8
    n = bins.n
    l_min = np.min(bins.hi - bins.lo, axis=1) * m.voxel_m
    would_split = (bins.n_explored / n < p.mu1) & (l_min / 2 >= p.mu2)
    would_split &= (bins.n_explored >= p.mu3) | (bins.n_occupied / n >= p.mu4)
    assert not would_split.any()
    # the unexplored map is the root's eight children only (nothing explored to divide on)
    blank = VoxelMap.unknown(m.shape, "blank")
    assert len(partition(blank, p)) == 8


def test_summed_area_table() -> None:
    a = np.random.default_rng(0).random((9, 7, 5)) > 0.4
    s = summed_area(a)
    assert s[-1, -1, -1] == a.sum() and s[4, 3, 2] == a[:4, :3, :2].sum()


def test_goal_selection_behaviours() -> None:
    m = explored_map(3)
    bins = partition(m, OctreeParams())
    vehicle = np.array([1.0, 1.0, 1.0])
    sysm = rank_bins(bins, vehicle, m.voxel_m, "systematic")
    greedy = rank_bins(bins, vehicle, m.voxel_m, "greedy")
    unexplored = bins.n - bins.n_explored
    assert unexplored[sysm[0]] == unexplored.max()
    dist = np.linalg.norm(bins.barycenters_m(m.voxel_m)[greedy] - vehicle, axis=1)
    assert np.all(np.diff(dist) >= 0)
    free = ~m.occupied
    goal = goal_in_bin(bins, int(sysm[0]), free)
    assert goal is not None and free[goal]
    lo, hi = bins.lo[sysm[0]], bins.hi[sysm[0]]
    assert np.all(np.asarray(goal) >= lo) and np.all(np.asarray(goal) < hi)
    with pytest.raises(GuidanceError, match="goal behaviour"):
        rank_bins(bins, vehicle, m.voxel_m, "random")
