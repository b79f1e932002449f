"""Counts-to-force calibration of a load cell with known weights, and tare.

Linear fit force_n = newton_per_count * (counts - zero_counts) over (mass, mean counts) pairs,
with residuals; saved atomically as ``calib_data/<rig>/cells/<cell>.json`` and applied to a rig with
:func:`apply_cell_calibrations` (an explicit file, never picked up implicitly).

The files are versioned (``docs/outputs.md``): ``<cell>.json`` is the current calibration, and
before it is replaced (only with ``overwrite``) the previous one is copied to
``history/<cell>.<time>.json`` beside it; the new file names that copy in ``previous``. A tare of a
cell with a known-weight calibration keeps that calibration's ``newton_per_count`` (and its masses
and residuals, the evidence for it) and changes only ``zero_counts`` (:func:`retared`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from bench.rig import Rig
from flight.atomic_write import atomic_write_text
from flight.errors import CalibrationError, ConfigError
from flight.outputs import OVERWRITE_HINT, keep_previous

G_M_S2 = 9.80665


@dataclass(frozen=True, slots=True)
class CellCalibration:
    cell: str
    newton_per_count: float
    zero_counts: int
    residuals_n: tuple[float, ...]
    masses_kg: tuple[float, ...]
    mean_counts: tuple[float, ...]

    tared_utc: str = ""
    """When ``zero_counts`` was last set by a tare ("" if by the fit itself)."""
    known_weight_utc: str = ""
    """When ``newton_per_count`` was fitted from known weights ("" if it is the rig's nominal)."""

    @property
    def residual_rms_n(self) -> float:
        return float(np.sqrt(np.mean(np.square(self.residuals_n)))) if self.residuals_n else 0.0

    @property
    def known_weight(self) -> bool:
        """Whether ``newton_per_count`` comes from known weights (not the rig's nominal value)."""
        return len(self.masses_kg) >= 2


def _utc_now() -> str:
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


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
        known_weight_utc=_utc_now(),
    )


def retared(previous: CellCalibration | None, tare: CellCalibration) -> CellCalibration:
    """The calibration after a tare: ``tare`` (the rig's nominal slope, the new zero) when there
    is no known-weight calibration to keep, else ``previous`` with only its zero replaced."""
    if previous is None or not previous.known_weight:
        return replace(tare, tared_utc=_utc_now())
    return replace(previous, zero_counts=tare.zero_counts, tared_utc=_utc_now())


def check_cell_file(path: Path, overwrite: bool) -> None:
    """Refuse to replace an existing cell calibration without ``overwrite`` (before measuring)."""
    path = Path(path)
    if path.exists() and not overwrite:
        raise ConfigError(
            f"{path}: the cell calibration already exists; {OVERWRITE_HINT} "
            "(the previous one is then kept in history/)"
        )


def save_cell_calibration(cal: CellCalibration, path: Path, overwrite: bool = False) -> Path:
    """Write ``cal`` as the current calibration at ``path``; an existing one is refused without
    ``overwrite``, else kept as ``history/<cell>.<time>.json`` first (module docstring)."""
    path = Path(path)
    check_cell_file(path, overwrite)
    kept = keep_previous(path)
    doc = {
        "schema_version": 1,
        "cell": cal.cell,
        "created_utc": _utc_now(),
        "newton_per_count": cal.newton_per_count,
        "zero_counts": cal.zero_counts,
        "masses_kg": list(cal.masses_kg),
        "mean_counts": list(cal.mean_counts),
        "residuals_n": list(cal.residuals_n),
        "residual_rms_n": cal.residual_rms_n,
        "known_weight_utc": cal.known_weight_utc or None,
        "tared_utc": cal.tared_utc or None,
        "previous": str(kept.relative_to(path.parent)) if kept is not None else None,
    }
    return atomic_write_text(path, json.dumps(doc, indent=2) + "\n")


def read_cell_calibration(path: Path) -> CellCalibration:
    """One cell's calibration file; a one-line :class:`CalibrationError` naming the file and the
    field otherwise."""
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
    try:
        return CellCalibration(
            name,
            float(npc),
            zero,
            tuple(float(x) for x in doc.get("residuals_n") or ()),
            tuple(float(x) for x in doc.get("masses_kg") or ()),
            tuple(float(x) for x in doc.get("mean_counts") or ()),
            tared_utc=str(doc.get("tared_utc") or ""),
            known_weight_utc=str(doc.get("known_weight_utc") or ""),
        )
    except (TypeError, ValueError) as err:
        raise CalibrationError(f"{path}: not a load-cell calibration: {err}") from err


def apply_cell_calibrations(rig: Rig, files: list[Path]) -> Rig:
    """The rig with the calibrations of ``files`` (one JSON per cell) applied."""
    by_name = {c.name: c for c in rig.cells}
    for f in files:
        cal = read_cell_calibration(f)
        if cal.cell not in by_name:
            raise CalibrationError(f"{f}: cell {cal.cell!r} is not in rig {rig.name}")
        by_name[cal.cell] = replace(
            by_name[cal.cell], newton_per_count=cal.newton_per_count, zero_counts=cal.zero_counts
        )
    return rig.with_cells(tuple(by_name[c.name] for c in rig.cells))
