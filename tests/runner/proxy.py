"""A real UDP proxy on 127.0.0.1 that can drop, mutate, delay and inject datagrams.

Put it between a MAVLink client and a vehicle listening with ``udpin:``::

    vehicle (udpin:127.0.0.1:S)  <--upstream socket-- proxy --client socket-->  client (udpout:127.0.0.1:P)

``proxy.port`` is P. Each direction has its own knobs (:class:`Direction`): ``drop`` (all),
``drop_fraction`` (random), ``delay_s``, and ``mutate`` (datagram -> datagram or None). Helpers
build mutators that rewrite fields of chosen MAVLink messages with a valid CRC (for NaN and jump
injection) and fuzzers that corrupt bytes. Reusable by any test that needs a faulty link.
"""

from __future__ import annotations

import contextlib
import heapq
import itertools
import math
import random
import selectors
import socket
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from struct import error as struct_error

from pymavlink.dialects.v20 import common as mavlink2

Mutator = Callable[[bytes], bytes | None]


@dataclass
class Direction:
    """Fault settings of one direction (mutable at run time; read by the proxy thread)."""

    drop: bool = False
    drop_fraction: float = 0.0
    delay_s: float = 0.0
    mutate: Mutator | None = None
    forwarded: int = 0
    dropped: int = 0
    seen_types: dict[str, int] = field(default_factory=dict)
    last_forwarded: dict[str, mavlink2.MAVLink_message] = field(default_factory=dict)


class UdpProxy:
    """Forward datagrams between one client and an upstream ``(host, port)``."""

    def __init__(self, upstream: tuple[str, int], seed: int = 0):
        self.upstream = upstream
        self.to_vehicle = Direction()
        self.to_client = Direction()
        self._rng = random.Random(seed)
        self._client_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._client_sock.bind(("127.0.0.1", 0))
        self._up_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._up_sock.bind(("127.0.0.1", 0))
        self.port = int(self._client_sock.getsockname()[1])
        self._client_addr: tuple[str, int] | None = None
        self._pending: list[tuple[float, int, socket.socket, bytes, tuple[str, int]]] = []
        self._counter = itertools.count()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="udp-proxy", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        """What the client connects to."""
        return f"udpout:127.0.0.1:{self.port}"

    def inject_to_client(self, datagram: bytes) -> None:
        """Send ``datagram`` to the client as if the vehicle had sent it."""
        with self._lock:
            addr = self._client_addr
        if addr is not None:
            self._client_sock.sendto(datagram, addr)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self._client_sock.close()
        self._up_sock.close()

    def __enter__(self) -> UdpProxy:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ internals
    def _run(self) -> None:
        sel = selectors.DefaultSelector()
        sel.register(self._client_sock, selectors.EVENT_READ, "client")
        sel.register(self._up_sock, selectors.EVENT_READ, "up")
        while not self._stop.is_set():
            self._flush_pending()
            for key, _ in sel.select(timeout=0.002):
                sock: socket.socket = key.fileobj  # type: ignore[assignment]
                try:
                    data, addr = sock.recvfrom(65535)
                except OSError:
                    continue
                if key.data == "client":
                    with self._lock:
                        self._client_addr = addr
                    self._forward(self.to_vehicle, data, self._up_sock, self.upstream)
                else:
                    with self._lock:
                        client = self._client_addr
                    if client is not None:
                        self._forward(self.to_client, data, self._client_sock, client)
        sel.close()

    def _forward(
        self, d: Direction, data: bytes, out: socket.socket, addr: tuple[str, int]
    ) -> None:
        _count_types(d, data)
        if d.drop or (d.drop_fraction and self._rng.random() < d.drop_fraction):
            d.dropped += 1
            return
        if d.mutate is not None:
            mutated = d.mutate(data)
            if mutated is None:
                d.dropped += 1
                return
            data = mutated
        d.forwarded += 1
        for msg in decode_all(data):
            d.last_forwarded[msg.get_type()] = msg
        if d.delay_s > 0:
            due = time.monotonic() + d.delay_s
            heapq.heappush(self._pending, (due, next(self._counter), out, data, addr))
            return
        _send(out, data, addr)

    def _flush_pending(self) -> None:
        now = time.monotonic()
        while self._pending and self._pending[0][0] <= now:
            _, _, out, data, addr = heapq.heappop(self._pending)
            _send(out, data, addr)


def _send(out: socket.socket, data: bytes, addr: tuple[str, int]) -> None:
    # the peer went away: a lossy link drops it, which is what a proxy models
    with contextlib.suppress(OSError):
        out.sendto(data, addr)


