"""One executor for every study: many independent runs, in local processes or on a Dask cluster.

A study is a picklable function and one parameter per run (:func:`run_study`); the result is the
list of the runs' results in run-index order. Runs get their randomness from their index only
(:mod:`flight.study.seeds`), so the result is the same whichever executor runs the study and on
however many workers:

- ``workers == 1``: every run in this process, one after the other;
- ``workers > 1`` (default: the cores this process may use): local worker processes
  (:class:`concurrent.futures.ProcessPoolExecutor`, forked on Linux so the imports and the numba
  cache are already there);
- ``cluster = "tcp://HOST:8786"``: a Dask distributed cluster (``dask scheduler`` and
  ``dask worker tcp://HOST:8786 --nthreads 1 --nworkers auto`` as Dask documents; the workers
  need the same qrbp importable).

Work is sent in chunks of many runs (:func:`chunk_size`: about four chunks per worker, at most
:data:`MAX_CHUNK` runs each), so the cost of scheduling is paid per chunk, not per run.

Each chunk's results are written to the study's journal (:mod:`flight.study.journal`) as soon as
it arrives, so an interrupted study resumes from its journal and ends with the same result. A
lost worker loses no run: when a local worker process dies the pool is rebuilt and every chunk
not yet returned is sent again; on Dask the scheduler reschedules a dead worker's chunks, and a
chunk that still fails for a lost worker (``KilledWorker``, a closed connection) is resubmitted.
A run that raises a user error (:class:`flight.errors.QrbpError`: a bad parameter, which every run
would refuse) stops the study with that one line. A run that raises anything else is a failure: it is counted on the progress bar, not journalled, and the study
ends with a :class:`StudyError` naming it after every other run is done (``--resume`` then reruns
only the failed runs).
"""

from __future__ import annotations

import json
import math
import os
import signal
import sys
import time
import traceback
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flight.errors import ConfigError, QrbpError
from flight.study.journal import Journal

MAX_CHUNK = 32
"""At most this many runs per chunk (a killed worker or an interrupt loses at most a chunk)."""
CHUNKS_PER_WORKER = 4
"""Chunks per worker: enough to balance uneven runs, few enough to keep scheduling cheap."""
CONNECT_TIMEOUT_S = 10.0
"""How long to wait for a Dask scheduler to answer."""
MAX_LOSSES = 5
"""A chunk (Dask) or the pool (local) may lose its worker this many times in a row."""


class StudyError(QrbpError, RuntimeError):
    """Runs of a study failed (after every other run finished), or its workers kept dying."""


@dataclass(frozen=True)
class StudyOptions:
    """How a study is executed (``--workers``, ``--cluster``, ``--resume``, ``--journal``)."""

    workers: int | None = None
    """Local worker processes; None: the cores this process may use; 1: in this process."""
    cluster: str | None = None
    """A Dask scheduler address (``tcp://HOST:8786``); the study then runs on that cluster."""
    resume: bool = False
    """Continue the study's journal: runs it holds are not run again."""
    journal: Path | None = None
    """The journal file (None: the user's cache folder, see flight.study.journal)."""
    chunk_size: int | None = None
    """Runs per chunk (None: :func:`chunk_size`)."""
    progress: bool = False
    """Show a progress bar on stderr: runs done, failures, estimated time left."""

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 1:
            raise ConfigError(f"--workers {self.workers}: expected at least 1")
        if self.cluster is not None and not self.cluster.startswith(("tcp://", "tls://")):
            raise ConfigError(
                f"--cluster {self.cluster!r}: expected a Dask scheduler address tcp://HOST:PORT"
            )
        if self.chunk_size is not None and self.chunk_size < 1:
            raise ConfigError(f"chunk size {self.chunk_size}: expected at least 1")


def default_workers() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def chunk_size(n_runs: int, parallel: int) -> int:
    """Runs per chunk: about :data:`CHUNKS_PER_WORKER` chunks per worker, 1..:data:`MAX_CHUNK`."""
    return max(1, min(MAX_CHUNK, math.ceil(n_runs / (CHUNKS_PER_WORKER * max(parallel, 1)))))


@dataclass(frozen=True)
class _Refused:
    """A run raised a user error (QrbpError): the study stops with its one line."""

    text: str


# (index, ok, result or error text or _Refused, seconds)
Record = tuple[int, bool, Any, float]
Chunk = list[tuple[int, Any]]


