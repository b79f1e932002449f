"""fMPC trajectory planner (Sec. 2.4) on the output-feedback linearized dynamics.

Per axis the translational state is ``[r, r', r'', r''']`` with the virtual input lambda
(eq. 2.9-2.12, ``A_r,i = a_i 1_3`` so that the characteristic polynomial is ``(s + pole)^4``,
``B_r = 1_3``), discretised by zero-order hold (eq. 2.13). One waypoint-to-waypoint segment is one
condensed QP in lambda over ``n_t`` steps:

- cost (2.3)-(2.5) with ``R~_r,lambda = 0``, ``q~ = 0``: ``w_i (|r~_i|^2 R_r + |lambda_i|^2 R_lambda)``
  plus the terminal ``|r_N - r^|^2 R_f``, where ``r~`` is eq. 2.7 (coasting the obstacle point
  nearest to the waypoint when ``mu13 < 1``) and ``w_i = g_barrier(0) / g_barrier(i)`` the barrier
  weight (2.8) evaluated on the previous solution (one re-weighted solve);
- boundary conditions (Table 2.1, eq. 2.17-2.19): the initial state is the previous segment's end,
  the end position is the waypoint and the end acceleration ``a^(d(r^, O)) d^``; the mission's
  last segment ends at rest;
- collision constraints (2.20): the segment's convex region ``F r_i <= f`` at every step.

Decisions (docs/guidance.md): nu_s = 1 (one segment per solve, so the discount factor does not
enter); per-rotor thrusts in (2.8) are the total thrust over four (the moment part needs the
f, G of the omitted Prop. 5.1.2); yaw turns linearly to face the segment's end (the decoupled yaw
chain of (2.9) has no constraint).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import expm

from flight.guidance.qp import solve_qp
from flight.guidance.regions import Region
from flight.guidance.voxmap import GuidanceError

F = NDArray[np.float64]
GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class FmpcParams:
    """Planner parameters (mu13..mu18 of the thesis, weights, limits)."""

    dt_s: float = 0.1
    speed_m_s: float = 1.0
    min_steps: int = 10
    pole_rad_s: float = 1.0
    mu13: float = 1.0
    mu14: float = 0.5
    mu15_m: float = 0.5
    mu16_m: float = 2.0
    mu17_m_s2: float = 0.5
    mu18: float = 1.0
    r_weight: float = 1.0
    lambda_weight: float = 1e-3
    final_weight: float = 10.0
    phi_max_rad: float = 0.6
    theta_max_rad: float = 0.6
    mass_kg: float = 1.5
    thrust_min_n: float = 0.3
    thrust_max_n: float = 9.0
    reweight: bool = True

    def __post_init__(self) -> None:
        if not (0 < self.mu13 <= 1 and self.mu14 > 0 and 0 <= self.mu18 <= 1):
            raise GuidanceError(
                f"fMPC parameters: mu13 in (0, 1], mu14 > 0, mu18 in [0, 1]; got {self}"
            )
        if not (0 < self.mu15_m < self.mu16_m and self.mu17_m_s2 >= 0):
            raise GuidanceError("fMPC parameters: need 0 < mu15 < mu16 and mu17 >= 0")


@dataclass
class Knots:
    """The planned trajectory at its knots: times (n,), and (n, 3) position ... jerk, yaw (n,)."""

    t_s: F
    pos: F
    vel: F
    acc: F
    jerk: F
    yaw: F
    solve_ms: list[float] = field(default_factory=list)


def axis_model(params: FmpcParams) -> tuple[F, F]:
    """ZOH discretisation (eq. 2.13) of one axis of (2.10)/(2.12): x = [r, r', r'', r''']."""
    p = params.pole_rad_s
    coeffs = [-(p**4), -4 * p**3, -6 * p**2, -4 * p]  # (s + p)^4: A_r,0 .. A_r,3
    Ac = np.zeros((4, 4))
    Ac[:3, 1:] = np.eye(3)
    Ac[3] = coeffs
    Bc = np.array([0.0, 0, 0, 1])
    M = np.zeros((5, 5))
    M[:4, :4] = Ac * params.dt_s
    M[:4, 4] = Bc * params.dt_s
    E = expm(M)
    return E[:4, :4], E[:4, 4]


def condensed(A: F, B: F, n: int) -> tuple[F, F]:
    """Phi (n+1, 4, 4) and Gamma (n+1, 4, n): x_i = Phi_i x_0 + Gamma_i lambda."""
    Phi = np.zeros((n + 1, 4, 4))
    Gam = np.zeros((n + 1, 4, n))
    Phi[0] = np.eye(4)
    for i in range(1, n + 1):
        Phi[i] = A @ Phi[i - 1]
        Gam[i] = A @ Gam[i - 1]
        Gam[i][:, i - 1] = B
    return Phi, Gam


def end_acceleration(dist_m: float, direction: F, params: FmpcParams) -> F:
    """eq. 2.17-2.18: zero near shelter, ``mu17`` in the open, linear in between."""
    a = params
    if dist_m <= a.mu15_m:
        mag = 0.0
    elif dist_m <= a.mu16_m:
        mag = a.mu17_m_s2 * (dist_m - a.mu15_m) / (a.mu16_m - a.mu15_m)
    else:
        mag = a.mu17_m_s2
    return mag * direction


def end_direction(prev: F, wp: F, nxt: F | None, mu18: float) -> F:
    """eq. 2.19: blend of the arriving and the leaving direction at waypoint ``wp``."""

    def unit(v: F) -> F:
        n = float(np.linalg.norm(v))
        return v / n if n > 1e-9 else np.zeros(3)

    d = mu18 * unit(wp - prev)
    if nxt is not None:
        d = d + (1 - mu18) * unit(nxt - wp)
    return d


def barrier(acc: F, yaw: F, params: FmpcParams) -> F:
    """eq. 2.8 on attitudes and rotor thrusts implied by the accelerations (n, 3); <= 0 outside."""
    p = params
    f = acc + np.array([0.0, 0.0, GRAVITY_M_S2])  # specific thrust, z up
    c, s = np.cos(yaw), np.sin(yaw)
    fx = c * f[:, 0] + s * f[:, 1]  # in the heading frame
    fy = -s * f[:, 0] + c * f[:, 1]
    theta = np.arctan2(fx, f[:, 2])
    phi = np.arctan2(-fy, np.hypot(fx, f[:, 2]))
    t_rotor = p.mass_kg * np.linalg.norm(f, axis=1) / 4
    return np.asarray(
        (p.phi_max_rad**2 - phi**2)
        * (p.theta_max_rad**2 - theta**2)
        * (t_rotor - p.thrust_min_n) ** 4
        * (p.thrust_max_n - t_rotor) ** 4,
        dtype=float,
    )


@dataclass(frozen=True)
class SegmentGoal:
    """One segment: end waypoint, end acceleration (or rest), its region, the coasting point."""

    end: F
    end_acc: F
    region: Region
    shelter: F | None
    at_rest: bool = False


def plan_segment(
    x0: F, goal: SegmentGoal, n: int, params: FmpcParams, model: tuple[F, F]
) -> tuple[F, float]:
    """Solve the segment's QP; returns the states (n + 1, 3, 4) and the solve time in ms."""
    import time

    t0 = time.perf_counter()
    A, B = model
    Phi, Gam = condensed(A, B, n)
    free = np.einsum("nij,aj->nai", Phi, x0)  # (n+1, 3, 4) free response
    Gp = Gam[:, 0, :]  # position rows (n+1, n)
    Ga = Gam[:, 2, :]
    mu13 = params.mu13
    target = goal.end
    k_r = mu13
    if goal.shelter is not None and mu13 < 1:  # eq. 2.7: coast the obstacle point near the waypoint
        w = params.mu14 * float(np.linalg.norm(goal.end - goal.shelter))
        alpha = (1 - mu13) * min(1.0, 1.0 / w) if w > 0 else (1 - mu13)
        k_r = alpha + mu13
        target = (alpha * goal.shelter + mu13 * goal.end) / k_r
    weights = np.ones(n)
    z = np.zeros(3 * n)
    for _ in range(2 if params.reweight else 1):
        H, c = _cost(Gp, free, target, k_r, weights, goal.end, params)
        E, e = _boundary(Gp, Ga, Gam, free, goal)
        G, h = _collision(Gp, free, goal.region)
        res = solve_qp(H, c, E, e, G, h)
        if res.max_violation > 1e-4:  # an iterate that breaks a constraint is no plan
            raise GuidanceError(
                f"fMPC: no feasible trajectory to {goal.end.round(2)} in {n} steps "
                f"(violation {res.max_violation:.3g})"
            )
        z = res.z
        if not params.reweight:
            break
        acc = free[1:, :, 2] + np.stack([Ga[1:] @ z[a * n : (a + 1) * n] for a in range(3)], axis=1)
        g = barrier(acc, np.zeros(n), params)
        g_hover = barrier(np.zeros((1, 3)), np.zeros(1), params)[0]
        weights = np.clip(g_hover / np.maximum(g, 1e-12), 1.0, 1e3)
    states = free + np.stack(
        [np.einsum("nij,j->ni", Gam, z[a * n : (a + 1) * n]) for a in range(3)], axis=1
    )
    return states, (time.perf_counter() - t0) * 1e3


