"""``qrbp fly --gain-set FILE`` flies that file and its log records the path and SHA-256."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest
from mcap.reader import make_reader

from flight.control.gains import GAINS_DIR
from qrbp.cli import main as qrbp_main

pytestmark = pytest.mark.slow

SHORT_HOVER_CSV = "# frame: NED\nt_s,x_m,y_m,z_m\n0,0,0,0\n1,0,0,-0.3\n2,0,0,-0.3\n"


def test_fly_records_the_gain_set_file_it_flew(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    gains = tmp_path / "bench_hover.toml"
    shutil.copy(GAINS_DIR / "hover.toml", gains)
    with gains.open("a", encoding="utf-8") as fh:
        fh.write("\n# bench copy\n")
    traj = tmp_path / "short.csv"
    traj.write_text(SHORT_HOVER_CSV)
    log = tmp_path / "fly.mcap"
    argv = ["fly", "--arm", "--lockstep", "--json", "--trajectory", str(traj)]
    code = qrbp_main([*argv, "--gain-set", str(gains), "--out", str(log)])
    captured = capsys.readouterr()
    assert code in (0, 1), captured.err[-2000:]  # 1: flown, then aborted by the watchdog
    assert json.loads(captured.out)["disarmed"] is True
    with log.open("rb") as fh:
        reader = make_reader(fh)
        config = next(dict(m.metadata) for m in reader.iter_metadata() if m.name == "config")
    assert config["gain_set"] == str(gains.resolve())
    assert config["gain_set_sha256"] == hashlib.sha256(gains.read_bytes()).hexdigest()
