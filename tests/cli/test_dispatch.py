"""The `qrbp` dispatcher: help lists every command, user errors are one line, pipes close quietly."""

from __future__ import annotations

import subprocess
import sys

from qrbp.cli import COMMANDS, main


def test_help_lists_every_command(capsys) -> None:
    assert main([]) == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


def test_unknown_command_is_refused() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "qrbp", "flyy"], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 2
    assert "invalid choice: 'flyy'" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_closed_pipe_gives_no_traceback() -> None:
    # A long listing piped into `head`: the reader closes early; no BrokenPipeError traceback.
    proc = subprocess.run(
        f"{sys.executable} -m qrbp bench dry-run characterize --rig thesis-lever --list | head -2",
        shell=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0
    assert len(proc.stdout.splitlines()) == 2
    assert "Traceback" not in proc.stderr
    assert "BrokenPipe" not in proc.stderr
