"""The controller's mixers: eq. 3.89-3.90 (rotor thrusts) and eq. 4.1-4.2 (Pixhawk wrench).

The controllers produce ``[T_upper, T_lower, M_x, M_z]`` in the vehicle frame J (Sec. 3.5) plus the
pitch moment realized by the upper/lower split (eq. 3.41, 3.57-3.58). Two mixers use them:

- eq. 3.89-3.90 gives the four rotor thrusts ``[T_ul, T_ur, T_lr, T_ll]`` (thesis order; in
  qrbp's rotor numbering of ``flight/model/frames.py`` these are rotors 2, 4, 1, 3);
- eq. 4.1-4.2 gives the wrench the Pixhawk is asked for, ``[T, M_x^P, M_y^P, M_z^P]`` in frame P,
  with the rows fixed by docs/thesis-decisions.md #2 (``flight.model.frames.mixer_j_to_p``: the
  J <-> P relation lives there only).

``c_T`` of eq. 3.90 is the rotor's reaction-torque-to-thrust ratio in metres (about 0.0125 m for
a 7 in prop), not the thrust coefficient (a laboratory defect, docs/facts.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.model.frames import mixer_j_to_p
from flight.model.params import VehicleParams

Vec = NDArray[np.float64]

#: index of each thesis rotor (T_ul, T_ur, T_lr, T_ll) in qrbp's rotor numbering 1..4 (0-based)
THESIS_TO_ROTOR_INDEX = (1, 3, 0, 2)


@dataclass(frozen=True)
class MixerGeometry:
    """Lever arms of the rotors.

    Parameters
    ----------
    l_m : distance of the rotor planes from the centre of mass along z^J (eq. 3.41 ``l``,
        eq. 4.2 ``l_x``): half the wing gap.
    l_y_m : spanwise distance of the rotors from the centre of mass (eq. 3.90 ``l_y``).
    c_t_m : reaction torque / thrust of one rotor, metres (eq. 3.90 ``c_T``).
    """

    l_m: float = 0.25
    l_y_m: float = 0.20
    c_t_m: float = 0.0125

    @staticmethod
    def from_vehicle(vehicle: VehicleParams) -> MixerGeometry:
        """Arms from the vehicle's :class:`flight.model.params.VehicleParams` (mean |z|, |y| of rotors)."""
        pos = np.asarray(vehicle.rotor_positions_frd_m(), dtype=np.float64)
        return MixerGeometry(
            l_m=float(np.mean(np.abs(pos[:, 2]))),
            l_y_m=float(np.mean(np.abs(pos[:, 1]))),
            c_t_m=float(vehicle.rotor_model.torque_to_thrust_m),
        )

    def matrix(self) -> NDArray[np.float64]:
        """Eq. 3.90: ``[T_u, T_l, M_x, M_z] = M [T_ul, T_ur, T_lr, T_ll]``."""
        c, ly = self.c_t_m, self.l_y_m
        return np.array(
            [
                [1.0, 1.0, 0.0, 0.0],
                [0.0, 0.0, 1.0, 1.0],
                [-c, c, -c, c],
                [ly, -ly, -ly, ly],
            ]
        )


def rotor_thrusts(geom: MixerGeometry, wrench_j: Vec) -> Vec:
    """Eq. 3.89: ``T = M^-1 [T_u, T_l, M_x, M_z]`` in thesis order [T_ul, T_ur, T_lr, T_ll]."""
    return np.asarray(np.linalg.solve(geom.matrix(), np.asarray(wrench_j, dtype=float)))


def rotor_thrusts_numbered(geom: MixerGeometry, wrench_j: Vec) -> Vec:
    """Eq. 3.89 in qrbp's rotor numbering (rotor 1..4 = index 0..3)."""
    out = np.empty(4)
    out[list(THESIS_TO_ROTOR_INDEX)] = rotor_thrusts(geom, wrench_j)
    return out


def wrench_from_rotors(geom: MixerGeometry, thrusts_thesis_order: Vec) -> Vec:
    """Eq. 3.90 forward: ``[T_u, T_l, M_x, M_z]`` of four rotor thrusts."""
    return np.asarray(geom.matrix() @ np.asarray(thrusts_thesis_order, dtype=float))


def pixhawk_wrench(geom: MixerGeometry, wrench_j: Vec) -> Vec:
    """Eq. 4.1-4.2 (decision #2): ``[T, M_x^P, M_y^P, M_z^P]`` of ``[T_u, T_l, M_x, M_z]``."""
    return np.asarray(mixer_j_to_p(geom.l_m) @ np.asarray(wrench_j, dtype=float))


def j_wrench_from_pixhawk(geom: MixerGeometry, wrench_p: Vec) -> Vec:
    """Inverse of :func:`pixhawk_wrench`."""
    return np.asarray(np.linalg.solve(mixer_j_to_p(geom.l_m), np.asarray(wrench_p, dtype=float)))
