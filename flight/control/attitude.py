"""Attitude quantities the controllers need, on top of :mod:`flight.model.frames`.

Decision (docs/thesis-decisions.md #5 / #7, the angles of Sec. 3.5): the thesis's Euler angles of J
(eq. 3.62) are singular in hover (pitch +90 deg), where phi and psi cannot be told apart, yet the
lateral controller uses both in quadcopter mode with ``B_kin,2 = I`` (eq. 3.75), i.e. as small
rotations about the body axes x^J and z^J. qrbp therefore

- builds the commanded attitude R_cmd from the commanded thrust direction and phi_cmd, in the
  parametrization that is regular in the active mode: quadcopter mode with the Pixhawk-frame
  Euler angles (yaw = heading - phi_cmd, pitch = theta_cmd - pi/2, roll = psi_cmd), biplane mode
  with the Euler angles of J (eq. 3.62: phi_cmd, theta_cmd, heading + psi_cmd). With zero lateral
  commands both give the same R_cmd, so a mode switch does not step the command;
- measures the attitude error as the rotation vector of ``R_cmd^T R`` in J axes: its x, y, z
  components are phi - phi_cmd, theta - theta_cmd, psi - psi_cmd (exactly so for one-axis
  errors), continuous across mode switches and free of gimbal lock in both modes.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from numpy.typing import NDArray

from flight.control.mode_switch import QUAD
from flight.model.frames import C_P_FROM_J, euler_zyx_to_rotation

Mat = NDArray[np.float64]
BIPLANE_PSI_MAX_RAD = 0.35


@functools.lru_cache(maxsize=16)
def heading_rotation(heading_rad: float) -> Mat:
    """R_z(heading): vectors of the heading frame (forward, right, down) -> NED.

    Cached (the heading set point rarely changes); the returned array is read-only."""
    c, s = math.cos(heading_rad), math.sin(heading_rad)
    out = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    out.setflags(write=False)
    return out


def commanded_rotation(
    mode: int, theta_cmd: float, psi_cmd: float, phi_cmd: float, heading_rad: float
) -> Mat:
    """R_cmd (J -> NED) in the parametrization regular in ``mode`` (module docstring)."""
    if mode == QUAD:
        r_p = euler_zyx_to_rotation(psi_cmd, theta_cmd - math.pi / 2, heading_rad - phi_cmd)
        return np.asarray(r_p @ C_P_FROM_J)
    return euler_zyx_to_rotation(phi_cmd, theta_cmd, heading_rad + psi_cmd)


def rotation_error(r_cmd: Mat, r: Mat) -> Mat:
    """Rotation vector (J axes) of ``R_cmd^T R``: the attitude error, |e| <= pi."""
    re = r_cmd.T @ r
    cos_a = max(-1.0, min(1.0, 0.5 * (re[0, 0] + re[1, 1] + re[2, 2] - 1.0)))
    v = 0.5 * np.array([re[2, 1] - re[1, 2], re[0, 2] - re[2, 0], re[1, 0] - re[0, 1]])
    sin_a = float(np.linalg.norm(v))
    angle = math.atan2(sin_a, cos_a)
    if sin_a < 1e-9:
        if cos_a > 0:
            return v
        # 180 deg: axis from the symmetric part
        axis = np.sqrt(np.maximum(np.diag(re) + 1.0, 0.0) / 2.0)
        return math.pi * axis
    return v * (angle / sin_a)


def thrust_angles(mode: int, f_fwd: float, f_right: float, f_up: float) -> tuple[float, float]:
    """(theta_cmd, psi_cmd) pointing the nose (thrust axis) along the demanded force, in the
    parametrization of ``mode`` (inverse of :func:`commanded_rotation`'s thrust direction)."""
    if mode == QUAD:
        return math.atan2(f_up, f_fwd), math.atan2(f_right, math.hypot(f_fwd, f_up))
    # biplane: the heading offset is bounded (a lateral force cannot be had by yawing a small
    # forward thrust through 90 deg; the y loop's integral of error then waits for the wings)
    psi = math.atan2(f_right, max(f_fwd, 1e-9))
    psi = max(-BIPLANE_PSI_MAX_RAD, min(BIPLANE_PSI_MAX_RAD, psi))
    return math.atan2(f_up, math.hypot(f_fwd, f_right)), psi
