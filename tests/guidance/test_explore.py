"""The exploration loop: explored fraction is monotone, same input same result, metrics add up."""

from __future__ import annotations

import numpy as np
import pytest

from flight.guidance.explore import ExploreResult, explorable, explore
from flight.guidance.voxmap import GuidanceError, VoxelMap


def two_rooms() -> VoxelMap:
    """8 x 6 x 2 m: a wall with a door splits it, a box in the first room."""
    occ = np.zeros((40, 30, 10), bool)
    occ[20, :, :] = True
    occ[20, 12:18, :8] = False  # door
    occ[8:12, 8:12, :5] = True  # a box
    return VoxelMap.from_occupied(occ, "two rooms")


@pytest.fixture(scope="module")
def run() -> ExploreResult:
    return explore(
        two_rooms(), "reckless", start_m=np.array([1.0, 1.0, 1.0]), target=0.9, max_goals=25
    )


def test_explored_fraction_is_monotone_and_metrics_consistent(run: ExploreResult) -> None:
    fractions = [f for _, f in run.history]
    times = [t for t, _ in run.history]
    assert np.all(np.diff(fractions) >= 0)
    assert np.all(np.diff(times) >= 0)
    assert run.explored_fraction >= fractions[-1]
    assert run.explored_fraction > 0.5  # the vehicle went through the door
    k = run.knots
    assert k is not None and run.flight_time_s == pytest.approx(k.t_s[-1] - k.t_s[0])
    assert run.distance_m == pytest.approx(
        float(np.sum(np.linalg.norm(np.diff(k.pos, axis=0), axis=1)))
    )
    assert np.all(np.diff(k.t_s) > 0)
    assert (k.pos[:, 0] > 4.0).any()  # reached the second room
    summary = run.summary()
    for key in (
        "status",
        "explored_fraction",
        "flight_time_s",
        "distance_m",
        "mean_obstacle_distance_m",
        "collisions",
        "planning_ms",
    ):
        assert key in summary


def test_same_input_same_result(run: ExploreResult) -> None:
    again = explore(
        two_rooms(), "reckless", start_m=np.array([1.0, 1.0, 1.0]), target=0.9, max_goals=25
    )
    assert again.goals == run.goals
    assert again.knots is not None and run.knots is not None
    np.testing.assert_array_equal(again.knots.pos, run.knots.pos)


def test_explorable_excludes_obstacle_insides() -> None:
    m = two_rooms()
    rel = explorable(m)
    assert not rel[10, 10, 2]  # inside the box
    assert rel[8, 10, 2] and rel[0, 0, 0]  # its face, free space


def test_bad_behaviour_is_an_error() -> None:
    with pytest.raises(GuidanceError, match="behaviour 'sneaky'"):
        explore(two_rooms(), "sneaky")
