"""Open a vehicle or a MAVLink link by URL: the one table from URL scheme to what serves it.

``open_vehicle(url, backend)`` is the one entry point plans, runners and the UI use::

    vehicle = open_vehicle("sim:?lockstep=1")           # in-process simulated PX4 on loopback
    vehicle = open_vehicle("udpin:0.0.0.0:14540")       # PX4 SITL / companion computer port
    vehicle = open_vehicle("/dev/ttyACM0:921600", backend="mavsdk")
    vehicle.connect()

Why this module sits above both :mod:`flight.link` and :mod:`flight.px4sim`: the simulated PX4 is
a MAVLink endpoint like a real autopilot, built on the link's ``Link`` and transports, so px4sim
imports the link. A ``sim:`` URL means "start a px4sim server on a free loopback port, then talk to
it through the link as to any vehicle". Were the link to resolve ``sim:`` itself it would import
px4sim and close the circle link -> px4sim -> link (an import inside a function is that circle
too, only hidden; ``tests/test_architecture.py`` counts those). So the link opens byte transports
only (udpin, udpout, tcp, tcpin, serial), px4sim serves, and this module, which knows both, holds
the scheme table: :data:`SERVED` lists the schemes served in-process (``sim:`` by px4sim), every
other scheme goes straight to the link's transports. Neither the link nor px4sim imports it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

from flight.errors import ConfigError
from flight.link.link import Link
from flight.link.link import open_link as open_transport_link
from flight.link.mavsdk_vehicle import MavsdkVehicle
from flight.link.pymavlink_vehicle import PymavlinkVehicle
from flight.link.urls import LinkUrl, parse_url
from flight.link.vehicle import Vehicle
from flight.px4sim.url import sim_options, start_sim_server
from flight.px4sim.vehicle import SimulatorLike, SimVehicleServer

BACKENDS: dict[str, type[PymavlinkVehicle] | type[MavsdkVehicle]] = {
    "pymavlink": PymavlinkVehicle,
    "mavsdk": MavsdkVehicle,  # MAVSDK 4.x; no MAVLink signing
}
"""Client implementations of :class:`~flight.link.vehicle.Vehicle` (MAVSDK itself is imported
only when a MAVSDK vehicle connects)."""


@dataclass(frozen=True, slots=True)
class Served:
    """An in-process vehicle started for a URL: the server, where the client reaches it, and the
    signing key the server asked for (the client's default)."""

    server: SimVehicleServer
    client_url: LinkUrl
    signing_key: bytes | None


def serve_sim(url: LinkUrl, simulator: SimulatorLike | None = None) -> Served:
    """``sim:[?stand=..&lockstep=1&speed=..&seed=..]``: a simulated PX4 on a free loopback port
    around ``simulator`` (default: a new flight model on the URL's stand)."""
    opts = sim_options(url)
    server = start_sim_server(opts, simulator)
    return Served(server, parse_url(f"udpout:127.0.0.1:{server.ports[0]}"), opts.signing_key)


SERVED: dict[str, Callable[[LinkUrl, SimulatorLike | None], Served]] = {"sim": serve_sim}
"""Schemes whose vehicle is started in-process; the rest are transports of :mod:`flight.link`."""


def _serve(url: LinkUrl, simulator: SimulatorLike | None) -> Served | None:
    """Start the in-process vehicle a URL names, or None for a transport URL."""
    serve = SERVED.get(url.scheme)
    if serve is None:
        if simulator is not None:
            raise ConfigError(f"link URL {url}: a simulator can only be given for sim: URLs")
        return None
    return serve(url, simulator)


@contextmanager
def _stopped_on_error(served: Served | None) -> Iterator[None]:
    """Stop the started vehicle if its client cannot be built (no server outlives a failure)."""
    try:
        yield
    except BaseException:
        if served is not None:
            served.server.stop()
        raise


def _client_url(url: LinkUrl, served: Served | None) -> LinkUrl:
    return url if served is None else served.client_url


def _signing_key(given: bytes | None, served: Served | None) -> bytes | None:
    """The client's key: the one given, else the one the started vehicle signs with."""
    return given if given is not None or served is None else served.signing_key


def _on_close(served: Served | None) -> Callable[[], None] | None:
    return None if served is None else served.server.stop


def open_vehicle(
    url: str | LinkUrl,
    backend: str = "pymavlink",
    *,
    simulator: SimulatorLike | None = None,
    signing_key: bytes | None = None,
    telemetry_hz: float = 100.0,
) -> Vehicle:
    """A :class:`Vehicle` for ``url`` (not yet connected: call ``connect()``).

    Parameters
    ----------
    url:
        Link URL (see :mod:`flight.link.urls`). ``sim:[?stand=..&lockstep=1&speed=..&seed=..]``
        starts a simulated vehicle on a free loopback port; the returned vehicle's ``server``
        attribute is that :class:`~flight.px4sim.vehicle.SimVehicleServer` (stopped on close).
    backend:
        ``"pymavlink"`` or ``"mavsdk"`` (MAVSDK 4.x; no MAVLink signing).
    simulator:
        For ``sim:`` only: a flight model to serve instead of a new ``flight.sim.Simulator``.
    signing_key:
        32-byte MAVLink 2 signing key (pymavlink backend only). For ``sim:`` URLs with
        ``signing_key=HEX`` the client uses the server's key unless one is given here.
    telemetry_hz:
        ODOMETRY rate asked of the vehicle.
    """
    if backend not in BACKENDS:
        raise ConfigError(f"backend {backend!r}: expected one of {', '.join(BACKENDS)}")
    parsed = parse_url(url) if isinstance(url, str) else url
    served = _serve(parsed, simulator)
    with _stopped_on_error(served):
        vehicle = BACKENDS[backend](
            _client_url(parsed, served),
            signing_key=_signing_key(signing_key, served),
            telemetry_hz=telemetry_hz,
            on_close=_on_close(served),
        )
    if served is not None:
        vehicle.server = served.server  # type: ignore[union-attr]
    return vehicle


def open_link(
    url: str | LinkUrl,
    *,
    source_system: int = 255,
    source_component: int = 190,
    signing_key: bytes | None = None,
    allow_unsigned: Callable[[int], bool] | None = None,
) -> Link:
    """A raw :class:`Link` for ``url``; for ``sim:`` the simulated vehicle it started is
    ``link.server``, stopped when the link closes."""
    parsed = parse_url(url) if isinstance(url, str) else url
    served = _serve(parsed, None)
    with _stopped_on_error(served):
        link = open_transport_link(
            _client_url(parsed, served),
            source_system=source_system,
            source_component=source_component,
            signing_key=_signing_key(signing_key, served),
            allow_unsigned=allow_unsigned,
            on_close=_on_close(served),
        )
    if served is not None:
        link.server = served.server
    return link
