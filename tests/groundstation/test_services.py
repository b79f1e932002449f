"""Ground-station services without a browser: control ownership, history, trajectories, recording."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np
import pytest

from flight.errors import ConfigError, QrbpError
from groundstation.services.errors import ActionRefused, ControlBusy, NotInControl
from groundstation.services.notifications import Level, NotificationCenter
from groundstation.services.recording import RecordingControl
from groundstation.services.session import ControlSession
from groundstation.services.telemetry import TelemetryHistory
from groundstation.services.trajectories import FlightArea, TrajectoryStore

# ------------------------------------------------------------------------------ control session


def test_one_holder_must_release_before_another_takes() -> None:
    s = ControlSession()
    s.join(1)
    s.join(2)
    with pytest.raises(NotInControl, match="take control first"):
        s.require(1, "arm")
    s.take(1)
    s.require(1, "arm")
    with pytest.raises(NotInControl, match=r"'arm' refused: browser #1 holds control"):
        s.require(2, "arm")
    with pytest.raises(ControlBusy, match="must release control"):
        s.take(2)
    with pytest.raises(NotInControl):
        s.release(2)
    s.release(1)
    s.take(2)
    assert s.state().holder == 2
    assert s.state().describe_for(1).startswith("Browser #2 holds control")
    assert isinstance(ControlBusy("x"), QrbpError)


def test_disconnect_releases_control_and_listeners_hear_it() -> None:
    s = ControlSession()
    seen = []
    s.on_change(lambda st: seen.append(st.holder))
    s.join(7)
    s.take(7)
    s.leave(7)
    assert s.state().holder is None
    assert s.state().clients == ()
    assert seen == [None, 7, None]


def test_take_is_atomic_under_contention() -> None:
    s = ControlSession()
    winners = []
    barrier = threading.Barrier(8)

    def grab(cid: int) -> None:
        barrier.wait()
        try:
            s.take(cid)
            winners.append(cid)
        except ControlBusy:
            pass

    threads = [threading.Thread(target=grab, args=(i,)) for i in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(winners) == 1 and s.state().holder == winners[0]


# ------------------------------------------------------------------------------ notifications


def test_notifications_are_bounded_and_pushed() -> None:
    n = NotificationCenter(capacity=3)
    got = []
    n.subscribe(got.append)
    for i in range(5):
        n.info(f"t{i}")
    n.error("bad", "body", client_id=4)
    assert [x.title for x in n.recent()] == ["t3", "t4", "bad"]
    assert got[-1].level is Level.ERROR and got[-1].client_id == 4
    assert len(got) == 6


# ------------------------------------------------------------------------------ telemetry history


def _feed(h: TelemetryHistory, t_end_s: float, rate_hz: float) -> None:
    for t in np.arange(0.0, t_end_s, 1.0 / rate_hz):
        h.append(float(t), np.array([t, 0, -1, 0, 0, 0]), np.array([t + 0.1, 0, -1, 0, 0, np.nan]))


def test_history_thins_at_the_source() -> None:
    h = TelemetryHistory(recent_s=60, min_interval_s=0.02, capacity=10_000)
    _feed(h, 10.0, 2000.0)  # 20,000 samples offered
    assert 495 <= len(h) <= 501  # 50 Hz kept
    s = h.series(window_s=None, max_points=10_000)
    assert np.all(np.diff(s.t_s) > 0.019)  # on a 50 Hz grid (one offered sample of jitter)
    assert np.mean(np.diff(s.t_s)) == pytest.approx(0.02, rel=1e-3)
    meas, cmd = s.channel("x")
    np.testing.assert_allclose(cmd - meas, 0.1)
    assert np.isnan(s.channel("yaw")[1]).all()


def test_history_is_bounded_for_long_flights() -> None:
    h = TelemetryHistory(recent_s=30, min_interval_s=0.02, capacity=1000)
    _feed(h, 3600.0, 100.0)  # one hour at 100 Hz
    assert len(h) <= 1000
    whole = h.series(window_s=None, max_points=300)
    assert len(whole) == 300
    assert whole.t_s[0] == 0.0 and whole.t_s[-1] > 3590  # spans the whole flight
    recent = h.series(window_s=30.0, max_points=300)
    assert len(recent) <= 300
    assert recent.t_s[-1] - recent.t_s[0] == pytest.approx(30.0, abs=0.2)
    assert recent.t_s[-1] > 3599.9
    assert h.trail(100).shape == (100, 3)


def test_history_window_longer_than_recent_uses_whole_buffer() -> None:
    h = TelemetryHistory(recent_s=10, min_interval_s=0.02, capacity=5000)
    _feed(h, 100.0, 50.0)
    s = h.series(window_s=60.0, max_points=5000)
    assert s.t_s[-1] - s.t_s[0] == pytest.approx(60.0, abs=0.1)
    rev = h.revision
    h.append(50.0, np.zeros(6))  # older than the last kept: thinned away
    assert h.revision == rev
    h.clear()
    assert len(h.series()) == 0


# ------------------------------------------------------------------------------ trajectory store


def test_store_profiles_and_uploads(data_dir: Path) -> None:
    store = TrajectoryStore(preview_points=100)
    hover = store.add_profile("hover", altitude_m=1.5)
    assert hover.kind == "profile" and "1.50 m high" in hover.summary
    assert hover.preview_ned_m.shape == (100, 3)
    assert hover.preview_ned_m[:, 2].min() == pytest.approx(-1.5)
    data = (data_dir / "acsl_trajectories/forward_trajectory_0p5.json").read_bytes()
    fwd = store.upload("forward_trajectory_0p5.json", data)
    assert fwd.kind == "file" and fwd.trajectory.duration_s == pytest.approx(4.2)
    assert store.selected is None
    store.select(fwd.entry_id)
    assert store.selected is fwd
    assert [e.entry_id for e in store.entries()] == [hover.entry_id, fwd.entry_id]
    assert "hover" in store.profiles() and "forward" in store.profiles()
    with pytest.raises(ConfigError, match="no trajectory #99"):
        store.select(99)


def test_store_refuses_bad_files_with_the_readers_message() -> None:
    store = TrajectoryStore()
    with pytest.raises(ConfigError, match=r"bad\.csv: line 1: missing frame header"):
        store.upload("bad.csv", b"t_s,x_m,y_m,z_m\n0,0,0,0\n")
    with pytest.raises(ConfigError, match="unknown trajectory file type"):
        store.upload("notes.txt", b"hello")
    assert store.entries() == []


def test_store_enforces_the_flight_area() -> None:
    store = TrajectoryStore(area=FlightArea(max_altitude_m=2.0, max_horizontal_m=5.0))
    with pytest.raises(ConfigError, match=r"t = 4\.0\d s: z: above the ceiling: altitude 2\.0\d* m "
                       r"exceeds the ceiling 2 m"):  # fmt: skip
        store.add_profile("hover", altitude_m=3.0)
    with pytest.raises(ConfigError, match=r"t = 7\.0\d s: x-y: distance from home 6 m exceeds"):
        store.add_profile("forward")
    below = "# frame: NED\nt_s,x_m,y_m,z_m\n0,0,0,0\n20,0,0,1\n"
    with pytest.raises(ConfigError, match=r"under\.csv: t = \d\.\d\d s: z: below the ground"):
        store.upload("under.csv", below.encode())
    fast = "# frame: NED\nt_s,x_m,y_m,z_m\n0,0,0,0\n1,0,4,-1\n"
    with pytest.raises(ConfigError, match=r"x-y: horizontal speed .* m/s exceeds the limit 3 m/s"):
        TrajectoryStore(area=FlightArea(max_speed_m_s=3.0)).upload("fast.csv", fast.encode())
    assert store.entries() == []


def test_store_refuses_huge_uploads() -> None:
    with pytest.raises(ConfigError, match="expected at most"):
        TrajectoryStore().upload("big.json", b" " * (6 * 1024 * 1024))


# ------------------------------------------------------------------------------ recording


def test_recording_switch_and_file(tmp_path: Path) -> None:
    rec = RecordingControl(tmp_path / "flights", enabled=False)
    assert rec.open("hover", {}, {}) is None
    rec.set_enabled(True)
    r = rec.open("hover alt=1", {"config": {"controller": "mrac"}}, {})
    assert r is not None and rec.active_path is not None
    with pytest.raises(ActionRefused, match="in progress"):
        rec.set_enabled(False)
    with pytest.raises(ActionRefused, match="already open"):
        rec.open("again", {}, {})
    r.write("/state", 0.0, {"pos_ned_m": [0.0, 0.0, -1.0]})
    path = rec.close()
    assert path is not None and path.name.endswith("-hover_alt_1.mcap")
    assert rec.close() is None and rec.last_path == path
    from mcap.reader import make_reader

    with path.open("rb") as f:
        msgs = list(make_reader(f).iter_messages())
    assert [
        (c.topic, json.loads(m.data)["pos_ned_m"]) for _, c, m in msgs if c.topic == "/state"
    ] == [("/state", [0.0, 0.0, -1.0])]


# ------------------------------------------------------------------------------ logs overlay


def test_overlay_keeps_both_series_vertices_on_one_axis() -> None:
    from groundstation.panels.logs import overlay_arrays
    from groundstation.services.log_library import SeriesData

    a = SeriesData(
        "a", "/state", "z", np.array([0.0, 1.0, 2.0]), np.array([0.0, 5.0, 0.0]), "minmax", 3
    )
    b = SeriesData(
        "b", "/state", "z", np.array([0.5, 1.5, 3.0]), np.array([1.0, -4.0, 1.0]), "minmax", 3
    )
    t, ya, yb = overlay_arrays(a, b)
    np.testing.assert_array_equal(t, [0.0, 0.5, 1.0, 1.5, 2.0, 3.0])
    assert np.nanmax(ya) == 5.0 and np.nanmin(yb) == -4.0  # peaks of both survive the merge
    assert np.isnan(ya[-1]) and np.isnan(yb[0])  # outside its own span: no value


def test_refused_realtime_priority_becomes_one_warning_per_flight(tmp_path: Path) -> None:
    from types import SimpleNamespace

    from groundstation.services.notifications import Level
    from groundstation.services.station import Station, StationConfig

    station = Station(StationConfig(record_dir=tmp_path, realtime_priority=50))
    assert station.host.realtime_priority == 50
    host = station.host
    host._runner = SimpleNamespace(realtime_refused="real-time priority 50 refused: EPERM")
    for _ in range(3):  # every tick of the flight asks; one notice
        host._report_priority_refusal()
    warnings = [n for n in station.notices.recent() if n.level is Level.WARNING]
    assert len(warnings) == 1 and "refused: EPERM" in warnings[0].body
    host._runner = SimpleNamespace(realtime_refused="real-time priority 50 refused: EPERM")
    host._report_priority_refusal()  # the next flight's runner: told again
    assert len([n for n in station.notices.recent() if n.level is Level.WARNING]) == 2
