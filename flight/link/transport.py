"""Byte transports behind a :class:`flight.link.link.Link`: UDP in/out, TCP client/server, serial.

A transport moves datagrams or stream chunks; it knows nothing about MAVLink. Receiving returns
``(peer, bytes)`` pairs so the link can keep one parser per peer (a corrupt stream from one client
must not break another's). After opening, transports never raise: failures are counted in
``errors`` and a dead TCP peer is dropped, so the vehicle layer notices a lost link by the heartbeat
age, the way an autopilot does. Opening errors are raised as :class:`LinkError` from the OS error.
"""

from __future__ import annotations

import contextlib
import select
import socket
import threading
import time
from collections.abc import Hashable
from typing import Any, Protocol

from flight.errors import LinkError
from flight.link.urls import LinkUrl

PEER_TIMEOUT_S = 10.0
"""A UDP peer not heard for this long stops receiving our messages."""
MAX_READS_PER_CALL = 512

Chunk = tuple[Hashable, bytes]


class Transport(Protocol):
    description: str
    errors: int

    def send(self, data: bytes) -> None: ...

    def recv(self, timeout_s: float) -> list[Chunk]: ...

    def close(self) -> None: ...


def _is_loopback(host: str) -> bool:
    return host in ("localhost",) or host.startswith("127.")


def _drain_udp(sock: socket.socket, timeout_s: float) -> list[tuple[Any, bytes]]:
    """Wait up to ``timeout_s`` for datagrams, then read every one already queued."""
    try:
        ready, _, _ = select.select([sock], [], [], max(0.0, timeout_s))
    except (OSError, ValueError):  # closed by another thread
        return []
    out: list[tuple[Any, bytes]] = []
    if not ready:
        return out
    for _ in range(MAX_READS_PER_CALL):
        try:
            data, addr = sock.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            break
        except OSError:  # ICMP port unreachable surfaces here on Linux; not fatal
            break
        out.append((addr, data))
    return out


UDP_RECEIVE_BUFFER_BYTES = 1 << 20
"""Asked of the kernel for each UDP socket (it caps at net.core.rmem_max, 208 KiB by default):
a telemetry burst while the receiving thread waits for the GIL (2,000 msg/s from a vehicle, or a
flood of garbage from another client) then queues instead of dropping the next command."""


def _udp_socket() -> socket.socket:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    with contextlib.suppress(OSError):  # best effort: a smaller buffer still works
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, UDP_RECEIVE_BUFFER_BYTES)
    return sock


class UdpIn:
    """Listen on HOST:PORT; send to every peer heard in the last :data:`PEER_TIMEOUT_S`."""

    def __init__(self, host: str, port: int) -> None:
        self.errors = 0
        self._sock = _udp_socket()
        try:
            self._sock.bind((host, port))
        except OSError as err:
            self._sock.close()
            raise LinkError(f"udpin:{host}:{port}: cannot listen ({err})") from err
        self._sock.setblocking(False)
        self.port = int(self._sock.getsockname()[1])
        self.description = f"udpin:{host}:{self.port}"
        self._peers: dict[Any, float] = {}
        self._lock = threading.Lock()

    def peers(self) -> list[Any]:
        now = time.monotonic()
        with self._lock:
            return [a for a, seen in self._peers.items() if now - seen < PEER_TIMEOUT_S]

    def send(self, data: bytes) -> None:
        for addr in self.peers():
            try:
                self._sock.sendto(data, addr)
            except OSError:
                self.errors += 1

    def recv(self, timeout_s: float) -> list[Chunk]:
        chunks = _drain_udp(self._sock, timeout_s)
        if chunks:
            now = time.monotonic()
            with self._lock:
                for addr, _ in chunks:
                    self._peers[addr] = now
        return [(addr, data) for addr, data in chunks]

    def close(self) -> None:
        self._sock.close()


class UdpOut:
    """Send to HOST:PORT from an ephemeral port; accept replies from anyone."""

    def __init__(self, host: str, port: int) -> None:
        self.errors = 0
        self._target = (host, port)
        self._sock = _udp_socket()
        try:
            self._sock.bind(("127.0.0.1" if _is_loopback(host) else "0.0.0.0", 0))
        except OSError as err:
            self._sock.close()
            raise LinkError(f"udpout:{host}:{port}: cannot open a socket ({err})") from err
        self._sock.setblocking(False)
        self.description = f"udpout:{host}:{port}"

    def send(self, data: bytes) -> None:
        try:
            self._sock.sendto(data, self._target)
        except OSError:
            self.errors += 1

    def recv(self, timeout_s: float) -> list[Chunk]:
        return [(addr, data) for addr, data in _drain_udp(self._sock, timeout_s)]

    def close(self) -> None:
        self._sock.close()


