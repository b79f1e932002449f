"""Monte Carlo on the study executor: one result for 1 worker, 2 workers and a Dask cluster, each
vehicle as flown alone, the model-error options honoured, and a killed CLI study resumed."""

from __future__ import annotations

import functools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flight.monte_carlo import MonteCarloStudy, fly_vehicle, run_monte_carlo, vehicle
from flight.sim.model_error import ModelError
from flight.study.executor import StudyOptions, run_study
from flight.trajectory.profiles import hover_profile

ROOT = Path(__file__).resolve().parents[2]
SHORT_HOVER = hover_profile(altitude_m=0.3, climb_rate_m_s=0.5, hold_s=0.4)  # 1.6 s of flight
N = 4


def study(**kw: object) -> dict:
    return run_monte_carlo(N, profile=SHORT_HOVER, seed=3, **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def one_worker() -> dict:
    return study(options=StudyOptions(workers=1))


def test_two_workers_give_the_same_report(one_worker: dict) -> None:
    assert one_worker["n"] == N and one_worker["fraction_stable"] == 1.0
    assert study(options=StudyOptions(workers=2)) == one_worker


def test_a_dask_cluster_gives_the_same_report(one_worker: dict, dask_cluster: str) -> None:
    assert study(options=StudyOptions(cluster=dask_cluster)) == one_worker


def test_every_vehicle_is_the_one_flown_alone() -> None:
    shared = MonteCarloStudy(profile=SHORT_HOVER, seed=3)
    fleet = run_study(functools.partial(fly_vehicle, shared), range(N), StudyOptions(workers=2))
    alone = fly_vehicle(shared, 2)
    assert fleet[2] == alone
    assert alone["uncertainty"] == {k: getattr(vehicle(3, 2), k) for k in alone["uncertainty"]}
    assert alone["seed"] == 3 + 2  # the sensor-noise seed the report names
    assert len({json.dumps(s["rms_m"]) for s in fleet}) == N  # distinct vehicles


def test_the_model_error_reaches_every_vehicle(one_worker: dict) -> None:
    err = ModelError(rotor_efficiency=(0.7, 1.0, 1.0, 1.0), cg_offset_frd_m=(0.0, 0.02, 0.0))
    faulty = study(options=StudyOptions(workers=1), model_error=err)
    assert faulty["model_error"]["rotor_efficiency"] == [0.7, 1.0, 1.0, 1.0]
    assert faulty["rms_m"] != one_worker["rms_m"]
    heavier = study(options=StudyOptions(workers=1), model_error=ModelError(mass_scale=1.5))
    assert heavier["rms_m"]["z"] != one_worker["rms_m"]["z"]


def test_cli_options_become_the_shared_model_error() -> None:
    from qrbp.cli import build_parser
    from qrbp.commands.simulate import _monte_carlo_error

    def error_of(*argv: str) -> ModelError:
        return _monte_carlo_error(build_parser("simulate").parse_args(["simulate", *argv]))

    assert error_of() == ModelError()  # the box alone, as before
    e = error_of("--rotor-efficiency", "1=0.75", "--cg-offset-m", "0,0.02,0", "--mass-scale", "1.2")
    assert e.rotor_efficiency == (0.75, 1.0, 1.0, 1.0) and e.cg_offset_frd_m == (0.0, 0.02, 0.0)
    assert e.mass_scale == 1.2 and e.inertia_scale == 1.0
    assert error_of("--scenario", "mass-160").mass_scale == pytest.approx(1.6 / 1.15)
    assert error_of("--scenario", "rotor1-70").mass_scale == pytest.approx(1.0)


# ----- the CLI, interrupted and resumed ---------------------------------------------------------

CLI_STUDY = ["simulate", "--monte-carlo", "6", "--controller", "cascaded", "--physics-hz", "200",
             "--rate-hz", "50", "--seed", "11", "--json"]  # fmt: skip


def cli_env(tmp_path: Path) -> dict[str, str]:
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"))
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH")) if p)
    return env


def steps(path: Path) -> list[int]:
    if not path.exists():
        return []
    out = []
    for line in path.read_bytes().split(b"\n"):
        try:
            rec = json.loads(line)
        except json.JSONDecodeError:
            continue
        if rec.get("type") == "step":
            out.append(rec["index"])
    return out


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_an_interrupted_cli_study_resumes_to_the_same_result(tmp_path: Path, sig: int) -> None:
    journal = tmp_path / "mc.jsonl"
    argv = [sys.executable, "-m", "qrbp", *CLI_STUDY, "--journal", str(journal)]
    env = cli_env(tmp_path)
    proc = subprocess.Popen([*argv, "--workers", "2"], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, start_new_session=True)  # fmt: skip
    try:
        deadline = time.monotonic() + 240
        while len(steps(journal)) < 2 and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert proc.poll() is None, proc.communicate()
        done_before = len(steps(journal))
        assert 2 <= done_before < 6, done_before
        if sig == signal.SIGKILL:
            os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its workers die at once
        else:
            proc.send_signal(signal.SIGINT)  # as Ctrl-C, to the CLI alone
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    if sig == signal.SIGINT:
        assert proc.returncode == 130, err
    before = steps(journal)
    assert len(before) < 6
    resumed = subprocess.run([*argv, "--resume"], env=env, capture_output=True, text=True,
                             timeout=300)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    after = steps(journal)
    assert sorted(after) == list(range(6))  # every vehicle once: the journalled ones not rerun
    assert after[: len(before)] == before
    reference = run_monte_carlo(6, controller="cascaded", physics_hz=200.0,
                                controller_rate_hz=50.0, seed=11)  # fmt: skip
    assert json.loads(resumed.stdout) == json.loads(json.dumps(reference))
