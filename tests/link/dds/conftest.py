"""Fixtures of the DDS link tests: a free DDS domain per test, the simulated PX4 serving it.

Domains are taken like free ports: an exclusive lock file per domain id, so concurrent test runs
on this machine (and tests within one run) never share a domain and cannot cross-talk. All
traffic stays on loopback (the default DDS configuration of ``flight.link.dds.node``).
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from flight.px4sim.dds_bridge import DdsBridge
from flight.px4sim.vehicle import SimVehicleServer
from flight.sim import make_simulator

DOMAIN_RANGE = range(120, 232)


class DomainLease:
    """An exclusive DDS domain id for as long as the lease is held."""

    def __init__(self) -> None:
        lock_dir = Path(tempfile.gettempdir()) / "qrbp-dds-domains"
        lock_dir.mkdir(exist_ok=True)
        start = os.getpid() % len(DOMAIN_RANGE)
        for k in range(len(DOMAIN_RANGE)):
            domain = DOMAIN_RANGE[(start + k) % len(DOMAIN_RANGE)]
            fd = os.open(lock_dir / f"{domain}.lock", os.O_CREAT | os.O_RDWR)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            self.domain, self._fd = domain, fd
            return
        raise RuntimeError("no free DDS domain id")

    def release(self) -> None:
        fcntl.flock(self._fd, fcntl.LOCK_UN)
        os.close(self._fd)


@pytest.fixture
def domain() -> Iterator[int]:
    lease = DomainLease()
    try:
        yield lease.domain
    finally:
        lease.release()


class DdsSim:
    """The simulated PX4 (real flight model) with its DDS bridge on ``domain``."""

    def __init__(
        self,
        domain: int,
        lockstep: bool = False,
        stand: str = "free",
        px4_version: str = "1.15",
        namespace: str = "",
        **server_kw: Any,
    ) -> None:
        self.domain = domain
        self.server = SimVehicleServer(
            make_simulator(stand, 0), ["udpin:127.0.0.1:0"], lockstep=lockstep, **server_kw
        ).start()
        try:
            self.bridge = DdsBridge(
                self.server, domain, px4_version=px4_version, namespace=namespace
            ).start()
        except BaseException:
            self.server.stop()
            raise

    def url(self, **options: str) -> str:
        query = "&".join(f"{k}={v}" for k, v in options.items())
        return f"dds:{self.domain}" + (f"?{query}" if query else "")

    def stop(self) -> None:
        self.bridge.stop()
        self.server.stop()


@pytest.fixture
def dds_sim(domain: int) -> Iterator[DdsSim]:
    sim = DdsSim(domain)
    try:
        yield sim
    finally:
        sim.stop()


@pytest.fixture
def dds_sim_lockstep(domain: int) -> Iterator[DdsSim]:
    sim = DdsSim(domain, lockstep=True)
    try:
        yield sim
    finally:
        sim.stop()
