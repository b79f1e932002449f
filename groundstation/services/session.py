"""Who may act: several browsers watch, at most one holds control.

Rules: any browser may watch; one browser holds control at a time and must release
it before another can take it; an action from a watcher is refused with a message naming the holder.
A browser that disconnects releases control (otherwise a closed tab would lock everyone out).
No viser here: clients are plain integer ids, so the rules are tested without a browser.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

from groundstation.services.errors import ControlBusy, NotInControl


@dataclass(frozen=True, slots=True)
class ControlState:
    """Snapshot for the UI: who holds control (None: nobody) and who is connected."""

    holder: int | None
    clients: tuple[int, ...]

    def describe_for(self, client_id: int) -> str:
        if self.holder is None:
            return "Nobody holds control. Take control to act."
        if self.holder == client_id:
            return "You hold control."
        return f"Browser #{self.holder} holds control; you are watching."


class ControlSession:
    """Thread-safe control ownership among connected clients."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._holder: int | None = None
        self._clients: list[int] = []
        self._listeners: list[Callable[[ControlState], None]] = []

    # -- clients -------------------------------------------------------------------------------
    def join(self, client_id: int) -> None:
        with self._lock:
            if client_id not in self._clients:
                self._clients.append(client_id)
        self._notify()

    def leave(self, client_id: int) -> None:
        """A browser went away; its control (if any) is released."""
        with self._lock:
            if client_id in self._clients:
                self._clients.remove(client_id)
            if self._holder == client_id:
                self._holder = None
        self._notify()

    # -- control -------------------------------------------------------------------------------
    def take(self, client_id: int) -> None:
        """Take control; refused while another browser holds it."""
        with self._lock:
            if self._holder not in (None, client_id):
                raise ControlBusy(
                    f"browser #{self._holder} holds control; it must release control before "
                    f"browser #{client_id} can take it"
                )
            self._holder = client_id
        self._notify()

    def release(self, client_id: int) -> None:
        with self._lock:
            if self._holder != client_id:
                raise NotInControl(
                    f"browser #{client_id} does not hold control; nothing to release"
                )
            self._holder = None
        self._notify()

    def require(self, client_id: int, action: str) -> None:
        """Raise :class:`NotInControl` unless ``client_id`` holds control."""
        with self._lock:
            holder = self._holder
        if holder == client_id:
            return
        if holder is None:
            raise NotInControl(f"'{action}' refused: take control first (nobody holds it)")
        raise NotInControl(f"'{action}' refused: browser #{holder} holds control; you are watching")

    def state(self) -> ControlState:
        with self._lock:
            return ControlState(self._holder, tuple(self._clients))

    def on_change(self, callback: Callable[[ControlState], None]) -> None:
        """Call ``callback(state)`` after every change (join, leave, take, release)."""
        self._listeners.append(callback)

    def _notify(self) -> None:
        state = self.state()
        for callback in list(self._listeners):
            callback(state)
