"""A minimal socketcand-protocol server on loopback: how the simulated stand reaches another process.

SocketCAN/vcan does not exist on this kernel, and python-can's ``virtual`` bus is in-process only;
python-can's ``socketcand`` client interface talks to this server exactly as to a real socketcand
daemon in front of a CAN adapter (``socketcand:127.0.0.1:PORT/can0``). Implemented: the greeting
``< hi >``, ``< open CHANNEL >``, ``< rawmode >`` and frames ``< frame ID SECS.USECS HEXDATA >`` to
every client in raw mode; frames the clients send (``< send ... >``) are accepted and dropped.
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time

import can


class SocketcandServer:
    """Serve CAN frames to socketcand clients; :meth:`send` has the python-can bus signature."""

    def __init__(self, host: str = "127.0.0.1", port: int = 0, channel: str = "can0") -> None:
        self.channel = channel
        self._sock = socket.create_server((host, port))
        self._sock.settimeout(0.2)
        self.host, self.port = self._sock.getsockname()[:2]
        self._clients: list[socket.socket] = []
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._accept_loop, name="socketcand", daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"socketcand:{self.host}:{self.port}/{self.channel}"

    @property
    def n_clients(self) -> int:
        with self._lock:
            return len(self._clients)

    def _accept_loop(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except (TimeoutError, OSError):
                continue
            threading.Thread(target=self._handshake, args=(conn,), daemon=True).start()

    def _handshake(self, conn: socket.socket) -> None:
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        conn.settimeout(5.0)
        try:
            conn.sendall(b"< hi >")
            if not _read_command(conn).startswith("< open "):
                conn.close()
                return
            conn.sendall(b"< ok >")
            if _read_command(conn) != "< rawmode >":
                conn.close()
                return
            conn.sendall(b"< ok >")
        except OSError:
            conn.close()
            return
        conn.settimeout(0.5)
        # python-can's client compares its recv() of the "< ok >" with the exact text: frames
        # must not ride in the same TCP segment, so start them a moment later.
        time.sleep(0.1)
        with self._lock:
            self._clients.append(conn)
        threading.Thread(target=self._drain, args=(conn,), daemon=True).start()

    def _drain(self, conn: socket.socket) -> None:
        """Read and drop what a client sends; notice when it leaves."""
        while not self._stop.is_set():
            try:
                if not conn.recv(4096):
                    break
            except TimeoutError:
                continue
            except OSError:
                break
        self._drop(conn)

    def _drop(self, conn: socket.socket) -> None:
        with self._lock:
            if conn in self._clients:
                self._clients.remove(conn)
        with contextlib.suppress(OSError):
            conn.close()

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        t = time.time()
        ident = f"{msg.arbitration_id:08X}" if msg.is_extended_id else f"{msg.arbitration_id:03X}"
        line = (
            f"< frame {ident} {int(t)}.{int((t % 1) * 1e6):06d} {bytes(msg.data).hex().upper()} >"
        )
        data = line.encode("ascii")
        with self._lock:
            clients = list(self._clients)
        for conn in clients:
            try:
                conn.sendall(data)
            except OSError:
                self._drop(conn)

    def close(self) -> None:
        self._stop.set()
        with self._lock:
            clients, self._clients = list(self._clients), []
        for conn in clients:
            with contextlib.suppress(OSError):
                conn.close()
        self._sock.close()
        self._thread.join(timeout=2.0)


def _read_command(conn: socket.socket) -> str:
    buf = b""
    while not buf.endswith(b">"):
        chunk = conn.recv(256)
        if not chunk:
            raise OSError("client left during the handshake")
        buf += chunk
        if len(buf) > 256:
            raise OSError("handshake line too long")
    return buf.decode("ascii", "replace").strip()
