"""Fixtures of the link tests: a simulated vehicle on a free loopback port and a raw client."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest

from flight.link.link import Link, open_link
from flight.px4sim.vehicle import SimVehicleServer

from .standin import StandInSimulator


class RawClient:
    """A bare MAVLink client (a ground station at 255/190) for protocol-level tests."""

    def __init__(self, port: int, signing_key: bytes | None = None, source_system: int = 255):
        self.link: Link = open_link(
            f"udpout:127.0.0.1:{port}", source_system=source_system, signing_key=signing_key
        )
        self.mav = self.link.mav
        self._pending: list[Any] = []
        self.heartbeat()

    def heartbeat(self) -> None:
        self.send(self.mav.heartbeat_encode(6, 8, 0, 0, 4))

    def send(self, msg: Any) -> None:
        self.link.send(msg)

    def wait(self, predicate: Callable[[Any], bool], timeout_s: float = 2.0) -> Any:
        """The first message matching ``predicate`` within ``timeout_s``, else None."""
        deadline = time.monotonic() + timeout_s
        while True:
            while self._pending:  # keep what arrived after a match for the next wait
                msg = self._pending.pop(0)
                if predicate(msg):
                    return msg
            if time.monotonic() >= deadline:
                return None
            self._pending = self.link.recv(0.02)

    def wait_type(self, kind: str, timeout_s: float = 2.0, **fields: Any) -> Any:
        return self.wait(
            lambda m: (
                m.get_type() == kind and all(getattr(m, k, None) == v for k, v in fields.items())
            ),
            timeout_s,
        )

    def collect(self, duration_s: float) -> list[Any]:
        out, self._pending = self._pending, []
        deadline = time.monotonic() + duration_s
        while time.monotonic() < deadline:
            out.extend(self.link.recv(0.02))
        return out

    def command(self, command: int, *params: float, timeout_s: float = 2.0) -> Any:
        p = [*params, *[0.0] * (7 - len(params))]
        self.send(self.mav.command_long_encode(1, 1, command, 0, *p))
        return self.wait_type("COMMAND_ACK", timeout_s, command=command)

    def close(self) -> None:
        self.link.close()


@pytest.fixture
def standin() -> StandInSimulator:
    return StandInSimulator()


@pytest.fixture
def server(standin: StandInSimulator) -> Iterator[SimVehicleServer]:
    srv = SimVehicleServer(standin, ["udpin:127.0.0.1:0"])
    with srv:
        yield srv


@pytest.fixture
def client(server: SimVehicleServer) -> Iterator[RawClient]:
    c = RawClient(server.ports[0])
    yield c
    c.close()
