"""Who may reach the ground station: loopback by default; beyond it only with an access token."""

from __future__ import annotations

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
