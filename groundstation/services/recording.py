"""Recording on/off: whether the next flight gets an MCAP log (flight.log's Recorder, written by the runner).

The runner writes every tick to the recorder it is given; this service decides whether there is
one, where it goes (``<directory>/<UTC time>-<trajectory>.mcap``, :func:`flight.outputs.time_named`) and closes it when the run ends.
The switch applies to the next flight: a log cannot be cut in the middle of one without losing
the context a reader needs, so toggling during a flight is refused with a message.
"""

from __future__ import annotations

import threading
from pathlib import Path
from typing import Any

from flight.outputs import time_named
from groundstation.services.errors import ActionRefused


class RecordingControl:
    """The recording switch and the log of the current flight."""

    def __init__(self, directory: Path, enabled: bool = True) -> None:
        self.directory = Path(directory)
        self._enabled = enabled
        self._lock = threading.Lock()
        self._current: Any = None
        self._current_path: Path | None = None
        self.last_path: Path | None = None

    @property
    def enabled(self) -> bool:
        with self._lock:
            return self._enabled

    @property
    def active_path(self) -> Path | None:
        with self._lock:
            return self._current_path

    def set_enabled(self, enabled: bool) -> None:
        with self._lock:
            if self._current is not None and enabled != self._enabled:
                raise ActionRefused(
                    f"recording of {self._current_path} is in progress; the switch applies "
                    "after this flight"
                )
            self._enabled = enabled

    def open(self, label: str, metadata: dict[str, Any], attachments: dict[str, bytes]) -> Any:
        """A new recorder for a flight (None when recording is off)."""
        from flight.log.recorder import Recorder

        with self._lock:
            if not self._enabled:
                return None
            if self._current is not None:
                raise ActionRefused(f"a recording is already open: {self._current_path}")
            self.directory.mkdir(parents=True, exist_ok=True)
            path = time_named(self.directory, label[:60])
            self._current = Recorder(
                path, kind="flight", metadata=metadata, attachments=attachments
            )
            self._current_path = path
            return self._current

    def close(self) -> Path | None:
        """Close the current recorder (idempotent); returns its path."""
        with self._lock:
            rec, path = self._current, self._current_path
            self._current, self._current_path = None, None
        if rec is not None:
            rec.close()
            self.last_path = path
        return path
