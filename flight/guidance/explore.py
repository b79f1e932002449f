"""The exploration loop of Sec. 2.6: goal -> path -> regions -> trajectory -> fly -> map update,
until the target share of the map is explored.

The vehicle flies the planned trajectory exactly (ideal tracking) while the forward camera looks
along its heading twice a second; the belief map it plans on starts unknown. Before each plan the
vehicle, at rest, turns its camera along the path's first metre and re-plans if that showed new
obstacles; the plan is cut after ``horizon_vox`` path voxels (the camera's range) and ends at
rest, so every plan starts from rest and the flown trajectory is continuous (position to jerk).
Only the part of the path the camera has already seen is flown, inside regions that keep clear of
unexplored voxels too (unexplored voxels count as free for path planning, as the thesis assumes,
but not for flying).
A trajectory that meets an obstacle nobody had seen is counted in ``collisions``.

*Explorable* voxels (the denominator of the explored fraction) are the true free voxels and the
occupied voxels with a free face neighbour: an obstacle's inside cannot be seen.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import binary_dilation

from flight.guidance import costs, octree, paths
from flight.guidance.camera import Camera, observe
from flight.guidance.fmpc import FmpcParams, Knots
from flight.guidance.pipeline import plan_along
from flight.guidance.voxmap import GuidanceError, VoxelMap

F = NDArray[np.float64]
Index = tuple[int, int, int]


@dataclass(frozen=True)
class Setting:
    """A behaviour of Sec. 2.6: path cost, trajectory coasting, goal selection."""

    path: costs.Behaviour
    mu13: float
    goals: str


SETTINGS = {
    "reckless": Setting(costs.RECKLESS, 1.0, "systematic"),
    "tactical": Setting(costs.TACTICAL, 0.7, "greedy"),
}


@dataclass
class ExploreResult:
    status: str
    explored_fraction: float
    flight_time_s: float
    distance_m: float
    explored_voxels: int
    mean_obstacle_distance_m: float
    collisions: int
    planning_ms: list[float]
    history: list[tuple[float, float]]
    knots: Knots | None = None
    goals: list[Index] = field(default_factory=list)

    def summary(self) -> dict[str, object]:
        ms = np.asarray(self.planning_ms) if self.planning_ms else np.zeros(1)
        return {
            "status": self.status,
            "explored_fraction": round(self.explored_fraction, 4),
            "flight_time_s": round(self.flight_time_s, 2),
            "distance_m": round(self.distance_m, 2),
            "explored_voxels_per_s": round(self.explored_voxels / max(self.flight_time_s, 1e-9), 2),
            "mean_obstacle_distance_m": round(self.mean_obstacle_distance_m, 3),
            "collisions": self.collisions,
            "planning_ms": {
                "median": round(float(np.median(ms)), 2),
                "p95": round(float(np.percentile(ms, 95)), 2),
            },
            "goals": len(self.goals),
        }


def explorable(truth: VoxelMap) -> NDArray[np.bool_]:
    occ = truth.occupied
    face = np.zeros((3, 3, 3), bool)
    face[1, 1, :] = face[1, :, 1] = face[:, 1, 1] = True
    return ~occ | (occ & binary_dilation(~occ, structure=face))


def nearest_traversable(pen: NDArray[np.int32], near: Index) -> Index:
    ok = np.argwhere(pen >= 0)
    if not len(ok):
        raise GuidanceError("map has no voxel the vehicle fits in")
    j = int(np.argmin(np.sum((ok - np.asarray(near)) ** 2, axis=1)))
    return (int(ok[j][0]), int(ok[j][1]), int(ok[j][2]))


@dataclass
class _Flight:
    """What has been flown so far."""

    t: list[float] = field(default_factory=list)
    states: list[F] = field(default_factory=list)  # (3, 4) each
    yaw: list[float] = field(default_factory=list)

    def add(self, k: Knots, upto: int, t0: float) -> None:
        first = 1 if self.t else 0
        for i in range(first, upto + 1):
            self.t.append(t0 + float(k.t_s[i] - k.t_s[0]))
            self.states.append(np.stack([k.pos[i], k.vel[i], k.acc[i], k.jerk[i]], axis=1))
            self.yaw.append(float(k.yaw[i]))

    def knots(self, start: F) -> Knots:
        if not self.states:  # nothing flown: the start, at rest
            self.add(Knots(np.zeros(1), start[None], *(np.zeros((1, 3)),) * 3, np.zeros(1)), 0, 0.0)
        X = np.asarray(self.states)
        return Knots(
            np.asarray(self.t), X[:, :, 0], X[:, :, 1], X[:, :, 2], X[:, :, 3], np.asarray(self.yaw)
        )


def explore(
    truth: VoxelMap,
    behaviour: str,
    start_m: F | None = None,
    target: float = 0.97,
    max_goals: int = 200,
    horizon_vox: int = 20,
    camera: Camera | None = None,
    octree_params: octree.OctreeParams | None = None,
    on_goal: Callable[[ExploreResult, VoxelMap], None] | None = None,
) -> ExploreResult:
    """Explore ``truth`` from ``start_m`` until ``target`` of it is explored (deterministic)."""
    if behaviour not in SETTINGS:
        raise GuidanceError(f"behaviour {behaviour!r}; expected one of {', '.join(SETTINGS)}")
    setting = SETTINGS[behaviour]
    cam = camera or Camera()
    params = FmpcParams(mu13=setting.mu13)
    oparams = octree_params or octree.OctreeParams()
    belief = VoxelMap.unknown(truth.shape, f"{truth.name} (belief)", truth.voxel_m)
    relevant = explorable(truth)
    truth_dist = costs.obstacle_distance_vox(truth.occupied)
    pen0 = costs.entry_costs(truth_dist, setting.path)
    sv = truth.index_of(start_m if start_m is not None else np.ones(3))
    sv_t: Index = (int(sv[0]), int(sv[1]), int(sv[2]))
    truth.check_voxel(sv_t, "start")
    start = nearest_traversable(pen0, sv_t)  # out of an obstacle's clearance, if it was in one
    pos = belief.centers(np.asarray([start]))[0]
    for yaw in np.arange(8) * np.pi / 4:  # look around before the first plan
        observe(belief, truth, pos, float(yaw), cam)
    flight = _Flight()
    state = np.zeros((3, 4))
    state[:, 0] = pos
    yaw0 = 0.0
    t_now = 0.0
    res = ExploreResult("incomplete", 0.0, 0.0, 0.0, 0, 0.0, 0, [], [])
    rejected: set[Index] = set()
    current: Index | None = None
    pmin = costs.min_entry_cost(setting.path)
    for _ in range(max_goals):
        res.explored_fraction = belief.explored_fraction(relevant)
        res.history.append((t_now, res.explored_fraction))
        if res.explored_fraction >= target:
            res.status = "complete"
            break
        t0 = time.perf_counter()
        hv = belief.index_of(state[:, 0])
        here: Index = (int(hv[0]), int(hv[1]), int(hv[2]))
        found = None
        for look in range(2):
            dist = costs.obstacle_distance_vox(belief.occupied)
            pen = costs.entry_costs(dist, setting.path)
            _free_around(pen, belief.occupied, here)
            found = _path_to(pen, pmin, here, current) if current is not None else None
            if found is None:
                found = _next_path(belief, pen, pmin, here, state[:, 0], setting, oparams, rejected)
            if found is None or look:
                break
            ahead = belief.centers(found[1][min(5, len(found[1]) - 1)][None])[0] - state[:, 0]
            yaw0 = float(np.arctan2(ahead[1], ahead[0])) if np.any(ahead[:2]) else yaw0
            if observe(belief, truth, state[:, 0], yaw0, cam) == 0:
                break  # nothing new: the path stands
        if found is None:
            res.status = "stalled"
            break
        goal, path = found
        res.goals.append(goal)
        # fly only what the camera has seen: the path up to its first unexplored voxel
        # ... and keeps the vehicle's clearance from unexplored voxels as from obstacles
        unsafe = belief.occupied | ~belief.explored
        _clear_around(unsafe, belief.occupied, here, int(setting.path.clearance_vox) + 1)
        clear = costs.obstacle_distance_vox(unsafe)[path[:, 0], path[:, 1], path[:, 2]]
        seen = clear >= setting.path.clearance_vox
        seen[0] = True  # where the vehicle is
        n_seen = int(np.argmin(seen)) if not seen.all() else len(path)
        reaches = n_seen == len(path) and len(path) <= horizon_vox + 1
        path = path[: min(n_seen, horizon_vox + 1)]
        if len(path) < 2:
            rejected.add(goal)
            current = None
            continue
        # commit to a goal until it is reached (no flip-flopping between bins); a reached goal is
        # never chosen again, even if its bin still has voxels the camera cannot see
        current = None if reaches else goal
        if current is None:
            rejected.add(goal)
        try:
            seen_free = VoxelMap.from_occupied(unsafe, "seen free")
            plan = plan_along(belief, path, dist, params, x0=state, yaw0=yaw0, region_map=seen_free)
        except GuidanceError:
            rejected.add(goal)  # no feasible trajectory from this state: try another goal
            current = None
            continue
        res.planning_ms.append((time.perf_counter() - t0) * 1e3)
        k = plan.knots
        upto = _fly(k, belief, truth, cam, setting, res)
        flight.add(k, upto, t_now)
        t_now += float(k.t_s[upto] - k.t_s[0])
        state = np.stack([k.pos[upto], k.vel[upto], k.acc[upto], k.jerk[upto]], axis=1)
        yaw0 = float(k.yaw[upto])
        if on_goal is not None:
            on_goal(res, belief)
    flown = flight.knots(pos)
    res.knots = flown
    res.flight_time_s = t_now
    res.distance_m = float(np.sum(np.linalg.norm(np.diff(flown.pos, axis=0), axis=1)))
    vox = np.clip(truth.index_of(flown.pos), 0, np.asarray(truth.shape) - 1)
    d_m = truth_dist[vox[:, 0], vox[:, 1], vox[:, 2]] * truth.voxel_m
    res.mean_obstacle_distance_m = float(np.mean(np.minimum(d_m, 1e3)))
    res.collisions = int(truth.occupied[vox[:, 0], vox[:, 1], vox[:, 2]].sum())
    res.explored_fraction = belief.explored_fraction(relevant)
    res.explored_voxels = int((belief.explored & relevant).sum())
    if res.status != "complete" and res.explored_fraction >= target:
        res.status = "complete"
    return res


def _clear_around(
    unsafe: NDArray[np.bool_], occupied: NDArray[np.bool_], here: Index, r: int
) -> None:
    """The space the vehicle stands in is known free, seen or not (below the camera's view)."""
    box = tuple(slice(max(h - r, 0), h + r + 1) for h in here)
    unsafe[box] = occupied[box]


def _free_around(
    pen: NDArray[np.int32], occupied: NDArray[np.bool_], here: Index, r: int = 2
) -> None:
    """Let the vehicle leave the clearance zone it may have entered before an obstacle was seen."""
    box = tuple(slice(max(h - r, 0), h + r + 1) for h in here)
    sub = pen[box]
    sub[(sub < 0) & ~occupied[box]] = 0


def _path_to(
    pen: NDArray[np.int32], pmin: int, here: Index, goal: Index
) -> tuple[Index, NDArray[np.int64]] | None:
    try:
        return goal, paths.astar(pen, here, goal, pmin).path
    except GuidanceError:
        return None


def _next_path(
    belief: VoxelMap,
    pen: NDArray[np.int32],
    pmin: int,
    here: Index,
    pos: F,
    setting: Setting,
    oparams: octree.OctreeParams,
    rejected: set[Index],
    tries: int = 30,
) -> tuple[Index, NDArray[np.int64]] | None:
    """The best reachable goal of the octree's ranking and the path to it."""
    bins = octree.partition(belief, oparams)
    ranked = octree.rank_bins(bins, pos, belief.voxel_m, setting.goals)
    traversable = pen >= 0
    avoid = np.asarray(sorted(rejected), np.int64).reshape(-1, 3)
    n_tried = 0
    for b in ranked:
        goal = octree.goal_in_bin(bins, int(b), traversable, avoid)
        if goal is None or goal in rejected or goal == here:
            continue
        n_tried += 1
        try:
            return goal, paths.astar(pen, here, goal, pmin).path
        except GuidanceError:
            rejected.add(goal)
        if n_tried >= tries:
            break
    return None


def _fly(
    k: Knots, belief: VoxelMap, truth: VoxelMap, cam: Camera, setting: Setting, res: ExploreResult
) -> int:
    """Fly the knots, observing every 0.5 s; returns the last knot flown."""
    frame_every = max(int(round(0.5 / max(float(k.t_s[1] - k.t_s[0]), 1e-9))), 1)
    last = len(k.t_s) - 1
    for i in range(frame_every, last + 1, frame_every):
        observe(belief, truth, k.pos[i], float(k.yaw[i]), cam)
    if last % frame_every:
        observe(belief, truth, k.pos[last], float(k.yaw[last]), cam)
    return last
