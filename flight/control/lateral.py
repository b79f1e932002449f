"""Lateral-directional control pieces (thesis Sec. 3.5.2, eq. 3.59-3.88) as pure functions.

The y channel (eq. 3.59-3.70) is an MRAC with a matched drag uncertainty; the attitude loop is a
switched kinematic loop (eq. 3.73-3.78) around a switched rate MRAC (eq. 3.79-3.88). Decisions:

- #7: eq. 3.69's undefined ``P_y`` is the P of eq. 3.70 and its regressor argument ``y_A`` is the
  velocity of eq. 3.68 (the regressor is a drag, a function of velocity); eq. 3.87's ``Gamma^-1``
  is ``Gamma`` (Appendix A lists rates).
- eq. 3.86 multiplies K_PD by the angles and rates themselves, which cannot track a nonzero
  phi_cmd (the pendulum sine of eq. 4.8): the PD acts on the errors (phi - phi_cmd, psi - psi_cmd,
  p - p_cmd, r - r_cmd).
- eq. 3.68's ``m y_cmd`` drives the reference model (eq. 3.63) whose input is an acceleration:
  with the tracking errors as state, the command is the trajectory's acceleration.
- eq. 3.84-3.85: the commanded-rate derivative uses the measured body rates for phi', psi'
  (B_kin,2 = I) and the trajectory's phi_cmd''; the force-derived psi_cmd is not differentiated
  (its derivative would amplify sensor noise), psi_cmd' = psi_cmd'' = 0.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from flight.control.mode_switch import QUAD

Mat = NDArray[np.float64]


def drag_regressor(r_heading_from_body: Mat, v_body_m_s: Mat) -> Mat:
    """Eq. 3.61 plus a constant: ``[||v|| R_21 v_1, ||v|| R_22 v_2, ||v|| R_23 v_3, 1]``.

    Decision: the constant 4th entry lets the y MRAC trim a constant lateral force, which the
    drag regressor cannot represent and the thesis's y loop (no integral) leaves as a steady
    offset; in simulation the offsets of the fitted moment maps (eq. 4.4-4.6 constants) tilt the
    hovering vehicle by a fraction of a degree, i.e. about 1 cm of steady y error without it.
    """
    speed = float(np.linalg.norm(v_body_m_s))
    out = np.ones(4)
    out[:3] = speed * r_heading_from_body[1, :] * v_body_m_s
    return out


def b_kin_inverse(mode: int, theta_trim_rad: float) -> Mat:
    """Eq. 3.77-3.78."""
    if mode == QUAD:
        return np.eye(2)
    return np.array([[1.0, -math.tan(theta_trim_rad)], [0.0, 1.0]])


def b_dyn(i_x_kgm2: float, i_z_kgm2: float, i_xz_kgm2: float = 0.0) -> Mat:
    """Eq. 3.82 (with I_xz = 0 it is diag(1/I_x, 1/I_z))."""
    d = i_xz_kgm2**2 - i_x_kgm2 * i_z_kgm2
    return np.array([[-i_z_kgm2 / d, -i_xz_kgm2 / d], [-i_xz_kgm2 / d, -i_x_kgm2 / d]])


def rate_command(b_kin_inv: Mat, k_p_kin: Mat, angle_error: Mat, angle_rate_cmd: Mat) -> Mat:
    """Eq. 3.76: ``[p, r]_cmd = B_kin^-1 ([phi', psi']_cmd - K_P,kin ([phi, psi] - cmd))``."""
    return np.asarray(b_kin_inv @ (angle_rate_cmd - k_p_kin @ angle_error))


def rate_command_derivative(
    b_kin_inv: Mat, k_p_kin: Mat, rates: Mat, angle_rate_cmd: Mat, angle_acc_cmd: Mat
) -> Mat:
    """Eq. 3.85 with [phi', psi'] = [p, r] (B_kin,2 = I)."""
    return np.asarray(b_kin_inv @ (angle_acc_cmd - k_p_kin @ (rates - angle_rate_cmd)))


def rho_command(b_dyn_inv: Mat, a_dyn_ref: Mat, rate_cmd: Mat, rate_cmd_dot: Mat) -> Mat:
    """Eq. 3.84."""
    return np.asarray(b_dyn_inv @ (-a_dyn_ref @ rate_cmd + rate_cmd_dot))
