"""Convex obstacle-free regions around a path point or segment (Sec. 2.5): MDCA, Bubble-bath
(eq. 2.24-2.30), SFC (eq. 2.31, Liu et al.) and IRIS (Deits and Tedrake).

Each returns a :class:`Region`, half-spaces ``A x <= b`` (eq. 2.20) that contain the seed point or
segment and exclude every occupied voxel of the map. Obstacles are the centres of occupied voxels
(the thesis's obstacle points); a plane is pulled back by up to half a voxel's support so it
clears the whole voxel cube when the seed leaves room. Only obstacles in a local box around the
seed are examined (the thesis's bounding box); the box's faces are part of every region, so
obstacles outside it are excluded too. Whether the obstacle planes alone bound the region (the
thesis reports SFC as the only method that can leave it unbounded) is recorded in
``bounded_by_obstacles``.

The shared step is IRIS's separating-hyperplane search: with an obstacle-free ellipsoid
``{C u + d : |u| <= 1}``, repeatedly take the remaining obstacle point of least ellipsoidal
distance, put a plane through it tangent to the dilated ellipsoid, and drop every obstacle point
it excludes. Decisions where the thesis is vague are in docs/guidance.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linprog, minimize
from scipy.spatial import ConvexHull, HalfspaceIntersection

from flight.guidance.voxmap import GuidanceError, VoxelMap

F = NDArray[np.float64]
EPS_M = 1e-6
"""Planes pass this far on the seed's side of the obstacle point that defines them."""


@dataclass(frozen=True)
class Region:
    """Half-spaces ``A x <= b`` (metres, map frame) around ``seed`` (k, 3)."""

    A: F
    b: F
    seed: F
    method: str
    n_obstacle_planes: int

    def bounded_by_obstacles(self) -> bool:
        """Whether the obstacle planes alone (without the local box) bound the region."""
        return _bounded(self.A[: self.n_obstacle_planes])

    def contains(self, x: F, tol: float = 1e-9) -> NDArray[np.bool_]:
        x = np.atleast_2d(x)
        return np.all(x @ self.A.T <= self.b + tol, axis=1)

    def volume_m3(self) -> float:
        """Volume of the polytope (it is bounded by the local box)."""
        centre = chebyshev_centre(self.A, self.b)
        hs = HalfspaceIntersection(np.hstack([self.A, -self.b[:, None]]), centre)
        return float(ConvexHull(hs.intersections).volume)


def chebyshev_centre(A: F, b: F) -> F:
    norms = np.linalg.norm(A, axis=1)
    res = linprog(
        np.r_[0, 0, 0, -1.0],
        A_ub=np.hstack([A, norms[:, None]]),
        b_ub=b,
        bounds=[(None, None)] * 3 + [(0, None)],
        method="highs",
    )
    if not res.success or res.x[3] <= 0:
        raise GuidanceError("convex region is empty or flat (no interior point)")
    return np.asarray(res.x[:3], dtype=float)


@dataclass(frozen=True)
class Local:
    """Obstacle points (n, 3) in the local box ``[lo, hi]`` around a seed, and the box planes."""

    points: F
    lo: F
    hi: F

    def box_planes(self) -> tuple[F, F]:
        eye = np.eye(3)
        return np.vstack([eye, -eye]), np.r_[self.hi, -self.lo]


def local_obstacles(m: VoxelMap, centre: F, half_m: float) -> Local:
    """Occupied voxel centres within the cube of half-size ``half_m`` about ``centre``, clipped
    to the map (outside the map is not flyable: the box stops at the map's faces)."""
    h = m.voxel_m
    lo_m = np.maximum(centre - half_m, 0.0)
    hi_m = np.minimum(centre + half_m, m.size_m)
    # every voxel whose centre is in the closed box, with a margin against round-off: a centre
    # left out is strictly outside a box face
    lo_i = np.maximum(np.ceil(lo_m / h - 0.5 - 1e-6).astype(int), 0)
    hi_i = np.minimum(np.floor(hi_m / h - 0.5 + 1e-6).astype(int) + 1, np.asarray(m.shape))
    sub = m.occupied[lo_i[0] : hi_i[0], lo_i[1] : hi_i[1], lo_i[2] : hi_i[2]]
    pts = (np.argwhere(sub) + lo_i + 0.5) * h
    return Local(pts.astype(float), lo_m, hi_m)


