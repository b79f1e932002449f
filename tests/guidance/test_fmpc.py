"""fMPC planner: constraints and boundary conditions hold; the export reads back; the QP solver."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import minimize

from flight.guidance import paths
from flight.guidance.costs import RECKLESS, entry_costs, obstacle_distance_vox
from flight.guidance.export import hermite7, lab_json
from flight.guidance.fmpc import FmpcParams, end_acceleration, end_direction
from flight.guidance.maps import office
from flight.guidance.pipeline import plan_along
from flight.guidance.qp import solve_qp
from flight.trajectory.files import load_trajectory


@pytest.fixture(scope="module")
def office_plan():  # type: ignore[no-untyped-def]
    m = office(0)
    d = obstacle_distance_vox(m.occupied)
    res = paths.astar(entry_costs(d, RECKLESS), (10, 10, 5), (40, 70, 5))
    params = FmpcParams(mu13=0.7)
    return m, d, params, plan_along(m, res.path, d, params)


def segment_slices(plan, params):  # type: ignore[no-untyped-def]
    """Knot index ranges of each segment (its end knot is where the waypoint is reached)."""
    t = plan.knots.t_s
    ends = [int(np.argmin(np.abs(plan.knots.pos - w).sum(axis=1))) for w in plan.waypoints[1:]]
    starts = [0, *ends[:-1]]
    assert len(t) == ends[-1] + 1
    return list(zip(starts, ends))


def test_trajectory_stays_in_its_regions_and_meets_the_waypoints(office_plan) -> None:  # type: ignore[no-untyped-def]
    m, d, params, plan = office_plan
    k = plan.knots
    for seg, (i0, i1) in enumerate(segment_slices(plan, params)):
        region = plan.regions[seg]
        assert region.contains(k.pos[i0 + 1 : i1 + 1], tol=1e-6).all(), (
            f"segment {seg} leaves its region"
        )
        np.testing.assert_allclose(k.pos[i1], plan.waypoints[seg + 1], atol=1e-6)  # r_end
    occ = m.occupied
    vox = m.index_of(k.pos)
    assert not occ[vox[:, 0], vox[:, 1], vox[:, 2]].any()


def test_boundary_conditions_of_table_2_1(office_plan) -> None:  # type: ignore[no-untyped-def]
    m, d, params, plan = office_plan
    k = plan.knots
    np.testing.assert_allclose(k.pos[0], plan.waypoints[0])
    np.testing.assert_allclose(k.vel[0], 0.0)  # the mission starts at rest
    slices = segment_slices(plan, params)
    wps = plan.waypoints
    for seg, (_, i1) in enumerate(slices[:-1]):
        vox = m.index_of(wps[seg + 1])
        clearance = float(d[tuple(vox)]) * m.voxel_m
        want = end_acceleration(
            clearance, end_direction(wps[seg], wps[seg + 1], wps[seg + 2], params.mu18), params
        )
        np.testing.assert_allclose(k.acc[i1], want, atol=1e-5)  # r''_end = a^ d^ (2.17-2.19)
    np.testing.assert_allclose(k.vel[-1], 0.0, atol=1e-6)  # the mission ends at rest
    np.testing.assert_allclose(k.acc[-1], 0.0, atol=1e-6)


def test_end_acceleration_law() -> None:
    p = FmpcParams(mu15_m=0.5, mu16_m=2.0, mu17_m_s2=1.0)
    e = np.array([1.0, 0, 0])
    assert np.allclose(end_acceleration(0.3, e, p), 0)
    assert np.allclose(end_acceleration(1.25, e, p), [0.5, 0, 0])
    assert np.allclose(end_acceleration(5.0, e, p), [1.0, 0, 0])


def test_export_reads_back_through_the_trajectory_reader(office_plan, tmp_path) -> None:  # type: ignore[no-untyped-def]
    _, _, _, plan = office_plan
    k = plan.knots
    path = tmp_path / "planned.json"
    path.write_text(json.dumps(lab_json(k)))
    traj = load_trajectory(path)
    assert traj.duration_s == pytest.approx(k.t_s[-1] - k.t_s[0])
    ned = (k.pos - k.pos[0]) * np.array([1, 1, -1])
    for i in range(0, len(k.t_s), 7):
        sp = traj.sample(float(k.t_s[i]))
        np.testing.assert_allclose(sp.pos_ned_m, ned[i], atol=1e-6)
        np.testing.assert_allclose(sp.vel_ned_m_s, k.vel[i] * np.array([1, 1, -1]), atol=1e-5)


def test_hermite7_matches_both_ends() -> None:
    c = hermite7(0.7, np.array([1.0, 2, 3, 4]), np.array([-1.0, 0.5, -2, 1]))
    for order, (a, b) in enumerate(zip([1.0, 2, 3, 4], [-1.0, 0.5, -2, 1])):
        d = np.polyder(c, order) if order else c
        assert np.polyval(d, 0.0) == pytest.approx(a)
        assert np.polyval(d, 0.7) == pytest.approx(b)


@pytest.mark.parametrize("seed", [0, 2, 3])
def test_qp_solver_matches_slsqp(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 12
    Q = rng.normal(size=(n, n))
    H = Q @ Q.T + np.eye(n)
    c = rng.normal(size=n)
    E, e = rng.normal(size=(2, n)), rng.normal(size=2)
    G, h = rng.normal(size=(30, n)), rng.uniform(0.5, 1, 30)
    res = solve_qp(H, c, E, e, G, h)
    ref = minimize(
        lambda z: 0.5 * z @ H @ z + c @ z,
        np.zeros(n),
        jac=lambda z: H @ z + c,
        method="SLSQP",
        constraints=[
            {"type": "eq", "fun": lambda z: E @ z - e},
            {"type": "ineq", "fun": lambda z: h - G @ z},
        ],
        options={"ftol": 1e-12, "maxiter": 500},
    )
    assert res.converged and res.max_violation < 1e-6
    np.testing.assert_allclose(res.z, ref.x, atol=1e-4)
