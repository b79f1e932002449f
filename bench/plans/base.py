"""Generic plan machinery: typed steps, :class:`Plan`, dry run and duration prediction.

A plan is a generator of small typed steps (bluesky style). Only :mod:`bench.runner` executes
steps on devices; tests assert the step lists without hardware. The stand plans
(:mod:`bench.plans.stand`) and the fixture protocols (``bench.fixtures``) are built from these.

Step semantics (what the runner does):

- :class:`SetInputs`: ramp the commanded U1..U4 to ``inputs`` at the rig's slew-rate limit.
- :class:`Settle`: hold the inputs for ``duration_s`` (readings are checked against the limits but
  not recorded).
- :class:`Wait`: like Settle, for reasons other than settling (e.g. letting a motor cool).
- :class:`Sample`: hold the inputs for ``duration_s`` and record the time-averaged readings (mean,
  standard deviation, count) under ``point``.
- :class:`Prompt`: zero the outputs, ask the operator to do ``message`` and wait for confirmation.
- :class:`Mark`: write a marker into the log/journal (section starts); takes no time.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass, field, is_dataclass
from typing import Any

from flight.types import ActuatorInputs


@dataclass(frozen=True, slots=True)
class SetInputs:
    inputs: ActuatorInputs


@dataclass(frozen=True, slots=True)
class Settle:
    duration_s: float


@dataclass(frozen=True, slots=True)
class Wait:
    duration_s: float
    reason: str = ""


@dataclass(frozen=True, slots=True)
class Sample:
    """Record time-averaged readings for ``duration_s``; ``point`` says what was measured.

    ``point`` is a frozen dataclass of the plan family (e.g. ``bench.plans.stand.StandPoint``); it
    is written to the journal and the run log as a plain JSON object.
    """

    duration_s: float
    label: str
    point: Any = None


@dataclass(frozen=True, slots=True)
class Prompt:
    message: str
    rotor: int = 0


@dataclass(frozen=True, slots=True)
class Mark:
    name: str
    detail: str = ""


Step = SetInputs | Settle | Wait | Sample | Prompt | Mark


@dataclass(frozen=True, slots=True)
class Plan:
    """A named, re-iterable procedure: ``factory()`` yields the steps afresh each time."""

    name: str
    factory: Callable[[], Iterator[Step]] = field(repr=False)
    description: str = ""

    def steps(self) -> list[Step]:
        return list(self.factory())

    def __iter__(self) -> Iterator[Step]:
        return self.factory()

    def fingerprint(self) -> str:
        """sha256 of the step list: a journal only resumes the plan it was written for."""
        h = hashlib.sha256()
        for step in self.factory():
            h.update(json.dumps(step_to_json(step), sort_keys=True).encode())
        return h.hexdigest()


def concat(name: str, plans: Iterable[Plan], description: str = "") -> Plan:
    """One plan running ``plans`` one after another."""
    parts = tuple(plans)

    def factory() -> Iterator[Step]:
        for p in parts:
            yield from p.factory()

    return Plan(name, factory, description)


def step_to_json(step: Step) -> dict[str, Any]:
    """A step as a JSON object ``{"type": ..., ...fields}`` (journal, dry-run output)."""
    body: dict[str, Any] = {"type": type(step).__name__}
    for key, value in asdict(step).items():
        body[key] = value
    if isinstance(step, Sample) and step.point is not None and not is_dataclass(step.point):
        body["point"] = step.point
    return body


def slew_time_s(start: ActuatorInputs, target: ActuatorInputs, slew_rate_per_s: float) -> float:
    """Time to ramp from ``start`` to ``target`` when every input moves at most the slew rate."""
    delta = abs(target.as_array() - start.as_array()).max()
    return float(delta / slew_rate_per_s)


@dataclass(frozen=True, slots=True)
class DryRun:
    """What a plan would do: the steps, their count per type and the predicted duration."""

    plan: str
    steps: tuple[Step, ...]
    predicted_s: float
    counts: dict[str, int]
    n_points: int


def dry_run(plan: Plan, slew_rate_per_s: float, prompt_estimate_s: float) -> DryRun:
    """List the steps of ``plan`` and predict its duration.

    The prediction is the sum of the slew ramps (from the previous target, starting at zero),
    every Settle/Wait/Sample duration and ``prompt_estimate_s`` per Prompt; a Prompt zeroes the
    outputs first, so the ramp after it starts from zero.
    """
    steps = tuple(plan.factory())
    return DryRun(
        plan=plan.name,
        steps=steps,
        predicted_s=predict_duration_s(steps, slew_rate_per_s, prompt_estimate_s),
        counts=_count_types(steps),
        n_points=sum(isinstance(s, Sample) for s in steps),
    )


def step_durations_s(
    steps: Iterable[Step], slew_rate_per_s: float, prompt_estimate_s: float
) -> list[float]:
    """Predicted duration of each step (see :func:`dry_run`)."""
    current = ActuatorInputs.zero()
    out = []
    for step in steps:
        if isinstance(step, SetInputs):
            out.append(slew_time_s(current, step.inputs, slew_rate_per_s))
            current = step.inputs
        elif isinstance(step, Settle | Wait | Sample):
            out.append(step.duration_s)
        elif isinstance(step, Prompt):
            out.append(slew_time_s(current, ActuatorInputs.zero(), slew_rate_per_s))
            out[-1] += prompt_estimate_s
            current = ActuatorInputs.zero()
        else:
            out.append(0.0)
    return out


def remaining_s(predicted_done_s: float, measured_done_s: float, predicted_left_s: float) -> float:
    """Time left: the plan's predicted remainder scaled by how the steps done so far ran against
    their prediction (a simulated stand in --fast mode runs many times faster than real time; a
    real stand waiting on slow cells runs slower). The prediction alone before any step is done."""
    if predicted_done_s <= 0.0 or measured_done_s <= 0.0:
        return predicted_left_s
    return predicted_left_s * measured_done_s / predicted_done_s


def predict_duration_s(
    steps: Iterable[Step], slew_rate_per_s: float, prompt_estimate_s: float
) -> float:
    return float(sum(step_durations_s(steps, slew_rate_per_s, prompt_estimate_s)))


def _count_types(steps: Iterable[Step]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for s in steps:
        counts[type(s).__name__] = counts.get(type(s).__name__, 0) + 1
    return counts


def format_step(step: Step) -> str:
    """One human-readable line for a step (dry-run listing)."""
    if isinstance(step, SetInputs):
        u = step.inputs
        return f"SetInputs U1={u.u1:.3f} U2={u.u2:+.3f} U3={u.u3:+.3f} U4={u.u4:+.3f}"
    if isinstance(step, Settle):
        return f"Settle {step.duration_s:g} s"
    if isinstance(step, Wait):
        return f"Wait {step.duration_s:g} s {step.reason}".rstrip()
    if isinstance(step, Sample):
        return f"Sample {step.duration_s:g} s  {step.label}"
    if isinstance(step, Prompt):
        return f"Prompt: {step.message}"
    return f"Mark {step.name} {step.detail}".rstrip()
