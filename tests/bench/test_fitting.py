"""Fitting: reduction of Alg. 4.2.1-4.2.4 and polynomial maps with ranges and statistics."""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.optimize import brentq

from bench.calib_file import read_calibration_maps, write_calibration
from bench.fitting.geometry import arms_from_positions, quad_x_positions
from bench.fitting.maps import fit_stand, max_deviation_u
from bench.fitting.polymap import THESIS_MAPS, fit_polymap, monotonic_range
from bench.fitting.reduce import CellStats, PointResult
from bench.plans.base import Sample
from bench.plans.stand import StandConfig, characterization_plan
from bench.rig import load_rig
from flight.errors import CalibrationError

ARMS = arms_from_positions(quad_x_positions(0.12, 0.18))


def quantity_for(name: str, u: float) -> float:
    """Invert a thesis map on its monotonic range (saturating at its edges): the stand's truth."""
    m = THESIS_MAPS[name]
    lo, hi = m.monotonic_range if name != "U1" else (0.0, 87.8)
    if (float(m(lo)) - u) * (float(m(hi)) - u) > 0:
        return lo if abs(float(m(lo)) - u) < abs(float(m(hi)) - u) else hi
    return float(brentq(lambda q: float(m(q)) - u, lo, hi))


def synthetic_results(noise: float = 0.0, seed: int = 0) -> list[PointResult]:
    """Per-rotor readings that reproduce eq. 4.3-4.6 exactly (plus optional noise)."""
    rng = np.random.default_rng(seed)
    rig = load_rig("sim-4cell")
    out = []
    mx, my = np.array(ARMS.mx_m), np.array(ARMS.my_m)
    for step in characterization_plan(StandConfig(rig)).steps():
        if not isinstance(step, Sample):
            continue
        p = step.point
        base = quantity_for("U1", p.u1) / 4 if p.u1 > THESIS_MAPS["U1"](0.0) else 0.0
        thrust = np.full(4, base)
        torque = np.array([0.013, 0.013, -0.013, -0.013]) * base
        if p.experiment == "mx" and p.u2:
            thrust += mx * quantity_for("U2", p.u2) / (mx @ mx)
        if p.experiment == "my" and p.u3:
            thrust += my * quantity_for("U3", p.u3) / (my @ my)
        if p.experiment == "mz" and p.u4:
            torque += quantity_for("U4", p.u4) / 4
        values = torque if p.axis == "torque" else thrust
        cells = tuple(
            CellStats(i + 1, p.axis, float(v + rng.normal(0, noise)), noise, 100)
            for i, v in enumerate(values)
        )
        out.append(PointResult(p, cells, 16.0, 0.0))
    return out


def test_exact_data_recovers_thesis_maps() -> None:
    fit = fit_stand(synthetic_results(), ARMS)
    assert set(fit.inverse) == {"U1", "U2", "U3", "U4"}
    for name in ("U2", "U3", "U4"):
        assert max_deviation_u(fit.inverse[name], THESIS_MAPS[name]) < 0.02, name
        assert fit.inverse[name].r2 > 0.999
    # U1: fit over the thrust range actually produced (U1 >= 0.0982 deadband)
    assert max_deviation_u(fit.inverse["U1"], THESIS_MAPS["U1"]) < 0.02
    assert fit.data["U2"].hysteresis == pytest.approx(0.0, abs=1e-9)


def test_positive_u2_gives_positive_mx_from_geometry() -> None:
    fit = fit_stand(synthetic_results(), ARMS)
    d = fit.data["U2"]
    assert np.all(np.sign(d.quantity[d.u > 0]) > 0)
    assert fit.forward["U2"].coefficients[1] > 0


def test_geometry_matches_thesis_sign_tables() -> None:
    # Alg. 4.2.2: SIGN = +1 for rotors 2, 3; Alg. 4.2.3: +1 for rotors 1, 3 (PX4 quad-X numbering)
    assert [np.sign(a) for a in ARMS.mx_m] == [-1, 1, 1, -1]
    assert [np.sign(a) for a in ARMS.my_m] == [1, -1, 1, -1]


def test_noise_gives_band_and_rms() -> None:
    fit = fit_stand(synthetic_results(noise=0.02, seed=3), ARMS)
    m = fit.inverse["U2"]
    assert 0 < m.residual_rms < 0.05
    band = m.band_halfwidth(np.array([0.0, 0.5]))
    assert np.all(band > 0) and np.all(band < 0.05)


def test_monotonic_range_of_eq_4_4_stops_at_its_peak() -> None:
    lo, hi = THESIS_MAPS["U2"].monotonic_range
    # docs/thesis-decisions.md #3: eq. 4.4 peaks near M = 1 N m
    assert 0.95 < hi < 1.05 and -1.05 < lo < -0.95
    u, clamped = THESIS_MAPS["U2"].evaluate_clamped([0.0, 1.4])
    assert clamped.tolist() == [False, True] and u[1] == pytest.approx(THESIS_MAPS["U2"](hi))


def test_monotonic_range_plain() -> None:
    assert monotonic_range([0, 1], (-1, 1), 0) == (-1, 1)
    lo, hi = monotonic_range([0, 0, 1], (-1, 2), 1.0)
    assert lo == pytest.approx(0.0, abs=1e-5) and lo > 0 and hi == 2


def test_fit_refuses_too_few_points() -> None:
    with pytest.raises(CalibrationError, match="need at least"):
        fit_polymap([1, 2, 3], [1, 2, 3], 3, "x", "y")


def test_calibration_file_roundtrip(tmp_path) -> None:
    fit = fit_stand(synthetic_results(), ARMS)
    log = tmp_path / "run.mcap"
    log.write_bytes(b"hello")
    path = write_calibration(fit, "sim-4cell", tmp_path / "calib", log, "0.1.0", stamp="T1")
    assert path == tmp_path / "calib" / "sim-4cell" / "T1.json"
    doc = json.loads(path.read_text())
    assert doc["schema_version"] == 1 and doc["rig"] == "sim-4cell"
    assert doc["source_log"]["sha256"] == (
        "2cf24dba5fb0a30e26e83b2ac5b9e29e1b161e5c1fa7425e73043362938b9824"
    )
    assert doc["maps"]["U1"]["input"] == "thrust_n" and doc["maps"]["U4"]["input"] == "moment_z_nm"
    assert len(doc["maps"]["U2"]["coefficients"]) == 4
    back = read_calibration_maps(path)
    assert back["U3"].coefficients == fit.inverse["U3"].coefficients
    again = write_calibration(fit, "sim-4cell", tmp_path / "calib", None, "0.1.0", stamp="T1")
    assert again != path and again.exists()
    assert not list((tmp_path / "calib" / "sim-4cell").glob(".*tmp"))


def test_calibration_file_loads_in_the_controllers(tmp_path) -> None:
    from flight.control.thrust_maps import load_calibration

    fit = fit_stand(synthetic_results(noise=0.005, seed=1), ARMS)
    path = write_calibration(fit, "sim-4cell", tmp_path, None, "0.1.0", stamp="T2")
    cal = load_calibration(path)
    assert cal.rig == "sim-4cell"
    assert cal.maps["U2"].coefficients == fit.inverse["U2"].coefficients
    # the controllers' inverse of our U1 map gives back the thrust our forward data had
    d = fit.data["U1"]
    k = int(np.argmin(abs(d.u - 0.5)))
    assert cal.maps["U1"].inverse(0.5) == pytest.approx(d.quantity[k], rel=0.02)
