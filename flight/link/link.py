"""``Link``: MAVLink 2 messages over a transport, with optional signing.

One encoder (one sequence counter, one signing timestamp) for everything we send, one parser per
peer for what we receive, so a client sending garbage cannot desynchronize another client's stream.
Parsing is robust: corrupt bytes, bad CRCs and refused signatures are counted and dropped, never
raised. Thread-safe: any thread may :meth:`Link.send`; one thread at a time should :meth:`Link.recv`.
"""

from __future__ import annotations

import struct
import threading
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any, TypeAlias

from pymavlink.dialects.v20 import common as mavlink2

from flight.errors import ConfigError
from flight.link import dialect
from flight.link.transport import Transport, open_transport
from flight.link.urls import LinkUrl, parse_url

SIGNING_EPOCH_S = 1420070400
"""MAVLink 2 signing timestamps count 10 us units since 2015-01-01."""

MavMessage: TypeAlias = mavlink2.MAVLink_message
EXTRA_MESSAGES = (dialect.MAVLink_esc_status_message,)
"""Messages registered with pymavlink by :mod:`flight.link.dialect` (importing it is the point)."""


def parse_signing_key(text: str) -> bytes:
    """A 32-byte signing key from 64 hex characters (raises :class:`ConfigError`)."""
    cleaned = text.strip().lower().removeprefix("0x")
    try:
        key = bytes.fromhex(cleaned)
    except ValueError as err:
        raise ConfigError(f"signing key: expected 64 hex characters, got {text!r}") from err
    if len(key) != 32:
        raise ConfigError(f"signing key: expected 32 bytes (64 hex characters), got {len(key)}")
    return key


class _Writer:
    """File-like sink that pymavlink's encoder writes packed messages into."""

    def __init__(self, transport: Transport) -> None:
        self.transport = transport

    def write(self, data: bytes) -> None:
        self.transport.send(bytes(data))


@dataclass(frozen=True, slots=True)
class LinkStats:
    """Counters since the link was opened."""

    sent: int
    received: int
    bad: int
    refused_signature: int
    transport_errors: int


def _signing_timestamp_now() -> int:
    return int((max(time.time(), SIGNING_EPOCH_S) - SIGNING_EPOCH_S) * 100_000)


class Link:
    """Send and receive MAVLink 2 messages.

    Parameters
    ----------
    transport:
        An open byte transport.
    source_system, source_component:
        Our MAVLink identity (a ground station is 255/190; the autopilot is 1/1).
    signing_key:
        32-byte secret; when given, everything we send is signed and received messages must be
        signed with the same key (except the ids ``allow_unsigned`` returns True for).
    allow_unsigned:
        Called with a message id for unsigned or wrongly signed messages while signing is on.
    """

    def __init__(
        self,
        transport: Transport,
        *,
        source_system: int = 255,
        source_component: int = 190,
        signing_key: bytes | None = None,
        allow_unsigned: Callable[[int], bool] | None = None,
        link_id: int = 0,
        on_close: Callable[[], None] | None = None,
    ) -> None:
        self.transport = transport
        self.server: Any = None  # the simulated vehicle behind a sim: link (flight.connect)
        self._on_close = on_close
        self.description = transport.description
        self._signing_key = signing_key
        self._allow_unsigned = allow_unsigned
        self._link_id = link_id
        self._src = (source_system, source_component)
        self.mav = mavlink2.MAVLink(_Writer(transport), source_system, source_component)
        self.mav.robust_parsing = True
        self._setup_signing(self.mav)
        self._parsers: dict[Hashable, Any] = {}
        self._send_lock = threading.Lock()
        self._sent = 0
        self._received = 0
        self._bad = 0
        self._closed = False

    def _setup_signing(self, mav: Any) -> None:
        if self._signing_key is None:
            return
        mav.signing.secret_key = self._signing_key
        mav.signing.sign_outgoing = True
        mav.signing.link_id = self._link_id
        mav.signing.timestamp = _signing_timestamp_now()
        if self._allow_unsigned is not None:
            allow = self._allow_unsigned
            mav.signing.allow_unsigned_callback = lambda _mav, msg_id: allow(msg_id)

    def _parser(self, peer: Hashable) -> Any:
        parser = self._parsers.get(peer)
        if parser is None:
            if len(self._parsers) > 64:  # bounded: forget old peers rather than grow forever
                self._parsers.clear()
            parser = mavlink2.MAVLink(None, *self._src)
            parser.robust_parsing = True
            self._setup_signing(parser)
            self._parsers[peer] = parser
        return parser

    def send(self, msg: MavMessage) -> None:
        """Encode and send one message (signed when a key is set)."""
        if self._closed:
            return
        with self._send_lock:
            self.mav.send(msg)
            self._sent += 1

    def recv(self, timeout_s: float = 0.05) -> list[MavMessage]:
        """Messages that arrived within ``timeout_s`` (possibly none)."""
        if self._closed:
            time.sleep(timeout_s)
            return []
        out: list[MavMessage] = []
        for peer, data in self.transport.recv(timeout_s):
            out.extend(self._parse(peer, data))
        self._received += len(out)
        return out

    def _parse(self, peer: Hashable, data: bytes) -> list[MavMessage]:
        parser = self._parser(peer)
        try:
            msgs = parser.parse_buffer(data) or []
        except (mavlink2.MAVError, struct.error, ValueError, IndexError, TypeError) as err:
            # robust_parsing covers CRC and framing; anything else resets this peer's parser
            del err
            self._parsers.pop(peer, None)
            self._bad += 1
            return []
        good = []
        for msg in msgs:
            if msg.get_type() in ("BAD_DATA", "UNKNOWN"):
                self._bad += 1
            else:
                good.append(msg)
        return good

    def stats(self) -> LinkStats:
        refused = sum(
            p.signing.reject_count + p.signing.badsig_count for p in self._parsers.values()
        )
        return LinkStats(self._sent, self._received, self._bad, refused, self.transport.errors)

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self.transport.close()
            if self._on_close is not None:
                self._on_close()

    def __enter__(self) -> Link:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_link(
    url: str | LinkUrl,
    *,
    source_system: int = 255,
    source_component: int = 190,
    signing_key: bytes | None = None,
    allow_unsigned: Callable[[int], bool] | None = None,
    on_close: Callable[[], None] | None = None,
) -> Link:
    """Open a :class:`Link` over the byte transport of a URL (see :mod:`flight.link.urls`);
    ``on_close`` runs once when the link closes.

    ``sim:`` is no transport: :func:`flight.connect.open_link` starts the simulated vehicle and
    links to it.
    """
    parsed = parse_url(url) if isinstance(url, str) else url
    if parsed.scheme == "sim":
        raise ConfigError(
            f"link URL {parsed}: sim: starts a simulated vehicle; open it with "
            "flight.connect.open_link or flight.connect.open_vehicle"
        )
    transport = open_transport(parsed)
    return Link(
        transport,
        source_system=source_system,
        source_component=source_component,
        signing_key=signing_key,
        allow_unsigned=allow_unsigned,
        on_close=on_close,
    )
