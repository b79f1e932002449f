"""Cell calibrations are versioned, and a tare never replaces a known-weight calibration's slope.

The tare used to write every cell's file from the rig's nominal ``newton_per_count``, replacing a
known-weight calibration (its slope, masses and residuals) without a backup or a word. Now
(docs/outputs.md): the current file is replaced only with ``--overwrite``, the previous one is
kept in ``history/``, and a tare keeps the known-weight slope and changes only the zero. The
cells are the simulated ones on a virtual CAN bus (``--can sim:``), through the real command.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from bench.devices.cell_calibration import (
    CellCalibration,
    read_cell_calibration,
    retared,
    save_cell_calibration,
)
from bench.rig import load_rig
from flight.errors import ConfigError
from flight.outputs import history_of
from qrbp.cli import main as qrbp_main

RIG = "sim-4cell"


def qrbp(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = qrbp_main(argv)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_tare_keeps_the_known_weight_slope_and_the_previous_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "cells"
    can = ["--can", "sim:", "--duration", "0.15", "--out", str(folder)]
    code, out, err = qrbp(
        ["bench", "calibrate", "r1-thrust", "--masses", "0,0.2,0.5", *can], capsys
    )
    assert code == 0, err
    assert f"wrote cell calibration: {folder / 'r1-thrust.json'}\n" == out.splitlines(True)[-1]
    known = json.loads((folder / "r1-thrust.json").read_text())
    nominal = next(c for c in load_rig(RIG).cells if c.name == "r1-thrust").newton_per_count
    assert known["masses_kg"] == [0.0, 0.2, 0.5] and known["known_weight_utc"]
    # the simulated cell's true slope differs from the rig's nominal one: the test can tell them apart
    assert abs(known["newton_per_count"] - nominal) > 1e-9

    # a second tare without --overwrite: refused before any reading, nothing changed
    before = (folder / "r1-thrust.json").read_bytes()
    code, _, err = qrbp(["bench", "tare", *can], capsys)
    assert code == 2 and "r1-thrust.json: the cell calibration already exists" in err
    assert "--overwrite" in err and (folder / "r1-thrust.json").read_bytes() == before
    assert sorted(p.name for p in folder.iterdir()) == ["r1-thrust.json"]

    code, out, err = qrbp(["bench", "tare", *can, "--overwrite", "--json"], capsys)
    assert code == 0, err
    result = json.loads(out)
    assert result["kept_known_weight_slope"] == ["r1-thrust"]
    assert err.count("wrote cell calibration: ") == len(load_rig(RIG).cells)
    tared = json.loads((folder / "r1-thrust.json").read_text())
    # the slope and its evidence kept, the zero measured anew, the tare's time recorded
    for key in ("newton_per_count", "masses_kg", "mean_counts", "residuals_n", "known_weight_utc"):
        assert tared[key] == known[key], key
    assert tared["zero_counts"] == round(result["zero_counts"]["r1-thrust"])
    assert tared["tared_utc"]
    # the known-weight file is kept byte for byte, and the new one points at it
    (kept,) = history_of(folder / "r1-thrust.json")
    assert kept.read_bytes() == before
    assert tared["previous"] == f"history/{kept.name}"
    # a cell without a known-weight calibration gets the rig's nominal slope
    other = json.loads((folder / "r2-thrust.json").read_text())
    assert other["newton_per_count"] == next(
        c.newton_per_count for c in load_rig(RIG).cells if c.name == "r2-thrust"
    )
    assert other["previous"] is None and other["masses_kg"] == []


def test_every_replacement_keeps_one_more_version(tmp_path: Path) -> None:
    path = tmp_path / "r1-thrust.json"
    cal = CellCalibration("r1-thrust", 0.001, 10, (0.0, 0.0), (0.0, 1.0), (10.0, 9816.0))
    save_cell_calibration(cal, path)
    with pytest.raises(ConfigError, match="already exists"):
        save_cell_calibration(cal, path)
    contents = [path.read_bytes()]
    for zero in (11, 12):
        os.utime(path, (1e9 + zero, 1e9 + zero))  # distinct times: distinct history names
        save_cell_calibration(retared(read_cell_calibration(path), _tare(zero)), path, True)
        contents.append(path.read_bytes())
    history = history_of(path)
    assert [p.read_bytes() for p in history] == contents[:2]
    current = read_cell_calibration(path)
    assert current.zero_counts == 12 and current.newton_per_count == 0.001


def test_a_tare_without_known_weights_takes_the_nominal_slope() -> None:
    tare = _tare(5)
    assert retared(None, tare).newton_per_count == tare.newton_per_count
    tared_only = CellCalibration("r1-thrust", 0.002, 1, (), (), (1.0,))
    assert retared(tared_only, tare).newton_per_count == tare.newton_per_count
    assert retared(tared_only, tare).zero_counts == 5


def _tare(zero: int) -> CellCalibration:
    return CellCalibration("r1-thrust", 0.00098, zero, (), (), (float(zero),))
