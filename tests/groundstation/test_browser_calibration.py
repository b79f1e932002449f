"""The calibration picker in real headless Chromium: the Control tab lists calib_data/ newest
first with rig, date and fit quality, and picking one sets the next flight's calibration."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from gcs_helpers import open_page, take_control, wait_until
from test_browser import choose, open_tab

from flight.control.calibration_file import default_calibration_path
from groundstation.panels.app import GcsServer
from groundstation.services.calibrations import entry_label
from groundstation.services.station import Station, StationConfig

pytestmark = pytest.mark.browser


def _write(root: Path, rig: str, created: str) -> Path:
    doc = json.loads(default_calibration_path().read_text())
    doc.update(rig=rig, created_utc=created)
    for m in doc["maps"].values():
        m.update(r2=0.999, residual_rms=0.001, n_points=10)
    path = root / rig / f"{created.replace(':', '').replace('-', '')}.json"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(doc))
    return path


@pytest.fixture
def station(tmp_path: Path) -> Iterator[Station]:
    root = tmp_path / "calib_data"
    _write(root, "thesis-lever", "2026-03-01T08:00:00Z")
    _write(root, "sim-4cell", "2026-11-30T17:45:00Z")
    st = Station(StationConfig(record_dir=tmp_path / "flights", calib_dir=root))
    try:
        yield st
    finally:
        st.close()


def test_picking_a_calibration_in_the_page(browser: Any, station: Station) -> None:
    server = GcsServer(station, port=0)
    page = open_page(browser, server.url)
    try:
        take_control(page)
        open_tab(page, "Control")
        entries = [e for e in station.calibrations.entries() if not e.error]
        assert [e.rig for e in entries][:2] == ["sim-4cell", "thesis-lever"]  # newest first
        older = entries[1]
        # the dropdown starts on the default (nothing picked yet) and offers every file
        page.get_by_label("Calibration").click()
        for e in entries:
            page.get_by_role("option", name=entry_label(e)).wait_for(timeout=10_000)
        page.keyboard.press("Escape")
        choose(page, "Calibration", entry_label(older))
        wait_until(lambda: station.calibrations.selected == older.path, 10.0, "the pick")
        page.get_by_text(f"Calibration: {older.path.name}").wait_for(timeout=10_000)
    finally:
        page.close()
        server.close()
