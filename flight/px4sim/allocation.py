"""PX4's multicopter control allocation and motor thrust model, for the simulated vehicle (pure).

What PX4 v1.15 does with ``thrust_and_torque`` offboard setpoints, rebuilt from its source
structure (ActuatorEffectivenessRotors, ControlAllocationPseudoInverse,
ControlAllocationSequentialDesaturation, FunctionMotors):

1. Effectiveness from the rotor geometry, ``CA_ROTORn_*``-style: per rotor a position and thrust
   axis in the Pixhawk's body FRD (frame P), a thrust coefficient CT and a moment ratio KM
   (positive for a counter-clockwise rotor); column i is ``[CT (r x a) - CT KM a, CT a]``
   (moments, then forces) per unit of actuator.
2. The mix is the pseudo-inverse, normalized as PX4 normalizes it: roll and pitch columns by
   ``max(sqrt(|col|^2 / (n_nonzero / 2)))``, yaw by its column maximum, each thrust axis by the
   mean of its absolute entries, so a unit torque or thrust setpoint is a comparable motor
   command on any airframe.
3. Sequential desaturation with airmode off: roll/pitch/thrust first (thrust only reduced),
   then roll and pitch reduced, then yaw added (15 % head-room above full, then reduced).
4. Each motor's normalized thrust -> output command by the inverse of PX4's thrust model
   ``thrust = (1 - f) u + f u^2`` with ``f = THR_MDL_FAC``; NaN stays NaN (stopped).

This is deliberately not the thesis's maps (eq. 4.4-4.6): on the DDS path PX4's allocator sits
where the thesis's Pixhawk mixer sat, and the stand refits the maps through it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.model.frames import C_P_FROM_J
from flight.model.params import VehicleParams

Array = NDArray[np.float64]
YAW_HEADROOM = 0.15
"""PX4 lets yaw use 15 % of the actuator range above full before reducing yaw."""
EPS = 1e-7


@dataclass(frozen=True, slots=True)
class RotorGeometry:
    """One rotor as PX4's CA_ROTORn_PX/PY/PZ, _AX/_AY/_AZ, _CT, _KM parameters give it."""

    position_frd_m: tuple[float, float, float]
    axis_frd: tuple[float, float, float] = (0.0, 0.0, -1.0)
    ct_n: float = 6.5
    km_m: float = 0.05


def rotors_from_airframe(params: VehicleParams) -> tuple[RotorGeometry, ...]:
    """CA_ROTOR* of the airframe: positions and thrust axis of frame J seen in frame P.

    The airframe's rotor ``spin`` +1 turns about its thrust axis (counter-clockwise seen from
    above in hover), PX4's positive KM; KM is the torque-to-thrust ratio, CT a rotor's full thrust.
    """
    model = params.rotor_model
    ct = model.thrust_max_n
    axis = C_P_FROM_J @ np.array([1.0, 0.0, 0.0])
    out = []
    for r in params.rotors:
        pos = C_P_FROM_J @ np.asarray(r.position_frd_m, dtype=float)
        out.append(
            RotorGeometry(
                (float(pos[0]), float(pos[1]), float(pos[2])),
                (float(axis[0]), float(axis[1]), float(axis[2])),
                ct,
                r.spin * model.torque_to_thrust_m,
            )
        )
    return tuple(out)


def effectiveness(rotors: Sequence[RotorGeometry]) -> Array:
    """(6, n): [Mx, My, Mz, Fx, Fy, Fz] per unit actuator (ActuatorEffectivenessRotors)."""
    e = np.zeros((6, len(rotors)))
    for i, r in enumerate(rotors):
        pos, axis = np.asarray(r.position_frd_m), np.asarray(r.axis_frd)
        axis = axis / np.linalg.norm(axis)
        e[:3, i] = r.ct_n * np.cross(pos, axis) - r.ct_n * r.km_m * axis
        e[3:, i] = r.ct_n * axis
    return e


