"""A tiny stand-in flight model with the methods of ``flight.sim.Simulator`` that the link uses.

Private to the link tests: a rigid body with linear thrust (U1 = 0.48 hovers), moments in frame P
proportional to U2..U4, a flat ground at the start point, a quad X mixer; it integrates in frame P
and reports frame J like the real model (hover = nose up). Cheap and exactly predictable, for the
protocol and clock tests; the real model (``flight.sim.Simulator``) is used by the contract suite.
"""

from __future__ import annotations

import numpy as np

from flight.link.geo import quat_multiply, quat_p_to_j
from flight.model.frames import C_P_FROM_J
from flight.types import ActuatorInputs, StateEstimate

G = 9.80665


class StandInSimulator:
    def __init__(self, stand: str = "free", seed: int = 0, physics_hz: float = 1000.0) -> None:
        self.stand = stand
        self.physics_dt_s = 1.0 / physics_hz
        self.mass_kg = 2.0
        self.inertia = np.array([0.03, 0.03, 0.05])
        self.moment_gain_nm = np.array([1.0, 1.0, 0.2])
        self._t = 0.0
        self.pos = np.zeros(3)
        self.vel = np.zeros(3)
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.omega = np.zeros(3)
        self.last_inputs = ActuatorInputs.zero()
        self.step_calls = 0

    @property
    def t_s(self) -> float:
        return self._t

    def step(self, inputs: ActuatorInputs, duration_s: float) -> None:
        self.step_calls += 1
        self.last_inputs = inputs
        n = max(1, int(round(duration_s / self.physics_dt_s)))
        dt = duration_s / n
        u = inputs.clipped()
        for _ in range(n):
            self._integrate(u, dt)
        self._t += duration_s

    def _rotation(self) -> np.ndarray:
        w, x, y, z = self.q
        return np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
            ]
        )

    def _integrate(self, u: ActuatorInputs, dt: float) -> None:
        if self.stand != "free":
            return  # clamped to the stand: no motion
        thrust_n = u.u1 / 0.48 * self.mass_kg * G
        acc = self._rotation() @ np.array([0.0, 0.0, -thrust_n / self.mass_kg]) + [0, 0, G]
        moment = self.moment_gain_nm * np.array([u.u2, u.u3, u.u4])
        self.omega = self.omega + dt * (moment / self.inertia)
        self.vel = self.vel + dt * acc
        self.pos = self.pos + dt * self.vel
        dq = np.concatenate([[1.0], 0.5 * self.omega * dt])
        self.q = quat_multiply(self.q, dq)
        self.q /= np.linalg.norm(self.q)
        if self.pos[2] >= 0.0 and self.vel[2] >= 0.0:  # on the ground
            self.pos[2] = 0.0
            self.vel[:] = 0.0
            self.omega[:] = 0.0
            self.q = np.array([1.0, 0.0, 0.0, 0.0])

    def estimate(self) -> StateEstimate:
        # the state is kept in frame P (level in hover); report body frame J like the real model
        return StateEstimate(
            self._t,
            self.pos.copy(),
            self.vel.copy(),
            quat_p_to_j(self.q),
            C_P_FROM_J.T @ self.omega,
        )

    def truth(self) -> StateEstimate:
        return self.estimate()

    def motor_outputs(self) -> np.ndarray:
        u = self.last_inputs.clipped()
        mix = np.array([[1, -1, 1, 1], [1, 1, -1, 1], [1, 1, 1, -1], [1, -1, -1, -1]], dtype=float)
        return np.clip(mix @ u.as_array(), 0.0, 1.0)

    def rotor_thrust_n(self) -> np.ndarray:
        return self.motor_outputs() * self.mass_kg * G / 2.0

    def load_cells(self) -> dict[str, np.ndarray]:
        return {"thrust_n": self.rotor_thrust_n(), "torque_nm": self.rotor_thrust_n() * 0.013}

    def battery_v(self) -> float:
        return 24.9  # 6S, nearly full