def _read_streams(socks: list[socket.socket], timeout_s: float) -> tuple[list[Chunk], list[Any]]:
    """Read what is available on stream sockets; returns chunks and the sockets that closed."""
    try:
        ready, _, _ = select.select(socks, [], [], max(0.0, timeout_s))
    except (OSError, ValueError):
        return [], []
    chunks: list[Chunk] = []
    dead: list[Any] = []
    for sock in ready:
        try:
            data = sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            continue
        except OSError:
            data = b""
        if data:
            chunks.append((sock.fileno(), data))
        else:
            dead.append(sock)
    return chunks, dead


class TcpClient:
    """Connect to a TCP server (``tcp:HOST:PORT``)."""

    def __init__(self, host: str, port: int, timeout_s: float = 5.0) -> None:
        self.errors = 0
        self.description = f"tcp:{host}:{port}"
        try:
            self._sock = socket.create_connection((host, port), timeout=timeout_s)
        except OSError as err:
            raise LinkError(f"tcp:{host}:{port}: cannot connect ({err})") from err
        self._sock.setblocking(False)
        self._sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.closed = False

    def send(self, data: bytes) -> None:
        if self.closed:
            return
        try:
            self._sock.setblocking(True)
            self._sock.sendall(data)
            self._sock.setblocking(False)
        except OSError:
            self.errors += 1
            self.closed = True

    def recv(self, timeout_s: float) -> list[Chunk]:
        if self.closed:
            time.sleep(timeout_s)
            return []
        chunks, dead = _read_streams([self._sock], timeout_s)
        if dead:
            self.closed = True
        return chunks

    def close(self) -> None:
        self.closed = True
        self._sock.close()


class TcpServer:
    """Listen for TCP clients (``tcpin:HOST:PORT``); send to all of them."""

    def __init__(self, host: str, port: int) -> None:
        self.errors = 0
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listener.bind((host, port))
            self._listener.listen(8)
        except OSError as err:
            self._listener.close()
            raise LinkError(f"tcpin:{host}:{port}: cannot listen ({err})") from err
        self._listener.setblocking(False)
        self.port = int(self._listener.getsockname()[1])
        self.description = f"tcpin:{host}:{self.port}"
        self._clients: list[socket.socket] = []
        self._lock = threading.Lock()

    def send(self, data: bytes) -> None:
        with self._lock:
            clients = list(self._clients)
        for sock in clients:
            try:
                sock.sendall(data)
            except OSError:
                self.errors += 1
                self._drop(sock)

    def _drop(self, sock: socket.socket) -> None:
        with self._lock:
            if sock in self._clients:
                self._clients.remove(sock)
        sock.close()

    def recv(self, timeout_s: float) -> list[Chunk]:
        with self._lock:
            socks = [self._listener, *self._clients]
        try:
            ready, _, _ = select.select(socks, [], [], max(0.0, timeout_s))
        except (OSError, ValueError):
            return []
        if self._listener in ready:
            with contextlib.suppress(OSError):
                client, _ = self._listener.accept()
                client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                client.settimeout(1.0)
                with self._lock:
                    self._clients.append(client)
        readable = [s for s in ready if s is not self._listener]
        chunks, dead = _read_streams(readable, 0.0) if readable else ([], [])
        for sock in dead:
            self._drop(sock)
        return chunks

    def close(self) -> None:
        with self._lock:
            clients, self._clients = self._clients, []
        for sock in clients:
            sock.close()
        self._listener.close()


class SerialPort:
    """A serial device (telemetry radio, USB to the Pixhawk)."""

    def __init__(self, device: str, baud: int) -> None:
        import serial  # pyserial; imported here so UDP-only users never need it

        self.errors = 0
        self.description = f"{device}:{baud}"
        self._failures: tuple[type[Exception], ...] = (serial.SerialException, OSError)
        try:
            self._port = serial.Serial(device, baud, timeout=0)
        except (serial.SerialException, OSError, ValueError) as err:
            raise LinkError(f"serial {device} at {baud} baud: cannot open ({err})") from err

    def send(self, data: bytes) -> None:
        try:
            self._port.write(data)
        except self._failures:  # unplugged: counted; the heartbeat age tells the vehicle layer
            self.errors += 1

    def recv(self, timeout_s: float) -> list[Chunk]:
        try:
            self._port.timeout = max(0.0, timeout_s)
            first = self._port.read(1)
            if not first:
                return []
            rest = self._port.read(self._port.in_waiting) if self._port.in_waiting else b""
        except self._failures:
            self.errors += 1
            time.sleep(timeout_s)
            return []
        return [("serial", first + rest)]

    def close(self) -> None:
        self._port.close()


def open_transport(url: LinkUrl) -> Transport:
    """Open the transport of a parsed URL (not ``sim:``, which :mod:`flight.connect` serves)."""
    if url.scheme == "udpin":
        return UdpIn(url.host, url.port)
    if url.scheme == "udpout":
        return UdpOut(url.host, url.port)
    if url.scheme == "tcp":
        return TcpClient(url.host, url.port)
    if url.scheme == "tcpin":
        return TcpServer(url.host, url.port)
    if url.scheme == "serial":
        return SerialPort(url.device, url.baud)
    raise LinkError(f"link URL {url}: scheme {url.scheme!r} has no byte transport")
