"""Counts-to-force calibration of a load cell with known weights, and tare.

Linear fit force_n = newton_per_count * (counts - zero_counts) over (mass, mean counts) pairs,
with residuals; saved atomically as ``calib_data/<rig>/cells/<cell>.json`` and applied to a rig with
:func:`apply_cell_calibrations` (an explicit file, never picked up implicitly).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from bench.files import atomic_write_text
from bench.rig import Rig
from flight.errors import CalibrationError

G_M_S2 = 9.80665


@dataclass(frozen=True, slots=True)
class CellCalibration:
    cell: str
    newton_per_count: float
    zero_counts: int
    residuals_n: tuple[float, ...]
    masses_kg: tuple[float, ...]
    mean_counts: tuple[float, ...]

    @property
    def residual_rms_n(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.residuals_n)))) if self.residuals_n else 0.0


def fit_known_weights(
    cell: str, masses_kg: list[float], mean_counts: list[float]
) -> CellCalibration:
    """Fit the counts-to-force line from known masses (kg) and the mean counts under each."""
    m = np.asarray(masses_kg, dtype=float)
    c = np.asarray(mean_counts, dtype=float)
    if m.size < 2 or m.size != c.size or np.ptp(m) <= 0 or np.ptp(c) <= 0:
        raise CalibrationError(
            f"cell {cell}: need at least two different known weights with different readings"
        )
    force = m * G_M_S2
    slope, intercept = np.polyfit(c, force, 1)
    zero = -intercept / slope
    resid = force - slope * (c - zero)
    return CellCalibration(
        cell,
        float(slope),
        int(round(zero)),
        tuple(float(r) for r in resid),
        tuple(float(x) for x in m),
        tuple(float(x) for x in c),
    )


def save_cell_calibration(cal: CellCalibration, path: Path) -> Path:
    doc = {
        "schema_version": 1,
        "cell": cal.cell,
        "created_utc": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "newton_per_count": cal.newton_per_count,
        "zero_counts": cal.zero_counts,
        "masses_kg": list(cal.masses_kg),
        "mean_counts": list(cal.mean_counts),
        "residuals_n": list(cal.residuals_n),
        "residual_rms_n": cal.residual_rms_n,
    }
    return atomic_write_text(path, json.dumps(doc, indent=2) + "\n")


def read_cell_calibration(path: Path) -> tuple[str, float, int]:
    """``(cell, newton_per_count, zero_counts)`` of one cell's calibration file; a one-line
    :class:`CalibrationError` naming the file and the field otherwise."""
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except UnicodeDecodeError as err:
        raise CalibrationError(f"{path}: not a UTF-8 text file (byte {err.start})") from err
    except OSError as err:
        raise CalibrationError(f"{path}: cannot read ({err.strerror})") from err
    except ValueError as err:
        raise CalibrationError(f"{path}: not valid JSON: {err}") from err
    if not isinstance(doc, dict):
        raise CalibrationError(f"{path}: not a load-cell calibration (expected a JSON object)")
    for field in ("cell", "newton_per_count", "zero_counts"):
        if field not in doc:
            raise CalibrationError(f"{path}: missing field {field}")
    name, npc, zero = doc["cell"], doc["newton_per_count"], doc["zero_counts"]
    if not isinstance(name, str) or not name:
        raise CalibrationError(f"{path}: cell = {name!r}: expected a cell name")
    if isinstance(npc, bool) or not isinstance(npc, int | float) or not np.isfinite(npc) or not npc:
        raise CalibrationError(
            f"{path}: newton_per_count = {npc!r}: expected a finite non-zero number"
        )
    if isinstance(zero, float) and zero.is_integer():
        zero = int(zero)
    if isinstance(zero, bool) or not isinstance(zero, int):
        raise CalibrationError(f"{path}: zero_counts = {zero!r}: expected an integer")
    return name, float(npc), zero


def apply_cell_calibrations(rig: Rig, files: list[Path]) -> Rig:
    """The rig with the calibrations of ``files`` (one JSON per cell) applied."""
    by_name = {c.name: c for c in rig.cells}
    for f in files:
        name, npc, zero = read_cell_calibration(f)
        if name not in by_name:
            raise CalibrationError(f"{f}: cell {name!r} is not in rig {rig.name}")
        by_name[name] = replace(by_name[name], newton_per_count=npc, zero_counts=zero)
    return rig.with_cells(tuple(by_name[c.name] for c in rig.cells))
