"""What the page's control panel selects (controller, gain set, adaptation, calibration) is what the
ground station flies and records in the flight log's metadata, at the service level the panel calls
(:meth:`ControllerHost.choose`, :meth:`CalibrationCatalog.select`, then Arm and Start) on the
embedded simulated vehicle; "default" is stored as the gain set it flies, so the page's status
line and the log name the same one."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest
from gcs_helpers import wait_until
from mcap.reader import make_reader

from flight.control.calibration_file import default_calibration_path
from flight.control.gains import GAINS_DIR
from groundstation.services.controller_host import ControllerChoice, controller_options
from groundstation.services.station import Station, StationConfig

pytestmark = pytest.mark.slow


def _calibration_copy(root: Path) -> Path:
    """The default maps under another rig name: other bytes, another SHA-256."""
    doc = json.loads(default_calibration_path().read_text())
    doc.update(rig="page-pick", created_utc="2026-12-01T10:00:00Z")
    path = root / "page-pick" / "20261201T100000Z.json"
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps(doc))
    return path


def _log(path: Path) -> tuple[dict[str, dict[str, str]], dict[str, bytes]]:
    with path.open("rb") as fh:
        reader = make_reader(fh)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        atts = {a.name: a.data for a in reader.iter_attachments()}
    return meta, atts


def test_the_page_choice_is_flown_and_logged(tmp_path: Path) -> None:
    calib = _calibration_copy(tmp_path / "calib_data")
    st = Station(StationConfig(record_dir=tmp_path / "flights", calib_dir=tmp_path / "calib_data"))
    try:
        host = st.host
        # what the panel's "Use this controller" / Arm do with the dropdowns and the picker
        assert "pendulum" in controller_options()["baseline"]
        host.choose(ControllerChoice("baseline", "pendulum", adaptation=False))
        st.calibrations.select(calib)
        assert host.status().controller == "baseline/pendulum"
        st.open_vehicle()
        entry = st.store.add_profile("hover", hold_s=1.0)
        st.store.select(entry.entry_id)
        wait_until(lambda: host.arm_check().ok, 60.0, lambda: f"arming: {host.arm_check()}")
        summary = host.arm_check().summary
        assert "with baseline/pendulum (adaptation off)" in summary and calib.name in summary
        host.arm(confirmed=True)
        host.start()
        wait_until(lambda: host.status().state in ("DISARMED", "ABORTED"), 60.0, "the end")
        log: Path = wait_until(lambda: st.recording.last_path, 10.0, "the flight log closed")
    finally:
        st.close()
    meta, atts = _log(log)
    config = meta["config"]
    assert config["controller"] == "baseline"
    assert config["gain_set"] == "pendulum"
    assert json.loads(config["adaptation"]) is False
    assert config["calibration_file"] == str(calib)
    shipped = (GAINS_DIR / "pendulum.toml").read_bytes()
    assert config["gain_set_sha256"] == hashlib.sha256(shipped).hexdigest()
    assert atts["gain_set.toml"] == shipped
    assert meta["calibration"]["sha256"] == hashlib.sha256(calib.read_bytes()).hexdigest()
    assert meta["calibration"]["rig"] == "page-pick"
    assert atts["calibration.json"] == calib.read_bytes()


def test_default_is_stored_as_the_gain_set_it_flies(tmp_path: Path) -> None:
    from flight.runner.session import prepare_flight

    st = Station(StationConfig(record_dir=tmp_path / "flights"))
    try:
        st.host.choose(ControllerChoice("baseline", "default"))
        assert st.host.choice.gain_set == "hover"
        assert st.host.status().controller == "baseline/hover"
        entry = st.store.add_profile("hover", hold_s=1.0)
        flight = prepare_flight(st.host.flight_request(entry))  # what Arm assembles
        assert flight.metadata["config"]["gain_set"] == "hover"
        assert flight.metadata["config"]["controller"] == "baseline"
    finally:
        st.close()
