"""Moment arms of the rotors about the micro-controller axes x^P, y^P.

Decisions #1 and #2 of ``docs/thesis-decisions.md``.

Decision (docs/thesis-decisions.md #2): the thesis's Alg. 4.2.2 writes l_x and Alg. 4.2.3 l_y with
hand-made SIGN(i) tables, and the mixer row [-l_x, -l_x, 0, 0] of eq. 4.2 cannot make a pitch moment
from equal thrusts. Instead of those, the arm of each rotor is derived from its position: a rotor at
r = (x, y, z) in frame P (FRD-like: x forward, y right, z down; P is the Pixhawk's FRD body frame,
see ``flight/model/frames.py``) pushes with F = -T z^P, so its moment is r x F = (-y T, x T, 0):

    M_x^P = sum_i (-y_i) T_i,      M_y^P = sum_i x_i T_i.

So "SIGN(i) l_x" of Alg. 4.2.2 is -y_i (positive for the rotors on the left, y < 0: rotors 2 and 3
in PX4's quad-X numbering, as the thesis's SIGN says) and "SIGN(i) l_y" of Alg. 4.2.3 is x_i
(positive for the front rotors 1 and 3, as the thesis says). The yaw moment comes from the torque
cells directly (signed about z^P), so Alg. 4.2.4's SIGN table is not needed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from flight.errors import ConfigError


@dataclass(frozen=True, slots=True)
class MomentArms:
    """Per-rotor arms (m): M_x^P = sum mx_m[i] * T_i, M_y^P = sum my_m[i] * T_i (rotor i+1)."""

    mx_m: tuple[float, ...]
    my_m: tuple[float, ...]

    @property
    def rotors(self) -> int:
        return len(self.mx_m)


def arms_from_positions(positions_p_m: ArrayLike) -> MomentArms:
    """Arms from rotor positions in frame P, shape (n_rotors, 3), metres (see module doc)."""
    pos = np.asarray(positions_p_m, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] < 1:
        raise ConfigError(f"rotor positions must have shape (n, 3), got {pos.shape}")
    return MomentArms(
        mx_m=tuple(float(-y) for y in pos[:, 1]),
        my_m=tuple(float(x) for x in pos[:, 0]),
    )


def quad_x_positions(arm_x_m: float, arm_y_m: float) -> Sequence[tuple[float, float, float]]:
    """PX4 quad-X numbering: 1 front-right, 2 back-left, 3 front-left, 4 back-right."""
    return (
        (arm_x_m, arm_y_m, 0.0),
        (-arm_x_m, -arm_y_m, 0.0),
        (arm_x_m, -arm_y_m, 0.0),
        (-arm_x_m, arm_y_m, 0.0),
    )


def arms_from_vehicle(params: object | None = None) -> MomentArms:
    """Arms of the flight model's vehicle: rotor positions in body FRD (= J) rotated into P.

    Uses ``flight.model.frames.C_P_FROM_J`` (x^P = z^J, y^P = y^J, z^P = -x^J) and
    ``VehicleParams.rotor_positions_frd_m``; ``params`` defaults to ``load_vehicle()``.
    """
    from flight.model.frames import C_P_FROM_J
    from flight.model.params import load_vehicle

    p = params if params is not None else load_vehicle()
    pos_j = np.asarray(p.rotor_positions_frd_m(), dtype=np.float64)  # type: ignore[attr-defined]
    return arms_from_positions(pos_j @ C_P_FROM_J.T)
