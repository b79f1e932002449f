"""The fixtures' gain sweep and the uncertainty suite on the study executor: the same result in
process, in worker processes and on a loopback Dask cluster."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from flight.study.executor import StudyOptions
from flight.trajectory.profiles import hover_profile
from qrbp.cli import main

SWEEP = ["pendulum-balance", "--duration", "1", "--sweep", "scale=0.1,1,2", "--no-report",
         "--connect", "sim:", "--json"]  # fmt: skip


def sweep(capsys: pytest.CaptureFixture[str], out: Path, *extra: str) -> dict:
    rc = main(["bench", "fixture", *SWEEP, "--out", str(out), *extra])
    js = json.loads(capsys.readouterr().out)
    assert rc == 0
    for row in [*js["ranking"], js["best"]]:  # the folders differ by --out: compare the figures
        row.pop("artifacts", None)
    js.pop("files")
    return js


def test_a_sweep_ranks_the_same_in_process_in_two_workers_and_on_dask(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, dask_cluster: str
) -> None:
    one = sweep(capsys, tmp_path / "one", "--workers", "1")
    assert one["runs"] == 4 and len(one["ranking"]) == 4
    assert sweep(capsys, tmp_path / "two", "--workers", "2") == one
    assert sweep(capsys, tmp_path / "dask", "--cluster", dask_cluster) == one
    journal = (tmp_path / "two" / "sweep.jsonl").read_text().splitlines()
    steps = [json.loads(x) for x in journal if '"type":"step"' in x]
    assert sorted(s["index"] for s in steps) == [0, 1, 2, 3]
    assert (tmp_path / "two" / "scale-2" / "metrics.json").is_file()  # written by a worker


def test_a_sweep_on_a_vehicle_link_is_not_parallel(capsys: pytest.CaptureFixture[str]) -> None:
    rc = main(["bench", "fixture", "pendulum-balance", "--sweep", "scale=1,2", "--connect",
               "udpin:127.0.0.1:0", "--workers", "2"])  # fmt: skip
    err = capsys.readouterr().err
    assert rc == 2 and "simulated fixture only" in err and err.count("\n") == 1


def test_the_uncertainty_suite_is_the_same_on_every_executor(dask_cluster: str) -> None:
    from flight.uncertainty_suite import run_suite

    names = ("nominal", "rotor1-80")
    short = hover_profile(altitude_m=0.3, hold_s=0.4)

    def suite(options: StudyOptions) -> tuple:
        return run_suite(names, ("baseline", "mrac"), profile=short, options=options)  # type: ignore[arg-type]

    rows, traces = suite(StudyOptions(workers=1))
    assert [(r["scenario"], r["controller"]) for r in rows] == [
        ("nominal", "baseline"), ("nominal", "mrac"), ("rotor1-80", "baseline"), ("rotor1-80", "mrac")
    ]  # fmt: skip
    assert set(traces) == {("rotor1-80", "baseline"), ("rotor1-80", "mrac")}
    assert len(traces[("rotor1-80", "mrac")]["t_s"]) > 100
    assert suite(StudyOptions(workers=2)) == (rows, traces)
    assert suite(StudyOptions(cluster=dask_cluster)) == (rows, traces)
