"""Start-up work of ``qrbp simulate``: what was made lazy or cheaper still gives the same answers.

- the summary's metrics, computed for the whole flight at once, equal the per-sample functions of
  flight.model.frames they replace;
- the controller designs' disk cache returns the solver's own solution, refuses a damaged entry
  and can be turned off;
- ``qrbp simulate --help`` and ``qrbp fly --help`` import neither python-control nor matplotlib
  nor scipy.stats (they load only when a design is solved or a plot drawn).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flight.control import linalg
from flight.model.frames import longitudinal_pitch_rad, quat_to_p_euler, tilt_from_hover_rad
from flight.simulate import run_simulation

ROOT = Path(__file__).resolve().parents[2]


def test_vectorized_metrics_equal_the_per_sample_functions() -> None:
    r = run_simulation("transition", seed=1, extra_s=0.0)
    assert len(r.q_wxyz) > 100
    pitch = [abs(math.degrees(longitudinal_pitch_rad(q) - math.pi / 2)) for q in r.q_wxyz]
    np.testing.assert_allclose(r.pitch_from_hover_deg(), pitch, rtol=1e-12, atol=1e-9)
    tilt = [math.degrees(tilt_from_hover_rad(q)) for q in r.q_wxyz]
    np.testing.assert_allclose(r.tilt_from_hover_deg(), tilt, rtol=1e-12, atol=1e-9)
    from flight.simulate import _p_euler

    np.testing.assert_allclose(
        _p_euler(r.q_wxyz), [quat_to_p_euler(q) for q in r.q_wxyz], rtol=1e-12, atol=1e-9
    )
    # singular attitude (P pitch +-90 deg): roll 0 and the yaw of the singular branch
    q_sing = np.array([[math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]])
    np.testing.assert_allclose(_p_euler(q_sing)[0], quat_to_p_euler(q_sing[0]), atol=1e-12)


def test_rms_deg_with_commanded_attitude_matches_per_sample() -> None:
    from flight.control.attitude import commanded_rotation, rotation_error
    from flight.control.mode_switch import QUAD
    from flight.model.frames import quat_to_rotation

    r = run_simulation("pendulum-sine", stand="pendulum", seed=1)
    cmd = r.attitude_cmd_rad
    assert np.isfinite(cmd).all(axis=1).any()
    errs = []
    for q, c in zip(r.q_wxyz, cmd):
        if np.all(np.isfinite(c)):
            rc = commanded_rotation(QUAD, float(c[1]), float(c[2]), float(c[0]), 0.0)
            ang = rotation_error(rc, quat_to_rotation(q))
        else:
            ang = np.array(quat_to_p_euler(q))
        errs.append(np.degrees(np.angle(np.exp(1j * ang))))
    rms = np.sqrt(np.mean(np.array(errs) ** 2, axis=0))
    got = r.rms_deg()
    np.testing.assert_allclose([got["roll"], got["pitch"], got["yaw"]], rms, rtol=1e-10)


def test_design_cache_returns_the_solution_and_refuses_a_damaged_entry(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("QRBP_CACHE_DIR", str(tmp_path))
    a = np.array([[0.0, 1.0], [-4.0, -2.0]])
    q = np.eye(2)
    first = linalg.lyapunov_p(a, q, "test")
    files = list((tmp_path / "designs").glob("lyap-*.npz"))
    assert len(files) == 1
    again = linalg.lyapunov_p(a, q, "test")
    np.testing.assert_array_equal(first.p, again.p)
    # a damaged entry (wrong P) fails the residual check instead of flying
    np.savez(files[0], np.eye(2))
    with pytest.raises(linalg.DesignError, match="residual"):
        linalg.lyapunov_p(a, q, "test")
    # an unreadable entry is solved again
    files[0].write_bytes(b"not an npz file")
    np.testing.assert_allclose(linalg.lyapunov_p(a, q, "test").p, first.p, rtol=1e-12)
    monkeypatch.setenv("QRBP_CACHE_DIR", "off")
    assert linalg._cache_dir() is None
    np.testing.assert_allclose(linalg.lyapunov_p(a, q, "test").p, first.p, rtol=1e-12)


def _imported_after(args: list[str]) -> set[str]:
    code = (
        "import sys, json\n"
        "from qrbp.cli import main\n"
        "try:\n"
        f"    main({args!r})\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(json.dumps(sorted(sys.modules)), file=sys.stderr)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    return set(json.loads(out.stderr.strip().splitlines()[-1]))


@pytest.mark.parametrize("command", [["simulate", "--help"], ["fly", "--help"]])
def test_help_imports_no_heavy_library(command: list[str]) -> None:
    mods = _imported_after(command)
    assert "qrbp.commands." + command[0] in mods  # the command module itself was loaded
    for heavy in ("control", "matplotlib", "scipy.stats", "scipy.signal", "pandas"):
        assert heavy not in mods, f"qrbp {' '.join(command)} imported {heavy}"


def test_diagnostic_table_equals_the_per_key_collection() -> None:
    from flight.simulate import _diagnostic_arrays

    rows = [{"b": float(i), "a": 2.0 * i, "mode": 2.0} for i in range(5)]
    table = _diagnostic_arrays(rows)
    assert list(table) == ["a", "b", "mode"]
    np.testing.assert_array_equal(table["a"], [0, 2, 4, 6, 8])
    np.testing.assert_array_equal(table["b"], [0, 1, 2, 3, 4])
    # rows with different keys or non-float values take the general path: NaN where missing
    mixed = [{"a": 1.0}, {"a": 2.0, "b": 3}, {"a": 3.0, "c": "text"}]
    out = _diagnostic_arrays(mixed)
    assert list(out) == ["a", "b"]
    np.testing.assert_array_equal(out["a"], [1.0, 2.0, 3.0])
    assert np.isnan(out["b"][0]) and out["b"][1] == 3.0 and np.isnan(out["b"][2])
