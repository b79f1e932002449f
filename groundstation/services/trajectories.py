"""Trajectory store: uploads and built-in profiles, validated, previewed, one selected for flight.

Files go through :func:`flight.trajectory.files.parse_trajectory` (CSV, QGC .plan, laboratory
JSON); profiles through :func:`flight.trajectory.profiles.get_profile`. Either way the result must
also pass the flight-area limits (:mod:`flight.trajectory.flight_area`; a file can be well formed
and still ask for 300 m), and the store keeps the error message for the page when something is refused.
"""

from __future__ import annotations

import itertools
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flight.errors import ConfigError
from flight.trajectory.files import parse_trajectory
from flight.trajectory.flight_area import FlightArea, sample_positions
from flight.trajectory.preflight import check_trajectory
from flight.trajectory.profiles import get_profile, profile_help
from flight.types import Trajectory

FloatArray = NDArray[np.float64]

MAX_UPLOAD_BYTES = 5 * 1024 * 1024


@dataclass(frozen=True)
class TrajectoryEntry:
    """A validated trajectory with its preview and a one-line summary."""

    entry_id: int
    name: str
    kind: str  # "file" | "profile"
    trajectory: Trajectory
    preview_ned_m: FloatArray  # (n, 3)
    summary: str
    params: dict[str, Any] = field(default_factory=dict)
    source: dict[str, Any] = field(default_factory=dict)
    """Where it came from, as the flight log records it: ``{"file": name}`` or
    ``{"profile": name, "params": {...}}``."""
    files: dict[str, bytes] = field(default_factory=dict)
    """The uploaded file's bytes (attached to the flight log)."""


class TrajectoryStore:
    """The trajectories of this ground-station session; one may be selected for flight."""

    def __init__(self, area: FlightArea | None = None, preview_points: int = 300) -> None:
        self.area = area or FlightArea()
        self._preview_points = preview_points
        self._lock = threading.Lock()
        self._entries: dict[int, TrajectoryEntry] = {}
        self._selected: int | None = None
        self._ids = itertools.count(1)

    def upload(self, name: str, data: bytes) -> TrajectoryEntry:
        """Validate an uploaded file and add it (not yet selected). Raises ConfigError."""
        if not name:
            raise ConfigError("upload has no file name; expected a .csv, .plan or .json file")
        if len(data) > MAX_UPLOAD_BYTES:
            raise ConfigError(
                f"{name}: {len(data)} bytes; expected at most {MAX_UPLOAD_BYTES} bytes"
            )
        traj = parse_trajectory(data, name)
        return self._add(name, "file", traj, {}, {"file": name}, {name: bytes(data)})

    def add_profile(self, profile: str, **params: Any) -> TrajectoryEntry:
        """Build a built-in profile (hover, forward, ...) with ``params``. Raises ConfigError."""
        traj = get_profile(profile, **params)
        label = profile + "".join(
            f" {k}={v:g}" if isinstance(v, float) else f" {k}={v}" for k, v in params.items()
        )
        source = {"profile": profile, "params": dict(params)}
        return self._add(label, "profile", traj, dict(params), source)

    def _add(
        self,
        name: str,
        kind: str,
        traj: Trajectory,
        params: dict[str, Any],
        source: dict[str, Any],
        files: dict[str, bytes] | None = None,
    ) -> TrajectoryEntry:
        summary = check_trajectory(traj, name, self.area)
        _, preview = sample_positions(traj, self._preview_points)
        with self._lock:
            entry = TrajectoryEntry(
                next(self._ids), name, kind, traj, preview, summary, params, source, files or {}
            )
            self._entries[entry.entry_id] = entry
        return entry

    def select(self, entry_id: int) -> TrajectoryEntry:
        with self._lock:
            if entry_id not in self._entries:
                raise ConfigError(
                    f"no trajectory #{entry_id}; expected one of {sorted(self._entries)}"
                )
            self._selected = entry_id
            return self._entries[entry_id]

    @property
    def selected(self) -> TrajectoryEntry | None:
        with self._lock:
            return None if self._selected is None else self._entries[self._selected]

    def entries(self) -> list[TrajectoryEntry]:
        with self._lock:
            return list(self._entries.values())

    def get(self, entry_id: int) -> TrajectoryEntry:
        with self._lock:
            return self._entries[entry_id]

    @staticmethod
    def profiles() -> dict[str, str]:
        """Built-in profile names and their one-line help."""
        return profile_help()
