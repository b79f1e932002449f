"""The simulated stand session: the flight model on the thrust stand behind the simulated PX4
(:mod:`flight.px4sim`), and the simulated load cells on a CAN bus, wired as the hardware is.

- Real time: the vehicle runs in real time (``speed``), the cells publish from a thread at the
  rig's frame rate; the runner uses the wall clock.
- ``--fast``: the vehicle runs in lockstep (each actuator setpoint advances the model by one
  runner tick) and the runner's clock is simulated time (:class:`LockstepClock`): the same plans,
  no waiting. Cells publish for each frame period of simulated time that passed.
"""

from __future__ import annotations

import itertools
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import can

from bench.clock import Clock, WallClock
from bench.devices.can_loadcell import CanLoadCells
from bench.devices.sim_stand import CellBehaviour, SimStand, simulator_truth
from bench.rig import Rig
from flight.connect import open_vehicle
from flight.errors import LinkTimeout
from flight.link.urls import parse_url
from flight.px4sim.url import sim_options, start_sim_server
from flight.sim import BenchSupply, Simulator, make_simulator

_bus_names = itertools.count()
LOCKSTEP_WAIT_S = 1.0
"""Wall time a lockstep sleep waits for the model to advance (a dropped link stops it)."""


SPIN_S = 0.0001
"""Poll period while waiting for the lockstep model (a busy loop would starve its thread)."""


class LockstepClock:
    """Simulated time of a lockstep vehicle; ``sleep`` waits for the setpoint just sent to advance
    the model, then publishes the cell frames that fell due."""

    def __init__(self, server: Any, stand: SimStand, frame_period_s: float) -> None:
        self._server = server
        self._stand = stand
        self._period_s = frame_period_s
        self._next_frame_s = self.now()
        self._seen_s = self.now()
        self._expect_s: float | None = None

    def now(self) -> float:
        # a float attribute read is atomic; taking the server's lock here would contend with the
        # physics thread on every poll
        return float(self._server.simulator.t_s)

    def prepare(self, duration_s: float) -> None:
        """The setpoint about to be sent advances the model by ``duration_s`` (lockstep)."""
        self._server.lockstep_dt_s = duration_s
        self._expect_s = self._seen_s + duration_s

    def sleep(self, duration_s: float) -> None:
        """Wait until the setpoint just sent has been applied (simulated time reached the expected
        time; a dropped link stops the model, so give up after ``LOCKSTEP_WAIT_S``), then publish
        the cell frames that fell due."""
        expect = self._expect_s if self._expect_s is not None else self._seen_s + 1e-9
        deadline = time.monotonic() + LOCKSTEP_WAIT_S
        t = self.now()
        # the model advances in whole physics steps: accept anything within one step of it
        tol = float(getattr(self._server.simulator, "dt_s", 0.0)) + 1e-6
        while t < expect - tol and time.monotonic() < deadline:
            time.sleep(SPIN_S)
            t = self.now()
        self._seen_s = t
        self._expect_s = None
        while self._next_frame_s <= t + 1e-9:
            self._stand.publish(self._period_s)
            self._next_frame_s += self._period_s


@dataclass
class SimSession:
    """Everything ``--connect sim:`` builds; :meth:`close` stops it all."""

    vehicle: Any
    server: Any
    stand: SimStand
    sensor: CanLoadCells
    clock: Clock
    buses: tuple[can.BusABC, can.BusABC]

    def close(self) -> None:
        self.stand.stop()
        self.sensor.close()
        for b in self.buses:
            b.shutdown()
        self.vehicle.close()
        self.server.stop()  # idempotent; open_vehicle's own server is already stopped


BENCH_PHYSICS_HZ = 200.0
"""Physics rate of the simulated bench: the clamped stand has no dynamics faster than the 20 ms
rotor lag, so 200 Hz suffices (and divides the runner's ticks exactly)."""


def rig_simulator(rig: Rig, seed: int = 0) -> Simulator:
    """The flight model on the thrust stand, powered as the rig says (its bench supply, or the
    vehicle's battery when the rig names no supply)."""
    s = rig.sim
    supply = None if s.supply_v is None else BenchSupply(s.supply_v, s.resistance_ohm)
    return make_simulator("thrust", seed, supply=supply, physics_hz=BENCH_PHYSICS_HZ)


