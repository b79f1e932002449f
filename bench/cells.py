"""Load-cell maintenance without a plan: tare every cell, or calibrate one with known weights.

``qrbp bench tare`` and ``qrbp bench calibrate`` call :func:`tare` and :func:`calibrate_cell`.
``can="sim:"`` opens simulated cells at rest on a virtual CAN bus (the known weights are then put
on them by the code); any other value is the rig's bus channel (None: the rig's own).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.clock import WallClock
from bench.devices.can_loadcell import CanLoadCells, tared
from bench.devices.cell_calibration import (
    CellCalibration,
    check_cell_file,
    fit_known_weights,
    read_cell_calibration,
    retared,
    save_cell_calibration,
)
from bench.rig import Rig, load_rig
from flight.errors import ConfigError, QrbpError
from flight.model.params import GRAVITY_M_S2
from flight.outputs import check_folder

SIM_CAN = "sim:"
"""The ``can`` value naming the simulated cells."""


@dataclass
class Cells:
    """An open set of cells; ``put_mass`` loads the simulated ones (None on hardware)."""

    rig: Rig
    sensor: Any
    put_mass: Callable[[float], None] | None


@contextmanager
def open_cells(rig_name: str, can: str | None) -> Iterator[Cells]:
    """The rig's cells, closed on every way out."""
    rig = load_rig(rig_name)
    if can != SIM_CAN:
        sensor = CanLoadCells(rig, None, WallClock(), channel=can)
        try:
            yield Cells(rig, sensor, None)
        finally:
            sensor.close()
        return
    import can as python_can

    from bench.devices.sim_stand import SimStand

    name = f"qrbp-cells-{id(rig)}"
    tx = python_can.Bus(interface="virtual", channel=name)
    rx = python_can.Bus(interface="virtual", channel=name)
    load = {"kg": 0.0}

    def truth() -> tuple[Any, Any]:
        return np.full(rig.rotors, load["kg"] * GRAVITY_M_S2), np.zeros(rig.rotors)

    def put_mass(kg: float) -> None:
        load["kg"] = kg
        time.sleep(0.05)
        sensor.poll()  # drop the readings taken before the weight was on

    stand = SimStand(rig, truth, tx)
    stand.start()
    sensor = CanLoadCells(rig, rx, WallClock())
    try:
        yield Cells(rig, sensor, put_mass)
    finally:
        stand.stop()
        sensor.close()
        tx.shutdown()
        rx.shutdown()


def mean_counts(sensor: Any, duration_s: float) -> dict[str, float]:
    """Each cell's mean raw reading over ``duration_s`` of wall time."""
    counts: dict[str, list[int]] = {}
    end = time.monotonic() + duration_s
    while time.monotonic() < end:
        for r in sensor.poll():
            counts.setdefault(r.cell, []).append(r.counts)
        time.sleep(0.01)
    sensor.check()
    return {k: float(np.mean(v)) for k, v in counts.items()}


def default_folder(rig_name: str) -> Path:
    return Path("calib_data") / rig_name / "cells"


def _check_outputs(folder: Path, names: Sequence[str], overwrite: bool) -> None:
    """Before anything is measured: the folder can be written, no file replaced unasked."""
    check_folder(folder, option="--out", what="cell calibration folder", resume=True)
    for name in names:
        check_cell_file(folder / f"{name}.json", overwrite)


def tare(
    rig_name: str, can: str | None, duration_s: float, out: Path | None, overwrite: bool = False
) -> dict[str, Any]:
    """Zero every cell (nothing on the stand, motors off); one calibration file per cell.

    A cell whose current file is a known-weight calibration keeps its ``newton_per_count``; only
    its zero changes (``docs/outputs.md``). Every replaced file is kept in ``history/``.
    """
    rig = load_rig(rig_name)
    folder = out or default_folder(rig.name)
    _check_outputs(folder, [c.name for c in rig.cells], overwrite)
    previous = {
        c.name: read_cell_calibration(folder / f"{c.name}.json")
        for c in rig.cells
        if (folder / f"{c.name}.json").exists()
    }
    with open_cells(rig_name, can) as cells:
        means = mean_counts(cells.sensor, duration_s)
    written, kept_slope = {}, []
    for cell in rig.cells:
        if cell.name not in means:
            raise QrbpError(f"cell {cell.name}: no readings during tare")
        t = tared(cell, means[cell.name])
        measured = CellCalibration(
            cell.name, t.newton_per_count, t.zero_counts, (), (), (means[cell.name],)
        )
        cal = retared(previous.get(cell.name), measured)
        if cal.known_weight:
            kept_slope.append(cell.name)
        path = save_cell_calibration(cal, folder / f"{cell.name}.json", overwrite=overwrite)
        written[cell.name] = str(path)
    return {
        "rig": rig.name,
        "zero_counts": {k: round(v, 1) for k, v in means.items()},
        "files": written,
        "kept_known_weight_slope": kept_slope,
    }


def calibrate_cell(
    rig_name: str,
    cell: str,
    masses_kg: Sequence[float],
    can: str | None,
    duration_s: float,
    out: Path | None,
    prompt: Callable[[float], None],
    overwrite: bool = False,
) -> dict[str, Any]:
    """Known-weight calibration of one cell (linear fit, residuals), saved as its file.

    ``prompt(kg)`` asks the operator to put the weight on (hardware); the simulated cells are
    loaded by the code.
    """
    rig = load_rig(rig_name)
    if cell not in {c.name for c in rig.cells}:
        raise ConfigError(f"cell {cell!r} not in rig {rig.name}: {[c.name for c in rig.cells]}")
    folder = out or default_folder(rig.name)
    _check_outputs(folder, [cell], overwrite)
    with open_cells(rig_name, can) as cells:
        counts = []
        for kg in masses_kg:
            if cells.put_mass is not None:
                cells.put_mass(kg)
            else:
                prompt(kg)
            counts.append(mean_counts(cells.sensor, duration_s)[cell])
    cal = fit_known_weights(cell, list(masses_kg), counts)
    path = save_cell_calibration(cal, folder / f"{cell}.json", overwrite=overwrite)
    return {
        "cell": cell,
        "newton_per_count": cal.newton_per_count,
        "zero_counts": cal.zero_counts,
        "residual_rms_n": cal.residual_rms_n,
        "file": str(path),
    }
