"""The ground station's calibration picker (services, no browser): ``calib_data/`` newest first,
each with rig, date and fit quality; the default always offered; unusable files marked."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from flight.control.calibration_file import default_calibration_path, read_calibration_file
from flight.errors import CalibrationError
from groundstation.services.calibrations import CalibrationCatalog, entry_label


def _copy(root: Path, rig: str, stamp: str, created: str, r2: float) -> Path:
    doc = json.loads(default_calibration_path().read_text())
    doc.update(rig=rig, created_utc=created)
    for m in doc["maps"].values():
        m.update(r2=r2, residual_rms=0.002, n_points=12)
    path = root / rig / f"{stamp}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(doc))
    return path


def test_newest_first_with_rig_date_and_quality(tmp_path: Path) -> None:
    root = tmp_path / "calib_data"
    old = _copy(root, "thesis-lever", "20260101T000000Z", "2026-01-01T00:00:00Z", 0.991)
    new = _copy(root, "sim-4cell", "20261201T120000Z", "2026-12-01T12:00:00Z", 0.9995)
    (root / "broken.json").write_text("{not json")
    catalog = CalibrationCatalog(root)
    entries = catalog.entries()
    usable = [e for e in entries if not e.error]
    assert [e.path for e in usable] == [new, old, default_calibration_path()]
    assert [e.path.name for e in entries if e.error] == ["broken.json"]
    label = entry_label(usable[0])
    assert label.startswith("sim-4cell 2026-12-01 12:00:00 UTC") and "R^2 >= 0.9995" in label
    assert "48 pts" in label  # 4 maps x 12 points
    assert "no fit statistics" in entry_label(usable[-1])  # the thesis's printed maps
    assert catalog.selected_path == default_calibration_path()
    catalog.select(old)
    assert catalog.selected_path == old
    assert read_calibration_file(catalog.selected_path).calibration.rig == "thesis-lever"


def test_a_file_named_on_the_command_line_is_offered_too(tmp_path: Path) -> None:
    elsewhere = _copy(tmp_path / "other", "rig-b", "T1", "2026-06-01T00:00:00Z", 0.99)
    catalog = CalibrationCatalog(tmp_path / "calib_data", selected=elsewhere)
    assert elsewhere in [e.path for e in catalog.entries()]
    with pytest.raises(CalibrationError, match="cannot read calibration"):
        catalog.select(tmp_path / "missing.json")
    assert catalog.selected == elsewhere
