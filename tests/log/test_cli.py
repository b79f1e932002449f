"""``qrbp log`` as a user runs it (subprocesses): JSON contract, plots, export, bad files."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from flight.log.recorder import Recorder

ROOT = Path(__file__).resolve().parents[2]
HOVER = Path("acsl_flight_logs/2024_07_23/flight_run_13_58_09")


def qrbp(*args: str | Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "qrbp", "log", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )


@pytest.fixture(scope="module")
def small_mcap(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("cli") / "run.mcap"
    with Recorder(path, "bench", {"config": {"plan": "sweep"}}, {}) as rec:
        for i in range(400):
            t = i * 0.01
            rec.write("/state", t, {"pos_ned_m": [0.0, 0.0, -t], "q_wxyz": [1.0, 0.0, 0.0, 0.0]})
            rec.write("/reference", t, {"pos_ned_m": [0.0, 0.0, -t - 0.01]})
            rec.write("/bench/step", t, {"thrust_n": 2.0 * t, "throttle": t / 4})
    return path


def test_info_json_contract(data_dir: Path) -> None:
    proc = qrbp("info", data_dir / HOVER, "--json")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1
    info = json.loads(lines[0])
    assert info["format"] == "acsl"
    assert info["channels"] == ["controller", "mocap"]
    assert info["duration_s"] == pytest.approx(25.82, abs=0.01)
    assert 100 * info["tracking_rms_m"]["x"] == pytest.approx(2.4, abs=0.1)
    assert info["rates_hz"]["controller"] == pytest.approx(100.0, rel=0.01)


def test_info_mcap_text_and_json(small_mcap: Path) -> None:
    info = json.loads(qrbp("info", small_mcap, "--json").stdout)
    assert info["format"] == "qrbp-mcap"
    assert info["tracking_rms_m"]["z"] == pytest.approx(0.01, abs=1e-9)
    assert info["recording"]["kind"] == "bench"
    text = qrbp("info", small_mcap)
    assert text.returncode == 0 and "/bench/step" in text.stdout


@pytest.mark.slow
def test_plot_presets(data_dir: Path, small_mcap: Path, tmp_path: Path) -> None:
    cases = [
        (data_dir / HOVER, "flight", "hover.png"),
        (data_dir / "ulog/sample_px4_events.ulg", "flight", "review.html"),
        (data_dir / "ulog/sample_log_small.ulg", "attitude", "att.png"),
        (small_mcap, "bench", "bench.png"),
    ]
    for src, preset, name in cases:
        out = tmp_path / name
        proc = qrbp("plot", src, "--preset", preset, "--out", out)
        assert proc.returncode == 0, proc.stderr
        head = out.read_bytes()[:16]
        assert (
            head.startswith(b"\x89PNG")
            if name.endswith(".png")
            else b"<html" in out.read_bytes()[:200]
        )


@pytest.mark.slow
def test_export_csv_and_parquet(small_mcap: Path, tmp_path: Path) -> None:
    import pandas as pd

    assert qrbp("export", small_mcap, "--csv", tmp_path / "csv").returncode == 0
    frame = pd.read_csv(tmp_path / "csv" / "bench__step.csv", index_col="t_s")
    assert len(frame) == 400 and frame["thrust_n"].iloc[-1] == pytest.approx(2 * 3.99)
    assert (tmp_path / "csv" / "normalized_position.csv").is_file()
    assert qrbp("export", small_mcap, "--parquet", tmp_path / "pq").returncode == 0
    assert len(pd.read_parquet(tmp_path / "pq" / "state.parquet")) == 400


@pytest.mark.slow
def test_compare_json_and_overlay(data_dir: Path, tmp_path: Path) -> None:
    a = data_dir / HOVER
    b = data_dir / "acsl_flight_logs/2024_07_25/flight_run_21_08_05"
    proc = qrbp("compare", a, b, "--json", "--out", tmp_path / "overlay.png")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    x = result["metrics"]["tracking_rms_x_m"]
    assert x["a"] == pytest.approx(0.0244, abs=1e-3) and x["diff"] == pytest.approx(x["b"] - x["a"])
    assert "KI_translational" in result["parameters_changed"]  # 1.8 -> 1.9
    assert (tmp_path / "overlay.png").stat().st_size > 10_000


def _bad_files(tmp: Path, data_root: Path, good_mcap: Path) -> dict[str, Path]:
    files = {}
    files["empty"] = tmp / "empty.mcap"
    files["empty"].write_bytes(b"")
    files["random"] = tmp / "random.ulg"
    files["random"].write_bytes(bytes(range(256)) * 40)
    files["text"] = tmp / "notes.log"
    files["text"].write_text("hello\nworld\n")
    files["mcap_header_only"] = tmp / "header.mcap"
    files["mcap_header_only"].write_bytes(good_mcap.read_bytes()[:40])
    data = bytearray(good_mcap.read_bytes())
    data[len(data) // 2] ^= 0x5A
    files["mcap_corrupted"] = tmp / "corrupt.mcap"
    files["mcap_corrupted"].write_bytes(bytes(data))
    files["ulog_truncated"] = tmp / "cut.ulg"
    files["ulog_truncated"].write_bytes(
        (data_root / "ulog/sample_px4_events.ulg").read_bytes()[:300]
    )
    files["lab_header_only"] = tmp / "controller_log.log"
    files["lab_header_only"].write_bytes(
        (data_root / HOVER / "mocap_log.log").read_bytes().splitlines()[0] + b"\n"
    )
    files["missing"] = tmp / "does_not_exist.mcap"
    return files


@pytest.mark.slow
def test_bad_files_give_one_line_error(data_dir: Path, small_mcap: Path, tmp_path: Path) -> None:
    for kind, path in _bad_files(tmp_path, data_dir, small_mcap).items():
        proc = qrbp("info", path, "--json")
        err = proc.stderr.strip()
        assert proc.returncode == 2, (kind, proc.stdout, err)
        assert "Traceback" not in proc.stderr, (kind, err)
        assert len(err.splitlines()) == 1, (kind, err)
        assert re.match(r"qrbp( log info)?: error: ", err) and path.name in err, (kind, err)
        assert proc.stdout == "", kind
