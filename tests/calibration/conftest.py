"""Calibration files for the loop tests: a real stand run, and bad files made from the default."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from flight.control.calibration_file import default_calibration_path

ENV = {**os.environ, "PYTHONUNBUFFERED": "1"}
#: a short stand plan (65 steps): the fast simulated characterization takes seconds
STAND_GRID = [
    "--settle", "0.1", "--average", "0.1", "--directions", "up",
    "--thrust-u1", "0.2,0.4,0.6,0.8", "--moment-u1", "0.5",
    "--u2=-0.4,-0.2,0,0.2,0.4", "--u3=-0.4,-0.2,0,0.2,0.4", "--u4=-0.3,-0.15,0,0.15,0.3",
]  # fmt: skip
#: a 3 s hover at 0.3 m (fly and the ground station read the same file)
SHORT_HOVER_CSV = "# frame: NED\nt_s,x_m,y_m,z_m\n0,0,0,0\n1,0,0,-0.3\n2.5,0,0,-0.3\n3,0,0,-0.3\n"


def qrbp(*args: str, timeout: float = 240) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "qrbp", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=ENV,
    )


@pytest.fixture(scope="session")
def stand_calibration(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """``qrbp bench characterize --sim --fast --out D``: the file the stand wrote."""
    out = tmp_path_factory.mktemp("stand") / "run"
    r = qrbp(
        "bench", "characterize", "--sim", "--fast", "--out", str(out), "--json", "--no-plots",
        *STAND_GRID,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr[-2000:]
    path = Path(json.loads(r.stdout)["calib_file"])
    assert path.parent == out / "calib_data" / "sim-4cell" and path.is_file()
    return path


@pytest.fixture
def bad_calibration(tmp_path: Path) -> Callable[[Callable[[dict[str, Any]], None]], Path]:
    """A copy of the default calibration changed by ``mutate``, written to a file."""

    def make(mutate: Callable[[dict[str, Any]], None]) -> Path:
        doc = json.loads(default_calibration_path().read_text())
        mutate(doc)
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(doc))
        return path

    return make
