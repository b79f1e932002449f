"""qrbp's MCAP files against an independent reader (npm @mcap/core), truncation and SIGKILL."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from flight.errors import LogFormatError
from flight.log import read_log
from flight.log.recorder import Recorder
from tests.log._node import node_check

N_TICKS = 3000  # 30 s at 100 Hz


def _record_flight(path: Path, chunk_bytes: int = 64 * 1024) -> dict[str, int]:
    """A flight-like recording with every channel kind; returns messages written per topic."""
    rng = np.random.default_rng(1)
    counts: dict[str, int] = {}
    meta = {"config": {"controller": "mrac", "rate_hz": 100}, "calibration": {"k_t": [1.0, 2.0]}}
    with Recorder(
        path, "flight", meta, {"gains.toml": b"[hover]\nkp = 1.0\n"}, chunk_bytes=chunk_bytes
    ) as rec:
        for i in range(N_TICKS):
            t = i * 0.01
            pos = [np.sin(t), 0.1 * rng.normal(), -1.0 + 0.01 * rng.normal()]
            q = [1.0, 0.01 * rng.normal(), 0.01 * rng.normal(), 0.0]
            rec.write(
                "/state",
                t,
                {
                    "pos_ned_m": pos,
                    "vel_ned_m_s": [0.0, 0.0, 0.0],
                    "q_wxyz": q,
                    "omega_frd_rad_s": list(rng.normal(size=3)),
                },
            )
            rec.write(
                "/reference",
                t,
                {
                    "pos_ned_m": [np.sin(t), 0.0, -1.0],
                    "vel_ned_m_s": [0.0, 0.0, 0.0],
                    "yaw_rad": 0.0,
                },
            )
            rec.write(
                "/command", t, {"u": list(rng.uniform(size=4)), "motors": list(rng.uniform(size=4))}
            )
            rec.write(
                "/controller",
                t,
                {"gain_norm": float(i), "saturated": bool(i % 7 == 0), "note": "ok"},
            )
            rec.write_pose(t, pos, q)
            if i % 500 == 0:
                rec.write("/mode", t, {"mode": "OFFBOARD" if i else "POSCTL"})
        for topic in ("/state", "/reference", "/command", "/controller", "/pose"):
            counts[topic] = N_TICKS
        counts["/mode"] = N_TICKS // 500
    return counts


@pytest.fixture(scope="module")
def flight_file(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, int]]:
    path = tmp_path_factory.mktemp("rec") / "flight.mcap"
    return path, _record_flight(path)


def test_independent_reader_reads_recorder_file(flight_file: tuple[Path, dict[str, int]]) -> None:
    path, counts = flight_file
    report = node_check(path)
    assert report["ok"] and report["complete"], report
    assert report["topics"] == counts
    total = sum(counts.values())
    assert report["message_count"] == report["indexed_message_count"] == total
    assert report["statistics_message_count"] == total
    assert report["schemas"]["/pose"] == "foxglove.PoseInFrame"
    assert report["attachments"] == ["gains.toml"]
    assert set(report["metadata"]) == {"qrbp", "config", "calibration", "qrbp.index"}


def test_python_reader_agrees(flight_file: tuple[Path, dict[str, int]]) -> None:
    path, counts = flight_file
    log = read_log(path)
    assert log.format == "qrbp-mcap" and log.recovery.complete
    assert {t: len(log.topics[t]) for t in log.topics} == counts
    assert log.duration_s == pytest.approx((N_TICKS - 1) * 0.01)
    state = log.topics["/state"]
    assert state["pos_ned_m[0]"].to_numpy() == pytest.approx(
        np.sin(state.index.to_numpy()), abs=1e-12
    )
    assert log.topics["/controller"]["note"].iloc[0] == "ok"
    assert log.topics["/pose"]["pose.position.x"].iloc[100] == pytest.approx(np.sin(1.0))
    assert log.metadata["config"]["rate_hz"] == 100
    assert log.metadata["attachments"]["gains.toml"].startswith(b"[hover]")
    pos = log.normalized("position")
    assert list(pos.columns) == ["x_m", "y_m", "z_m"]
    assert log.normalized("mode")["mode"].iloc[-1] == "OFFBOARD"


def test_corrupted_byte_detected_by_both_readers(
    flight_file: tuple[Path, dict[str, int]], tmp_path: Path
) -> None:
    path, _ = flight_file
    data = bytearray(path.read_bytes())
    data[len(data) // 3] ^= 0xFF  # inside a chunk's compressed data
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    assert node_check(bad)["ok"] is False
    with pytest.raises(LogFormatError, match="bad.mcap"):
        read_log(bad)


@pytest.mark.parametrize("fraction", [0.35, 0.8, 0.999])
def test_truncated_copy_recovers_up_to_last_chunk(
    flight_file: tuple[Path, dict[str, int]], tmp_path: Path, fraction: float
) -> None:
    path, counts = flight_file
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * fraction)])
    log = read_log(cut)
    assert not log.recovery.complete
    independent = node_check(cut)  # linear read of the same prefix by @mcap/core
    assert independent["ok"] and not independent["complete"]
    recovered = {t: len(log.topics[t]) for t in log.topics}
    assert recovered == {t: n for t, n in independent["topics"].items()}
    assert log.recovery.messages == independent["message_count"]
    # the loss is at most the chunk being written: 64 KiB of ~100-byte messages, < 1000 messages
    written_before_cut = sum(counts.values()) * fraction
    assert log.recovery.messages > written_before_cut - 1500
    state = log.topics["/state"]  # recovered rows equal the original's first rows
    full = read_log(path).topics["/state"]
    assert np.array_equal(state.to_numpy(), full.iloc[: len(state)].to_numpy())


CHILD = textwrap.dedent(
    """
    import sys, time
    from flight.log.recorder import Recorder
    rec = Recorder(sys.argv[1], "flight", {"config": {"rate_hz": 100}}, {}, chunk_bytes=16 * 1024)
    last = 0
    i = 0
    while True:
        rec.write("/state", i * 0.01, {"pos_ned_m": [i * 1e-3, 0.0, -1.0], "k": float(i)})
        i += 1
        if rec.bytes_written != last:  # a chunk reached the OS: everything written so far is safe
            last = rec.bytes_written
            print(rec.message_count, flush=True)
        if i % 50 == 0:
            time.sleep(0.001)
    """
)


@pytest.mark.slow
def test_sigkilled_writer_loses_at_most_the_last_chunk(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    proc = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path)],
        stdout=subprocess.PIPE,
        text=True,
        cwd=Path(__file__).resolve().parents[2],
    )
    safe = []
    try:
        assert proc.stdout is not None
        while len(safe) < 8:
            line = proc.stdout.readline()
            assert line, "writer exited early"
            safe.append(int(line))
    finally:
        proc.kill()  # SIGKILL: no close(), no summary, chunk in progress lost
        proc.wait(timeout=10)
    log = read_log(path)
    assert not log.recovery.complete
    n = len(log.topics["/state"])
    assert n >= safe[-1]  # everything up to the last flushed chunk is back
    assert n == node_check(path)["message_count"]
    k = log.topics["/state"]["k"].to_numpy()
    assert np.array_equal(k, np.arange(n, dtype=float))  # in order, no holes


def test_foreign_file_without_indexes_and_corrupted_cut(tmp_path: Path) -> None:
    """Other writers may skip message/chunk indexes; a cut file with a bad chunk is an error."""
    import json

    from mcap.writer import IndexType, Writer

    path = tmp_path / "foreign.mcap"
    with path.open("wb") as fh:
        writer = Writer(fh, index_types=IndexType.NONE, chunk_size=2000)
        writer.start()
        sid = writer.register_schema("x", "jsonschema", b'{"type":"object"}')
        cid = writer.register_channel("/foo", "json", sid)
        for i in range(500):  # Unix-epoch times, as foreign files carry
            writer.add_message(
                cid, 10**18 + i * 10**7, json.dumps({"a": i, "s": "x"}).encode(), 10**18 + i * 10**7
            )
        writer.finish()
    log = read_log(path)
    assert log.format == "mcap" and log.recovery.complete
    foo = log.topics["/foo"]
    assert len(foo) == 500 == node_check(path)["message_count"]
    assert foo["a"].iloc[-1] == 499 and foo.index[1] == pytest.approx(
        0.01
    )  # from the first message
    cut = bytearray(path.read_bytes())[:5000]
    cut[3000] ^= 0xFF
    bad = tmp_path / "badcut.mcap"
    bad.write_bytes(bytes(cut))
    with pytest.raises(LogFormatError, match="badcut.mcap"):
        read_log(bad)