def _cost(Gp: F, free: F, target: F, k_r: float, w: F, end: F, p: FmpcParams) -> tuple[F, F]:
    n = Gp.shape[1]
    H = np.zeros((3 * n, 3 * n))
    c = np.zeros(3 * n)
    Gi = Gp[1:]  # steps 1..n
    Wr = w * p.r_weight * k_r**2
    for a in range(3):
        sl = slice(a * n, (a + 1) * n)
        off = free[1:, a, 0] - target[a]
        H[sl, sl] = 2 * (Gi.T @ (Wr[:, None] * Gi) + np.diag(w * p.lambda_weight))
        H[sl, sl] += 2 * p.final_weight * np.outer(Gp[n], Gp[n])
        c[sl] = 2 * Gi.T @ (Wr * off) + 2 * p.final_weight * Gp[n] * (free[n, a, 0] - end[a])
    return H, c


def _boundary(Gp: F, Ga: F, Gam: F, free: F, goal: SegmentGoal) -> tuple[F, F]:
    """Table 2.1: end position = waypoint, end acceleration = a^ d^ (and rest at the end)."""
    n = Gp.shape[1]
    rows, rhs = [], []
    kinds = [(0, goal.end), (2, goal.end_acc)]
    if goal.at_rest:
        kinds = [(0, goal.end), (1, np.zeros(3)), (2, np.zeros(3))]
    for order, value in kinds:
        for a in range(3):
            r = np.zeros(3 * n)
            r[a * n : (a + 1) * n] = Gam[n, order]
            rows.append(r)
            rhs.append(value[a] - free[n, a, order])
    return np.vstack(rows), np.asarray(rhs)