def _count_types(d: Direction, data: bytes) -> None:
    for msg in decode_all(data):
        name = msg.get_type()
        d.seen_types[name] = d.seen_types.get(name, 0) + 1


# ---------------------------------------------------------------------- MAVLink helpers
def decode_all(data: bytes) -> list[mavlink2.MAVLink_message]:
    """All valid MAVLink messages in a datagram (bad bytes skipped)."""
    parser = mavlink2.MAVLink(None)
    parser.robust_parsing = True
    try:
        msgs = parser.parse_buffer(data) or []
    except mavlink2.MAVError:
        return []
    return [m for m in msgs if m.get_type() != "BAD_DATA"]


def encode(msg: mavlink2.MAVLink_message, src_system: int, src_component: int, seq: int) -> bytes:
    """Re-pack ``msg`` as MAVLink 2 from the given source with a valid CRC (unsigned)."""
    mav = mavlink2.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
    mav.seq = seq
    return bytes(msg.pack(mav))


def rewrite_fields(
    types: Iterable[str], edit: Callable[[mavlink2.MAVLink_message], None]
) -> Mutator:
    """A mutator applying ``edit(msg)`` to every message of ``types`` in a datagram (valid CRC)."""
    wanted = set(types)

    def mutate(data: bytes) -> bytes | None:
        msgs = decode_all(data)
        if not any(m.get_type() in wanted for m in msgs):
            return data
        out = bytearray()
        for m in msgs:
            if m.get_type() in wanted:
                edit(m)
            out += encode(m, m.get_srcSystem(), m.get_srcComponent(), m.get_seq())
        return bytes(out)

    return mutate


def fuzz_bytes(rng: random.Random, data: bytes) -> bytes:
    """Corrupt a datagram: flip bits, truncate, duplicate or splice random bytes."""
    b = bytearray(data)
    choice = rng.randrange(4)
    if choice == 0 and b:
        for _ in range(rng.randint(1, 4)):
            b[rng.randrange(len(b))] ^= 1 << rng.randrange(8)
    elif choice == 1 and len(b) > 1:
        b = b[: rng.randrange(1, len(b))]
    elif choice == 2:
        b = b + b[: rng.randrange(len(b) + 1)]
    else:
        pos = rng.randrange(len(b) + 1)
        b[pos:pos] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 40)))
    return bytes(b)


def random_datagram(rng: random.Random) -> bytes:
    """Random bytes, sometimes starting with a MAVLink 2 magic byte to look like a frame."""
    n = rng.randint(1, 300)
    data = bytearray(rng.randrange(256) for _ in range(n))
    if rng.random() < 0.5:
        data[0] = 0xFD
    return bytes(data)


_INT_RANGES = {
    "uint8_t": (0, 2**8 - 1),
    "int8_t": (-(2**7), 2**7 - 1),
    "uint16_t": (0, 2**16 - 1),
    "int16_t": (-(2**15), 2**15 - 1),
    "uint32_t": (0, 2**32 - 1),
    "int32_t": (-(2**31), 2**31 - 1),
    "uint64_t": (0, 2**64 - 1),
    "int64_t": (-(2**63), 2**63 - 1),
}


def _random_value(rng: random.Random, ftype: str) -> float | int:
    if ftype in ("float", "double"):
        return rng.choice(
            [rng.uniform(-1e6, 1e6), rng.uniform(-2.0, 2.0), math.nan, math.inf, -math.inf, 0.0]
        )
    lo, hi = _INT_RANGES[ftype]
    return rng.randint(lo, hi)


def randomize_fields(rng: random.Random, msg: mavlink2.MAVLink_message) -> None:
    """Give every numeric field of ``msg`` a random value of its type (NaN/inf included)."""
    for name, ftype in zip(msg.fieldnames, msg.fieldtypes):
        if ftype == "char":
            continue
        value = getattr(msg, name)
        if isinstance(value, list | tuple):
            setattr(msg, name, [_random_value(rng, ftype) for _ in value])
        else:
            setattr(msg, name, _random_value(rng, ftype))


def valid_garbage(rng: random.Random) -> Mutator:
    """A mutator re-encoding each message with random field values and a *valid* CRC."""

    def mutate(data: bytes) -> bytes | None:
        out = bytearray()
        for m in decode_all(data):
            randomize_fields(rng, m)
            try:
                out += encode(m, m.get_srcSystem(), m.get_srcComponent(), m.get_seq())
            except (struct_error, OverflowError, ValueError):
                continue
        return bytes(out) or None

    return mutate
