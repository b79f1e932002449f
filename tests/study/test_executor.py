"""The study executor: same results in process, in worker processes and on Dask; a killed worker
loses no run; failures are counted and rerun by --resume; the journal resumes a study."""

from __future__ import annotations

import functools
import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from flight.errors import ConfigError
from flight.study.executor import StudyError, StudyOptions, chunk_size, run_study
from flight.study.journal import Journal, open_study_journal, read_journal
from flight.study.seeds import run_rng, run_seed


def draw(seed: int, index: int) -> dict[str, float]:
    """A run whose randomness comes from its index only."""
    rng = run_rng(seed, index)
    return {"index": index, "x": float(rng.normal())}


def draw_and_mark(folder: str, seed: int, index: int) -> dict[str, float]:
    """As :func:`draw`, leaving a file per call (to count the runs that were executed)."""
    (
        Path(folder) / f"call-{index}-{os.getpid()}-{np.random.default_rng().integers(1 << 62)}"
    ).touch()
    return draw(seed, index)


def kill_once(folder: str, victim: int, seed: int, index: int) -> dict[str, float]:
    """Run ``victim`` kills its worker process the first time (a lost worker, mid-study)."""
    marker = Path(folder) / "killed"
    if index == victim and not marker.exists():
        marker.write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return draw(seed, index)


def fail_on(bad: frozenset[int], index: int) -> int:
    if index in bad:
        raise RuntimeError(f"run {index} broke")
    return index * index


def refuse(index: int) -> int:
    raise ConfigError(f"--thing {index}: expected something else")


EXPECTED = [draw(7, i) for i in range(12)]


def test_seeds_come_from_the_index_only() -> None:
    assert run_seed(7, 3) == run_seed(7, 3) != run_seed(7, 4) != run_seed(8, 3)
    a = run_rng(7, 3).normal(size=4)
    assert np.array_equal(a, np.random.default_rng(np.random.SeedSequence([7, 3])).normal(size=4))
    with pytest.raises(ConfigError, match="--seed -1"):
        run_seed(-1, 0)


@pytest.mark.parametrize("workers", [1, 2])
@pytest.mark.parametrize("chunk", [None, 1, 5])
def test_same_results_in_order_for_any_workers_and_chunks(workers: int, chunk: int | None) -> None:
    out = run_study(
        functools.partial(draw, 7), range(12), StudyOptions(workers=workers, chunk_size=chunk)
    )
    assert out == EXPECTED


def test_chunks_hold_many_runs_for_large_studies() -> None:
    assert chunk_size(1000, 2) == 32 and chunk_size(30, 2) == 4 and chunk_size(3, 8) == 1


def test_a_killed_local_worker_loses_no_run(tmp_path: Path) -> None:
    fn = functools.partial(kill_once, str(tmp_path), 5, 7)
    out = run_study(fn, range(12), StudyOptions(workers=2, chunk_size=2))
    assert (tmp_path / "killed").exists()  # the worker really died
    assert out == EXPECTED


def test_a_killed_dask_worker_loses_no_run(tmp_path: Path, dask_cluster: str) -> None:
    fn = functools.partial(kill_once, str(tmp_path), 5, 7)
    out = run_study(fn, range(12), StudyOptions(cluster=dask_cluster, chunk_size=2))
    assert (tmp_path / "killed").exists()
    assert out == EXPECTED


def test_dask_gives_the_same_results(dask_cluster: str) -> None:
    assert run_study(functools.partial(draw, 7), range(12), StudyOptions(cluster=dask_cluster)) == (
        EXPECTED
    )


def header() -> dict[str, object]:
    return {"kind": "test-study", "n": 12, "seed": 7}


def test_failures_are_counted_journalled_apart_and_rerun_by_resume(tmp_path: Path) -> None:
    path = tmp_path / "j.jsonl"
    book = open_study_journal(path, header(), resume=False)
    with pytest.raises(StudyError, match=r"2 of 12 runs failed \(run 3: RuntimeError: run 3 broke"):
        run_study(functools.partial(fail_on, frozenset({3, 8})), range(12),
                  StudyOptions(workers=2), journal=book)  # fmt: skip
    book.close()
    assert sorted(read_journal(path).completed) == [i for i in range(12) if i not in (3, 8)]
    events = [json.loads(x) for x in path.read_text().splitlines() if '"type":"event"' in x]
    assert sorted(e["index"] for e in events) == [3, 8] and "Traceback" in events[0]["error"]
    book = open_study_journal(path, header(), resume=True)
    out = run_study(functools.partial(fail_on, frozenset()), range(12), StudyOptions(workers=1),
                    journal=book)  # fmt: skip
    book.close()
    assert out == [i * i for i in range(12)]
    lines = [json.loads(x) for x in path.read_text().splitlines()]
    assert sorted(r["index"] for r in lines if r["type"] == "step") == list(range(12))


def test_a_user_error_in_a_run_stops_the_study_with_its_line() -> None:
    for workers in (1, 2):
        with pytest.raises(ConfigError, match=r"^--thing \d+: expected something else$"):
            run_study(refuse, range(4), StudyOptions(workers=workers))


def test_resume_runs_only_what_the_journal_lacks(tmp_path: Path) -> None:
    calls = tmp_path / "calls"
    calls.mkdir()
    path = tmp_path / "j.jsonl"
    book = open_study_journal(path, header(), resume=False)
    run_study(functools.partial(draw_and_mark, str(calls), 7), range(5), journal=book)
    book.close()
    assert len(list(calls.iterdir())) == 5
    # the journal of a longer study with the same header: its first 5 runs are taken from it
    book = Journal.resume(path, header())
    out = run_study(functools.partial(draw_and_mark, str(calls), 7), range(12),
                    StudyOptions(workers=2), journal=book)  # fmt: skip
    book.close()
    assert out == EXPECTED
    assert len(list(calls.iterdir())) == 12
    with pytest.raises(ConfigError, match="seed is 7, this run has 8"):
        open_study_journal(path, {**header(), "seed": 8}, resume=True)
    with pytest.raises(ConfigError, match="--resume: no journal"):
        open_study_journal(tmp_path / "none.jsonl", header(), resume=True)


def test_default_journal_lives_in_the_cache_and_is_found_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    book = open_study_journal(None, header(), resume=False)
    assert book.path.parent == tmp_path / "qrbp" / "studies"
    run_study(functools.partial(draw, 7), range(3), journal=book)
    book.close()
    again = open_study_journal(None, header(), resume=True)
    assert sorted(again.state.completed) == [0, 1, 2]
    again.close()
    fresh = open_study_journal(None, header(), resume=False)  # the same study anew: replaced
    assert fresh.state.completed == {}
    fresh.close()


def test_bad_options_are_one_line_errors(monkeypatch: pytest.MonkeyPatch) -> None:
    from flight.study import executor

    monkeypatch.setattr(executor, "CONNECT_TIMEOUT_S", 1.0)
    with pytest.raises(ConfigError, match="--workers 0"):
        StudyOptions(workers=0)
    with pytest.raises(ConfigError, match="--cluster 'localhost:8786'"):
        StudyOptions(cluster="localhost:8786")
    with pytest.raises(ConfigError, match="cannot reach the scheduler"):
        run_study(functools.partial(draw, 7), range(2), StudyOptions(cluster="tcp://127.0.0.1:9"))
