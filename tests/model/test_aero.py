"""Finite-wing NACA 0012 table: symmetry, continuity, finite-AR values, unit confusion caught."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flight.errors import ConfigError
from flight.model.aero import TABLE_DIR, build_table, read_section_table
from flight.model.params import load_vehicle


@pytest.fixture(scope="module")
def table():
    p = load_vehicle()
    return build_table(p.aero, p.wings)


def test_shipped_table_equals_the_test_data(data_dir: Path) -> None:
    name = "naca0012_sheldahl_klimas_1981.csv"
    assert (TABLE_DIR / name).read_bytes() == (data_dir / "aero" / name).read_bytes()


def test_cl_odd_cd_even(table) -> None:
    a = np.linspace(0.0, np.pi, 721)
    cl_p, cd_p = table.coefficients(a)
    cl_m, cd_m = table.coefficients(-a)
    np.testing.assert_allclose(cl_m, -cl_p, atol=1e-12)
    np.testing.assert_allclose(cd_m, cd_p, atol=1e-12)
    assert np.all(cd_p > 0)


def test_continuous_across_plus_minus_180_deg(table) -> None:
    eps = np.deg2rad(0.01)
    for f in (0, 1):
        left = table.coefficients(np.pi - eps)[f]
        right = table.coefficients(-np.pi + eps)[f]
        assert left == pytest.approx(right, abs=2e-3)
    # wrapping: any angle maps into [-pi, pi)
    np.testing.assert_allclose(table.coefficients(0.3 + 2 * np.pi), table.coefficients(0.3))
    # no jumps anywhere on a fine grid
    a = np.linspace(-np.pi, np.pi, 20001)
    cl, cd = table.coefficients(a)
    assert np.max(np.abs(np.diff(cl))) < 0.01 and np.max(np.abs(np.diff(cd))) < 0.01


def test_finite_aspect_ratio_values(table) -> None:
    p = load_vehicle()
    isolated = build_table(replace(p.aero, biplane_interference=1.0), p.wings)
    a = np.deg2rad(4.0)
    assert isolated.coefficients(a)[0] / a == pytest.approx(3.0, rel=0.02)  # lift slope ~3.0/rad
    biplane_slope = table.coefficients(a)[0] / a
    assert 0.8 * 3.0 <= biplane_slope <= 0.9 * 3.0  # interference lowers it 10-20 %
    assert table.coefficients(np.pi / 2)[1] == pytest.approx(1.17, abs=0.01)  # broadside
    assert table.coefficients(np.pi / 2)[1] < 1.8  # not the 2-D section value


def test_degrees_radians_confusion_is_caught(table, tmp_path: Path) -> None:
    # the API takes radians: 5 deg gives a small, attached-flow lift coefficient
    cl5 = table.coefficients(np.deg2rad(5.0))[0]
    assert 0.15 < cl5 < 0.3
    # every coefficient is bounded: a per-degree fit evaluated in radians (the lab's cl = 134)
    # or a table in radians cannot produce this
    cl, cd = table.coefficients(np.linspace(-10, 10, 2001))
    assert np.max(np.abs(cl)) < 1.5 and np.max(cd) < 1.5
    # a section table written in radians is refused
    a, cl_s, cd_s = read_section_table(TABLE_DIR / "naca0012_sheldahl_klimas_1981.csv")
    bad = tmp_path / "radians.csv"
    rows = "\n".join(f"{np.deg2rad(x)},{y},{z}" for x, y, z in zip(a, cl_s, cd_s))
    bad.write_text("alpha_deg,cl,cd\n" + rows + "\n")
    with pytest.raises(ConfigError, match="degrees"):
        read_section_table(bad)
