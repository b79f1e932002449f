"""The calibration picker behind the control panel (no viser): which calibration the next flight
flies, chosen among ``calib_data/`` newest first, each with rig, date and fit quality."""

from __future__ import annotations

import threading
from pathlib import Path

from flight.control.calibration_file import (
    CalibrationEntry,
    default_calibration_path,
    describe_calibration,
    list_calibrations,
)
from flight.errors import CalibrationError


class CalibrationCatalog:
    """The calibrations on offer and the selected one (``None``: ``calib_data/default.json``)."""

    def __init__(self, root: Path, selected: Path | None = None) -> None:
        self.root = Path(root)
        self._lock = threading.Lock()
        self._selected: Path | None = None
        if selected is not None:
            self.select(selected)

    def entries(self) -> list[CalibrationEntry]:
        """Every calibration under the folder, newest first; the default and the selected one
        are listed even when they live elsewhere."""
        found = list_calibrations(self.root)
        paths = {e.path.resolve() for e in found}
        extra = [default_calibration_path()]
        if self._selected is not None:
            extra.append(self._selected)
        for path in extra:
            if path.resolve() not in paths:
                found.append(describe_calibration(path))
                paths.add(path.resolve())
        return sorted(found, key=lambda e: (e.created_utc, str(e.path)), reverse=True)

    def select(self, path: Path | None) -> None:
        """Choose the calibration of the next flight; an unusable file is refused (one line)."""
        if path is not None:
            entry = describe_calibration(Path(path))
            if entry.error:
                raise CalibrationError(entry.error)
        with self._lock:
            self._selected = None if path is None else Path(path)

    @property
    def selected(self) -> Path | None:
        with self._lock:
            return self._selected

    @property
    def selected_path(self) -> Path:
        """The file the next flight flies."""
        return self.selected or default_calibration_path()


def entry_label(entry: CalibrationEntry) -> str:
    """One line for a picker: rig, date, fit quality, file."""
    if entry.error:
        return f"{entry.path.name}: unusable"
    date = entry.created_utc.replace("T", " ").rstrip("Z")
    return f"{entry.rig or '?'} {date} UTC, {entry.quality} ({entry.path.name})"
