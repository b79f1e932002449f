"""The Pixhawk side: normalized inputs U1..U4 -> four motor commands (PX4-like, with saturation).

Chain (what PX4 does for this Quad-X-in-frame-P airframe, see :mod:`flight.model.frames`):

1. U1 -> collective thrust ``T = eq. 4.3 inverted`` (PX4 passes U1 straight to the motors; the
   motor/ESC curve is what eq. 4.3 measured).
2. U2, U3, U4 -> moments M_x^P, M_y^P, M_z^P through the moment channels (``PixhawkParams``: the
   thesis's maps eq. 4.4-4.6 inverted on their monotonic branch, M(U) = U_map^-1(U) - M0 with
   M0 = U_map^-1(0), so that U = 0 gives no moment as the sweeps define it; inputs beyond the
   branch give the branch-edge moment: docs/thesis-decisions.md #3). Eq. 4.5's constant (-0.0284)
   thus shows as a 0.048 N m offset of M_y^P between the map and the model: a calibration error the
   controllers' integral / adaptive terms absorb (as on the real vehicle).
3. Allocation by the inverse of the effectiveness matrix of the real geometry (eq. 3.89-3.90 in
   frame P): rotor thrusts from [T, M_x^P, M_y^P, M_z^P]; arms are the rotor positions (|y| for
   M_x^P, gap/2 for M_y^P) and the torque-to-thrust ratio (metres) for M_z^P.
4. Saturation as PX4's multicopter mixer with airmode off: roll/pitch first (collective lowered
   at the top; roll/pitch scaled down at the bottom), then yaw, for which the collective may rise
   by up to 15 % of a rotor's full thrust, then yaw is reduced. Saturation is reported.
5. Each rotor thrust -> motor command by eq. 4.3 (the ESC/motor nonlinearity); U1 below the ESC's
   start (eq. 4.3's constant) passes through unchanged (motors idle, no thrust).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.model import rotor as rotor_model
from flight.model.frames import C_P_FROM_J
from flight.model.params import VehicleParams
from flight.types import U1_RANGE, U_MOMENT_RANGE, ActuatorInputs

YAW_THRUST_BOOST = 0.15
"""PX4 mixer: fraction of full rotor thrust the collective may rise by to keep the yaw moment."""


@dataclass(frozen=True)
class MixerOutput:
    """One mixing result.

    ``commands``: normalized motor commands (4,) in [0, 1]; ``thrust_sp_n``: rotor thrust set
    points (4,) at the map voltage; ``wrench_p``: [T, M_x^P, M_y^P, M_z^P] realized by them;
    ``saturated``: names of the channels that were limited.
    """

    commands: NDArray[np.float64]
    thrust_sp_n: NDArray[np.float64]
    wrench_p: NDArray[np.float64]
    saturated: tuple[str, ...]


def effectiveness_p(params: VehicleParams) -> NDArray[np.float64]:
    """(4, 4) matrix: [T, M_x^P, M_y^P, M_z^P] per newton of each rotor's thrust (eq. 3.90 in P)."""
    b = np.zeros((4, 4))
    c_t = params.rotor_model.torque_to_thrust_m
    x_hat = np.array([1.0, 0.0, 0.0])
    for i, r in enumerate(params.rotors):
        m_j = np.cross(np.asarray(r.position_frd_m), x_hat) - r.spin * c_t * x_hat
        b[0, i] = 1.0
        b[1:, i] = C_P_FROM_J @ m_j
    return b


class MomentChannel:
    """Input U of one moment axis -> moment in N m (inverse of a cubic map U(M), monotonic branch)."""

    def __init__(self, coeffs: tuple[float, ...], linear: bool) -> None:
        self.coeffs = np.asarray(coeffs, dtype=float)
        self.linear = linear
        self.slope = float(self.coeffs[1])
        m_lo, m_hi = self._monotonic_branch()
        self.m_range = (m_lo, m_hi)
        grid = np.linspace(m_lo, m_hi, 4001)
        self.u_grid = np.polynomial.polynomial.polyval(grid, self.coeffs)
        # zero input must give zero moment: shift by the map's own zero crossing M0 = U^-1(0)
        self.m0 = float(np.interp(0.0, self.u_grid, grid))
        self.m_grid = grid - self.m0

    def _monotonic_branch(self) -> tuple[float, float]:
        d = np.polynomial.polynomial.polyder(self.coeffs)
        roots = np.roots(d[::-1]) if np.any(d[1:]) else np.array([])
        real = [float(r.real) for r in np.atleast_1d(roots) if abs(r.imag) < 1e-12]
        lo = max([r for r in real if r < 0], default=-5.0)
        hi = min([r for r in real if r > 0], default=5.0)
        return max(lo, -5.0), min(hi, 5.0)

    def moment_nm(self, u: float) -> float:
        if self.linear:
            return u / self.slope
        return float(np.interp(u, self.u_grid, self.m_grid))

    def input_for(self, moment_nm: float) -> float:
        """Inverse (the map itself without its constant): for tests and calibrations."""
        if self.linear:
            return moment_nm * self.slope
        return float(np.interp(moment_nm, self.m_grid, self.u_grid))


