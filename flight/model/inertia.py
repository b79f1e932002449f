"""Inertia estimate of the QRBP (the thesis gives none).

Derivation (body FRD, about the centre of mass, taken at the body origin):

- rotor units (motor, propeller, ESC, mount) as point masses ``m_r`` at the hub positions:
  ``I += m_r (|r|^2 E - r r^T)``;
- each wing as a thin flat plate (span ``b`` along y, chord ``c`` along x) of mass ``m_w`` at
  ``z = +-gap/2``: ``I_xx = m_w (b^2/12 + z^2)``, ``I_yy = m_w (c^2/12 + z^2)``,
  ``I_zz = m_w (b^2 + c^2)/12``;
- the fuselage (battery, Pixhawk, Odroid, power module) as a solid box ``a x w x h`` holding the
  rest of the mass: ``I_xx = m (w^2 + h^2)/12`` and so on.

The small x offsets of the wings and rotors from the centre of mass are neglected in the products
of inertia (the vehicle is symmetric in y; the x-z product is below 2 % of the diagonal).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from flight.model.params import VehicleParams


def estimate_inertia(params: VehicleParams) -> NDArray[np.float64]:
    """Inertia (3, 3) in kg m^2 from ``params.inertia_estimate`` and the geometry."""
    est = params.inertia_estimate
    inertia = np.zeros((3, 3))
    for r in params.rotor_positions_frd_m():
        inertia += est.rotor_unit_mass_kg * (r @ r * np.eye(3) - np.outer(r, r))
    b, c, z = params.wings.span_m, params.wings.chord_m, params.wings.gap_m / 2.0
    plate = np.diag([b**2 / 12 + z**2, c**2 / 12 + z**2, (b**2 + c**2) / 12])
    inertia += 2.0 * est.wing_mass_kg * plate
    m_f = params.mass_kg - 4 * est.rotor_unit_mass_kg - 2 * est.wing_mass_kg
    if m_f <= 0:
        raise ValueError("component masses exceed the vehicle mass")
    a, w, h = est.fuselage_size_m
    inertia += m_f / 12.0 * np.diag([w**2 + h**2, a**2 + h**2, a**2 + w**2])
    # the symmetric rotor layout cancels the products of inertia up to round-off
    return 0.5 * (inertia + inertia.T)