def separating_planes(
    points: F,
    C: F,
    d: F,
    seeds: F,
    half_voxel_m: float,
    planes: list[tuple[F, float]] | None = None,
) -> list[tuple[F, float]]:
    """IRIS's separating hyperplanes of ``points`` from the ellipsoid ``{C u + d}``.

    Points already excluded by ``planes`` (if given) are skipped.
    """
    out: list[tuple[F, float]] = []
    if not len(points):
        return out
    left = np.ones(len(points), dtype=bool)
    for a, b in planes or []:
        left &= points @ a <= b + EPS_M
    Cinv = np.linalg.inv(C)
    y = (points - d) @ Cinv.T
    dist2 = np.einsum("ij,ij->i", y, y)
    order = np.argsort(dist2)
    rank = 0
    while left.any():
        while not left[order[rank]]:
            rank += 1
        j = order[rank]
        a = Cinv.T @ y[j]
        a /= np.linalg.norm(a)
        on = float(a @ points[j])
        slack = on - float(np.max(seeds @ a))
        if slack <= EPS_M:
            raise GuidanceError(f"obstacle at {points[j].round(3)} touches the seed: no region")
        pull = min(half_voxel_m * float(np.abs(a).sum()), 0.5 * slack)
        b = on - max(pull, 2 * EPS_M)
        out.append((a, b))
        left &= points @ a <= b + EPS_M  # excluded only with a margin against round-off
    return out


def _stack(planes: list[tuple[F, float]], box: tuple[F, F]) -> tuple[F, F]:
    if planes:
        A = np.vstack([np.vstack([a for a, _ in planes]), box[0]])
        b = np.r_[np.array([b for _, b in planes]), box[1]]
        return A, b
    return box


def _bounded(N: F) -> bool:
    """Whether planes with normals ``N`` bound a set: no direction x != 0 has N x <= 0."""
    if len(N) < 4:
        return False
    # unbounded iff some direction x has N x <= 0 for all rows: LP max sum over a box
    for sign in np.vstack([np.eye(3), -np.eye(3)]):
        res = linprog(-sign, A_ub=N, b_ub=np.zeros(len(N)), bounds=[(-1, 1)] * 3, method="highs")
        if res.success and -res.fun > 1e-9:
            return False
    return True


def _stretched_ellipsoid(points: F, centre: F, axis: F, a: float, cap_m: float) -> tuple[F, float]:
    """Semi-axis ``a`` along ``axis``; the two others equal and grown until an obstacle point
    touches (eq. 2.31's b = c), capped at ``cap_m``. Returns (C, b)."""
    axis = axis / np.linalg.norm(axis)
    rel = points - centre
    u = rel @ axis
    w = np.linalg.norm(rel - np.outer(u, axis), axis=1)
    inside = np.abs(u) < a
    b = cap_m
    if inside.any():
        b = min(b, float(np.min(w[inside] / np.sqrt(1.0 - (u[inside] / a) ** 2))))
    e2 = np.cross(axis, [1.0, 0, 0] if abs(axis[0]) < 0.9 else [0, 1.0, 0])
    e2 /= np.linalg.norm(e2)
    e3 = np.cross(axis, e2)
    R = np.column_stack([axis, e2, e3])
    return R @ np.diag([a, b, b]) @ R.T, b


def _nearest(points: F, p: F) -> tuple[float, F]:
    if not len(points):
        return np.inf, np.array([1.0, 0, 0])
    d = np.linalg.norm(points - p, axis=1)
    j = int(np.argmin(d))
    return float(d[j]), (points[j] - p) / max(d[j], 1e-12)


