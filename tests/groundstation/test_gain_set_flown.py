"""What the ground station is asked to fly is what it flies and logs: the gain set from
``qrbp gcs --gain-set`` (a name or a TOML file) reaches the flight session, the page keeps it, and
the MCAP metadata records it (the name, or the file's path and SHA-256; the exact bytes attached)."""

from __future__ import annotations

import hashlib
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from gcs_helpers import wait_until
from mcap.reader import make_reader

from flight.control.gains import GAINS_DIR
from groundstation.services.station import Station
from qrbp.cli import build_parser
from qrbp.commands.gcs import station_config

pytestmark = pytest.mark.slow


def _station(tmp_path: Path, *options: str) -> Station:
    """The station ``qrbp gcs OPTIONS`` builds, through the command's own parser."""
    args = build_parser("gcs").parse_args(
        ["gcs", "--record-dir", str(tmp_path / "flights"), *options]
    )
    return Station(station_config(args))


def _fly_short_hover(st: Station) -> Path:
    st.open_vehicle()
    entry = st.store.add_profile("hover", hold_s=1.0)
    st.store.select(entry.entry_id)
    wait_until(lambda: st.host.arm_check().ok, 60.0, lambda: f"arming: {st.host.arm_check()}")
    st.host.arm(confirmed=True)
    st.host.start()
    wait_until(lambda: st.host.status().state in ("DISARMED", "ABORTED"), 60.0, "the flight's end")
    assert not st.connection.health().armed
    # the log is closed by the host's end-of-flight thread, just after the runner's end
    path: Path = wait_until(lambda: st.recording.last_path, 10.0, "the flight log closed")
    return path


def _config_and_attachments(path: Path) -> tuple[dict[str, str], dict[str, bytes]]:
    with path.open("rb") as fh:
        reader = make_reader(fh)
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        atts = {a.name: a.data for a in reader.iter_attachments()}
    return meta["config"], atts


@pytest.fixture
def gain_file(tmp_path: Path) -> Path:
    """A gain set outside ``flight/control/gains`` (the hover set under another file name)."""
    path = tmp_path / "my gains" / "field_hover.toml"
    path.parent.mkdir()
    shutil.copy(GAINS_DIR / "hover.toml", path)
    with path.open("a", encoding="utf-8") as fh:
        fh.write("\n# field copy\n")  # other bytes than the shipped set: a different SHA-256
    return path


@pytest.fixture
def file_station(tmp_path: Path, gain_file: Path) -> Iterator[Station]:
    st = _station(tmp_path, "--gain-set", str(gain_file))
    try:
        yield st
    finally:
        st.close()


def test_gain_set_file_from_the_command_line_is_flown_and_logged(
    file_station: Station, gain_file: Path
) -> None:
    host = file_station.host
    assert host.choice.gain_set == str(gain_file.resolve())
    # the page's dropdown offers the file, so choosing "Use this controller" or arming keeps it
    assert str(gain_file.resolve()) in host.options()["mrac"]
    log = _fly_short_hover(file_station)
    config, atts = _config_and_attachments(log)
    assert config["controller"] == "mrac"
    assert config["gain_set"] == str(gain_file.resolve())
    assert config["gain_set_sha256"] == hashlib.sha256(gain_file.read_bytes()).hexdigest()
    assert atts["gain_set.toml"] == gain_file.read_bytes()


def test_named_gain_set_from_the_command_line_is_flown_and_logged(tmp_path: Path) -> None:
    st = _station(tmp_path, "--gain-set", "pendulum")
    try:
        assert st.host.choice.gain_set == "pendulum"
        log = _fly_short_hover(st)
    finally:
        st.close()
    config, atts = _config_and_attachments(log)
    shipped = (GAINS_DIR / "pendulum.toml").read_bytes()
    assert config["gain_set"] == "pendulum"
    assert config["gain_set_sha256"] == hashlib.sha256(shipped).hexdigest()
    assert atts["gain_set.toml"] == shipped
