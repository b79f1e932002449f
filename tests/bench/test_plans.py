"""Stand plans as step lists, asserted without hardware (bluesky style)."""

from __future__ import annotations

import pytest

from bench.plans.base import (
    Mark,
    Prompt,
    Sample,
    SetInputs,
    Settle,
    dry_run,
    predict_duration_s,
    step_to_json,
)
from bench.plans.stand import StandConfig, StandGrids, characterization_plan, experiment_plan
from bench.rig import load_rig
from flight.errors import ConfigError
from flight.types import ActuatorInputs


@pytest.fixture(scope="module")
def sim_rig():
    return load_rig("sim-4cell")


def test_thrust_plan_is_alg_4_2_1_up_and_down(sim_rig) -> None:
    steps = experiment_plan(StandConfig(sim_rig), "thrust").steps()
    assert isinstance(steps[0], Mark)
    samples = [s for s in steps if isinstance(s, Sample)]
    u1 = [s.point.u1 for s in samples]
    up = [round(0.05 * j, 10) for j in range(1, 21)]
    assert u1 == up + up[::-1]
    assert all(s.point.rotors == (1, 2, 3, 4) for s in samples)
    assert all(s.point.u2 == s.point.u3 == s.point.u4 == 0.0 for s in samples)
    # each point: SetInputs, Settle, Sample; the plan ends at zero
    body = steps[1:-1]
    for i in range(0, len(body), 3):
        assert isinstance(body[i], SetInputs)
        assert isinstance(body[i + 1], Settle) and body[i + 1].duration_s == sim_rig.timing.settle_s
        assert isinstance(body[i + 2], Sample)
        assert body[i].inputs == body[i + 2].point.inputs
    assert steps[-1] == SetInputs(ActuatorInputs.zero())


@pytest.mark.parametrize(
    ("exp", "field", "ks"),
    [("mx", "u2", range(-10, 11)), ("my", "u3", range(-10, 11)), ("mz", "u4", range(-8, 9))],
)
def test_moment_plans_grids(sim_rig, exp: str, field: str, ks) -> None:
    samples = [
        s for s in experiment_plan(StandConfig(sim_rig), exp).steps() if isinstance(s, Sample)
    ]
    grid = [round(0.05 * k, 10) for k in ks]
    assert len(samples) == 3 * 2 * len(grid)
    assert sorted({s.point.u1 for s in samples}) == [0.4, 0.5, 0.6]
    first = [getattr(s.point, field) for s in samples[: 2 * len(grid)]]
    assert first == grid + grid[::-1]
    assert all(s.point.axis == ("torque" if exp == "mz" else "thrust") for s in samples)


def test_full_characterization_counts(sim_rig) -> None:
    d = dry_run(characterization_plan(StandConfig(sim_rig)), 2.0, 30.0)
    # thesis: 20 + 3*21 + 3*21 + 3*17 = 197 points per pass; up + down = 394
    assert d.n_points == 394
    assert d.counts["Sample"] == d.counts["Settle"] == 394
    assert "Prompt" not in d.counts


def test_moved_rig_prompts_per_rotor_and_samples_788_thesis_readings() -> None:
    rig = load_rig("thesis-lever")
    grids = StandGrids(directions=("up",))
    steps = characterization_plan(StandConfig(rig, grids)).steps()
    prompts = [s for s in steps if isinstance(s, Prompt)]
    assert [p.rotor for p in prompts] == [1, 2, 3, 4] * 4
    # the thesis's 788 readings: one rotor at a time, one pass
    assert sum(isinstance(s, Sample) for s in steps) == 788
    idx = steps.index(prompts[1])
    before = [s for s in steps[:idx] if isinstance(s, Sample)]
    assert all(s.point.rotors == (1,) for s in before)


def test_custom_grid_and_duration(sim_rig) -> None:
    grids = StandGrids(thrust_u1=(0.2, 0.6), directions=("up",))
    plan = experiment_plan(StandConfig(sim_rig, grids), "thrust")
    steps = plan.steps()
    # slew 0->0.2 (0.1 s) + 1 + 1, 0.2->0.6 (0.2 s) + 1 + 1, back to 0 (0.3 s) at 2 /s
    assert predict_duration_s(steps, 2.0, 0.0) == pytest.approx(0.1 + 2 + 0.2 + 2 + 0.3)
    assert step_to_json(steps[1])["inputs"] == {"u1": 0.2, "u2": 0.0, "u3": 0.0, "u4": 0.0}


def test_grid_beyond_limits_refused(sim_rig) -> None:
    with pytest.raises(ConfigError, match="max_u_moment"):
        experiment_plan(StandConfig(sim_rig, StandGrids(u2=(-0.6, 0.0, 0.6))), "mx").steps()


def test_fingerprint_changes_with_grid(sim_rig) -> None:
    a = experiment_plan(StandConfig(sim_rig), "thrust").fingerprint()
    b = experiment_plan(StandConfig(sim_rig, StandGrids(thrust_u1=(0.5,))), "thrust").fingerprint()
    assert a != b and a == experiment_plan(StandConfig(sim_rig), "thrust").fingerprint()
