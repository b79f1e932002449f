"""Notifications: a bounded history of what happened, pushed to every listener (the browsers)."""

from __future__ import annotations

import enum
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass


class Level(enum.Enum):
    INFO = "info"
    SUCCESS = "success"
    WARNING = "warning"
    ERROR = "error"


@dataclass(frozen=True, slots=True)
class Notice:
    """One notification; ``client_id`` set means it is for that browser only (e.g. a refusal)."""

    level: Level
    title: str
    body: str
    wall_time_s: float
    client_id: int | None = None


class NotificationCenter:
    """Keeps the last ``capacity`` notices and calls listeners for each new one."""

    def __init__(self, capacity: int = 200) -> None:
        self._lock = threading.Lock()
        self._notices: deque[Notice] = deque(maxlen=capacity)
        self._listeners: list[Callable[[Notice], None]] = []

    def push(
        self, level: Level, title: str, body: str = "", client_id: int | None = None
    ) -> Notice:
        notice = Notice(level, title, body, time.time(), client_id)
        with self._lock:
            self._notices.append(notice)
        for callback in list(self._listeners):
            callback(notice)
        return notice

    def info(self, title: str, body: str = "", client_id: int | None = None) -> Notice:
        return self.push(Level.INFO, title, body, client_id)

    def success(self, title: str, body: str = "", client_id: int | None = None) -> Notice:
        return self.push(Level.SUCCESS, title, body, client_id)

    def warning(self, title: str, body: str = "", client_id: int | None = None) -> Notice:
        return self.push(Level.WARNING, title, body, client_id)

    def error(self, title: str, body: str = "", client_id: int | None = None) -> Notice:
        return self.push(Level.ERROR, title, body, client_id)

    def recent(self, n: int = 20) -> list[Notice]:
        with self._lock:
            return list(self._notices)[-n:]

    def subscribe(self, callback: Callable[[Notice], None]) -> None:
        self._listeners.append(callback)