def run_chunk(fn: Callable[[Any], Any], chunk: Chunk) -> list[Record]:
    """Run one chunk (in a worker); a run that raises becomes a failure record."""
    out: list[Record] = []
    for index, param in chunk:
        t0 = time.perf_counter()
        try:
            value = fn(param)
        except QrbpError as err:  # a bad parameter: every run would refuse it
            out.append((index, False, _Refused(str(err)), time.perf_counter() - t0))
        except Exception as err:  # a failed run is data; the study goes on
            text = f"{type(err).__name__}: {err}"
            tb = traceback.format_exc(limit=-3)
            out.append((index, False, f"{text}\n{tb}", time.perf_counter() - t0))
        else:
            out.append((index, True, value, time.perf_counter() - t0))
    return out


def run_study(
    fn: Callable[[Any], Any],
    params: Sequence[Any],
    options: StudyOptions = StudyOptions(),  # noqa: B008 (frozen)
    *,
    journal: Journal | None = None,
    describe: Callable[[int, Any], dict[str, Any]] | None = None,
    on_result: Callable[[int, Any], None] | None = None,
    label: str = "study",
) -> list[Any]:
    """``[fn(p) for p in params]``, run as ``options`` says; see the module docstring.

    ``fn`` and every parameter must pickle (a module-level function, or a
    :func:`functools.partial` of one). With a ``journal``, results must be JSON-able: runs the
    journal holds are taken from it, every new result is written to it as its chunk arrives
    (``describe(index, param)`` is the step recorded with it), and every result is returned as
    the journal holds it (JSON round trip), so a resumed study returns what an uninterrupted one
    does. ``on_result(index, result)`` is called in this process as each new result arrives.
    """
    n = len(params)
    results: dict[int, Any] = {}
    if journal is not None:
        results = {i: rec["result"] for i, rec in journal.state.completed.items() if 0 <= i < n}
    todo = [i for i in range(n) if i not in results]
    failures: dict[int, str] = {}
    workers = options.workers or default_workers()

    def on_records(records: Iterable[Record]) -> None:
        for index, ok, value, seconds in records:
            if not ok and isinstance(value, _Refused):
                raise ConfigError(value.text)
            if not ok:
                failures[index] = str(value)
                if journal is not None:  # the traceback, for the record (not a finished run)
                    journal.event("run failed", index=index, error=str(value))
                bar.advance(ok=False, seconds=seconds)
                continue
            if journal is not None:
                value = json.loads(json.dumps(value))
                step = describe(index, params[index]) if describe is not None else {}
                journal.step_done(index, step, value)
            results[index] = value
            if on_result is not None:
                on_result(index, value)
            bar.advance(ok=True, seconds=seconds)

    bar = _Bar(label, n, len(results), options.progress)
    try:
        if not todo:
            pass
        elif options.cluster is not None:
            _run_dask(fn, params, todo, options, on_records, bar)
        elif workers == 1 or len(todo) == 1:
            for i in todo:
                on_records(run_chunk(fn, [(i, params[i])]))
        else:
            _run_processes(fn, params, todo, workers, options, on_records, bar)
    finally:
        bar.close()
    if failures:
        first = min(failures)
        head = failures[first].splitlines()[0]
        kept = "; the others are journalled, --resume reruns the failed ones" if journal else ""
        raise StudyError(f"{label}: {len(failures)} of {n} runs failed (run {first}: {head}){kept}")
    return [results[i] for i in range(n)]


def _chunks(params: Sequence[Any], todo: list[int], size: int) -> list[Chunk]:
    return [[(i, params[i]) for i in todo[k : k + size]] for k in range(0, len(todo), size)]


