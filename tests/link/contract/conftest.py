"""The Vehicle contract suite: one set of tests, both backends, simulated vehicle or hardware.

Always: each backend against the simulated PX4-like vehicle (``sim:``, the real flight model
``flight.sim.Simulator`` behind a real MAVLink endpoint on a free loopback port). The DDS backend
runs it on both setpoint paths against the same simulated vehicle serving PX4 v1.15's bridge
topics on a free DDS domain, with its MAVLink endpoint beside the bridge for parameters and
missions (``dds:N?mavlink=...``), as on the real vehicle.
With ``pytest --hardware-url URL``: the same tests against that vehicle as well (marker
``hardware``). On hardware, run with the PROPELLERS REMOVED: the suite arms the vehicle and sends
actuator controls (zero thrust on hardware), sets and restores parameters, and replaces the mission.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import pytest

from flight.connect import open_vehicle

BACKENDS = ("pymavlink", "mavsdk", "dds:thrust-torque", "dds:motors")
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
    if backend.startswith("dds:"):
        yield from _dds_vehicle(backend.removeprefix("dds:"), target, request)
        return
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


def _dds_vehicle(path: str, target: str, request: pytest.FixtureRequest) -> Iterator[Any]:
    if target == "hardware":
        url = request.config.getoption("--hardware-url")
        if not str(url).startswith("dds:"):
            pytest.skip(f"the DDS backend needs a dds: hardware URL, not {url}")
        v = open_vehicle(url, setpoints=path)
        stop: Any = None
    else:
        from flight.px4sim.dds_bridge import DdsBridge
        from flight.px4sim.vehicle import SimVehicleServer
        from flight.sim import Simulator

        from ..dds.conftest import DomainLease

        lease = DomainLease()
        server = SimVehicleServer(Simulator(seed=1), ["udpin:127.0.0.1:0"]).start()
        bridge = DdsBridge(server, lease.domain).start()
        side = f"udpout:127.0.0.1:{server.ports[0]}"
        v = open_vehicle(f"dds:{lease.domain}?mavlink={side}", setpoints=path)

        def stop() -> None:
            bridge.stop()
            server.stop()
            lease.release()

    try:
        v.connect(timeout_s=15.0)
        deadline = time.monotonic() + 60.0
        while v.latest() is None and time.monotonic() < deadline:
            time.sleep(0.05)  # the model's first steps compile it
        yield v
    finally:
        try:
            if v.health().armed:
                v.disarm(force=True)
        finally:
            v.close()
            if stop is not None:
                stop()
