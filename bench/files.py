"""Content hashes and a stand fit's calibration file (atomic writes: :mod:`flight.atomic_write`)."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from bench.fitting.maps import StandFit


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_fit_calibration(
    fit: StandFit,
    rig: str,
    out_root: Path,
    source_log: Path | None,
    software_version: str,
    stamp: str | None = None,
    partial: dict[str, Any] | None = None,
) -> Path:
    """A stand fit written as ``out_root/<rig>/<timestamp>.json`` through the one calibration
    format (:mod:`flight.control.calibration_file`, validated and atomic); returns its path.
    ``partial``: the fit is from part of its run (the file's ``partial`` record)."""
    from flight.control.calibration_file import calibration_document, write_calibration

    doc = calibration_document(
        fit.inverse, fit.forward, rig, source_log, software_version, fit.hysteresis(), partial
    )
    return write_calibration(doc, out_root, stamp)
