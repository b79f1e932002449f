"""``qrbp bench fit`` of a log that holds only part of its run (a cut journal, a cut MCAP, the MCAP
of a resumed run) fails with ``failed: partial`` and exit 1 and writes nothing; with
``--allow-partial`` it writes the maps marked partial in the calibration file, which stays
readable, as files without the field do."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from flight.control.calibration_file import describe_calibration, read_calibration_file
from tests.bench.test_cli import ENV, GRID

# six thrust points: one lost still leaves enough for the quadratic U1 (degree + 2)
GRID_6 = [("0.2,0.3,0.4,0.5,0.6,0.8" if g == "0.2,0.4,0.6,0.8" else g) for g in GRID]

pytestmark = pytest.mark.slow


def qrbp(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "qrbp", *args], capture_output=True, text=True, timeout=240, env=ENV
    )


@pytest.fixture(scope="module")
def whole_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("whole") / "run"
    r = qrbp(
        "bench", "characterize", "--connect", "sim:", "--fast", "--out", str(out), "--json", *GRID_6
    )
    assert r.returncode == 0, r.stderr[-2000:]
    header = json.loads((out / "journal.jsonl").read_text().splitlines()[0])
    # the plan's samples per experiment: 6 thrust points, 5 per moment experiment
    assert header["expected_samples"] == {"thrust": 6, "mx": 5, "my": 5, "mz": 5}
    return out


def _cut_journal(run: Path, folder: Path, keep_samples: int) -> Path:
    """The journal up to its ``keep_samples``-th sample (a run cut there)."""
    lines = (run / "journal.jsonl").read_text().splitlines()
    kept, samples = [], 0
    for line in lines:
        if '"result":{' in line:
            samples += 1
            if samples > keep_samples:
                break
        kept.append(line)
    folder.mkdir()
    path = folder / "journal.jsonl"
    path.write_text("\n".join(kept) + '\n{"type":"step","ind')  # and a torn last line
    return path


def test_a_cut_journal_fails_as_partial(whole_run: Path, tmp_path: Path) -> None:
    journal = _cut_journal(whole_run, tmp_path / "cut", keep_samples=14)
    calib = tmp_path / "calib"
    r = qrbp("bench", "fit", str(journal), "--calib-root", str(calib), "--out", str(tmp_path))
    assert r.returncode == 1, r.stderr
    line = r.stdout.strip()
    assert line.startswith(f"{journal}: failed: partial: ")
    # 14 samples: thrust 6 of 6, mx 5 of 5, my 3 of 5, mz none
    assert "U3 from 3 of 5 samples; U4 not fitted (0 of 5 samples)" in line
    assert "U1" not in line.split("partial:")[1] and "Traceback" not in r.stderr
    assert not calib.exists()  # nothing written


def test_allow_partial_writes_the_maps_marked_partial(whole_run: Path, tmp_path: Path) -> None:
    journal = _cut_journal(whole_run, tmp_path / "cut", keep_samples=14)
    calib = tmp_path / "calib"
    r = qrbp("bench", "fit", str(journal), "--calib-root", str(calib), "--out", str(tmp_path),
             "--allow-partial", "--json")  # fmt: skip
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["status"] == "partial" and "U3 from 3 of 5 samples" in doc["reason"]
    assert doc["steps"] == 21 and doc["steps_done"] == 14
    written = json.loads(Path(doc["calib_file"]).read_text())
    assert written["partial"]["maps"] == {
        "U3": {"samples": 3, "expected": 5},
        "U4": {"samples": 0, "expected": 5},
    }
    # U3's 3 samples are too few for its cubic: left out, and said so; U4 had no sample
    assert sorted(written["maps"]) == ["U1", "U2"]
    assert "fit u3(moment_y_nm): 3 finite points, need at least 5" in doc["reason"]
    entry = describe_calibration(Path(doc["calib_file"]))
    assert entry.quality.startswith("unusable")  # four maps are needed to fly


def test_a_partial_file_with_every_map_is_readable_and_says_so(
    whole_run: Path, tmp_path: Path
) -> None:
    lines = (whole_run / "journal.jsonl").read_text().splitlines()
    first_sample = next(i for i, line in enumerate(lines) if '"result":{' in line)
    (tmp_path / "gap").mkdir()
    journal = tmp_path / "gap" / "journal.jsonl"  # one thrust sample lost: U1 from 5 of 6
    journal.write_text("\n".join(lines[:first_sample] + lines[first_sample + 1 :]) + "\n")
    r = qrbp("bench", "fit", str(journal), "--calib-root", str(tmp_path / "calib"),
             "--out", str(tmp_path), "--allow-partial", "--json")  # fmt: skip
    assert r.returncode == 0, r.stderr
    path = Path(json.loads(r.stdout)["calib_file"])
    cal = read_calibration_file(path)  # flyable: all four maps
    reason = cal.log_metadata()["partial"]
    assert reason.endswith("failed: partial: U1 from 5 of 6 samples")
    assert describe_calibration(path).quality == f"PARTIAL ({reason})"
    # a whole run's file, and every file written before the field, has none
    assert read_calibration_file().log_metadata()["partial"] == ""


def test_a_cut_mcap_fails_as_partial_and_points_to_the_journal(
    whole_run: Path, tmp_path: Path
) -> None:
    folder = tmp_path / "run"
    shutil.copytree(whole_run, folder)
    from bench.runlog import read_results

    log = folder / "run.mcap"
    data = log.read_bytes()
    for fraction in (0.5, 0.6, 0.4, 0.7, 0.3, 0.8, 0.2, 0.9):  # a cut that keeps some samples
        log.write_bytes(data[: int(len(data) * fraction)])
        try:
            if 0 < len(read_results(log)[0]) < 21:
                break
        except ValueError:  # no sample at all in this prefix
            continue
    else:
        pytest.fail("no prefix of the run log holds part of its samples")
    r = qrbp("bench", "fit", str(log), "--calib-root", str(tmp_path / "calib"), "--json",
             "--out", str(tmp_path))  # fmt: skip
    assert r.returncode == 1, r.stderr
    doc = json.loads(r.stdout)
    assert doc["status"] == "failed" and f"{log}: failed: partial: " in doc["reason"]
    assert f"the journal {folder / 'journal.jsonl'} holds every sample" in doc["reason"]
    assert not (tmp_path / "calib").exists()
    r = qrbp("bench", "fit", str(folder / "journal.jsonl"), "--calib-root",
             str(tmp_path / "calib"), "--json", "--out", str(tmp_path))  # fmt: skip
    assert r.returncode == 0 and json.loads(r.stdout)["status"] == "completed", r.stdout
