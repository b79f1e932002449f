"""Recorder: files read back with the mcap library, schema, metadata, attachments, NaN."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from flight.log.recorder import Recorder


def _read_all(path: Path) -> tuple[list[tuple[str, int, dict]], object]:
    with path.open("rb") as fh:
        reader = make_reader(fh)
        msgs = [
            (ch.topic, m.log_time, json.loads(m.data))
            for _sch, ch, m in reader.iter_messages(log_time_order=False)
        ]
        return msgs, reader.get_summary()


def test_write_read_back(tmp_path: Path) -> None:
    path = tmp_path / "run.mcap"
    meta = {"config": {"rate_hz": 100, "name": "hover"}, "calibration": {"k": [1.0, 2.0]}}
    with Recorder(path, "flight", meta, {"gains.toml": b"kp = 1.0\n"}) as rec:
        for i in range(250):
            rec.write("/state", i * 0.01, {"pos_ned_m": [i, 0.0, -1.0], "mode": "OFFBOARD"})
        rec.write_pose(1.5, [1.0, 2.0, -3.0], [1.0, 0.0, 0.0, 0.0])
        rec.write("/controller", 0.5, {"gain": float("nan"), "flag": True})
    msgs, summary = _read_all(path)
    state = [m for m in msgs if m[0] == "/state"]
    assert len(state) == 250
    assert state[10][1] == 100_000_000  # log_time in ns since start
    assert state[10][2]["t_s"] == pytest.approx(0.1)
    assert state[10][2]["pos_ned_m"] == [10, 0.0, -1.0]
    ctrl = [m for m in msgs if m[0] == "/controller"][0][2]
    assert ctrl["gain"] is None and ctrl["flag"] is True  # NaN stored as JSON null
    pose = [m for m in msgs if m[0] == "/pose"][0][2]
    assert pose["pose"]["position"] == {"x": 1.0, "y": 2.0, "z": -3.0}
    assert pose["timestamp"] == {"sec": 1, "nsec": 500_000_000}
    schemas = {s.name: s for s in summary.schemas.values()}
    assert "foxglove.PoseInFrame" in schemas
    state_schema = json.loads(schemas["qrbp.state"].data)
    assert state_schema["properties"]["pos_ned_m"]["type"] == "array"
    assert state_schema["properties"]["mode"] == {"type": "string"}
    with path.open("rb") as fh:
        reader = make_reader(fh)
        metas = {m.name: m.metadata for m in reader.iter_metadata()}
        atts = {a.name: a.data for a in reader.iter_attachments()}
    assert metas["qrbp"]["kind"] == "flight"
    assert metas["qrbp"]["software_version"]
    assert json.loads(metas["config"]["rate_hz"]) == 100
    assert metas["config"]["name"] == "hover"
    assert atts == {"gains.toml": b"kp = 1.0\n"}


def test_write_many_matches_write(tmp_path: Path) -> None:
    n = 1000
    t = np.arange(n) * 0.01
    pos = np.random.default_rng(0).normal(size=(n, 3))
    with Recorder(tmp_path / "a.mcap", "bench", {}, {}) as rec:
        rec.write_many("/bench/step", t, {"pos": pos, "k": np.arange(n)})
    msgs, _ = _read_all(tmp_path / "a.mcap")
    assert len(msgs) == n
    assert msgs[7][2]["pos"] == pytest.approx(pos[7].tolist())
    assert msgs[7][2]["k"] == 7


def test_small_chunks_are_on_disk_before_close(tmp_path: Path) -> None:
    path = tmp_path / "live.mcap"
    rec = Recorder(path, "flight", {}, {}, chunk_bytes=4096)
    for i in range(2000):
        rec.write("/state", i * 0.01, {"x": math.sin(i), "y": float(i)})
    # not closed: finished chunks must already be in the file
    assert path.stat().st_size > 20_000
    assert rec.bytes_written == path.stat().st_size
    rec.close()
    rec.close()  # idempotent


def test_bad_records_rejected(tmp_path: Path) -> None:
    with Recorder(tmp_path / "b.mcap", "flight", {}, {}) as rec:
        with pytest.raises(TypeError, match="field 'd'"):
            rec.write("/x", 0.0, {"d": {"nested": 1}})
        with pytest.raises(ValueError, match="start with '/'"):
            rec.write("state", 0.0, {"a": 1.0})
        with pytest.raises(ValueError, match="t_s"):
            rec.write("/x", -1.0, {"a": 1.0})
