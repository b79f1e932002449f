"""Open a python-can bus from one configuration string ``interface:channel``.

==============================  ==================================================================
``virtual:NAME``                python-can's in-process bus (threads of one process see each other)
``socketcand:HOST:PORT/CHAN``   a socketcand server over TCP (``qrbp sim --stand thrust --can``)
``slcan:/dev/ttyACM0@BAUD``     an slcan adapter (CANable, ...) or a pseudo-terminal speaking slcan
``pcan:PCAN_USBBUS1``           PEAK PCAN-USB (any other python-can interface works the same way)
``socketcan:can0``              Linux SocketCAN (not available on kernels without CAN)
==============================  ==================================================================
"""

from __future__ import annotations

import logging
from typing import Any

import can

from flight.errors import ConfigError, LinkError


def parse_channel(spec: str) -> tuple[str, dict[str, Any]]:
    """(python-can interface, keyword arguments) for ``spec`` (see module doc)."""
    if ":" not in spec:
        raise ConfigError(f"CAN channel {spec!r}: expected 'interface:channel', e.g. virtual:stand")
    iface, rest = spec.split(":", 1)
    if not rest:
        raise ConfigError(f"CAN channel {spec!r}: empty channel after '{iface}:'")
    if iface == "socketcand":
        try:
            hostport, chan = rest.split("/", 1) if "/" in rest else (rest, "can0")
            host, port = hostport.rsplit(":", 1)
            return iface, {"host": host, "port": int(port), "channel": chan}
        except ValueError as err:
            raise ConfigError(
                f"CAN channel {spec!r}: expected socketcand:HOST:PORT/CHANNEL"
            ) from err
    if iface == "slcan":
        path, _, baud = rest.partition("@")
        kwargs: dict[str, Any] = {"channel": path}
        if baud:
            kwargs["ttyBaudrate"] = int(baud)
        return iface, kwargs
    return iface, {"channel": rest}


def open_bus(spec: str, bitrate: int = 1_000_000) -> can.BusABC:
    """Open the bus described by ``spec``; errors become :class:`LinkError` naming the spec."""
    iface, kwargs = parse_channel(spec)
    if iface == "socketcand":
        # python-can logs a warning for every frame split across TCP reads (harmless)
        logging.getLogger("can.interfaces.socketcand.socketcand").setLevel(logging.ERROR)
    if iface in ("slcan", "pcan", "kvaser", "ixxat", "vector", "gs_usb"):
        kwargs["bitrate"] = bitrate
    try:
        return can.Bus(interface=iface, **kwargs)
    except (can.CanError, OSError, ValueError, TimeoutError, ImportError) as err:
        raise LinkError(f"cannot open CAN bus {spec!r}: {err}") from err
