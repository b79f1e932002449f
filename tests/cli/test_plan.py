"""`qrbp plan`: the --json interface scripts read, and one-line errors for bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flight.trajectory.files import load_trajectory
from qrbp.cli import main


def plan(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "qrbp", "plan", *args], capture_output=True, text=True, timeout=600
    )


def test_bench_paths_json_interface(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "bench-paths", "--json", "--repeats", "1", "--obstacles", "3"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("astar_ms", "lpastar_ms"):
        assert set(doc[key]) >= {"median", "p95"} and doc[key]["median"] > 0
    assert doc["cost_mismatches"] == 0
    assert doc["map"]["voxels"] == [100, 100, 30]


def test_bench_octree_and_regions_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "bench-octree", "--json", "--maps", "1", "--repeats", "1"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["octree_ms"]["median"] > 0
    assert main(["plan", "bench-regions", "--json", "--paths", "1", "--stride", "25"]) == 0
    doc = json.loads(capsys.readouterr().out)
    for meth in ("mdca", "bubble", "sfc", "iris"):
        assert doc[meth]["ms_per_point"]["median"] > 0 and doc[meth]["volume_m3"]["median"] > 0


def test_explore_json_and_trajectory_out(tmp_path: Path) -> None:
    occ = np.zeros((30, 25, 10), bool)
    occ[15, :, :] = True
    occ[15, 10:16, :8] = False  # a door
    room = tmp_path / "room.npy"
    np.save(room, occ)
    out = tmp_path / "traj.json"
    proc = plan("explore", "--map", str(room), "--behaviour", "tactical", "--json", "--target", "0.8",
                "--max-goals", "15", "--out", str(out))  # fmt: skip
    assert proc.returncode in (0, 1), proc.stderr
    doc = json.loads(proc.stdout)
    keys = {
        "status",
        "explored_fraction",
        "flight_time_s",
        "distance_m",
        "mean_obstacle_distance_m",
        "collisions",
        "planning_ms",
    }
    assert keys <= set(doc) and set(doc["planning_ms"]) == {"median", "p95"}
    assert (proc.returncode == 0) == (doc["status"] == "complete")
    traj = load_trajectory(out)  # the format `qrbp fly --trajectory` reads
    assert traj.duration_s == pytest.approx(doc["flight_time_s"], abs=0.01)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["explore", "--map", "attic"], "--map attic: expected one of random30"),
        (
            ["explore", "--map", "office", "--start", "10.1,8.9,1"],
            "start (50, 44, 5) is inside an obstacle",
        ),
        (
            ["bench-paths", "--map", "office", "--goal", "50,44,5", "--repeats", "1"],
            "goal (50, 44, 5) is inside an obstacle or its clearance",
        ),
        (["bench-paths", "--goal", "500,0,0", "--repeats", "1"], "outside the map"),
        (["explore", "--start", "1,2"], "expected 3 comma-separated numbers"),
    ],
)
def test_bad_input_is_one_line(args: list[str], message: str) -> None:
    proc = plan(*args)
    assert proc.returncode == 2
    assert message in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert "Traceback" not in proc.stderr
    # one line; argparse's own option errors put its usage line first
    assert len(lines) == 1 or (lines[0].startswith("usage:") and message in lines[-1])


def test_bad_map_file_and_unreachable_goal(tmp_path: Path) -> None:
    bad = tmp_path / "flat.npy"
    np.save(bad, np.zeros((4, 4), bool))
    proc = plan("explore", "--map", str(bad))
    assert proc.returncode == 2 and "expected a 3-D boolean array" in proc.stderr
    walled = tmp_path / "walled.npy"
    occ = np.zeros((20, 20, 6), bool)
    occ[10] = True  # the start cannot reach the other half
    np.save(walled, occ)
    proc = plan("explore", "--map", str(walled), "--max-goals", "2", "--json")
    assert proc.returncode == 1 and json.loads(proc.stdout)["status"] in ("stalled", "incomplete")