def open_sim_session(
    rig: Rig,
    *,
    fast: bool,
    tick_s: float,
    seed: int = 0,
    behaviour: CellBehaviour | None = None,
    simulator: Any = None,
    via: Callable[[int], str] | None = None,
    connect_timeout_s: float = 10.0,
) -> SimSession:
    """Start the simulated vehicle (in-process, on loopback) and its simulated cells.

    ``via(port) -> url``: connect through something else (tests put a fault proxy between the
    vehicle's port and the client); the server is then stopped by :meth:`SimSession.close`.
    """
    sim = simulator if simulator is not None else rig_simulator(rig, seed)
    url = f"sim:?stand=thrust&lockstep={'1' if fast else '0'}&dt={tick_s:g}&seed={seed}"
    if via is None:
        vehicle = open_vehicle(url, simulator=sim)
        server = vehicle.server  # type: ignore[attr-defined]
    else:
        server = start_sim_server(sim_options(parse_url(url)), sim)
        vehicle = open_vehicle(via(server.ports[0]))
        vehicle.server = server  # type: ignore[attr-defined]
    try:
        vehicle.connect(timeout_s=connect_timeout_s)
    except LinkTimeout:
        vehicle.close()
        server.stop()
        raise
    name = f"qrbp-sim-stand-{next(_bus_names)}-{id(server)}"
    tx = can.Bus(interface="virtual", channel=name, receive_own_messages=False)
    rx = can.Bus(interface="virtual", channel=name)
    stand = SimStand(rig, simulator_truth(server.simulator, server.lock), tx, behaviour, seed)
    clock: Clock
    if fast:
        clock = LockstepClock(server, stand, 1.0 / rig.can.frame_rate_hz)
    else:
        clock = WallClock()
        stand.start()
    sensor = CanLoadCells(rig, rx, clock)
    return SimSession(vehicle, server, stand, sensor, clock, (tx, rx))


class StandServer:
    """``qrbp sim --stand thrust --can URL``: the cells of a running SimVehicleServer, served over
    socketcand on loopback for a bench process (see :mod:`bench.devices.socketcand_server`)."""

    def __init__(
        self, server: Any, rig: Rig, host: str = "127.0.0.1", port: int = 0, seed: int = 0
    ):
        from bench.devices.socketcand_server import SocketcandServer

        self.can_server = SocketcandServer(host, port)
        self.stand = SimStand(rig, simulator_truth(server.simulator, server.lock), self.can_server,
                              None, seed)  # fmt: skip
        self.stand.start()
        self._lock = threading.Lock()

    @property
    def url(self) -> str:
        return self.can_server.url

    def close(self) -> None:
        self.stand.stop()
        self.can_server.close()


def start_cli_cells(server: Any, can_url: str, seed: int = 0) -> Callable[[], None]:
    """``qrbp sim --stand thrust --can socketcand:HOST:PORT[?rig=NAME]``: serve the simulated
    cells of ``server``'s flight model over socketcand (port 0 picks a free one; the URL a bench
    process connects to, ``socketcand:HOST:PORT/can0``, is printed on stderr). Returns the stop
    function."""
    import sys

    from bench.rig import load_rig
    from flight.errors import ConfigError

    host, port_n, rig_name = parse_cell_server_url(can_url)
    try:
        cells = StandServer(server, load_rig(rig_name), host, port_n, seed)
    except OSError as err:
        raise ConfigError(
            f"--can {can_url}: cannot serve on {host}:{port_n} ({err.strerror}); "
            "expected a free port (or 0: any free port)"
        ) from err
    print(f"qrbp sim: load cells of rig {rig_name} at {cells.url}", file=sys.stderr, flush=True)
    return cells.close


def parse_cell_server_url(can_url: str) -> tuple[str, int, str]:
    """``socketcand:HOST:PORT[?rig=NAME]`` -> ``(host, port, rig name)`` (one-line
    ConfigError naming the URL otherwise)."""
    from flight.errors import ConfigError

    spec, _, query = can_url.partition("?")
    rig_name = "sim-4cell"
    for part in filter(None, query.split("&")):
        key, _, value = part.partition("=")
        if key != "rig" or not value:
            raise ConfigError(f"--can {can_url}: unknown option {part!r}; expected rig=NAME")
        rig_name = value
    iface, _, rest = spec.partition(":")
    if iface != "socketcand":
        raise ConfigError(
            f"--can {can_url}: a separate process can reach the simulated cells only over "
            "socketcand (socketcand:HOST:PORT); python-can's virtual bus is in-process only"
        )
    host, _, port = rest.split("/")[0].rpartition(":")
    try:
        port_n = int(port)
    except ValueError as err:
        raise ConfigError(f"--can {can_url}: expected socketcand:HOST:PORT") from err
    if not 0 <= port_n <= 65535:
        raise ConfigError(f"--can {can_url}: port {port_n}: expected 0..65535")
    return host or "127.0.0.1", port_n, rig_name
