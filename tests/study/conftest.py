"""A Dask ``LocalCluster`` on loopback for the study tests (started once for the session, when a
test first asks for it, and shut down after)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def dask_cluster() -> Iterator[str]:
    """The scheduler address of a 2-worker, 1-thread-each LocalCluster on 127.0.0.1."""
    from distributed import LocalCluster

    with pytest.MonkeyPatch.context() as env:
        # the spawned workers import the repository (and this test package) as the test does
        path = os.environ.get("PYTHONPATH")
        env.setenv("PYTHONPATH", os.pathsep.join(p for p in (str(ROOT), path) if p))
        # as docs/ARCHITECTURE.md advises for study workers: no statistical profiler
        env.setenv("DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED", "False")
        cluster = LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
        try:
            yield cluster.scheduler_address
        finally:
            cluster.close()