class PixhawkMixer:
    """U1..U4 -> motor commands for one vehicle (see the module docstring)."""

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        self.rotor = params.rotor_model
        self.b = effectiveness_p(params)
        self.a = np.linalg.inv(self.b)
        linear = params.pixhawk.moment_channel == "linear"
        px = params.pixhawk
        self.channels = (
            MomentChannel(px.u2_of_moment_x_coeffs, linear),
            MomentChannel(px.u3_of_moment_y_coeffs, linear),
            MomentChannel(px.u4_of_moment_z_coeffs, linear),
        )
        self.t_max = self.rotor.thrust_max_n
        self.u_start = self.rotor.u1_of_total_thrust_coeffs[0]

    def mix(self, inputs: ActuatorInputs) -> MixerOutput:
        return self.mix_reference(inputs)

    def wrench_of_inputs(self, inputs: ActuatorInputs) -> NDArray[np.float64]:
        """Requested [T, M_x^P, M_y^P, M_z^P] of (clipped) inputs."""
        u = inputs.clipped()
        t = float(rotor_model.total_thrust_n(self.rotor, u.u1))
        mx, my, mz = (ch.moment_nm(v) for ch, v in zip(self.channels, (u.u2, u.u3, u.u4)))
        return np.array([t, mx, my, mz])

    def mix_reference(self, inputs: ActuatorInputs) -> MixerOutput:
        """Pure numpy mixer (the reference of the compiled one in ``flight.sim``)."""
        sat: list[str] = []
        lo, hi = U_MOMENT_RANGE
        raw = inputs.as_array()
        if not U1_RANGE[0] <= raw[0] <= U1_RANGE[1]:
            sat.append("u1")
        sat += [n for n, v in zip(("u2", "u3", "u4"), raw[1:]) if not lo <= v <= hi]
        w = self.wrench_of_inputs(inputs)
        t_rp = self.a @ np.array([w[0], w[1], w[2], 0.0])
        t_y = self.a @ np.array([0.0, 0.0, 0.0, w[3]])
        t_rp, rp_sat = self._fit_roll_pitch(t_rp, w[0] / 4.0)
        thrust, yaw_sat = self._fit_yaw(t_rp, t_y)
        if rp_sat:
            sat.append("roll_pitch")
        if yaw_sat:
            sat.append("yaw")
        commands = np.asarray(rotor_model.command_for_rotor_thrust(self.rotor, thrust), dtype=float)
        idle = float(np.clip(inputs.u1, 0.0, self.u_start))
        commands = np.where(thrust > 0.0, commands, idle)
        return MixerOutput(commands, thrust, self.b @ thrust, tuple(sat))

    def _fit_roll_pitch(
        self, t: NDArray[np.float64], base: float
    ) -> tuple[NDArray[np.float64], bool]:
        diff = t - base
        if t.max() - t.min() > self.t_max:  # cannot fit at any collective: scale the moments
            diff = diff * self.t_max / (t.max() - t.min())
            t = base + diff
        if t.max() > self.t_max:  # airmode off: lower the collective at the top
            return t - (t.max() - self.t_max), True
        if t.min() < 0.0:  # ... and reduce roll/pitch at the bottom
            k = base / max(base - t.min(), 1e-12)
            return base + diff * k, True
        return t, False

    def _fit_yaw(
        self, t_rp: NDArray[np.float64], t_y: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], bool]:
        t = t_rp + t_y
        if t.min() >= 0.0 and t.max() <= self.t_max:
            return t, False
        boost = min(max(-t.min(), 0.0), YAW_THRUST_BOOST * self.t_max, self.t_max - t_rp.max())
        t_rp = t_rp + max(boost, 0.0)
        # largest yaw fraction k in [0, 1] keeping every rotor in [0, t_max]
        k = 1.0
        for base_i, y_i in zip(t_rp, t_y):
            if y_i > 0:
                k = min(k, (self.t_max - base_i) / y_i)
            elif y_i < 0:
                k = min(k, -base_i / y_i)
        k = max(k, 0.0)
        return np.clip(t_rp + k * t_y, 0.0, self.t_max), True
