"""The ground station's log-library service (the logs panel's back end)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flight.errors import LogFormatError
from flight.log.recorder import Recorder
from groundstation.services.log_library import LogLibrary, LogLibraryError

HOVER = Path("acsl_flight_logs/2024_07_23/flight_run_13_58_09")


@pytest.fixture()
def long_mcap(tmp_path: Path) -> Path:
    path = tmp_path / "long.mcap"
    n = 20_000
    t = np.arange(n) * 0.01 + 5.0
    z = -np.sin(t)
    z[12_345] = 7.0  # a spike that decimation must keep
    with Recorder(path, "simulation", {}, {}) as rec:
        rec.write_many("/state", t, {"pos_ned_m": np.column_stack([t, 0 * t, z])})
    return path


def test_open_list_series_zoom(long_mcap: Path) -> None:
    lib = LogLibrary()
    info = lib.open(long_mcap)
    assert info.format == "qrbp-mcap" and info.start_s == pytest.approx(5.0)
    chans = {c.name: c for c in lib.channels(info.log_id)}
    assert chans["/state"].count == 20_000 and "pos_ned_m[2]" in chans["/state"].columns
    assert "norm:position" in chans
    full = lib.series(info.log_id, "/state", "pos_ned_m[2]", max_points=400)
    assert len(full.t_s) <= 402 and full.source_points == 20_000 and 7.0 in full.values
    zoom = lib.series(info.log_id, "norm:position", "z_m", window_s=(100.0, 110.0), max_points=400)
    assert zoom.t_s[0] >= 100.0 and zoom.t_s[-1] <= 110.0 and zoom.source_points == 1001
    assert len(zoom.t_s) == 1001 or len(zoom.t_s) <= 402
    shape = lib.series(info.log_id, "/state", "pos_ned_m[2]", max_points=300, method="lttb")
    assert len(shape.t_s) == 300
    assert set(full.to_json()) >= {"t_s", "values", "method"}


def test_overlay_two_logs_from_their_starts(long_mcap: Path, data_dir: Path) -> None:
    lib = LogLibrary()
    a = lib.open(long_mcap).log_id
    b = lib.open(data_dir / HOVER).log_id
    sa, sb = lib.overlay(a, b, "norm:position", "z_m", max_points=500)
    assert sa.t_s[0] == pytest.approx(0.0) and sb.t_s[0] == pytest.approx(
        10.0116
    )  # lab: mocap starts at 0
    assert lib.summary(b)["tracking_rms_m"]["x"] == pytest.approx(0.0244, abs=1e-3)


def test_errors_are_one_line(tmp_path: Path, long_mcap: Path) -> None:
    lib = LogLibrary(max_open=1)
    bad = tmp_path / "bad.bin"
    bad.write_bytes(b"\x00" * 100)
    with pytest.raises(LogFormatError, match="bad.bin"):
        lib.open(bad)
    first = lib.open(long_mcap).log_id
    second = lib.open(long_mcap).log_id
    assert [i.log_id for i in lib.logs()] == [second]  # oldest closed at max_open
    with pytest.raises(LogLibraryError, match="not open"):
        lib.channels(first)
    with pytest.raises(LogLibraryError, match="no column"):
        lib.series(second, "/state", "nope")
    with pytest.raises(LogLibraryError, match="no channel"):
        lib.series(second, "/nothing", "x")
