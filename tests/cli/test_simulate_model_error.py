"""``qrbp simulate`` model-error options, --compare and bad values."""

from __future__ import annotations

import json
import re
import subprocess
import sys

import pytest


def _qrbp(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "qrbp", "simulate", *args],
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_compare_flies_each_controller_on_the_same_vehicle() -> None:
    p = _qrbp(
        "--scenario", "rotor1-80", "--cg-offset-m", "0,0.01,0", "--compare", "baseline,mrac",
        "--json",
    )  # fmt: skip
    assert p.returncode in (0, 1), p.stderr
    lines = [json.loads(line) for line in p.stdout.strip().splitlines()]
    assert [s["controller"] for s in lines] == ["baseline", "mrac"]
    for s in lines:
        assert s["seed"] == 0 and set(s["rms_m"]) == {"x", "y", "z"}
        assert s["uncertainty"]["rotor_efficiency"] == [0.8, 1.0, 1.0, 1.0]
        assert s["uncertainty"]["cg_offset_m"] == [0.0, 0.01, 0.0]
        assert s["uncertainty"]["mass_scale"] == 1.15
    # a rotor at 80 % is felt: far worse than the ~1 cm of the default model error alone
    assert max(lines[0]["rms_m"].values()) > 0.05


@pytest.mark.parametrize(
    ("args", "word"),
    [
        (["--wind-mps", "1,2"], "--wind-mps"),
        (["--gust-mps", "3"], "--gust-mps"),
        (["--rotor-efficiency", "5=0.7"], "rotor 1-4"),
        (["--rotor-efficiency", "1=x"], "--rotor-efficiency"),
        (["--cg-offset-m", "0,0.5,0"], "cg offset"),
        (["--scenario", "nosuch"], "nosuch"),
        (["--suite", "nosuch"], "nosuch"),
        (["--compare", "mrac"], "--compare"),
    ],
)
def test_bad_model_error_options_fail_in_one_line(
    args: list[str], word: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from qrbp.cli import main

    assert main(["simulate", *args]) == 2
    err = capsys.readouterr().err
    assert re.match(r"qrbp( simulate)?: error:", err) and word in err
    assert err.strip().count("\n") == 0 and "Traceback" not in err
