"""Rotor / ESC / motor static model from the thesis's measured thrust map (eq. 4.3).

Eq. 4.3 gives the total thrust of the four rotors when all get the same command u:
``u = c0 + c1 T + c2 T^2`` for T in [0, 71] N. One rotor gives a quarter of it. Inverting it:
``T(u) = (c1 - sqrt(c1^2 + 4 c2 (u - c0))) / (-2 c2)`` (c2 < 0). Below ``u = c0`` the ESC does not
spin the motor up (no thrust); above ``u_full = U1(71 N) = 0.923`` the ESC is at full power
(its endpoint calibration ends before PWM max) and the thrust stays at 71 N / 4.
At bus voltage V the thrust scales with (V / map_voltage_v)^2 (rotor speed ~ duty x V).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from flight.model.params import RotorModel

FloatOrArray = float | NDArray[np.float64]


def u_full(model: RotorModel) -> float:
    """Command at which the ESC reaches full power (U1 of eq. 4.3 at the maximum thrust)."""
    c0, c1, c2 = model.u1_of_total_thrust_coeffs
    t = model.total_thrust_max_n
    return c0 + c1 * t + c2 * t * t


def total_thrust_n(model: RotorModel, u: FloatOrArray) -> FloatOrArray:
    """Total static thrust (4 rotors, same command ``u``) at the map voltage: eq. 4.3 inverted."""
    c0, c1, c2 = model.u1_of_total_thrust_coeffs
    uc = np.clip(np.asarray(u, dtype=float), c0, u_full(model))
    disc = np.maximum(c1 * c1 + 4.0 * c2 * (uc - c0), 0.0)
    t = (c1 - np.sqrt(disc)) / (-2.0 * c2) if c2 != 0 else (uc - c0) / c1
    return t if np.ndim(t) else float(t)


def rotor_thrust_n(model: RotorModel, u: FloatOrArray) -> FloatOrArray:
    """Static thrust of one rotor at command ``u`` (map voltage)."""
    return total_thrust_n(model, u) / 4.0


def command_for_rotor_thrust(model: RotorModel, thrust_n: FloatOrArray) -> FloatOrArray:
    """Motor command giving ``thrust_n`` on one rotor (eq. 4.3 at 4 x thrust), clipped to range."""
    c0, c1, c2 = model.u1_of_total_thrust_coeffs
    t = np.clip(4.0 * np.asarray(thrust_n, dtype=float), 0.0, model.total_thrust_max_n)
    u = c0 + c1 * t + c2 * t * t
    return u if np.ndim(u) else float(u)


def induced_velocity_m_s(model: RotorModel, thrust_n: FloatOrArray, rho: float) -> FloatOrArray:
    """Momentum-theory induced velocity at the disk in hover, sqrt(T / (2 rho A))."""
    return np.sqrt(np.maximum(thrust_n, 0.0) / (2.0 * rho * model.disk_area_m2))


def electrical_power_w(model: RotorModel, thrust_n: FloatOrArray, rho: float) -> FloatOrArray:
    """Electrical power of one rotor: ideal induced power / (figure of merit x drive efficiency)."""
    t = np.maximum(thrust_n, 0.0)
    ideal = t * np.sqrt(t / (2.0 * rho * model.disk_area_m2))
    return ideal / (model.figure_of_merit * model.drive_efficiency)
