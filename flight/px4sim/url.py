"""``sim:`` URLs: an in-process simulated vehicle served on a free loopback port.

``sim:?stand=thrust&lockstep=1&speed=2&seed=3&dt=0.0025&step=0.0025&signing_key=HEX`` starts a
:class:`~flight.px4sim.vehicle.SimVehicleServer` around ``flight.sim.Simulator`` listening on
``udpin:127.0.0.1:<free port>``; the client then talks to it over real loopback MAVLink.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flight.errors import ConfigError
from flight.link.link import parse_signing_key
from flight.link.urls import LinkUrl
from flight.px4sim.vehicle import SimulatorLike, SimVehicleServer
from flight.sim import STANDS, make_simulator

_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off", "")


@dataclass(frozen=True, slots=True)
class SimOptions:
    stand: str = "free"
    lockstep: bool = False
    speed: float = 1.0
    seed: int = 0
    lockstep_dt_s: float = 0.01
    signing_key: bytes | None = None
    step_s: float = 0.004


def _bool(url: LinkUrl, key: str, text: str) -> bool:
    if text.lower() in _TRUE:
        return True
    if text.lower() in _FALSE:
        return False
    raise ConfigError(f"link URL {url}: {key}={text!r}, expected 0 or 1")


def _number(url: LinkUrl, key: str, text: str, positive: bool = True) -> float:
    try:
        value = float(text)
    except ValueError as err:
        raise ConfigError(f"link URL {url}: {key}={text!r}, expected a number") from err
    if not math.isfinite(value) or (positive and value <= 0):
        raise ConfigError(f"link URL {url}: {key}={text!r}, expected a positive number")
    return value


def sim_options(url: LinkUrl) -> SimOptions:
    """Options of a parsed ``sim:`` URL (raises :class:`ConfigError` naming the bad key)."""
    opts = dict(url.options)
    known = {"stand", "lockstep", "speed", "seed", "dt", "step", "signing_key"}
    unknown = sorted(set(opts) - known)
    if unknown:
        raise ConfigError(
            f"link URL {url}: unknown option {unknown[0]!r}; expected {', '.join(sorted(known))}"
        )
    stand = opts.get("stand", "free")
    if stand not in STANDS:
        raise ConfigError(f"link URL {url}: stand={stand!r}, expected one of {', '.join(STANDS)}")
    seed_text = opts.get("seed", "0")
    if not seed_text.lstrip("-").isdigit():
        raise ConfigError(f"link URL {url}: seed={seed_text!r}, expected an integer")
    key = opts.get("signing_key")
    return SimOptions(
        stand=stand,
        lockstep=_bool(url, "lockstep", opts.get("lockstep", "0")),
        speed=_number(url, "speed", opts.get("speed", "1")),
        seed=int(seed_text),
        lockstep_dt_s=_number(url, "dt", opts.get("dt", "0.01")),
        signing_key=parse_signing_key(key) if key else None,
        step_s=_number(url, "step", opts.get("step", "0.004")),
    )


def start_sim_server(
    opts: SimOptions,
    simulator: SimulatorLike | None = None,
    urls: tuple[str, ...] = ("udpin:127.0.0.1:0",),
    param_file: str | None = None,
) -> SimVehicleServer:
    """Start a :class:`SimVehicleServer` for ``opts`` (on a free loopback port by default) around
    ``simulator``, or around :func:`flight.sim.make_simulator` on the URL's stand."""
    sim = simulator if simulator is not None else make_simulator(opts.stand, opts.seed)
    server = SimVehicleServer(
        sim,
        urls,
        lockstep=opts.lockstep,
        speed=opts.speed,
        seed=opts.seed,
        signing_key=opts.signing_key,
        param_file=param_file,
        lockstep_dt_s=opts.lockstep_dt_s,
        step_s=opts.step_s,
    )
    return server.start()
