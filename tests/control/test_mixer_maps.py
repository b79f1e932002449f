"""Mixer round trips and moment signs (eq. 3.89-3.90, 4.1-4.2); thrust maps and their ranges."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flight.control.mixer import (
    MixerGeometry,
    j_wrench_from_pixhawk,
    pixhawk_wrench,
    rotor_thrusts,
    rotor_thrusts_numbered,
    wrench_from_rotors,
)
from flight.control.thrust_maps import load_calibration, parse_calibration
from flight.errors import CalibrationError, QrbpError
from flight.model.params import load_vehicle
from flight.types import ActuatorInputs

GEOM = MixerGeometry.from_vehicle(load_vehicle())
finite = st.floats(-20, 20, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(tu=finite, tl=finite, mx=st.floats(-1, 1), mz=st.floats(-3, 3))
def test_mixer_round_trips(tu: float, tl: float, mx: float, mz: float) -> None:
    w = np.array([tu, tl, mx, mz])
    assert np.allclose(wrench_from_rotors(GEOM, rotor_thrusts(GEOM, w)), w, atol=1e-9)
    assert np.allclose(j_wrench_from_pixhawk(GEOM, pixhawk_wrench(GEOM, w)), w, atol=1e-9)


def _moments_of_rotors(thrusts_numbered: np.ndarray) -> np.ndarray:
    """Physical moment (body J) of the rotor thrusts along +x^J plus their reaction torques."""
    v = load_vehicle()
    pos = v.rotor_positions_frd_m()
    spins = v.rotor_spins()
    total = np.zeros(3)
    for p, s, t in zip(pos, spins, thrusts_numbered):
        total += np.cross(p, np.array([t, 0.0, 0.0]))
        total += np.array([-s * v.rotor_model.torque_to_thrust_m * t, 0.0, 0.0])
    return total


@pytest.mark.parametrize(
    ("wrench", "axis", "sign"),
    [
        ([6.0, 6.0, 0.1, 0.0], 0, +1),  # +M_x^J (about the thrust axis) from reaction torques
        ([6.0, 6.0, 0.0, 0.3], 2, +1),  # +M_z^J from left/right differential thrust
        ([5.0, 7.0, 0.0, 0.0], 1, +1),  # T_lower > T_upper: +M_y^J (eq. 3.41)
        ([7.0, 5.0, 0.0, 0.0], 1, -1),
    ],
)
def test_moment_signs_against_the_vehicle_geometry(
    wrench: list[float], axis: int, sign: int
) -> None:
    thrusts = rotor_thrusts_numbered(GEOM, np.array(wrench))
    m = _moments_of_rotors(thrusts)
    assert np.sign(m[axis]) == sign
    others = [i for i in range(3) if i != axis]
    assert np.allclose(m[others], 0.0, atol=1e-9)
    if axis == 1:
        assert m[1] == pytest.approx(GEOM.l_m * (wrench[1] - wrench[0]))


def test_pixhawk_wrench_signs() -> None:
    # decision #2: M_y^P = l (T_lower - T_upper) > 0 for T_lower > T_upper; M_z^P = -M_x^J
    t, mxp, myp, mzp = pixhawk_wrench(GEOM, np.array([5.0, 7.0, 0.2, 0.3]))
    assert t == pytest.approx(12.0)
    assert myp == pytest.approx(2.0 * GEOM.l_m)
    assert mxp == pytest.approx(0.3)
    assert mzp == pytest.approx(-0.2)


def test_default_calibration_is_eq_4_3_to_4_6() -> None:
    cal = load_calibration()
    assert cal.maps["U1"].raw(20.0) == pytest.approx(0.0982 + 0.0195 * 20 - 0.000111 * 400)
    assert cal.maps["U4"].coefficients[0] == pytest.approx(6.71e-3)  # docs/thesis-decisions.md #4
    # decision #3: eq. 4.4 is only used up to its peak / the sweep's U2 = 0.5
    lo, hi = cal.maps["U2"].domain
    assert hi < 1.03 and cal.maps["U2"].raw(hi) <= 0.5 + 1e-6
    # eq. 4.6 only where U4 stayed within the sweep (|U4| <= 0.4), not the printed +-0.6 N m
    assert abs(cal.maps["U4"].raw(cal.maps["U4"].domain[1])) <= 0.4
    assert cal.maps["U4"].raw(0.6) > 0.8


def test_map_out_of_range_is_reported_not_extrapolated() -> None:
    cal = load_calibration()
    inside = cal.maps["U2"].evaluate(0.5)
    assert not inside.clamped
    out = cal.maps["U2"].evaluate(1.4)
    assert out.clamped and out.input_value == cal.maps["U2"].domain[1]
    assert out.u == pytest.approx(cal.maps["U2"].raw(cal.maps["U2"].domain[1]))
    assert out.u != pytest.approx(cal.maps["U2"].raw(1.4))
    with pytest.raises(CalibrationError, match="U4.*outside its domain"):
        cal.maps["U4"].evaluate(0.5, strict=True)
    inputs, flagged = cal.u_from_wrench(80.0, 0.0, -2.0, 0.0)
    assert flagged == ("U1_map", "U3_map")
    assert isinstance(inputs, ActuatorInputs)


def test_map_inverse_round_trip() -> None:
    cal = load_calibration()
    for name, x in (("U1", 23.0), ("U2", -0.4), ("U3", 0.9), ("U4", 0.1)):
        m = cal.maps[name]
        assert m.inverse(m.raw(x)) == pytest.approx(x, abs=1e-9)
    u, _ = cal.u_from_wrench(23.0, 0.1, -0.2, 0.05)
    assert np.allclose(cal.wrench_from_u(u), (23.0, 0.1, -0.2, 0.05), atol=1e-9)


def _doc() -> dict:
    return json.loads(Path(load_calibration().source_path).read_text())


def test_bench_style_file_loads(tmp_path: Path) -> None:
    doc = _doc()
    doc["rig"] = "sim-4cell"
    doc["maps"]["U1"].update(
        coefficients=[0.1, 0.02, -0.0001], residual_rms=0.004, r2=0.998, n_points=60
    )
    doc["extra_field_from_bench"] = {"anything": 1}
    path = tmp_path / "run.json"
    path.write_text(json.dumps(doc))
    cal = load_calibration(path)
    assert cal.rig == "sim-4cell" and cal.maps["U1"].n_points == 60


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d.update(schema_version=2), "schema_version"),
        (lambda d: d["maps"].pop("U3"), "missing U3"),
        (lambda d: d["maps"]["U2"].update(valid_range=[1.0, -1.0]), "maps.U2.valid_range"),
        (lambda d: d["maps"]["U2"].update(monotonic_range=[-1.5, 1.5]), "not strictly monotonic"),
        (lambda d: d["maps"]["U1"].update(coefficients="x"), "maps.U1.coefficients"),
        (lambda d: d["maps"]["U4"].update(input="thrust_n"), "maps.U4.input"),
        (lambda d: d["maps"]["U1"].update(degree=3), "maps.U1.degree"),
    ],
)
def test_bad_calibration_names_the_field(mutate, needle: str) -> None:
    doc = _doc()
    mutate(doc)
    with pytest.raises(CalibrationError, match=needle):
        parse_calibration(doc, "cal.json")


def test_missing_file_is_a_one_line_error(tmp_path: Path) -> None:
    with pytest.raises(QrbpError, match="cannot read calibration"):
        load_calibration(tmp_path / "nope.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    with pytest.raises(CalibrationError, match="not valid JSON"):
        load_calibration(bad)
