"""Pieces the Vehicle backends share: subscriber lists, waiting for a reported state, SYS_STATUS
interpretation."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any, Generic, TypeVar

from flight.errors import LinkTimeout
from flight.link.px4 import SYS_STATUS_PREARM_CHECK

T = TypeVar("T")


class Subscribers(Generic[T]):
    """Thread-safe callback list; a failing callback is counted, never kills the receive thread.

    ``T`` is what is published: a :class:`~flight.link.vehicle.Telemetry` sample, or a raw
    received message for the message listeners of a backend."""

    def __init__(self) -> None:
        self._callbacks: list[Callable[[T], None]] = []
        self._lock = threading.Lock()
        self.errors = 0
        self.last_error: Exception | None = None

    def add(self, callback: Callable[[T], None]) -> Callable[[], None]:
        with self._lock:
            self._callbacks.append(callback)

        def unsubscribe() -> None:
            with self._lock:
                if callback in self._callbacks:
                    self._callbacks.remove(callback)

        return unsubscribe

    def publish(self, sample: T) -> None:
        with self._lock:
            callbacks = list(self._callbacks)
        for cb in callbacks:
            try:
                cb(sample)
            except Exception as err:  # noqa: BLE001 - subscriber bugs must not stop telemetry
                self.errors += 1
                self.last_error = err


def wait_for_state(url: str, check: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Poll ``check`` until it holds; :class:`LinkTimeout` naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while not check():
        if time.monotonic() > deadline:
            raise LinkTimeout(f"{url}: {what} not reported within {timeout_s:g} s")
        time.sleep(0.005)


def sensors_ok_from_sys_status(sys_status: Any) -> bool:
    """True when every present and enabled sensor (pre-arm bit aside) reports healthy."""
    if sys_status is None:
        return False
    mask = (
        sys_status.onboard_control_sensors_present & sys_status.onboard_control_sensors_enabled
    ) & ~SYS_STATUS_PREARM_CHECK
    return (sys_status.onboard_control_sensors_health & mask) == mask
