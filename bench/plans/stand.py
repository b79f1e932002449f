"""Stand plans: Algorithms 4.2.1-4.2.4 of the thesis as generators of typed steps.

Grids (defaults = the thesis's, every one configurable through :class:`StandGrids`):

- Alg. 4.2.1 (``thrust``): U1 = 0.05 j, j = 1..20, U2 = U3 = U4 = 0.
- Alg. 4.2.2 (``mx``): U2 = 0.05 k, k = -10..10, at U1 in {0.4, 0.5, 0.6}.
- Alg. 4.2.3 (``my``): U3 = 0.05 k, k = -10..10, at U1 in {0.4, 0.5, 0.6}.
- Alg. 4.2.4 (``mz``): U4 = 0.05 k, k = -8..8, at U1 in {0.4, 0.5, 0.6}; torque cells.

Decision (order and hysteresis): the thesis loops U2 outside U1; here each U1 gets its own
monotonic sweep of the moment input, first up (ascending) and then down (descending), so the
bearing friction / hysteresis of a stand shows as the difference between the two directions
(thesis 6.2). The static maps do not depend on the order; the zero-input reference T(U1, 0) of
each (U1, direction) sweep is its own k = 0 point, measured in the same pass.

Layouts: with one cell per rotor (``per-rotor``) every point samples all rotors at once; with a
moved cell (``moved``, the thesis's lever) each experiment runs once per rotor after a
:class:`~bench.plans.base.Prompt` to move the cell (outputs are zero during the prompt).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Literal, TypeGuard

from bench.plans.base import Mark, Plan, Prompt, Sample, SetInputs, Settle, Step, concat
from bench.rig import Axis, Rig
from flight.errors import ConfigError
from flight.types import ActuatorInputs

Experiment = Literal["thrust", "mx", "my", "mz"]
EXPERIMENTS: tuple[Experiment, ...] = ("thrust", "mx", "my", "mz")
Direction = Literal["up", "down"]


def _grid(step: float, lo: int, hi: int) -> tuple[float, ...]:
    return tuple(round(step * k, 10) for k in range(lo, hi + 1))


@dataclass(frozen=True, slots=True)
class StandGrids:
    """The swept values; defaults are the thesis's grids (Alg. 4.2.1-4.2.4)."""

    thrust_u1: tuple[float, ...] = _grid(0.05, 1, 20)
    moment_u1: tuple[float, ...] = (0.4, 0.5, 0.6)
    u2: tuple[float, ...] = _grid(0.05, -10, 10)
    u3: tuple[float, ...] = _grid(0.05, -10, 10)
    u4: tuple[float, ...] = _grid(0.05, -8, 8)
    directions: tuple[Direction, ...] = ("up", "down")


@dataclass(frozen=True, slots=True)
class StandPoint:
    """What one Sample measures: the experiment, the commanded inputs, the sweep direction, the
    value of the swept input, the rotors sampled and the cell axis."""

    experiment: Experiment
    u1: float
    u2: float
    u3: float
    u4: float
    swept: float
    direction: Direction
    rotors: tuple[int, ...]
    axis: Literal["thrust", "torque"]

    @property
    def inputs(self) -> ActuatorInputs:
        return ActuatorInputs(self.u1, self.u2, self.u3, self.u4)


@dataclass(frozen=True, slots=True)
class PlanTiming:
    settle_s: float
    average_s: float


@dataclass(frozen=True, slots=True)
class StandConfig:
    """Everything a stand plan needs: the rig, the grids and the per-point timing."""

    rig: Rig
    grids: StandGrids = field(default_factory=StandGrids)
    timing: PlanTiming | None = None

    @property
    def settle_s(self) -> float:
        return self.timing.settle_s if self.timing else self.rig.timing.settle_s

    @property
    def average_s(self) -> float:
        return self.timing.average_s if self.timing else self.rig.timing.average_s


def _sweep(values: Sequence[float], direction: Direction) -> tuple[float, ...]:
    ordered = sorted(values)
    return tuple(ordered if direction == "up" else ordered[::-1])


def _inputs(experiment: Experiment, u1: float, swept: float) -> ActuatorInputs:
    if experiment == "thrust":
        return ActuatorInputs(swept, 0.0, 0.0, 0.0)
    if experiment == "mx":
        return ActuatorInputs(u1, swept, 0.0, 0.0)
    if experiment == "my":
        return ActuatorInputs(u1, 0.0, swept, 0.0)
    return ActuatorInputs(u1, 0.0, 0.0, swept)


