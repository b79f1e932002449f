"""The control panel in real headless Chromium: the controller, gain set, adaptation and calibration
picked in the page become the next flight's, and the flight assembled for Arm records exactly them
in its log metadata (the flight itself: ``test_page_choice_flown.py``)."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from gcs_helpers import open_page, take_control, wait_until
from test_browser import choose, open_tab

from flight.control.calibration_file import default_calibration_path
from flight.runner.session import prepare_flight
from groundstation.panels.app import GcsServer
from groundstation.services.calibrations import entry_label
from groundstation.services.controller_host import ControllerChoice
from groundstation.services.station import Station, StationConfig

pytestmark = pytest.mark.browser


@pytest.fixture
def station(tmp_path: Path) -> Iterator[Station]:
    root = tmp_path / "calib_data"
    doc = json.loads(default_calibration_path().read_text())
    doc.update(rig="page-pick", created_utc="2026-12-01T10:00:00Z")
    path = root / "page-pick" / "20261201T100000Z.json"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(doc))
    st = Station(StationConfig(record_dir=tmp_path / "flights", calib_dir=root))
    try:
        yield st
    finally:
        st.close()


def test_the_page_choice_is_the_flight_choice(browser: Any, station: Station) -> None:
    server = GcsServer(station, port=0)
    page = open_page(browser, server.url)
    try:
        take_control(page)
        open_tab(page, "Control")
        choose(page, "Controller", "baseline")
        choose(page, "Gain set", "pendulum")
        page.get_by_label("Adaptation").click()
        picked = next(e for e in station.calibrations.entries() if e.rig == "page-pick")
        choose(page, "Calibration", entry_label(picked))
        page.get_by_role("button", name="Use this controller").click()
        want = ControllerChoice("baseline", "pendulum", adaptation=False)
        wait_until(lambda: station.host.choice == want, 15.0, lambda: f"{station.host.choice}")
        wait_until(lambda: station.calibrations.selected == picked.path, 10.0, "the pick")
    finally:
        page.close()
        server.close()
    entry = station.store.add_profile("hover", hold_s=1.0)
    flight = prepare_flight(station.host.flight_request(entry))  # what Arm flies and records
    config = flight.metadata["config"]
    assert (config["controller"], config["gain_set"], config["adaptation"]) == (
        "baseline",
        "pendulum",
        False,
    )
    assert config["calibration_file"] == str(picked.path)
    assert flight.metadata["calibration"]["rig"] == "page-pick"
