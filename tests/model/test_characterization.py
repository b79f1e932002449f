"""The simulated vehicle is the thesis's vehicle as characterized (eq. 4.3-4.6).

Runs the stand sweeps of Alg. 4.2.1-4.2.4 on the model (pure: mixer + ESC/motor curve at the map
voltage, no CAN, no time integration; ``test_stand_sweeps_on_the_simulator`` repeats them on the
clamped simulator with its battery), fits the thesis's polynomial forms and compares the fits with
the printed maps over the swept ranges.

Decisions (docs/thesis-decisions.md #1-#4): net thrust = T(U1, U) - T(U1, 0) so that +U gives +M
(#1); moment arms from the rotor positions (|y| for M_x^P, gap/2 for M_y^P) and signed reaction
torques about z^P for M_z^P (#2); the fits are compared only over the moment range the sweep covers
(#3); eq. 4.6's constant is 6.71e-3 (#4). Points where the stand reads no information (thrust 0 in
the ESC's dead band, or full power) are left out of the U1 fit.

Eq. 4.5's constant (-0.0284) cannot come from any sweep: by the algorithm's definition U3 = 0 has
zero net moment, so a fit through such data passes near (0, 0). The model reproduces eq. 4.5 up to
that constant (checked separately); its full deviation is about 0.028.
"""

from __future__ import annotations

import numpy as np
import pytest

from flight.model import rotor
from flight.model.frames import C_P_FROM_J
from flight.model.mixer import PixhawkMixer
from flight.model.params import load_vehicle
from flight.types import ActuatorInputs

P = load_vehicle()
POLY = np.polynomial.polynomial
EQ = {
    "U1": (0.0982, 0.0195, -0.000111),
    "U2": (-0.00515, 0.737, 0.00581, -0.237),
    "U3": (-0.0284, 0.588, 0.0173, -0.119),
    "U4": (6.71e-3, 1.56, -0.0624, -0.435),
}
SWEEP_K = {"U2": 10, "U3": 10, "U4": 8}


def _arms_p() -> np.ndarray:
    """(3, 4): moment about x^P, y^P per newton of each rotor (geometry), and z^P per newton."""
    arms = np.zeros((3, 4))
    for i, r in enumerate(P.rotors):
        pos_p = C_P_FROM_J @ np.asarray(r.position_frd_m)
        arms[0, i] = -pos_p[1]  # thrust along -z^P at y^P: M_x = -y T
        arms[1, i] = pos_p[0]  # M_y = x T
        arms[2, i] = r.spin * P.rotor_model.torque_to_thrust_m  # reaction torque cell about z^P
    return arms


def pure_stand(u: ActuatorInputs) -> np.ndarray:
    """Per-rotor thrust the stand reads at steady state (map voltage)."""
    out = PixhawkMixer(P).mix_reference(u)
    return np.asarray(rotor.rotor_thrust_n(P.rotor_model, out.commands))


def thrust_sweep(read) -> tuple[np.ndarray, np.ndarray]:
    """Alg. 4.2.1: U1 = 0.05 j, j = 1..20; total thrust."""
    u1 = 0.05 * np.arange(1, 21)
    return u1, np.array([read(ActuatorInputs(u, 0.0, 0.0, 0.0)).sum() for u in u1])


def moment_sweep(read, axis: str) -> tuple[np.ndarray, np.ndarray]:
    """Alg. 4.2.2-4.2.4: U = 0.05 k at U1 in {0.4, 0.5, 0.6}; net moment averaged over U1."""
    j = {"U2": 0, "U3": 1, "U4": 2}[axis]
    arms = _arms_p()[j]
    ks = SWEEP_K[axis]
    us = 0.05 * np.arange(-ks, ks + 1)
    moments = []
    for u in us:
        total = 0.0
        for u1 in (0.4, 0.5, 0.6):
            v = [u1, 0.0, 0.0, 0.0]
            v[1 + j] = u
            net = read(ActuatorInputs(*v)) - read(ActuatorInputs(u1, 0.0, 0.0, 0.0))
            total += float(arms @ net)
        moments.append(total / 3.0)
    return us, np.array(moments)