def _point_ellipsoid(points: F, p: F, cap_m: float) -> F:
    """A sphere touching the nearest obstacle, stretched across that direction (MDCA step 2)."""
    r1, e1 = _nearest(points, p)
    r1 = min(r1, cap_m)
    C, _ = _stretched_ellipsoid(points, p, e1, r1 * (1 - 1e-9), cap_m)
    return C


def fibonacci_directions(n: int) -> F:
    """``n`` nearly uniform unit vectors (deterministic: same input, same region)."""
    k = np.arange(n) + 0.5
    z = 1 - 2 * k / n
    phi = np.pi * (3 - np.sqrt(5)) * k
    r = np.sqrt(1 - z**2)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def mdca(m: VoxelMap, p: F, rho_m: float = 2.0, n_samples: int = 14) -> Region:
    """MDCA: an ellipsoid about ``p`` touching nearby obstacles, ``n_samples`` tangent planes on
    its surface, then separating planes for any obstacle those leave inside."""
    loc = local_obstacles(m, p, rho_m)
    C = _point_ellipsoid(loc.points, p, rho_m)
    Cinv = np.linalg.inv(C)
    planes: list[tuple[F, float]] = []
    for u in fibonacci_directions(n_samples):
        s = C @ u + p
        a = Cinv.T @ u  # gradient of |C^-1 (x - p)|^2 at s
        a /= np.linalg.norm(a)
        planes.append((a, float(a @ s)))
    planes += separating_planes(loc.points, C, p, p[None], m.voxel_m / 2, planes)
    A, b = _stack(planes, loc.box_planes())
    return Region(A, b, p[None], "mdca", len(planes))


def bubble_bath(
    m: VoxelMap,
    p: F,
    velocity: F,
    rho_m: float = 2.0,
    mu11: float = 1.2,
    mu12: float = 0.3,
    n_children: int = 6,
) -> Region:
    """Bubble-bath (eq. 2.24-2.30): parent ellipsoid, children on its boundary, the obstacle
    subset near them (eq. 2.30) separated first, then any obstacle still inside."""
    loc = local_obstacles(m, p, rho_m)
    pts = loc.points
    rel = pts - p
    in_h = (np.einsum("ij,ij->i", rel, rel) <= rho_m**2) & (rel @ velocity >= 0)  # eq. 2.24
    C = _point_ellipsoid(pts, p, rho_m) / np.sqrt(mu11)  # E(P, r, c / mu11)
    near = _within(pts, C, p, 1 + mu12)
    for direction in fibonacci_directions(n_children):  # eq. 2.29: centres on the boundary
        centre = C @ direction + p
        r, _ = _nearest(pts, centre)
        if 0 < r < np.inf:
            near |= _within(pts, np.eye(3) * min(r, rho_m), centre, 1 + mu12)
    o_c = pts[in_h & near]  # eq. 2.30
    planes = separating_planes(o_c, C, p, p[None], m.voxel_m / 2)
    planes += separating_planes(pts, C, p, p[None], m.voxel_m / 2, planes)
    A, b = _stack(planes, loc.box_planes())
    return Region(A, b, p[None], "bubble", len(planes))


def _within(points: F, C: F, d: F, scale: float) -> NDArray[np.bool_]:
    y = np.linalg.solve(C, (points - d).T).T
    return np.einsum("ij,ij->i", y, y) <= scale**2


def sfc(m: VoxelMap, p0: F, p1: F, rho_m: float = 2.0, r_uav_m: float = 0.15) -> Region:
    """SFC (Liu et al., eq. 2.31): the ellipsoid on the segment, shrunk to the nearest obstacle,
    dilated to collect planes, then moved in by the vehicle radius (never past the segment)."""
    seeds = np.vstack([p0, p1])
    mid = (p0 + p1) / 2
    half = float(np.linalg.norm(p1 - p0)) / 2
    loc = local_obstacles(m, mid, rho_m + half)
    if half < 1e-9:
        C = _point_ellipsoid(loc.points, mid, rho_m)
    else:
        C, _ = _stretched_ellipsoid(loc.points, mid, p1 - p0, half, half)
    planes = separating_planes(loc.points, C, mid, seeds, m.voxel_m / 2)
    shrunk = []
    for a, off in planes:
        room = off - float(np.max(seeds @ a))
        shrunk.append((a, off - min(r_uav_m, 0.5 * room)))  # the seeds keep half their room
    A, b = _stack(shrunk, loc.box_planes())
    return Region(A, b, seeds, "sfc", len(shrunk))


