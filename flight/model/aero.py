"""Wing section coefficients through 360 degrees with finite-aspect-ratio corrections.

Source: NACA 0012 through 180 deg (Sheldahl and Klimas 1981, SAND80-2114; the CSV ships next to
this module, a copy of ``tests/data/aero``). The table is mirrored to [-180, 180] deg with cl odd
and cd even, then corrected for a finite wing (aspect ratio ~2.7) and the biplane:

- attached flow (near 0 and near +-180 deg, the trailing edge first): the section curve is
  evaluated at the angle scaled by ``k = a_3d / a_2d`` (``a_3d`` = ``lift_slope_per_rad`` times
  ``biplane_interference``), so the lift slope becomes ``a_3d`` and the stall moves to a larger
  angle, as it does on a low-aspect-ratio wing; plus induced drag ``cl^2 / (pi e AR)``;
- separated flow: the tabulated post-stall curves scaled by ``broadside_cd / cd_2d(90 deg)`` (1.17
  instead of 1.80: Viterna; Khan and Nahon 2015);
- a smooth blend between the two over 15..35 deg from the nearest attached direction.

The result is tabulated every 0.25 deg on [-180, 180]; :class:`AeroTable` interpolates it. Angles
are radians everywhere in the API; the CSV's ``alpha_deg`` column is checked to be degrees
(0..180) so that a table in radians, or a degree fit evaluated in radians (the laboratory's defect:
a lift coefficient of 134 in a real log), is caught.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from flight.errors import ConfigError
from flight.model.params import AeroParams, WingParams

TABLE_DIR = Path(__file__).parent
GRID_STEP_DEG = 0.25
OSWALD_E = 0.8


def read_section_table(
    path: Path,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """(alpha_deg, cl, cd) of a section table 0..180 deg; ConfigError on a malformed file."""
    try:
        lines = [
            ln for ln in path.read_text(encoding="utf-8").splitlines() if not ln.startswith("#")
        ]
    except OSError as err:
        raise ConfigError(f"{path}: cannot read aerodynamic table: {err.strerror}") from err
    rows = list(csv.DictReader(lines))
    if not rows or set(rows[0]) != {"alpha_deg", "cl", "cd"}:
        raise ConfigError(f"{path}: expected columns alpha_deg,cl,cd")
    try:
        a = np.array([float(r["alpha_deg"]) for r in rows])
        cl = np.array([float(r["cl"]) for r in rows])
        cd = np.array([float(r["cd"]) for r in rows])
    except ValueError as err:
        raise ConfigError(f"{path}: non-numeric value: {err}") from err
    if a[0] != 0.0 or a[-1] != 180.0 or np.any(np.diff(a) <= 0):
        raise ConfigError(
            f"{path}: column alpha_deg must rise from 0 to 180 (degrees); got {a[0]}..{a[-1]}"
        )
    if np.any(cd <= 0) or np.max(np.abs(cl)) > 3.0:
        raise ConfigError(f"{path}: coefficients out of range (cd > 0, |cl| < 3 expected)")
    return a, cl, cd


def _mirror(a: NDArray[np.float64], cl: NDArray[np.float64], cd: NDArray[np.float64]):
    a_full = np.concatenate([-a[:0:-1], a])
    return a_full, np.concatenate([-cl[:0:-1], cl]), np.concatenate([cd[:0:-1], cd])


def _blend_weight(dist_deg: NDArray[np.float64]) -> NDArray[np.float64]:
    """1 in attached flow (< 15 deg from 0 or 180), 0 beyond 35 deg, smooth in between."""
    s = np.clip((dist_deg - 15.0) / 20.0, 0.0, 1.0)
    return 1.0 - s * s * (3.0 - 2.0 * s)


@dataclass(frozen=True)
class AeroTable:
    """Finite-wing cl(alpha), cd(alpha) on a uniform grid over [-pi, pi] (radians)."""

    alpha_rad: NDArray[np.float64]
    cl: NDArray[np.float64]
    cd: NDArray[np.float64]

    @property
    def step_rad(self) -> float:
        return float(self.alpha_rad[1] - self.alpha_rad[0])

    def coefficients(self, alpha_rad: float | NDArray[np.float64]):
        """(cl, cd) at ``alpha_rad`` (radians, any value: wrapped to [-pi, pi))."""
        a = np.mod(np.asarray(alpha_rad, dtype=float) + np.pi, 2 * np.pi) - np.pi
        return np.interp(a, self.alpha_rad, self.cl), np.interp(a, self.alpha_rad, self.cd)


def build_table(aero: AeroParams, wings: WingParams, table_path: Path | None = None) -> AeroTable:
    """Finite-wing table for these wings (see the module docstring for the corrections)."""
    path = table_path if table_path is not None else TABLE_DIR / aero.table
    a, cl, cd = _mirror(*read_section_table(path))
    slope_2d = float(np.interp(4.0, a, cl) / np.deg2rad(4.0))
    k = aero.lift_slope_per_rad * aero.biplane_interference / slope_2d
    grid = np.arange(-180.0, 180.0 + GRID_STEP_DEG / 2, GRID_STEP_DEG)
    # signed angle from the nearest attached direction (0 or +-180 deg)
    near = np.where(np.abs(grid) <= 90.0, 0.0, np.sign(grid) * 180.0)
    off = grid - near
    att_angle = near + k * off
    cl_att = np.interp(att_angle, a, cl)
    ar = wings.aspect_ratio
    cd_att = np.interp(att_angle, a, cd) + cl_att**2 / (np.pi * OSWALD_E * ar)
    post = aero.broadside_cd / float(np.interp(90.0, a, cd))
    cl_sep = post * np.interp(grid, a, cl)
    cd_sep = post * np.interp(grid, a, cd)
    w = _blend_weight(np.abs(off))
    cl_3d = w * cl_att + (1 - w) * cl_sep
    cd_3d = w * cd_att + (1 - w) * cd_sep
    # exact symmetry and closure at +-180 deg
    cl_3d = 0.5 * (cl_3d - cl_3d[::-1])
    cd_3d = 0.5 * (cd_3d + cd_3d[::-1])
    return AeroTable(np.deg2rad(grid), cl_3d, cd_3d)
