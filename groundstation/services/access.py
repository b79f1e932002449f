"""Who may reach the ground station: loopback by default; beyond it only with an access token."""

from __future__ import annotations

import socket

from flight.errors import ConfigError

LOOPBACK = ("127.0.0.1", "localhost", "::1")
MIN_TOKEN_CHARS = 8


def check_bind(host: str, token: str | None) -> None:
    """A non-loopback bind needs a token (viser has no authentication of its own)."""
    if host not in LOOPBACK and not token:
        raise ConfigError(
            f"--host {host}: binding beyond loopback needs --token TOKEN (browsers must enter it)"
        )
    if token is not None and len(token) < MIN_TOKEN_CHARS:
        raise ConfigError("--token: at least 8 characters expected")


DEFAULT_PORT = 8080
"""The page's port when none is given; if busy the server takes the next free one (printed)."""


def check_port(host: str, port: int | None) -> int:
    """The port to serve on: ``None`` -> :data:`DEFAULT_PORT`; 0 -> any free port; a port given
    explicitly must be in 1..65535 and free (an asked-for port is the port served, or a refusal)."""
    if port is None:
        return DEFAULT_PORT
    if port == 0:
        return 0
    if not 1 <= port <= 65535:
        raise ConfigError(f"--port {port}: expected 1..65535 (or 0: any free port)")
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as probe:
        # SO_REUSEADDR: a listening socket still refuses, a previous run's TIME_WAIT does not
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as err:
            raise ConfigError(
                f"--port {port}: cannot serve on {host}:{port} ({err.strerror}); "
                "expected a free port (or 0: any free port)"
            ) from err
    return port