def normalized_mix(e: Array) -> Array:
    """(n, 6) pseudo-inverse of ``e`` scaled as ControlAllocationPseudoInverse normalizes it."""
    mix: Array = np.asarray(np.linalg.pinv(e), dtype=np.float64)
    scale = np.ones(6)
    nonzero = [int(np.sum(np.abs(mix[:, k]) > 1e-3)) for k in (0, 1)]
    rp = [
        math.sqrt(float(mix[:, k] @ mix[:, k]) / (n / 2.0)) if n else 1.0
        for k, n in zip((0, 1), nonzero)
    ]
    scale[0] = scale[1] = max(rp)
    scale[2] = float(mix[:, 2].max())
    scale[5] = 1.0
    for axis in (5, 4, 3):  # thrust z first: x and y fall back to its scale
        col = np.abs(mix[:, axis])
        n = int(np.sum(col > np.finfo(np.float32).eps))
        scale[axis] = float(col.sum() / n) if n else scale[5]
    for k in range(6):
        if scale[k] > np.finfo(np.float32).eps:
            mix[:, k] /= scale[k]
    mix[np.abs(mix) < 1e-3] = 0.0
    return mix


def _desaturation_gain(direction: Array, sp: Array, lo: Array, hi: Array) -> float:
    k_min = k_max = 0.0
    for d, s, a, b in zip(direction, sp, lo, hi):
        if abs(d) < EPS:
            continue
        for limit in ((a,) if s < a else ()) + ((b,) if s > b else ()):
            k = (limit - s) / d
            k_min, k_max = min(k_min, k), max(k_max, k)
    return k_min + k_max


def _desaturate(
    sp: Array, direction: Array, lo: Array, hi: Array, increase_only: bool = False
) -> Array:
    gain = _desaturation_gain(direction, sp, lo, hi)
    if increase_only and gain < 0.0:
        return sp
    sp = sp + gain * direction
    gain = 0.5 * _desaturation_gain(direction, sp, lo, hi)
    if increase_only and gain < 0.0:
        return sp
    return sp + gain * direction


class ControlAllocator:
    """torque (3) + thrust (3), normalized body FRD -> n motor thrust fractions in [0, 1]."""

    def __init__(self, rotors: Sequence[RotorGeometry]) -> None:
        self.rotors = tuple(rotors)
        self.mix = normalized_mix(effectiveness(self.rotors))
        n = len(self.rotors)
        self.lo, self.hi = np.zeros(n), np.ones(n)

    def allocate(self, torque: Sequence[float], thrust: Sequence[float]) -> Array:
        """ControlAllocationSequentialDesaturation with airmode disabled (PX4's default)."""
        c = np.concatenate([np.asarray(torque, dtype=float), np.asarray(thrust, dtype=float)])
        mix, lo, hi = self.mix, self.lo, self.hi
        no_yaw = c.copy()
        no_yaw[2] = 0.0
        sp = mix @ no_yaw
        sp = _desaturate(sp, mix[:, 5], lo, hi, increase_only=True)  # only reduce thrust
        sp = _desaturate(sp, mix[:, 0], lo, hi)
        sp = _desaturate(sp, mix[:, 1], lo, hi)
        sp = sp + mix[:, 2] * c[2]
        sp = _desaturate(sp, mix[:, 2], lo, hi + (hi - lo) * YAW_HEADROOM)
        sp = _desaturate(sp, mix[:, 5], lo, hi, increase_only=True)
        return np.clip(sp, lo, hi)


def thrust_model_output(values: Array, thr_mdl_fac: float) -> Array:
    """FunctionMotors: normalized thrust -> output command inverting (1 - f) u + f u^2."""
    v = np.asarray(values, dtype=float)
    f = float(thr_mdl_fac)
    if not 0.0 < f <= 1.0:
        return v.copy()
    b = 1.0 - f
    t1, t2 = b / (2.0 * f), b * b / (4.0 * f * f)
    with np.errstate(invalid="ignore"):
        pos = -t1 + np.sqrt(t2 + np.maximum(v, 0.0) / f)
        neg = t1 - np.sqrt(t2 - np.minimum(v, 0.0) / f)
    return np.where(v > 0.0, pos, np.where(v < 0.0, neg, np.where(np.isnan(v), np.nan, 0.0)))


def motor_outputs(controls: Array, thr_mdl_fac: float) -> Array:
    """ActuatorMotors.control (or allocated thrusts) -> commands the ESCs get: the thrust model,
    NaN -> 0 (stopped), negative -> 0 (no reversible motors), clipped to [0, 1]."""
    out = thrust_model_output(np.asarray(controls, dtype=float), thr_mdl_fac)
    out = np.where(np.isfinite(out), out, 0.0)
    return np.clip(out, 0.0, 1.0)