def _collision(Gp: F, free: F, region: Region) -> tuple[F, F]:
    """eq. 2.20 at steps 1..n: F r_i <= f, affine in lambda."""
    n = Gp.shape[1]
    Ar, br = region.A, region.b
    m = len(br)
    G = np.zeros((n * m, 3 * n))
    for a in range(3):
        G[:, a * n : (a + 1) * n] = (Ar[None, :, a, None] * Gp[1:, None, :]).reshape(n * m, n)
    h = (br[None, :] - free[1:, :, 0] @ Ar.T).reshape(-1)
    return G, h


def _segment_with_retries(
    state: F, goal: SegmentGoal, n: int, params: FmpcParams, model: tuple[F, F], tries: int = 3
) -> tuple[F, float, int]:
    """A segment that is infeasible in ``n`` steps (the vehicle arrives too fast for its region)
    is given twice the time, up to ``tries`` times."""
    for attempt in range(tries):
        try:
            states, ms = plan_segment(state, goal, n, params, model)
            return states, ms, n
        except GuidanceError:
            if attempt == tries - 1:
                raise
            n *= 2
    raise AssertionError("unreachable")


def plan_trajectory(
    waypoints: F,
    regions: list[Region],
    shelters: list[F | None],
    clearances_m: F,
    params: FmpcParams,
    x0: F | None = None,
    yaw0: float = 0.0,
) -> Knots:
    """Plan through ``waypoints`` (n, 3) segment by segment; ``regions[k]`` must contain
    waypoints k and k + 1, ``clearances_m[k]`` is d(r^_k, O) for eq. 2.17."""
    if len(waypoints) < 2:
        raise GuidanceError("fMPC: need at least two waypoints")
    model = axis_model(params)
    state = np.zeros((3, 4)) if x0 is None else np.array(x0, dtype=float)
    if x0 is None:
        state[:, 0] = waypoints[0]
    ts, xs, yaws, solve_ms = [0.0], [state.copy()], [yaw0], []
    t, yaw = 0.0, yaw0
    for k in range(len(waypoints) - 1):
        wp, prev = waypoints[k + 1], waypoints[k]
        nxt = waypoints[k + 2] if k + 2 < len(waypoints) else None
        last = nxt is None
        direction = end_direction(prev, wp, nxt, params.mu18)
        goal = SegmentGoal(
            wp,
            end_acceleration(float(clearances_m[k + 1]), direction, params),
            regions[k],
            shelters[k],
            at_rest=last,
        )
        dist = float(np.linalg.norm(wp - state[:, 0]))
        n = max(params.min_steps, math.ceil(dist / params.speed_m_s / params.dt_s))
        if last:
            n = max(n, 2 * params.min_steps)
        states, ms, n = _segment_with_retries(state, goal, n, params, model)
        solve_ms.append(ms)
        heading = math.atan2(wp[1] - prev[1], wp[0] - prev[0]) if dist > 1e-9 else yaw
        target_yaw = yaw + (heading - yaw + math.pi) % (2 * math.pi) - math.pi
        for i in range(1, n + 1):
            ts.append(t + i * params.dt_s)
            xs.append(states[i])
            yaws.append(yaw + (target_yaw - yaw) * i / n)
        t += n * params.dt_s
        yaw = target_yaw
        state = states[n]
    X = np.asarray(xs)  # (m, 3, 4)
    return Knots(
        np.asarray(ts), X[:, :, 0], X[:, :, 1], X[:, :, 2], X[:, :, 3], np.asarray(yaws), solve_ms
    )
