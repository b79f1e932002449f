"""Controller host and vehicle connection on the real simulated vehicle (MAVLink over loopback)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from gcs_helpers import wait_until

from flight.errors import SafetyError
from groundstation.services.controller_host import ControllerChoice, controller_options
from groundstation.services.errors import ActionRefused
from groundstation.services.station import Station, StationConfig
from groundstation.services.trajectories import TrajectoryStore

pytestmark = pytest.mark.slow


@pytest.fixture
def station(tmp_path: Path) -> Iterator[Station]:
    st = Station(StationConfig(record_dir=tmp_path / "flights"))
    st.open_vehicle()
    try:
        yield st
    finally:
        st.close()


def _select_short_hover(st: Station) -> None:
    entry = st.store.add_profile("hover", hold_s=1.0)
    st.store.select(entry.entry_id)
    wait_until(
        lambda: st.host.arm_check().ok, 10.0, lambda: f"arming allowed: {st.host.arm_check()}"
    )


def test_health_and_telemetry_of_the_simulated_vehicle(station: Station) -> None:
    h = station.connection.health_view()
    assert h.connected and not h.armed and h.prearm_ok and h.heartbeat_age_s < 2.0
    assert 20.0 < h.battery_v < 26.0  # 6S pack
    wait_until(lambda: len(station.history) > 10, 5.0, "telemetry samples")
    s = station.history.series(None, 1000)
    assert np.isnan(s.commanded).all()  # nothing commanded without a flight
    assert np.all(np.abs(s.measured[:, 2]) < 0.05)  # resting on the ground
    # standing nose up: phi and psi near 0, theta near 90 deg, without the +-180 deg jumps the
    # Euler angles of the body show there on estimator noise
    assert np.all(np.abs(s.measured[:, [3, 5]]) < np.radians(3.0))
    assert np.all(np.abs(s.measured[:, 4] - np.pi / 2) < np.radians(3.0))


def test_arming_needs_confirmation_trajectory_and_no_flight(station: Station) -> None:
    host = station.host
    wait_until(lambda: station.connection.health().prearm_ok, 10.0, "pre-arm ok")
    # the built-in hover profile is selected from the start
    default = station.store.selected
    assert default is not None and default.name == "hover" and default.params == {}
    store, host.store = host.store, TrajectoryStore()  # nothing loaded at all
    check = host.arm_check()
    assert not check.ok and "no trajectory selected" in check.problems
    with pytest.raises(ActionRefused, match="no trajectory selected"):
        host.arm(confirmed=True)
    host.store = store
    _select_short_hover(station)
    with pytest.raises(SafetyError, match="explicit confirmation"):
        host.arm(confirmed=False)
    with pytest.raises(ActionRefused, match="no flight armed"):
        host.start()
    assert not station.connection.health().armed


def test_hover_flight_records_commanded_and_measured(station: Station) -> None:
    assert set(controller_options()) >= {"mrac", "baseline"}
    _select_short_hover(station)
    station.host.choose(ControllerChoice("baseline", "default"))
    station.host.arm(confirmed=True)
    assert station.connection.health().armed
    station.host.start()
    wait_until(
        lambda: station.host.status().state in ("DISARMED", "ABORTED"), 30.0, "the flight to end"
    )
    status = station.host.status()
    assert status.state == "DISARMED", status.reason
    assert not station.connection.health().armed
    s = station.history.series(None, 5000)
    flown = ~np.isnan(s.commanded[:, 2])
    assert flown.sum() > 100  # 50 Hz over several seconds
    meas_z, cmd_z = s.channel("z")
    assert cmd_z[flown].min() == pytest.approx(-1.0, abs=0.02)  # commanded 1 m up
    assert meas_z[flown].min() < -0.8  # and it climbed
    assert np.nanmax(np.abs(meas_z[flown] - cmd_z[flown])) < 0.4
    # the recording was closed and reads back with the flight on it
    path = wait_until(lambda: station.recording.last_path, 5.0, "the log to close")
    from flight.log import read_log

    log = read_log(path)
    assert log.duration_s > 4.0
    titles = [n.title for n in station.notices.recent()]
    assert titles[-1] == "Flight ended"
    # after a flight the disarmed vehicle sits in OFFBOARD; the host returns it to HOLD so
    # PX4's pre-arm passes again and a second flight can be armed
    _select_short_hover(station)
    station.host.arm(confirmed=True)
    station.host.start()
    wait_until(lambda: station.host.status().state in ("DISARMED", "ABORTED"), 30.0, "the end")
    assert station.host.status().state == "DISARMED", station.host.status().reason


def test_emergency_stop_mid_flight_disarms(station: Station) -> None:
    _select_short_hover(station)
    station.host.choose(ControllerChoice("baseline", "default"))
    station.host.arm(confirmed=True)
    station.host.start()
    wait_until(lambda: station.host.status().state == "RUNNING", 10.0, "the runner to fly")
    wait_until(lambda: station.connection.latest().est.pos_ned_m[2] < -0.2, 10.0, "lift-off")
    text = station.host.emergency_stop()
    assert "runner stopped" in text and "force-disarmed" in text
    wait_until(lambda: not station.connection.health().armed, 5.0, "the vehicle to disarm")
    wait_until(lambda: station.host.status().state == "ABORTED", 5.0, "the runner to abort")
    assert "EMERGENCY STOP" in station.host.status().reason


def test_run_follows_a_vehicle_that_disarmed_itself_before_start(station: Station) -> None:
    """Armed, Start not pressed: the vehicle disarms itself (COM_DISARM_PRFLT); the run ends
    (zero, disarm) instead of staying ARMED, and the next Arm is accepted."""
    host = station.host
    station.connection.vehicle.set_param("COM_DISARM_PRFLT", 2.0)
    _select_short_hover(station)
    host.choose(ControllerChoice("baseline", "default"))
    host.arm(confirmed=True)
    assert host.status().state == "ARMED"
    wait_until(lambda: not station.connection.health().armed, 10.0, "the vehicle to disarm itself")
    wait_until(
        lambda: host.status().state != "ARMED", 5.0, lambda: f"the run to end: {host.status()}"
    )
    s = host.status()
    assert s.state == "ABORTED" and "disarmed itself" in s.reason, s
    wait_until(lambda: host.arm_check().ok, 10.0, lambda: f"arming allowed: {host.arm_check()}")
    host.arm(confirmed=True)
    assert station.connection.health().armed and host.status().state == "ARMED"
    host.stop()
    wait_until(lambda: not station.connection.health().armed, 5.0, "disarmed after stop")
