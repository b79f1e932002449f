"""Nothing overwritten without ``--overwrite``, on every command that writes (docs/outputs.md).

Each refusal case puts a file where the command would write, runs the command as a user would
(``qrbp.cli.main`` in a temporary working folder) and checks: exit 2, one ``qrbp: error:`` line
naming the file and ``--overwrite``, and the file's bytes and modification time untouched (the
refusal comes before anything runs). The replacement cases run the real command with
``--overwrite`` on short runs and check the file was replaced by a real output.
"""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import pytest

from qrbp.cli import main as qrbp_main

OLD = b"an earlier result that must survive\n"
OLD_MTIME = 1_000_000_000  # 2001: any change of the file would move it
ULOG = Path(__file__).resolve().parents[1] / "data" / "ulog" / "sample_log_small.ulg"
SHORT_CSV = "# frame: ENU\nt_s,x_m,y_m,z_m\n0,0,0,0\n1.5,0,0,0.6\n3,0,0,0.6\n4.5,0,0,0\n"
"""A 4.5 s climb and descent (the MAVSDK lockstep test's trajectory)."""


def plant(path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(OLD)
    os.utime(path, (OLD_MTIME, OLD_MTIME))
    return path


INPUTS = {
    "runs/a/run.mcap": b"\x89MCAP0\r\n",  # the magic a stand log starts with; never read further
    "a.json": b"{}\n",
    "b.json": b"{}\n",
}
"""Inputs a refused command names; they must exist (inputs are checked while parsing, before the
outputs), and the refusal comes before they are read."""


def plant_inputs(folder: Path, argv: list[str]) -> None:
    for name, data in INPUTS.items():
        if name in argv:
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            (folder / name).write_bytes(data)


def untouched(path: Path) -> bool:
    return path.read_bytes() == OLD and path.stat().st_mtime == OLD_MTIME


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """Exit code, stdout, stderr; a value refused while parsing exits through argparse."""
    try:
        code = qrbp_main(argv)
    except SystemExit as exc:
        code = int(exc.code or 0)
    captured = capsys.readouterr()
    return code, captured.out, captured.err


# (id, the file planted, the command line) -- every command that writes a file or a folder
REFUSALS = [
    ("fly --out", "x.mcap", ["fly", "--arm", "--lockstep", "--out", "x.mcap"]),
    ("simulate --out csv", "h.csv", ["simulate", "--out", "h.csv"]),
    ("simulate --out mcap", "h.mcap", ["simulate", "--out", "h.mcap"]),
    ("simulate --plot", "h.png", ["simulate", "--plot", "h.png"]),
    ("simulate --suite plot", "s.png", ["simulate", "--suite", "uncertainty", "--plot", "s.png"]),
    ("bench characterize --out", "runs/a/journal.jsonl",
     ["bench", "characterize", "--connect", "sim:", "--fast", "--out", "runs/a"]),
    ("bench thrust --out", "runs/a/run.mcap",
     ["bench", "thrust", "--connect", "sim:", "--fast", "--out", "runs/a"]),
    ("bench fit plots", "runs/a/maps.png", ["bench", "fit", "runs/a/run.mcap"]),
    ("bench fit --out plots", "plots/maps.png",
     ["bench", "fit", "runs/a/run.mcap", "--out", "plots"]),
    ("bench tare", "cells/r2-torque.json",
     ["bench", "tare", "--can", "sim:", "--duration", "0.1", "--out", "cells"]),
    ("bench calibrate", "cells/r1-thrust.json",
     ["bench", "calibrate", "r1-thrust", "--masses", "0,0.5", "--can", "sim:",
      "--duration", "0.1", "--out", "cells"]),
    ("bench fixture --out", "runs/f/metrics.json",
     ["bench", "fixture", "step-roll", "--connect", "sim:", "--out", "runs/f"]),
    ("bench fixture --sweep --out", "runs/s/sweep.jsonl",
     ["bench", "fixture", "step-roll", "--connect", "sim:", "--sweep", "scale=1,2",
      "--out", "runs/s"]),
    ("bench fixture compare --out", "cmp/compare.html",
     ["bench", "fixture", "compare", "a.json", "b.json", "--out", "cmp"]),
    ("log plot", "p.png", ["log", "plot", str(ULOG), "--out", "p.png"]),
    ("log compare --out", "o.html", ["log", "compare", str(ULOG), str(ULOG), "--out", "o.html"]),
    ("log export --csv", "csv/state.csv", ["log", "export", str(ULOG), "--csv", "csv"]),
    ("log export --parquet", "pq/state.parquet", ["log", "export", str(ULOG), "--parquet", "pq"]),
    ("plan explore --out", "traj.json",
     ["plan", "explore", "--map", "office", "--max-goals", "2", "--out", "traj.json"]),
]  # fmt: skip


@pytest.mark.parametrize(
    ("planted", "argv"), [r[1:] for r in REFUSALS], ids=[r[0] for r in REFUSALS]
)
def test_an_existing_output_is_refused_before_anything_runs(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    planted: str, argv: list[str],
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    plant_inputs(tmp_path, argv)
    target = plant(tmp_path / planted)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    code, out, err = run(argv, capsys)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("qrbp: error: "), err
    assert "--overwrite" in lines[0] and Path(planted).parent.name in lines[0], lines[0]
    assert "Traceback" not in err and out == ""
    assert untouched(target)
    # nothing else was written either (no log, no folder, no journal)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["fly", "--arm", "--out", "x.csv"], "--out x.csv: expected a .mcap file name"),
        (["fly", "--arm", "--out", "x"], "--out x: expected a .mcap file name"),
        (["simulate", "--out", "x.txt"], "--out x.txt: expected a .csv or .mcap file name"),
        (["simulate", "--plot", "x.jpg"], "--plot x.jpg: expected a .png file name"),
        (["log", "plot", str(ULOG), "--out", "x.pdf"], "--out x.pdf: expected a .png or .html file name"),
        (["plan", "explore", "--map", "office", "--out", "t.csv"], "--out t.csv: expected a .json file name"),
        (["fly", "--arm", "--out", "/nonexistent/x.mcap"],
         "--out /nonexistent/x.mcap: no folder /nonexistent"),
        (["simulate", "--out", "/nonexistent/h.csv"], "--out /nonexistent/h.csv: no folder /nonexistent"),
        (["fly", "--arm", "--out", "/dev/null"], "--out /dev/null: expected a .mcap file name"),
        (["fly", "--arm", "--out", "sub.mcap"], "--out sub.mcap: is a folder; expected a file name"),
        (["fly", "--arm", "--no-log", "--out", "x.mcap"], "--no-log and --out: give one of them"),
        (["simulate", "--monte-carlo", "3", "--out", "mc.csv", "--plot", "mc.png"],
         "--out mc.csv: --monte-carlo writes no time history"),
        (["simulate", "--monte-carlo", "3", "--plot", "mc.png"],
         "--plot mc.png: --monte-carlo draws no figure"),
        (["simulate", "--compare", "baseline,mrac", "--out", "c.csv"],
         "--out c.csv: --compare writes no time history"),
        (["simulate", "--suite", "uncertainty", "--out", "s.csv"],
         "--out s.csv: --suite writes no time history"),
    ],
)  # fmt: skip
def test_an_output_that_would_not_be_written_as_asked_is_refused_at_start(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    argv: list[str], expected: str,
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub.mcap").mkdir()
    code, out, err = run(argv, capsys)
    assert code == 2 and out == ""
    assert re.match(r"qrbp( [a-z]+)*: error: ", err) and err.count("\n") == 1, err
    assert expected in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sub.mcap"]


def test_a_refused_run_folder_names_resume_or_overwrite_and_resume_is_not_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    plant(tmp_path / "runs/a/journal.jsonl")
    argv = ["bench", "thrust", "--connect", "sim:", "--fast", "--out", "runs/a"]
    code, _, err = run(argv, capsys)
    assert code == 2 and "runs/a: the run folder already holds a result (journal.jsonl)" in err
    # --resume goes past the folder check to the journal, which is not a journal
    code, _, err = run([*argv, "--resume"], capsys)
    assert code == 2 and "journal runs/a/journal.jsonl" in err, err
    assert untouched(tmp_path / "runs/a/journal.jsonl")


# ---------------------------------------------------------------- with --overwrite: replaced


def test_simulate_replaces_its_outputs_with_overwrite_and_says_where(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    csv, png = plant(tmp_path / "h.csv"), plant(tmp_path / "h.png")
    code, out, err = run(
        ["simulate", "--out", "h.csv", "--plot", "h.png", "--overwrite", "--json"], capsys
    )
    assert code == 0, err
    assert json.loads(out)["status"] == "completed"
    assert csv.read_text().startswith("t_s,") and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote time history: h.csv\n" in err and "wrote plot: h.png\n" in err
    assert oct(csv.stat().st_mode & 0o777) == oct(0o666 & ~umask())


def test_fly_replaces_a_log_with_overwrite_only_once_flown(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    (tmp_path / "up.csv").write_text(SHORT_CSV)
    log = plant(tmp_path / "x.mcap")
    fly = ["fly", "--lockstep", "--controller", "baseline", "--trajectory", "up.csv"]
    # checks only (no --arm): nothing flown, so the old log stays, even with --overwrite
    code, _, err = run([*fly, "--out", "x.mcap", "--overwrite"], capsys)
    assert code == 2 and "refusing to arm without --arm" in err
    assert untouched(log)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["up.csv", "x.mcap"]
    code, out, err = run([*fly, "--arm", "--json", "--out", "x.mcap", "--overwrite"], capsys)
    assert code == 0, err[-2000:]
    assert json.loads(out)["status"] == "completed"
    assert log.read_bytes()[:5] == b"\x89MCAP"
    assert "wrote flight log: x.mcap\n" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["up.csv", "x.mcap"]


def test_fly_logs_an_armed_flight_by_default_into_a_time_named_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("QRBP_LOG_DIR")  # the default: logs/ in the working folder
    (tmp_path / "up.csv").write_text(SHORT_CSV)
    fly = ["fly", "--lockstep", "--controller", "baseline", "--trajectory", "up.csv"]
    code, _, _ = run(fly, capsys)  # not armed: no log, no folder
    assert code == 2 and not (tmp_path / "logs").exists()
    code, out, err = run([*fly, "--arm", "--json"], capsys)
    assert code == 0, err[-2000:]
    json.loads(out)  # stdout is exactly the JSON summary; the 'wrote' line is on stderr
    logs = list((tmp_path / "logs").iterdir())
    assert len(logs) == 1
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d{6}Z-up\.mcap", logs[0].name), logs[0].name
    assert logs[0].read_bytes()[:5] == b"\x89MCAP"
    assert f"wrote flight log: logs/{logs[0].name}\n" in err
    code, out, err = run([*fly, "--arm", "--no-log"], capsys)
    assert code == 0, err[-2000:]
    assert len(list((tmp_path / "logs").iterdir())) == 1 and "wrote" not in out + err


def test_bench_run_and_fit_replace_with_overwrite(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    old_journal = plant(tmp_path / "runs/a/journal.jsonl")
    old_rerun_log = plant(tmp_path / "runs/a/run.1.mcap")
    kept_cal = plant(tmp_path / "runs/a/calib_data/sim-4cell/20200101T000000Z.json")
    argv = ["bench", "thrust", "--connect", "sim:", "--fast", "--out", "runs/a",
            "--thrust-u1", "0.1,0.3,0.5,0.7,0.9", "--directions", "up", "--settle", "0.2",
            "--average", "0.2", "--no-plots", "--json"]  # fmt: skip
    code, out, err = run([*argv, "--overwrite"], capsys)
    assert code == 0, err[-2000:]
    summary = json.loads(out)
    assert summary["status"] == "completed" and summary["steps_done"] == summary["steps"]
    assert old_journal.read_bytes() != OLD and not old_rerun_log.exists()
    assert untouched(kept_cal)  # calibrations are never replaced, --overwrite or not
    new_cal = Path(summary["calib_file"])
    assert new_cal.is_file() and new_cal != kept_cal
    assert (new_cal.parent / "CURRENT").read_text() == new_cal.name + "\n"
    assert f"wrote calibration: {new_cal}\n" in err and "wrote run folder: runs/a\n" in err
    # bench fit into the same folder: the plots are new; a second fit needs --overwrite
    maps = plant(tmp_path / "runs/a/maps.png")
    fit = ["bench", "fit", "runs/a/run.mcap", "--calib-root", "runs/a/calib_data", "--json"]
    code, _, err = run(fit, capsys)
    assert code == 2 and "runs/a/maps.png: the plot already exists" in err
    assert untouched(maps)
    code, out, err = run([*fit, "--overwrite"], capsys)
    assert code == 0, err[-2000:]
    assert maps.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote plot: runs/a/maps.png\n" in err
    assert len(list(new_cal.parent.glob("*.json"))) == 3  # every fit kept


def test_log_plot_and_export_replace_with_overwrite(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    png = plant(tmp_path / "p.png")
    code, out, err = run(["log", "plot", str(ULOG), "--out", "p.png", "--overwrite"], capsys)
    assert code == 0, err
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and "wrote plot" in out
    plant(tmp_path / "csv/old.csv")
    code, out, err = run(["log", "export", str(ULOG), "--csv", "csv", "--overwrite"], capsys)
    assert code == 0, err
    assert len(list((tmp_path / "csv").glob("*.csv"))) > 1 and "wrote" in out


def test_fixture_replaces_a_run_folder_with_overwrite(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    metrics = plant(tmp_path / "runs/f/metrics.json")
    argv = ["bench", "fixture", "step-roll", "--connect", "sim:", "--duration", "1",
            "--no-report", "--out", "runs/f", "--json", "--overwrite"]  # fmt: skip
    code, out, err = run(argv, capsys)
    assert code == 0, err[-2000:]
    assert json.loads(out)["outcome"] == "completed"
    assert json.loads(metrics.read_text())["protocol"] == "step-roll"
    assert "wrote metrics: runs/f/metrics.json\n" in err


# ---------------------------------------------------------------- a failed start blocks nothing


def test_a_stand_run_that_fails_to_start_leaves_nothing_behind(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """No vehicle answers: the same command fails the same way again (it used to find the
    first attempt's journal and refuse: 'journal ... already exists')."""
    monkeypatch.chdir(tmp_path)
    argv = ["bench", "thrust", "--connect", "tcp:127.0.0.1:1", "--out", "runs/t"]
    for _attempt in range(2):
        code, _, err = run(argv, capsys)
        assert code == 2 and "cannot connect" in err, err
        assert not (tmp_path / "runs/t").exists()
    # an existing (empty) folder given as --out stays, and stays empty
    (tmp_path / "runs/t").mkdir(parents=True)
    code, _, err = run(argv, capsys)
    assert code == 2 and "cannot connect" in err
    assert list((tmp_path / "runs/t").iterdir()) == []


def umask() -> int:
    from flight.atomic_write import current_umask

    return current_umask()


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["bench", "fixture", "step-roll", "--connect", "tcp:127.0.0.1:1", "--out", "runs/f"],
         "needs an explicit --arm"),
        (["bench", "fixture", "step-roll", "--connect", "tcp:127.0.0.1:1", "--sweep",
          "scale=1,2", "--out", "runs/f"], "needs an explicit --arm"),
        (["bench", "fixture", "step-roll", "--connect", "tcp:127.0.0.1:1", "--arm",
          "--out", "runs/f"], "127.0.0.1:1"),
    ],
)  # fmt: skip
def test_a_fixture_run_that_fails_to_start_leaves_nothing_behind(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
    argv: list[str], expected: str,
) -> None:  # fmt: skip
    monkeypatch.chdir(tmp_path)
    for _attempt in range(2):
        code, _, err = run(argv, capsys)
        assert code == 2 and expected in err, err
        assert not (tmp_path / "runs/f").exists()


def test_a_run_folder_may_hold_other_files(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """Only an earlier result is refused: an input kept in the output folder (a gain file) is
    not one, and stays."""
    monkeypatch.chdir(tmp_path)
    gains = tmp_path / "runs/f/gains.toml"
    gains.parent.mkdir(parents=True)
    gains.write_text("scale = 1.0\n")
    argv = ["bench", "fixture", "step-roll", "--connect", "sim:", "--duration", "1",
            "--no-report", "--gains", str(gains), "--out", "runs/f", "--json"]  # fmt: skip
    code, out, err = run(argv, capsys)
    assert code == 0, err[-2000:]
    assert (tmp_path / "runs/f/metrics.json").is_file() and gains.read_text() == "scale = 1.0\n"
    code, _, err = run(argv, capsys)  # now it holds a result
    assert code == 2 and "runs/f: the fixture run folder already holds a result" in err, err


def test_the_ground_station_logs_into_the_same_folder_and_checks_it_at_start(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from flight.outputs import logs_dir
    from groundstation.services.recording import RecordingControl
    from groundstation.services.station import StationConfig

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("QRBP_LOG_DIR", str(tmp_path / "flightlogs"))
    assert StationConfig().record_dir == logs_dir() == tmp_path / "flightlogs"
    rec = RecordingControl(logs_dir())
    rec.open("hover", {}, {})
    path = rec.close()
    assert path is not None and path.parent == tmp_path / "flightlogs"
    assert re.fullmatch(r"\d{4}-\d\d-\d\dT\d{6}Z-hover\.mcap", path.name), path.name
    plant(tmp_path / "afile")
    code, _, err = run(
        ["gcs", "--port", "0", "--record-dir", "afile/x", "--exit-after", "1"], capsys
    )
    assert code == 2 and re.fullmatch(
        r"qrbp gcs: error: --record-dir afile/x: \S*afile is not a folder\n", err
    ), err