def fit_u1(u1: np.ndarray, thrust: np.ndarray) -> np.ndarray:
    informative = (thrust > 1e-6) & (thrust < P.rotor_model.total_thrust_max_n * 0.999)
    return POLY.polyfit(thrust[informative], u1[informative], 2)


def max_dev(
    fit: np.ndarray, eq: tuple[float, ...], lo: float, hi: float, drop_const: bool = False
) -> float:
    x = np.linspace(lo, hi, 400)
    ref = POLY.polyval(x, eq) - (eq[0] if drop_const else 0.0)
    got = POLY.polyval(x, fit) - (fit[0] if drop_const else 0.0)
    return float(np.max(np.abs(got - ref)))


def test_thrust_map_eq_4_3_is_reproduced() -> None:
    u1, thrust = thrust_sweep(pure_stand)
    assert thrust.max() == pytest.approx(71.0)  # the swept range of eq. 4.3
    assert max_dev(fit_u1(u1, thrust), EQ["U1"], 0.0, 71.0) < 0.02


@pytest.mark.parametrize("axis", ["U2", "U4"])
def test_moment_maps_eq_4_4_and_4_6_are_reproduced(axis: str) -> None:
    us, moments = moment_sweep(pure_stand, axis)
    assert moments[0] < 0 < moments[-1]  # decision #1: +U gives +M
    fit = POLY.polyfit(moments, us, 3)
    assert max_dev(fit, EQ[axis], moments.min(), moments.max()) < 0.02


def test_moment_map_eq_4_5_up_to_its_constant() -> None:
    us, moments = moment_sweep(pure_stand, "U3")
    fit = POLY.polyfit(moments, us, 3)
    assert abs(fit[0]) < 0.005  # zero input, zero moment
    # slope and cubic term as printed; the constant (and with it the small quadratic term)
    # differ: total deviation ~0.028, at M = 0
    assert fit[1] == pytest.approx(EQ["U3"][1], rel=0.01)
    assert fit[3] == pytest.approx(EQ["U3"][3], rel=0.02)
    assert max_dev(fit, EQ["U3"], moments.min(), moments.max()) < 0.03


def test_a_plain_linear_channel_would_not_reproduce_the_thesis_maps() -> None:
    """Why the model carries the measured maps: PX4's linear mixer misses them by > 0.02."""
    from dataclasses import replace

    linear = replace(P, pixhawk=replace(P.pixhawk, moment_channel="linear"))
    mixer = PixhawkMixer(linear)

    def read(u: ActuatorInputs) -> np.ndarray:
        return np.asarray(rotor.rotor_thrust_n(P.rotor_model, mixer.mix_reference(u).commands))

    us, moments = moment_sweep(read, "U2")
    fit = POLY.polyfit(moments, us, 3)
    assert max_dev(fit, EQ["U2"], moments.min(), moments.max()) > 0.02


@pytest.mark.slow
def test_stand_sweeps_on_the_simulator() -> None:
    """Same sweeps on the clamped simulator (rotor lag settled, battery sag and discharge on).

    The thesis characterized "within a certain operating range in terms of voltage"; over these
    sweeps the simulated pack drains from 90 % to about 83 % and sags under load, which moves the
    fits by up to ~0.02 in U (measured 0.019-0.021), hence the 0.025 bound here."""
    from flight.sim import Simulator

    sim = Simulator(stand="thrust")

    def read(u: ActuatorInputs) -> np.ndarray:
        sim.step(u, 0.15)
        return sim.load_cells().thrust_n

    u1, thrust = thrust_sweep(read)
    assert max_dev(fit_u1(u1, thrust), EQ["U1"], 0.0, 71.0) < 0.025
    for axis in ("U2", "U4"):
        us, moments = moment_sweep(read, axis)
        fit = POLY.polyfit(moments, us, 3)
        assert max_dev(fit, EQ[axis], moments.min(), moments.max()) < 0.025, axis
