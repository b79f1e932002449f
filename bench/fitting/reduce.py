"""From time-averaged stand samples to the (quantity, input) points of Algorithms 4.2.1-4.2.4.

- Alg. 4.2.1: T_total(U1) = sum_i T_rotor,i(U1).
- Alg. 4.2.2 / 4.2.3: per rotor, the net thrust change dT_i = T_i(U1, U) - T_i(U1, 0); the moment
  M = sum_i a_i dT_i with the moment arm a_i of rotor i taken from the geometry
  (:mod:`bench.fitting.geometry`); then averaged over the U1 values (M_total,k).
- Alg. 4.2.4: per rotor, the net reaction torque dQ_i = Q_i(U1, U4) - Q_i(U1, 0) about body z, read
  signed by the torque cells; M_z = sum_i dQ_i; averaged over U1.

Decision (docs/thesis-decisions.md #1): the net change is T(U1, U) - T(U1, 0) as in the algorithm
box (the prose's T(U1, 0) - T(U1, U) flips the sign). With the arms from the geometry, positive U2
then gives positive M_x^P (a test checks it on the simulated stand), which is what the controllers
assume (eq. 4.4 has slope +0.737).

The up and down sweeps are kept apart until the fit so the hysteresis of the stand
(mean |M_up - M_down| at equal input) can be reported; the fit uses both.
"""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from bench.fitting.geometry import MomentArms
from bench.plans.stand import Experiment, StandPoint
from flight.errors import CalibrationError


@dataclass(frozen=True, slots=True)
class CellStats:
    """Time-averaged reading of one cell during one Sample step (thrust N or torque N m)."""

    rotor: int
    axis: str
    mean: float
    std: float
    count: int


@dataclass(frozen=True, slots=True)
class PointResult:
    """One completed Sample step: what was commanded and what every sampled cell read."""

    point: StandPoint
    cells: tuple[CellStats, ...]
    battery_v: float
    t_s: float


@dataclass(frozen=True, slots=True)
class MapData:
    """Reduced points of one map: ``quantity`` (thrust N or moment N m) against input ``u``."""

    name: str
    quantity_name: str
    u: NDArray[np.float64]
    quantity: NDArray[np.float64]
    direction: tuple[str, ...]
    hysteresis: float

    @property
    def n(self) -> int:
        return int(self.u.size)


MAP_OF: dict[Experiment, tuple[str, str]] = {
    "thrust": ("U1", "thrust_n"),
    "mx": ("U2", "moment_x_nm"),
    "my": ("U3", "moment_y_nm"),
    "mz": ("U4", "moment_z_nm"),
}


def _per_rotor(
    results: list[PointResult], experiment: Experiment
) -> dict[tuple[float, float, str], dict[int, float]]:
    """(u1, swept, direction) -> rotor -> mean reading (repeats averaged, moved cells merged)."""
    sums: dict[tuple[float, float, str], dict[int, list[float]]] = defaultdict(
        lambda: defaultdict(list)
    )
    for r in results:
        p = r.point
        if p.experiment != experiment:
            continue
        key = (round(p.u1, 9), round(p.swept, 9), p.direction)
        for c in r.cells:
            if c.axis == p.axis and c.count > 0 and np.isfinite(c.mean):
                sums[key][c.rotor].append(c.mean)
    return {k: {rot: float(np.mean(v)) for rot, v in d.items()} for k, d in sums.items()}


def _complete(readings: dict[int, float], rotors: int) -> bool:
    return all(r in readings for r in range(1, rotors + 1))


def reduce_thrust(results: list[PointResult], rotors: int) -> MapData:
    """Alg. 4.2.1: total thrust of all rotors at each U1 (each sweep direction separately)."""
    table = _per_rotor(results, "thrust")
    keys = sorted(k for k, v in table.items() if _complete(v, rotors))
    if not keys:
        raise CalibrationError("no complete thrust points (Algorithm 4.2.1) in the run")
    u = np.array([k[1] for k in keys])
    total = np.array([sum(table[k][r] for r in range(1, rotors + 1)) for k in keys])
    dirs = tuple(k[2] for k in keys)
    return MapData("U1", "thrust_n", u, total, dirs, _hysteresis(u, total, dirs))


def reduce_moment(results: list[PointResult], experiment: Experiment, arms: MomentArms) -> MapData:
    """Alg. 4.2.2-4.2.4: net moment per swept input, averaged over U1, per sweep direction."""
    name, qname = MAP_OF[experiment]
    rotors = arms.rotors
    table = _per_rotor(results, experiment)
    coeff = {"mx": arms.mx_m, "my": arms.my_m, "mz": tuple(1.0 for _ in range(rotors))}[experiment]
    by_k: dict[tuple[float, str], list[float]] = defaultdict(list)
    for (u1, k, direction), readings in table.items():
        ref = table.get((u1, 0.0, direction))
        if ref is None or not _complete(ref, rotors) or not _complete(readings, rotors):
            continue
        # eq. Alg. 4.2.2: T_net = T(U1, U) - T(U1, 0); M = sum_i arm_i * T_net,i (decision #1)
        moment = sum(coeff[i - 1] * (readings[i] - ref[i]) for i in range(1, rotors + 1))
        by_k[(k, direction)].append(moment)
    if not by_k:
        raise CalibrationError(
            f"no complete {experiment} points with a zero-input reference (Algorithm for {name})"
        )
    keys = sorted(by_k)
    u = np.array([k for k, _ in keys])
    m = np.array([np.mean(by_k[key]) for key in keys])  # M_total,k: mean over U1
    dirs = tuple(d for _, d in keys)
    return MapData(name, qname, u, m, dirs, _hysteresis(u, m, dirs))


def _hysteresis(u: NDArray[np.float64], q: NDArray[np.float64], dirs: tuple[str, ...]) -> float:
    """Mean |q_up - q_down| over inputs measured in both directions (NaN if only one)."""
    up = {round(float(a), 9): float(b) for a, b, d in zip(u, q, dirs) if d == "up"}
    down = {round(float(a), 9): float(b) for a, b, d in zip(u, q, dirs) if d == "down"}
    both = sorted(set(up) & set(down))
    if not both:
        return float("nan")
    return float(np.mean([abs(up[k] - down[k]) for k in both]))
