"""Does a calibration cover what a flight will ask of it? (pure; checked before arming)

The wrench a trajectory needs is estimated from the vehicle model:

- thrust: the specific force the trajectory commands, ``m |a_cmd - g|`` over its samples (hover:
  ``m g``), from ``1 / THRUST_MARGIN`` of the smallest to ``THRUST_MARGIN`` times the largest, so the
  controller has room to correct around the feed-forward (eq. 4.3 maps it to U1);
- moments: ``+- I_ii * DESIGN_ANGULAR_ACCEL_RAD_S2`` about each axis of frame P (eq. 4.4-4.6),
  the moment to change the body rate by that much per second, the attitude loop's working range.

Two verdicts per map: the needed range reaching outside the map's domain (valid range intersected
with monotonic range) is a *warning* (the controller clamps there and reports the map as
saturated); the polynomial not being strictly monotonic over the part of the needed range that
its valid range covers is a *refusal* (the inverse map folds back where the flight needs it, so a
larger demand would command less), and so is a decreasing thrust map U1: more thrust always needs a
larger U1 (eq. 4.3), and a decreasing map would command idle for a climb (the moment maps U2-U4
keep either sign: their sign follows the rotor numbering of the rig, docs/thesis-decisions.md #1).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flight.control.thrust_maps import MAP_NAMES, Calibration
from flight.model.params import GRAVITY_M_S2
from flight.types import Trajectory

THRUST_MARGIN = 1.3
DESIGN_ANGULAR_ACCEL_RAD_S2 = 3.0
N_SAMPLES = 500


@dataclass(frozen=True, slots=True)
class WrenchNeeds:
    """Input ranges of U1..U4's maps a flight needs: thrust N, then M_x, M_y, M_z in N m."""

    ranges: dict[str, tuple[float, float]]


@dataclass(frozen=True, slots=True)
class Coverage:
    warnings: tuple[str, ...]
    refusals: tuple[str, ...]


def wrench_needs(trajectory: Trajectory, mass_kg: float, inertia_kgm2: np.ndarray) -> WrenchNeeds:
    """The needed input range of each map for ``trajectory`` (see the module docstring)."""
    times = np.linspace(0.0, float(trajectory.duration_s), N_SAMPLES)
    gravity = np.array([0.0, 0.0, GRAVITY_M_S2])  # NED: down
    acc = np.array([np.asarray(trajectory.sample(float(t)).acc_ned_m_s2, float) for t in times])
    force_n = mass_kg * np.linalg.norm(acc - gravity, axis=1)
    ranges = {"U1": (float(force_n.min()) / THRUST_MARGIN, float(force_n.max()) * THRUST_MARGIN)}
    inertia = np.diag(np.asarray(inertia_kgm2, dtype=float))
    for name, i_axis in zip(MAP_NAMES[1:], inertia):
        m = float(i_axis) * DESIGN_ANGULAR_ACCEL_RAD_S2
        ranges[name] = (-m, m)
    return WrenchNeeds(ranges)


def check_coverage(calibration: Calibration, needs: WrenchNeeds) -> Coverage:
    """Warnings (needed range beyond a map's domain) and refusals (map folds back where needed)."""
    warnings, refusals = [], []
    for name in MAP_NAMES:
        pmap = calibration.maps[name]
        lo, hi = needs.ranges[name]
        d_lo, d_hi = pmap.domain
        if lo < d_lo or hi > d_hi:
            warnings.append(
                f"{name}: the flight needs {pmap.input} in [{lo:.3g}, {hi:.3g}], the calibration "
                f"covers [{d_lo:.3g}, {d_hi:.3g}] (clamped outside)"
            )
        c_lo, c_hi = max(lo, pmap.valid_range[0]), min(hi, pmap.valid_range[1])
        if c_lo < c_hi and not pmap.is_monotonic_on(c_lo, c_hi):
            refusals.append(
                f"maps.{name}: not monotonic over the needed {pmap.input} range "
                f"[{c_lo:.3g}, {c_hi:.3g}]"
            )
        elif name == "U1" and c_lo < c_hi and float(pmap(c_hi)) < float(pmap(c_lo)):
            refusals.append(
                f"maps.U1: decreasing over the needed {pmap.input} range [{c_lo:.3g}, {c_hi:.3g}] "
                f"(U1 {float(pmap(c_lo)):.3g} -> {float(pmap(c_hi)):.3g}); expected more thrust "
                "to need more U1"
            )
    return Coverage(tuple(warnings), tuple(refusals))
