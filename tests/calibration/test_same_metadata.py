"""``qrbp fly`` and the ground station assemble a flight the same way: the same inputs (vehicle URL,
trajectory file, controller and gain set, calibration, rate) give the same log metadata records and
attachments, read back from the two MCAP files."""

from __future__ import annotations

import json
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader

from flight.errors import QrbpError
from groundstation.services.station import Station, StationConfig

from .conftest import SHORT_HOVER_CSV, qrbp

pytestmark = pytest.mark.slow

#: the ground station's embedded simulated vehicle, named as a URL qrbp fly accepts
EMBEDDED_SIM_URL = "sim:?stand=free&speed=1&seed=0"


def _records(path: Path) -> tuple[dict[str, dict[str, str]], dict[str, bytes]]:
    with path.open("rb") as fh:
        reader = make_reader(fh)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        atts = {a.name: a.data for a in reader.iter_attachments()}
    meta["qrbp"].pop("start_utc")  # when each flight started: the only record that must differ
    # the recorder's close-time index summarizes the recorded data, not the request
    meta.pop("qrbp.index", None)
    return meta, atts


def _wait(predicate: Any, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


@pytest.fixture
def station(tmp_path: Path, stand_calibration: Path) -> Iterator[Station]:
    st = Station(StationConfig(record_dir=tmp_path / "flights", calibration=stand_calibration))
    st.open_vehicle()
    try:
        yield st
    finally:
        st.close()


def _fly_from_the_station(st: Station, traj: Path) -> Path:
    st.store.select(st.store.upload(traj.name, traj.read_bytes()).entry_id)
    _wait(lambda: st.host.arm_check().ok, 15.0, f"arming allowed: {st.host.arm_check()}")
    st.host.arm(confirmed=True)
    st.host.start()
    _wait(lambda: st.host.status().state in ("DISARMED", "ABORTED"), 60.0, "the flight's end")
    # a watchdog abort on a loaded machine (late ticks) still ends disarmed with the log written;
    # what is compared here is what was recorded before arming
    assert not st.connection.health().armed
    # the log is closed by the host's end-of-flight thread, just after the runner's end
    _wait(lambda: st.recording.last_path is not None, 10.0, "the flight log closed")
    path = st.recording.last_path
    assert path is not None
    return path


def test_fly_and_ground_station_give_the_same_metadata(
    station: Station, stand_calibration: Path, tmp_path: Path
) -> None:
    traj = tmp_path / "short_hover.csv"
    traj.write_text(SHORT_HOVER_CSV)
    assert station.connection.url == EMBEDDED_SIM_URL
    gcs_log = _fly_from_the_station(station, traj)
    fly_log = tmp_path / "fly.mcap"
    r = qrbp(
        "fly", "--connect", EMBEDDED_SIM_URL, "--arm", "--trajectory", str(traj),
        "--controller", "mrac", "--gain-set", "hover", "--calibration", str(stand_calibration),
        "--out", str(fly_log), "--json",
    )  # fmt: skip
    assert r.returncode in (0, 1), r.stderr[-2000:]  # 1: flown, then aborted by the watchdog
    assert json.loads(r.stdout)["disarmed"] is True
    gcs_meta, gcs_atts = _records(gcs_log)
    fly_meta, fly_atts = _records(fly_log)
    assert set(fly_meta) == {"qrbp", "config", "calibration", "safety"}
    assert fly_meta == gcs_meta
    assert fly_atts == gcs_atts
    assert set(fly_atts) == {"short_hover.csv", "calibration.json", "config.json", "gain_set.toml"}
    assert fly_atts["calibration.json"] == stand_calibration.read_bytes()


def test_ground_station_refuses_a_calibration_that_folds_where_needed(
    station: Station, bad_calibration, tmp_path: Path
) -> None:
    from .test_refusals import _fold_u1_at_20_n

    entry = station.store.add_profile("hover", hold_s=1.0)
    station.store.select(entry.entry_id)
    station.calibrations.select(bad_calibration(_fold_u1_at_20_n))
    _wait(lambda: station.connection.health().prearm_ok, 10.0, "pre-arm ok")
    check = station.host.arm_check()
    assert not check.ok
    assert any("maps.U1: not monotonic over the needed thrust_n range" in p for p in check.problems)
    with pytest.raises(QrbpError, match="maps.U1: not monotonic"):
        station.host.arm(confirmed=True)
    assert not station.connection.health().armed
