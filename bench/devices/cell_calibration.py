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

from bench.rig import Rig
from flight.atomic_write import atomic_write_text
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


def apply_cell_calibrations(rig: Rig, files: list[Path]) -> Rig:
    """The rig with the calibrations of ``files`` (one JSON per cell) applied."""
    by_name = {c.name: c for c in rig.cells}
    for f in files:
        try:
            doc = json.loads(Path(f).read_text(encoding="utf-8"))
            name = doc["cell"]
            npc, zero = float(doc["newton_per_count"]), int(doc["zero_counts"])
        except (OSError, KeyError, TypeError, ValueError) as err:
            raise CalibrationError(f"{f}: not a load-cell calibration: {err}") from err
        if name not in by_name:
            raise CalibrationError(f"{f}: cell {name!r} is not in rig {rig.name}")
        by_name[name] = replace(by_name[name], newton_per_count=npc, zero_counts=zero)
    return rig.with_cells(tuple(by_name[c.name] for c in rig.cells))
