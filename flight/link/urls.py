"""Link URLs in pymavlink's vocabulary, plus ``sim:`` (pure parsing, no sockets).

Accepted forms::

    udpin:HOST:PORT        listen for datagrams; reply to every peer heard recently
    udpout:HOST:PORT       send to HOST:PORT first (from an ephemeral local port)
    tcp:HOST:PORT          connect to a TCP server
    tcpin:HOST:PORT        listen for TCP clients (any number)
    /dev/ttyACM0[:BAUD]    a serial device (also ``/dev/ttyACM0,BAUD``, ``serial:/dev/ttyACM0:BAUD``,
                           ``...?baud=BAUD``); default 57600 baud
    sim:[?stand=thrust&lockstep=1&speed=2&seed=0]
                           an in-process simulated vehicle on loopback
    dds:DOMAIN[?ns=/px4_1&setpoints=motors&px4=1.16&iface=eth0&mavlink=URL]
                           PX4 v1.15+ over its uXRCE-DDS bridge (options: flight.link.dds.url)

MAVSDK's ``udpin://`` style (with ``//``) is accepted too.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from urllib.parse import parse_qsl

from flight.errors import ConfigError

SCHEMES = ("udpin", "udpout", "tcp", "tcpin", "serial", "sim", "dds")
DEFAULT_BAUD = 57600


@dataclass(frozen=True, slots=True)
class LinkUrl:
    """A parsed link URL; ``options`` holds ``?key=value`` pairs (``sim:`` settings)."""

    scheme: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = DEFAULT_BAUD
    options: dict[str, str] = field(default_factory=dict)

    def __str__(self) -> str:
        if self.scheme == "serial":
            return f"{self.device}:{self.baud}"
        if self.scheme == "sim":
            query = "&".join(f"{k}={v}" for k, v in self.options.items())
            return "sim:" + (f"?{query}" if query else "")
        if self.scheme == "dds":
            query = "&".join(f"{k}={v}" for k, v in self.options.items())
            return f"dds:{self.port}" + (f"?{query}" if query else "")
        return f"{self.scheme}:{self.host}:{self.port}"

    def mavsdk_url(self) -> str:
        """The same endpoint in MAVSDK's syntax (``udpin://HOST:PORT``, ``serial:///dev/x:B``)."""
        if self.scheme == "serial":
            return f"serial://{self.device}:{self.baud}"
        if self.scheme == "tcpin":
            return f"tcpin://{self.host}:{self.port}"
        if self.scheme == "tcp":
            return f"tcpout://{self.host}:{self.port}"
        if self.scheme in ("udpin", "udpout"):
            return f"{self.scheme}://{self.host}:{self.port}"
        raise ConfigError(f"link URL {self}: has no MAVSDK equivalent")


def _split_query(text: str) -> tuple[str, dict[str, str]]:
    if "?" not in text:
        return text, {}
    base, query = text.split("?", 1)
    return base, dict(parse_qsl(query, keep_blank_values=True))


def _host_port(url: str, rest: str) -> tuple[str, int]:
    host, sep, port_text = rest.rpartition(":")
    if not sep or not port_text.isdigit():
        raise ConfigError(f"link URL {url!r}: expected HOST:PORT after the scheme, got {rest!r}")
    port = int(port_text)
    if port > 65535:
        raise ConfigError(f"link URL {url!r}: port {port} is out of range 0..65535")
    return host or "0.0.0.0", port


def _serial(url: str, rest: str, options: dict[str, str]) -> LinkUrl:
    device, baud_text = rest, options.pop("baud", "")
    for sep in (",", ":"):
        head, found, tail = rest.rpartition(sep)
        if found and tail.isdigit():
            device, baud_text = head, tail
            break
    if baud_text and not baud_text.isdigit():
        raise ConfigError(f"link URL {url!r}: baud must be an integer, got {baud_text!r}")
    if not device:
        raise ConfigError(f"link URL {url!r}: expected a serial device path")
    baud = int(baud_text) if baud_text else DEFAULT_BAUD
    return LinkUrl("serial", device=device, baud=baud, options=options)


def parse_url(url: str) -> LinkUrl:
    """Parse a link URL; raises :class:`ConfigError` naming the URL and what was expected."""
    text = url.strip()
    base, options = _split_query(text)
    if base.startswith("/") or base.startswith("COM"):
        return _serial(url, base, options)
    scheme, sep, rest = base.partition(":")
    if not sep or scheme not in SCHEMES:
        raise ConfigError(
            f"link URL {url!r}: unknown scheme; expected one of "
            f"{', '.join(s + ':' for s in SCHEMES)} or a serial device path"
        )
    rest = rest.removeprefix("//")
    if scheme == "sim":
        if rest:
            raise ConfigError(f"link URL {url!r}: sim: takes only ?key=value options")
        return LinkUrl("sim", options=options)
    if scheme == "serial":
        return _serial(url, rest, options)
    if scheme == "dds":
        if not rest.isdigit() or int(rest) > 232:
            raise ConfigError(f"link URL {url!r}: expected dds:DOMAIN with DOMAIN 0..232")
        return LinkUrl("dds", port=int(rest), options=options)
    host, port = _host_port(url, rest)
    return LinkUrl(scheme, host=host, port=port, options=options)