def _points(cfg: StandConfig, experiment: Experiment) -> Iterator[tuple[float, float, Direction]]:
    """(u1, swept value, direction) in execution order."""
    g = cfg.grids
    if experiment == "thrust":
        for direction in g.directions:
            for u in _sweep(g.thrust_u1, direction):
                yield u, u, direction
        return
    values = {"mx": g.u2, "my": g.u3, "mz": g.u4}[experiment]
    for u1 in g.moment_u1:
        for direction in g.directions:
            for k in _sweep(values, direction):
                yield u1, k, direction


def _check(cfg: StandConfig, experiment: Experiment) -> None:
    rig, lim = cfg.rig, cfg.rig.limits
    axis: Axis = "torque" if experiment == "mz" else "thrust"
    if not rig.has_axis(axis):
        raise ConfigError(
            f"rig {rig.name} ({rig.source}) has no {axis} cell: cannot run {experiment}"
        )
    for u1, swept, _ in _points(cfg, experiment):
        u = _inputs(experiment, u1, swept)
        if not 0.0 <= u.u1 <= lim.max_u1:
            raise ConfigError(f"grid value U1 = {u.u1} outside [0, limits.max_u1 = {lim.max_u1}]")
        worst = max(abs(u.u2), abs(u.u3), abs(u.u4))
        if worst > lim.max_u_moment:
            raise ConfigError(
                f"grid value {worst} of {experiment} exceeds limits.max_u_moment = {lim.max_u_moment}"
            )


def _is_experiment(name: str) -> TypeGuard[Experiment]:
    return name in EXPERIMENTS


def experiment_plan(cfg: StandConfig, experiment: str) -> Plan:
    """The plan of one algorithm (thrust = 4.2.1, mx = 4.2.2, my = 4.2.3, mz = 4.2.4)."""
    if not _is_experiment(experiment):
        raise ConfigError(f"unknown experiment {experiment!r}: expected one of {EXPERIMENTS}")
    _check(cfg, experiment)
    rig = cfg.rig
    axis: Literal["thrust", "torque"] = "torque" if experiment == "mz" else "thrust"
    groups: tuple[tuple[int, ...], ...] = (
        tuple((r,) for r in range(1, rig.rotors + 1))
        if rig.layout == "moved"
        else (tuple(range(1, rig.rotors + 1)),)
    )
    alg = {"thrust": "4.2.1", "mx": "4.2.2", "my": "4.2.3", "mz": "4.2.4"}[experiment]

    def factory() -> Iterator[Step]:
        yield Mark("experiment", f"{experiment} (Algorithm {alg})")
        for rotors in groups:
            if rig.layout == "moved":
                yield Prompt(f"move the {axis} cell to rotor {rotors[0]} and confirm", rotors[0])
            for u1, swept, direction in _points(cfg, experiment):
                u = _inputs(experiment, u1, swept)
                yield SetInputs(u)
                yield Settle(cfg.settle_s)
                point = StandPoint(
                    experiment, u.u1, u.u2, u.u3, u.u4, swept, direction, rotors, axis
                )
                yield Sample(cfg.average_s, _label(point), point)
        yield SetInputs(ActuatorInputs.zero())

    return Plan(experiment, factory, f"Algorithm {alg} on rig {rig.name}")


def characterization_plan(cfg: StandConfig) -> Plan:
    """The full characterization: Algorithms 4.2.1, 4.2.2, 4.2.3 and 4.2.4 in turn."""
    wanted = [e for e in EXPERIMENTS if e != "mz" or cfg.rig.has_axis("torque")]
    return concat(
        "characterize",
        (experiment_plan(cfg, e) for e in wanted),
        f"Algorithms 4.2.1-4.2.4 on rig {cfg.rig.name}",
    )


def _label(p: StandPoint) -> str:
    where = "all rotors" if len(p.rotors) > 1 else f"rotor {p.rotors[0]}"
    if p.experiment == "thrust":
        return f"thrust U1={p.u1:.2f} {p.direction} ({where})"
    name = {"mx": "U2", "my": "U3", "mz": "U4"}[p.experiment]
    return f"{p.experiment} U1={p.u1:.2f} {name}={p.swept:+.2f} {p.direction} ({where})"


def expected_samples(plan: Plan) -> dict[str, int]:
    """How many samples each experiment of ``plan`` takes (``{"thrust": 40, "mx": 126, ...}``):
    the journal and the run log record it, so a fit can tell a whole run from a part of one."""
    counts: dict[str, int] = {}
    for step in plan:
        experiment = getattr(getattr(step, "point", None), "experiment", None)
        if isinstance(step, Sample) and experiment is not None:
            counts[experiment] = counts.get(experiment, 0) + 1
    return counts
