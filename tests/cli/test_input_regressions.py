"""Inputs that once gave a traceback, ran for nothing, or were silently accepted: each is now
refused before anything runs, in one line naming the option or the file and field, exit 2.

Run in this process through ``qrbp.cli.main`` (the parse refuses: nothing heavy starts).
"""

from __future__ import annotations

import json
import math
import re
import socket
from collections.abc import Iterator
from pathlib import Path

import pytest

from bench.rig import RIGS_DIR
from qrbp.cli import main

BINARY = bytes(range(256))[::-1] * 4


@pytest.fixture
def cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty working folder (checked empty afterwards) and a crash folder outside it."""
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setenv("QRBP_CRASH_DIR", str(tmp_path / "crashes"))
    return work


def refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """The one line ``main(argv)`` refuses with (exit 2, no traceback)."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code  # type: ignore[assignment]
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code == 2, err
    assert "Traceback" not in err
    assert 1 <= len(lines) <= 3, err
    return lines[-1]


def nothing_written(cwd: Path) -> None:
    assert sorted(p.name for p in cwd.iterdir()) == []


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["simulate", "--seed", "-1"], "--seed -1: expected an integer 0..4294967295"),
        (["sim", "--seed=-1", "--duration", "1"], "--seed -1: expected an integer 0..4294967295"),
        (["bench", "dry-run", "--settle", "nan"], "--settle nan: expected a finite number in (0, 3600] s"),
        (["bench", "calibrate", "r1-thrust", "--masses=-1,nan", "--can", "sim:"],
         "--masses -1,nan: '-1' in the list: expected a finite number in [0, 1000] kg"),
        (["bench", "calibrate", "r1-thrust", "--masses=0,nan", "--can", "sim:"],
         "'nan' in the list"),
        (["simulate", "--out", "/nonexistent/x.mcap"], "--out /nonexistent/x.mcap: no folder"),
        (["fly", "--out", "/nonexistent/x.mcap"], "--out /nonexistent/x.mcap: no folder"),
        (["simulate", "--out", "/dev/null"], "--out /dev/null: expected a .csv or .mcap file"),
        (["fly", "--out", "/dev/null"], "--out /dev/null: expected a .mcap file name"),
        (["fly", "--out", "x.csv"], "--out x.csv: expected a .mcap file name"),
        (["fly", "--realtime-priority", "0"], "--realtime-priority 0: expected an integer 1..99"),
        (["gcs", "--realtime-priority", "200"],
         "--realtime-priority 200: expected an integer 1..99"),
        (["gcs", "--port", "99999", "--exit-after", "3"], "--port 99999: expected 1..65535"),
        (["simulate", "--monte-carlo", "3", "--out", "mc.csv", "--plot", "mc.png"],
         "--out mc.csv: --monte-carlo writes no time history"),
        (["simulate", "--monte-carlo", "3", "--plot", "mc.png"],
         "--plot mc.png: --monte-carlo draws no figure"),
    ],
)  # fmt: skip
def test_a_bad_option_is_one_line(
    argv: list[str], says: str, cwd: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert says in refused(argv, capsys)
    nothing_written(cwd)


@pytest.fixture
def bad(tmp_path: Path) -> Path:
    d = tmp_path / "inputs"
    d.mkdir()
    for name in ("binary.toml", "binary.json", "binary-cell.json"):
        (d / name).write_bytes(BINARY)
    rig = (RIGS_DIR / "sim-4cell.toml").read_text()
    (d / "nan-settle.toml").write_text(re.sub(r"settle_s = [0-9.]+", "settle_s = nan", rig))
    npc = r"newton_per_count = [0-9.]+"
    (d / "zero-cell.toml").write_text(re.sub(npc, "newton_per_count = 0.0", rig, count=1))
    (d / "nan-cell.toml").write_text(re.sub(npc, "newton_per_count = nan", rig, count=1))
    cell = {"schema_version": 1, "cell": "r1-thrust", "zero_counts": 0}
    (d / "zero.json").write_text(json.dumps({**cell, "newton_per_count": 0}))
    (d / "nan.json").write_text(json.dumps({**cell, "newton_per_count": math.nan}))
    (d / "params.json").write_text('{"COM_OF_LOSS_T": NaN}')
    return d


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["bench", "dry-run", "--rig", "{d}/binary.toml"], "binary.toml: not a UTF-8 text file"),
        (["bench", "dry-run", "--rig", "{d}/nan-settle.toml"],
         "nan-settle.toml: timing.settle_s = nan: expected a finite number"),
        (["bench", "dry-run", "--rig", "{d}/zero-cell.toml"],
         "zero-cell.toml: cell[0].newton_per_count = 0: expected non-zero"),
        (["bench", "dry-run", "--rig", "{d}/nan-cell.toml"],
         "nan-cell.toml: cell[0].newton_per_count = nan: expected a finite number"),
        (["bench", "characterize", "--connect", "sim:", "--fast", "--cells", "{d}/zero.json"],
         "zero.json: newton_per_count = 0: expected a finite non-zero number"),
        (["bench", "characterize", "--connect", "sim:", "--fast", "--cells", "{d}/nan.json"],
         "nan.json: newton_per_count = nan: expected a finite non-zero number"),
        (["bench", "characterize", "--connect", "sim:", "--cells", "{d}/binary-cell.json"],
         "binary-cell.json: not a UTF-8 text file"),
        (["simulate", "--calibration", "{d}/binary.json"], "binary.json: not a UTF-8 text file"),
        (["fly", "--gain-set", "{d}/binary.toml"], "binary.toml: not a UTF-8 text file"),
        (["sim", "--params", "{d}/binary.json"], "binary.json: not a UTF-8 text file"),
        (["sim", "--params", "{d}/params.json"], "parameter COM_OF_LOSS_T must be finite"),
        (["bench", "fit", "{d}/binary.json"], "expected a .mcap or .jsonl file"),
        (["bench", "fixture", "step-roll", "--gains", "{d}/binary.toml"],
         "binary.toml: not a UTF-8 text file"),
        (["bench", "dry-run", "--rig", "{d}/binary.json"], "binary.json"),
        (["bench", "characterize", "--vehicle", "{d}/binary.toml"],
         "binary.toml: not a UTF-8 text file"),
    ],
)  # fmt: skip
def test_a_bad_file_is_one_line_naming_the_file_and_field(
    argv: list[str], says: str, bad: Path, cwd: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = refused([a.format(d=bad) for a in argv], capsys)
    assert says in line
    assert "UnicodeDecodeError" not in line
    nothing_written(cwd)


@pytest.fixture
def busy_port() -> Iterator[int]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        yield s.getsockname()[1]


def test_a_socketcand_port_in_use_is_refused(
    busy_port: int, cwd: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    url = f"socketcand:127.0.0.1:{busy_port}"
    line = refused(["sim", "--stand", "thrust", "--can", url, "--duration", "1"], capsys)
    assert f"--can {url}: cannot serve on 127.0.0.1:{busy_port}" in line
    nothing_written(cwd)


def test_the_cell_server_refuses_a_port_taken_after_the_check(busy_port: int) -> None:
    """The same refusal when the port is taken between the check and the start (no traceback)."""
    from types import SimpleNamespace

    from bench.sim_env import start_cli_cells
    from flight.errors import ConfigError
    from flight.sim import make_simulator

    server = SimpleNamespace(simulator=make_simulator("thrust", 0), lock=None)
    with pytest.raises(ConfigError, match=f"cannot serve on 127.0.0.1:{busy_port}"):
        start_cli_cells(server, f"socketcand:127.0.0.1:{busy_port}")


def test_the_fixture_help_states_the_protocols_own_amplitudes(
    capsys: pytest.CaptureFixture[str],
) -> None:
    from bench.fixtures.protocols import ProtocolConfig

    assert main(["bench", "fixture", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    cfg = ProtocolConfig()
    step, chirp, sine = (
        round(math.degrees(a))
        for a in (cfg.step_size_rad, cfg.chirp_amplitude_rad, cfg.sine_amplitude_rad)
    )
    assert (step, chirp, sine) == (5, 1, 60)
    assert f"(default: {step} / {chirp} / {sine})" in text
    assert f"chirp band, Hz (default: {cfg.chirp_f0_hz:g},{cfg.chirp_f1_hz:g})" in text


def test_the_ground_station_says_a_refused_priority_on_the_console(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from types import SimpleNamespace

    from groundstation.services.station import Station, StationConfig
    from qrbp.commands.gcs import _print_priority_refusal

    station = Station(StationConfig(record_dir=tmp_path, realtime_priority=50))
    station.notices.subscribe(_print_priority_refusal)
    station.notices.info("Started", "flying hover")  # other notices stay in the page
    station.host._runner = SimpleNamespace(realtime_refused="real-time priority 50 refused: EPERM")
    station.host._report_priority_refusal()
    err = capsys.readouterr().err
    assert err == (
        "qrbp gcs: warning: real-time priority 50 refused: EPERM; the controller runs at "
        "normal priority\n"
    )
