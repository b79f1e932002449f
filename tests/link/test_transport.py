"""Byte transports: serial over a pseudo-terminal, UDP peers, TCP clients coming and going."""

from __future__ import annotations

import os
import time

import pytest

from flight.errors import LinkError
from flight.link.link import Link, open_link
from flight.link.transport import TcpServer, UdpIn, open_transport
from flight.link.urls import parse_url


def test_serial_link_over_a_pty() -> None:
    master, slave = os.openpty()
    try:
        link = open_link(f"{os.ttyname(slave)}:115200")
        other = Link(_PtyEnd(master), source_system=1, source_component=1)
        other.send(other.mav.heartbeat_encode(20, 12, 0, 0, 3))
        got = []
        deadline = time.monotonic() + 2
        while not got and time.monotonic() < deadline:
            got = link.recv(0.05)
        assert got and got[0].get_type() == "HEARTBEAT"
        link.send(link.mav.ping_encode(1, 2, 0, 0))
        back = []
        deadline = time.monotonic() + 2
        while not back and time.monotonic() < deadline:
            back = other.recv(0.05)
        assert back and back[0].get_type() == "PING"
        link.close()
    finally:
        os.close(master)
        os.close(slave)


class _PtyEnd:
    """The master side of a pty as a transport (what a Pixhawk's USB port would be)."""

    description = "pty master"
    errors = 0

    def __init__(self, fd: int) -> None:
        self.fd = fd
        os.set_blocking(fd, False)

    def send(self, data: bytes) -> None:
        os.write(self.fd, data)

    def recv(self, timeout_s: float):
        time.sleep(timeout_s)
        try:
            return [("pty", os.read(self.fd, 4096))]
        except BlockingIOError:
            return []

    def close(self) -> None:
        pass


def test_missing_serial_device_is_a_link_error() -> None:
    with pytest.raises(LinkError, match="cannot open"):
        open_transport(parse_url("/dev/qrbp-no-such-tty:57600"))


def test_port_in_use_is_a_link_error() -> None:
    first = UdpIn("127.0.0.1", 0)
    try:
        with pytest.raises(LinkError, match="cannot listen"):
            UdpIn("127.0.0.1", first.port)
    finally:
        first.close()


def test_udpin_answers_every_recent_peer() -> None:
    server = UdpIn("127.0.0.1", 0)
    a = open_transport(parse_url(f"udpout:127.0.0.1:{server.port}"))
    b = open_transport(parse_url(f"udpout:127.0.0.1:{server.port}"))
    a.send(b"a")
    b.send(b"b")
    assert len(server.recv(0.5) + server.recv(0.1)) == 2
    server.send(b"hello")
    assert a.recv(0.5)[0][1] == b"hello" and b.recv(0.5)[0][1] == b"hello"
    for t in (a, b, server):
        t.close()


def test_tcp_server_drops_a_client_that_left() -> None:
    server = TcpServer("127.0.0.1", 0)
    client = open_transport(parse_url(f"tcp:127.0.0.1:{server.port}"))
    server.recv(0.2)  # accept
    client.send(b"x")
    assert server.recv(0.5)
    client.close()
    server.recv(0.2)
    server.send(b"after")  # must not raise
    server.close()


def test_udp_sockets_ask_for_a_large_receive_buffer() -> None:
    """A burst queues in the kernel instead of dropping the next command (capped by rmem_max)."""
    import socket
    from pathlib import Path

    from flight.link.transport import UDP_RECEIVE_BUFFER_BYTES, UdpIn, UdpOut

    cap = int(Path("/proc/sys/net/core/rmem_max").read_text())
    expected = 2 * min(UDP_RECEIVE_BUFFER_BYTES, cap)  # Linux doubles the value for bookkeeping
    for link in (UdpIn("127.0.0.1", 0), UdpOut("127.0.0.1", 9)):
        try:
            got = link._sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
            assert got >= expected
        finally:
            link.close()
