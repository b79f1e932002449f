"""A* and LPA*: compiled planners equal the reference; LPA* equals A* after every map change."""

from __future__ import annotations

import numpy as np
import pytest

from flight.guidance import paths, paths_ref
from flight.guidance.costs import (
    RECKLESS,
    TACTICAL,
    Behaviour,
    entry_costs,
    min_entry_cost,
    neighbour_offsets,
    obstacle_distance_vox,
    octile,
    update_entry_costs,
)
from flight.guidance.maps import random_boxes
from flight.guidance.voxmap import GuidanceError


def small_map(seed: int, fill: float = 0.08) -> np.ndarray:
    rng = np.random.default_rng(seed)
    occ = np.zeros((24, 20, 8), dtype=bool)
    for _ in range(int(fill * occ.size / 8)):
        i, j, k = rng.integers(0, 22), rng.integers(0, 18), rng.integers(0, 6)
        occ[i : i + 2, j : j + 2, k : k + 2] = True
    occ[:3, :3, :3] = False
    occ[-3:, -3:, :3] = False
    return occ


def test_heuristic_is_the_exact_free_grid_distance() -> None:
    """octile() equals Dijkstra on an empty grid: admissible and consistent."""
    pen = np.zeros((7, 6, 5), np.int32)
    start = (0, 0, 0)
    for goal in [(6, 5, 4), (3, 0, 2), (6, 1, 1), (2, 5, 0)]:
        cost, _ = paths_ref.astar(pen, 0, int(np.ravel_multi_index(goal, pen.shape)))
        assert cost == octile(start, goal)


@pytest.mark.parametrize("behaviour", [RECKLESS, TACTICAL])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_compiled_planners_match_the_reference(behaviour: Behaviour, seed: int) -> None:
    pen = entry_costs(obstacle_distance_vox(small_map(seed)), behaviour)
    pm = min_entry_cost(behaviour)
    s, t = (1, 1, 1), (22, 18, 1)
    ref_cost, ref_path = paths_ref.astar(
        pen, *(int(np.ravel_multi_index(v, pen.shape)) for v in (s, t)), pmin=pm
    )
    a = paths.astar(pen, s, t, pm)
    lp = paths.LPAStar(pen, s, t, pm).compute()
    lp_own = paths.LPAStar(pen, s, t, pm).compute_lpa()
    ref_lpa = paths_ref.LPAStar(
        pen, *(int(np.ravel_multi_index(v, pen.shape)) for v in (s, t)), pmin=pm
    )
    assert a.cost == lp.cost == lp_own.cost == ref_cost == ref_lpa.compute()
    for res in (a, lp, lp_own):
        assert tuple(res.path[0]) == s and tuple(res.path[-1]) == t
        assert path_cost(pen, res.path) == res.cost


def path_cost(pen: np.ndarray, path: np.ndarray) -> int:
    offs, steps = neighbour_offsets()
    step_of = {tuple(o): int(c) for o, c in zip(offs.tolist(), steps.tolist())}
    total = 0
    for a, b in zip(path[:-1], path[1:]):
        assert pen[tuple(b)] >= 0, "path enters a blocked voxel"
        total += step_of[tuple((b - a).tolist())] + int(pen[tuple(b)])
    return total


@pytest.mark.parametrize("behaviour", [RECKLESS, TACTICAL])
def test_lpastar_cost_equals_astar_after_every_change(behaviour: Behaviour) -> None:
    """Obstacles dropped on the current path one by one (Sec. 2.3.4), and some removed."""
    occ = random_boxes(5, 0.1).occupied[:60, :60, :12].copy()
    pen = entry_costs(obstacle_distance_vox(occ), behaviour)
    pm = min_entry_cost(behaviour)
    s, t = (1, 1, 1), (57, 57, 2)
    lpa = paths.LPAStar(pen, s, t, pm, margin=1000.0)  # repairs, never the fall-back
    res = lpa.compute()
    assert res.cost == paths.astar(pen, s, t, pm).cost
    rng = np.random.default_rng(0)
    repaired = 0
    for step in range(14):
        changed = np.zeros_like(occ)
        if step % 5 == 4:  # remove a block somewhere
            ii = np.argwhere(occ)
            i, j, k = ii[rng.integers(len(ii))]
            occ[i, j, k] = False
            changed[i, j, k] = True
        else:  # a 3-voxel block on the middle of the current path
            p = res.path[len(res.path) // 2 + int(rng.integers(-5, 6))]
            lo = np.maximum(p - 1, 0)
            box = tuple(slice(a, b) for a, b in zip(lo, p + 2))
            changed[box] = ~occ[box]
            occ[box] = True
        flat = update_entry_costs(pen, occ, changed, behaviour)
        full = entry_costs(obstacle_distance_vox(occ), behaviour)
        assert np.array_equal(pen, full), "local cost update differs from a full recompute"
        res = lpa.repair(flat)
        fresh = paths.astar(pen, s, t, pm)
        assert res.cost == fresh.cost, f"change {step}: LPA* {res.cost} != A* {fresh.cost}"
        assert path_cost(pen, res.path) == res.cost
        repaired += not res.fell_back
    assert repaired == 14  # every change was repaired, none fell back to a fresh search


def test_unreachable_goal_and_goal_in_obstacle_are_errors() -> None:
    occ = np.zeros((20, 20, 6), dtype=bool)
    occ[10, :, :] = True  # a wall cutting the map in two
    pen = entry_costs(obstacle_distance_vox(occ), RECKLESS)
    with pytest.raises(GuidanceError, match="unreachable"):
        paths.astar(pen, (2, 2, 2), (17, 17, 2))
    with pytest.raises(GuidanceError, match="inside an obstacle"):
        paths.astar(pen, (2, 2, 2), (10, 5, 2))
    with pytest.raises(GuidanceError, match="outside the map"):
        paths.LPAStar(pen, (2, 2, 2), (30, 5, 2))


def test_fall_back_gives_the_astar_cost_too() -> None:
    """With no repair budget every change falls back to a fresh search: still A*'s cost."""
    occ = random_boxes(5, 0.1).occupied[:60, :60, :12].copy()
    pen = entry_costs(obstacle_distance_vox(occ), RECKLESS)
    s, t = (1, 1, 1), (57, 57, 2)
    lpa = paths.LPAStar(pen, s, t, 0, margin=0.0)
    res = lpa.compute()
    fell_back = 0
    for j in (1, 2, 3):
        changed = np.zeros_like(occ)
        p = res.path[len(res.path) * j // 5]
        box = tuple(slice(max(int(c) - 1, 0), int(c) + 2) for c in p)
        changed[box] = ~occ[box]
        occ[box] = True
        res = lpa.repair(update_entry_costs(pen, occ, changed, RECKLESS))
        fell_back += res.fell_back
        assert res.cost == paths.astar(pen, s, t).cost
    assert fell_back >= 2  # a one-pop budget rarely suffices
