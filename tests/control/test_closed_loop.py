"""Closed loop on the flight simulator: profiles, the CLI keys, Monte Carlo, plots, rate convergence."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flight.control.studies import (
    DEFAULT_UNCERTAINTY,
    gain_set_for_profile,
    monte_carlo,
    sample_vehicles,
)
from flight.errors import ConfigError
from flight.sim.simulator import EstimatorConfig
from flight.simulate import run_simulation
from flight.trajectory.profiles import get_profile, profile_names


def test_fixture_profiles_are_eq_4_7_and_4_8() -> None:
    assert {"pendulum-balance", "pendulum-sine", "transition"} <= set(profile_names())
    bal = get_profile("pendulum-balance")
    assert bal.sample(3.0).attitude_cmd_rad == pytest.approx((0.0, math.pi / 2, 0.0))
    sine = get_profile("pendulum-sine")
    phi = sine.sample(2.5).attitude_cmd_rad[0]
    assert phi == pytest.approx(1.0472 * math.sin(0.6283 * 2.5))
    assert sine.sample(2.5).attitude_cmd_rad[1] == pytest.approx(math.pi / 2)
    with pytest.raises(ConfigError, match="duration_s"):
        get_profile("pendulum-sine", duration_s=-1.0)


def test_transition_profile_shape() -> None:
    tr = get_profile("transition")
    t0, t1 = tr.wing_borne_window_s
    assert t1 - t0 >= 10.0
    assert tr.sample(0.5 * (t0 + t1)).vel_ned_m_s[0] == pytest.approx(16.0)
    end = tr.sample(tr.duration_s)
    assert end.pos_ned_m[2] == pytest.approx(0.0) and np.allclose(end.vel_ned_m_s, 0.0)
    # position is the integral of velocity (the feedforward is consistent)
    ts = np.linspace(0, tr.duration_s, 20001)
    x = np.array([tr.sample(t).pos_ned_m[0] for t in ts])
    v = np.array([tr.sample(t).vel_ned_m_s[0] for t in ts])
    assert np.max(np.abs(np.gradient(x, ts) - v)) < 0.05
    assert tr.extent_m == pytest.approx(x.max())


def test_profile_gain_sets() -> None:
    assert gain_set_for_profile("forward") == "forward"
    assert gain_set_for_profile("pendulum-sine") == "pendulum"
    assert gain_set_for_profile("hover") == "hover"


@pytest.mark.slow
def test_hover_with_default_uncertainty_adaptive_and_baseline() -> None:
    for name in ("mrac", "baseline"):
        r = run_simulation("hover", controller=name, seed=1, **DEFAULT_UNCERTAINTY.as_dict())
        assert r.status.value == "completed", r.reason
        rms = r.rms_m()
        assert max(rms.values()) < 0.03, (name, rms)


@pytest.mark.slow
def test_pendulum_sine_tracks_on_the_stand() -> None:
    r = run_simulation(
        "pendulum-sine", controller="mrac", stand="pendulum", **DEFAULT_UNCERTAINTY.as_dict()
    )
    assert r.status.value == "completed", r.reason
    rms = r.rms_deg()
    assert rms["roll"] < 5.0 and rms["pitch"] < 1.0 and rms["yaw"] < 1.0


@pytest.mark.slow
def test_tracking_converges_as_the_controller_rate_rises() -> None:
    """The discrete controller's flight approaches the 400 Hz flight as its rate rises."""
    traj = get_profile("hover", altitude_m=0.5, hold_s=1.0)
    est = EstimatorConfig(rate_hz=1000.0, delay_s=0.0).noiseless()

    def fly(rate: float) -> np.ndarray:
        r = run_simulation(
            traj, controller="mrac", controller_rate_hz=rate, physics_hz=2000.0, estimator=est
        )
        assert r.status.value == "completed"
        t = np.arange(0.0, traj.duration_s, 0.01)
        return np.stack([np.interp(t, r.t_s, r.pos_ned_m[:, i]) for i in range(3)], axis=1)

    ref = fly(400.0)
    dev = [float(np.sqrt(np.mean((fly(rate) - ref) ** 2))) for rate in (50.0, 100.0, 200.0)]
    assert dev[0] > dev[1] > dev[2], dev


def test_monte_carlo_report_shape() -> None:
    vehicles = sample_vehicles(4, seed=2)
    assert all(1.0 <= v.mass_scale <= 1.15 and 0.7 <= v.inertia_scale <= 1.3 for v in vehicles)
    assert sample_vehicles(4, seed=2) == vehicles

    def fake(unc, seed):  # a summary as run_simulation().summary() returns it
        bad = unc is vehicles[1]
        return {
            "status": "diverged" if bad else "completed",
            "reason": "r",
            "rms_m": {"x": 0.01, "y": 0.02 * seed, "z": 0.03},
            "rms_deg": {"roll": 0.1, "pitch": 0.2, "yaw": 0.3},
        }

    rep = monte_carlo(fake, vehicles, seed=0)
    assert rep["n"] == 4 and rep["fraction_stable"] == 0.75 and rep["n_unstable"] == 1
    assert rep["rms_m"]["y"]["max"] == pytest.approx(0.06)
    assert rep["worst"]["seed"] == 3
    with pytest.raises(ConfigError):
        sample_vehicles(0)


@pytest.mark.slow
def test_cli_json_keys_plot_and_monte_carlo(tmp_path: Path) -> None:
    png = tmp_path / "hover.png"
    out = subprocess.run(
        [sys.executable, "-m", "qrbp.cli", "simulate", "--json", "--plot", str(png)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert (
        s["controller"] == "mrac"
        and "switches" in s
        and set(s["rms_deg"]) == {"roll", "pitch", "yaw"}
    )
    assert s["uncertainty"]["mass_scale"] == pytest.approx(1.15)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    mc = subprocess.run(
        [
            sys.executable,
            "-m",
            "qrbp.cli",
            "simulate",
            "--json",
            "--monte-carlo",
            "1",
            "--profile",
            "pendulum-balance",
            "--stand",
            "pendulum",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert mc.returncode == 0, mc.stderr
    rep = json.loads(mc.stdout)
    assert rep["n"] == 1 and rep["fraction_stable"] == 1.0
    bad = subprocess.run(
        [sys.executable, "-m", "qrbp.cli", "simulate", "--plot", str(tmp_path / "x.jpg")],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert bad.returncode == 2 and "expected a .png" in bad.stderr and "Traceback" not in bad.stderr