# ----- local processes ----------------------------------------------------------------------


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group: the parent alone handles it (and ends the workers)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_processes(
    fn: Callable[[Any], Any],
    params: Sequence[Any],
    todo: list[int],
    workers: int,
    options: StudyOptions,
    on_records: Callable[[Iterable[Record]], None],
    bar: _Bar,
) -> None:
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    size = options.chunk_size or chunk_size(len(todo), workers)
    pending = dict(enumerate(_chunks(params, todo, size)))
    context = multiprocessing.get_context("fork" if sys.platform == "linux" else None)
    bar.parallel = min(workers, len(pending))
    losses = 0
    while pending:
        pool = ProcessPoolExecutor(
            max_workers=min(workers, len(pending)), mp_context=context, initializer=_worker_init
        )
        try:
            futures = {pool.submit(run_chunk, fn, chunk): cid for cid, chunk in pending.items()}
            broken = False
            waiting = set(futures)
            while waiting and not broken:
                done, waiting = wait(waiting, return_when=FIRST_COMPLETED)
                for fut in done:
                    try:
                        records = fut.result()
                    except BrokenProcessPool:
                        broken = True  # a worker died: harvest what finished, then rebuild
                        continue
                    del pending[futures[fut]]
                    losses = 0
                    on_records(records)
            if broken:
                for fut in waiting:
                    if fut.done() and not fut.cancelled() and fut.exception() is None:
                        del pending[futures[fut]]
                        on_records(fut.result())
                losses += 1
                if losses > MAX_LOSSES:
                    raise StudyError(
                        f"a worker process died {losses} times in a row "
                        f"({len(pending)} chunks left); the journal keeps the finished runs"
                    )
        except BaseException:
            _end_pool(pool)
            raise
        if broken:
            _end_pool(pool)
        else:
            pool.shutdown()


def _end_pool(pool: Any) -> None:
    """Stop a pool now: cancel what is queued and end its worker processes."""
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        if p.is_alive():
            p.kill()
    for p in processes:
        p.join(timeout=5)


# ----- Dask ---------------------------------------------------------------------------------


def _run_dask(
    fn: Callable[[Any], Any],
    params: Sequence[Any],
    todo: list[int],
    options: StudyOptions,
    on_records: Callable[[Iterable[Record]], None],
    bar: _Bar,
) -> None:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ConfigError(
            f"--cluster {options.cluster}: needs the 'distributed' package (pip install distributed)"
        ) from None
    try:
        client = Client(options.cluster, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
    except (OSError, TimeoutError) as err:
        raise ConfigError(
            f"--cluster {options.cluster}: cannot reach the scheduler: {err}"
        ) from None
    futures: dict[Any, int] = {}
    try:
        threads = sum(client.nthreads().values()) or 1
        bar.parallel = threads
        size = options.chunk_size or chunk_size(len(todo), threads)
        chunks = dict(enumerate(_chunks(params, todo, size)))
        for cid, c in chunks.items():
            futures[client.submit(run_chunk, fn, c, pure=False)] = cid
        losses = dict.fromkeys(chunks, 0)
        queue = as_completed(list(futures), loop=client.loop)
        for fut in queue:
            cid = futures.pop(fut)
            try:
                records = fut.result()
            except Exception as err:  # the chunk's worker was lost: send it again
                losses[cid] += 1
                if losses[cid] > MAX_LOSSES:
                    raise StudyError(
                        f"--cluster {options.cluster}: chunk of runs {chunks[cid][0][0]}.. "
                        f"failed {losses[cid]} times ({type(err).__name__}: {err})"
                    ) from None
                again = client.submit(run_chunk, fn, chunks[cid], pure=False)
                futures[again] = cid
                queue.add(again)
                continue
            fut.release()
            on_records(records)
    except BaseException:
        client.cancel(list(futures))
        raise
    finally:
        client.close()


# ----- progress -----------------------------------------------------------------------------


class _Bar:
    """Runs done out of the total, failures and the time left from the measured run times."""

    def __init__(self, label: str, total: int, done: int, enabled: bool) -> None:
        self.total, self.done, self.failed = total, done, 0
        self.parallel = 1
        self._run_s = 0.0
        self._measured = 0
        self._bar: Any = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(
                total=total,
                initial=done,
                unit="run",
                desc=label,
                file=sys.stderr,
                leave=False,
                bar_format="{desc}: {n}/{total} runs |{bar}| {elapsed}{postfix}",
            )
            self._show()

    def advance(self, *, ok: bool, seconds: float) -> None:
        self.done += 1
        self.failed += not ok
        self._run_s += seconds
        self._measured += 1
        if self._bar is not None:
            self._bar.update(1)
            self._show()

    def eta_s(self) -> float | None:
        """Runs left x the mean measured run time / the workers (None before the first run)."""
        if not self._measured:
            return None
        return (self.total - self.done) * self._run_s / self._measured / max(self.parallel, 1)

    def _show(self) -> None:
        from tqdm import tqdm

        eta = self.eta_s()
        left = "?" if eta is None else tqdm.format_interval(eta)
        self._bar.set_postfix_str(f"{self.failed} failed, ETA {left}", refresh=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
