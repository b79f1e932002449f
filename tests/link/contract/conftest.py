"""The Vehicle contract suite: one set of tests, both backends, simulated vehicle or hardware.

Always: each backend against the simulated PX4-like vehicle (``sim:``, the real flight model
``flight.sim.Simulator`` behind a real MAVLink endpoint on a free loopback port).
With ``pytest --hardware-url URL``: the same tests against that vehicle as well (marker
``hardware``). On hardware, run with the PROPELLERS REMOVED: the suite arms the vehicle and sends
actuator controls (zero thrust on hardware), sets and restores parameters, and replaces the mission.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest

from flight.connect import open_vehicle

BACKENDS = ("pymavlink", "mavsdk")
TARGETS = ("sim", pytest.param("hardware", marks=pytest.mark.hardware))


@pytest.fixture(scope="module", params=BACKENDS)
def backend(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(scope="module", params=TARGETS)
def target(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(scope="module")
def vehicle(backend: str, target: str, request: pytest.FixtureRequest) -> Iterator[Any]:
    """A connected vehicle, shared by the tests of a module (each restores what it changes)."""
    if target == "hardware":
        url = request.config.getoption("--hardware-url")
        v = open_vehicle(url, backend=backend)
    else:
        from flight.sim import Simulator

        v = open_vehicle("sim:", backend=backend, simulator=Simulator(seed=1))
    try:
        v.connect(timeout_s=15.0)
        yield v
    finally:
        try:
            if v.health().armed:
                v.disarm(force=True)
        finally:
            v.close()


@pytest.fixture
def on_sim(target: str) -> bool:
    return target == "sim"