def iris(m: VoxelMap, p: F, rho_m: float = 2.0, max_iter: int = 4, tol: float = 0.02) -> Region:
    """IRIS: alternate separating planes and the largest ellipsoid inscribed in them, until the
    ellipsoid's volume grows by less than ``tol``; a polytope that would lose the seed is not
    taken (the previous one is kept)."""
    loc = local_obstacles(m, p, rho_m)
    box = loc.box_planes()
    r0, _ = _nearest(loc.points, p)
    C, d = np.eye(3) * min(0.5 * r0, rho_m) * 0.99, p.copy()
    best: tuple[F, F, list[tuple[F, float]]] | None = None
    vol = float(np.linalg.det(C))
    for _ in range(max_iter):
        planes = separating_planes(loc.points, C, d, d[None], m.voxel_m / 2)
        A, b = _stack(planes, box)
        if np.any(A @ p > b + 1e-9):
            break
        best = (A, b, planes)
        C, d = max_inscribed_ellipsoid(A, b, C, d)
        new_vol = float(np.linalg.det(C))
        if new_vol <= vol * (1 + tol):
            break
        vol = new_vol
    if best is None:
        raise GuidanceError(f"IRIS found no region around {p.round(3)}")
    A, b, planes = best
    return Region(A, b, p[None], "iris", len(planes))


def max_inscribed_ellipsoid(A: F, b: F, C0: F, d0: F) -> tuple[F, F]:
    """Largest ellipsoid ``{L u + d}`` (L lower triangular) in ``A x <= b``: maximise log det L
    subject to ``|L^T a_i| + a_i d <= b_i`` (solved with SLSQP from the previous ellipsoid)."""
    tri = np.tril_indices(3)
    L0 = np.linalg.cholesky(C0 @ C0.T)
    x0 = np.r_[L0[tri], d0]
    diag = [i for i, (r, c) in enumerate(zip(*tri)) if r == c]

    def unpack(x: F) -> tuple[F, F]:
        L = np.zeros((3, 3))
        L[tri] = x[:6]
        return L, x[6:]

    def cons(x: F) -> F:
        L, d = unpack(x)
        return np.asarray(b - A @ d - np.linalg.norm(A @ L, axis=1), dtype=float)

    res = minimize(
        lambda x: -float(np.sum(np.log(np.maximum(x[diag], 1e-12)))),
        x0,
        method="SLSQP",
        constraints=[{"type": "ineq", "fun": cons}],
        bounds=[(1e-6, None) if i in diag else (None, None) for i in range(6)] + [(None, None)] * 3,
        options={"maxiter": 60, "ftol": 1e-6},
    )
    L, d = unpack(res.x if res.success and np.all(cons(res.x) >= -1e-7) else x0)
    return L, d


METHODS = ("mdca", "bubble", "sfc", "iris")


def region_for(method: str, m: VoxelMap, path_m: F, i: int) -> Region:
    """The region of ``method`` at path point ``i`` (SFC: the segment from ``i`` to ``i + 1``)."""
    p = path_m[i]
    nxt = path_m[min(i + 1, len(path_m) - 1)]
    if method == "mdca":
        return mdca(m, p)
    if method == "bubble":
        return bubble_bath(m, p, nxt - p if np.any(nxt != p) else np.array([1.0, 0, 0]))
    if method == "sfc":
        return sfc(m, p, nxt)
    if method == "iris":
        return iris(m, p)
    raise GuidanceError(f"unknown region method {method!r}; expected one of {', '.join(METHODS)}")
