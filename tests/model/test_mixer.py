"""Pixhawk mixer: inverse round trip, sign of each moment against the rotor geometry, units."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flight.model import rotor
from flight.model.mixer import PixhawkMixer, effectiveness_p
from flight.model.params import load_vehicle
from flight.sim.mixing import CompiledMixer
from flight.sim.packing import pack_params
from flight.types import ActuatorInputs

P = load_vehicle()
MIXER = PixhawkMixer(P)
COMPILED = CompiledMixer(P, pack_params(P, "free"))


def test_allocation_is_the_inverse_of_the_effectiveness() -> None:
    np.testing.assert_allclose(MIXER.b @ MIXER.a, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(effectiveness_p(P)[0], np.ones(4))


@settings(max_examples=150, deadline=None)
@given(st.floats(0.3, 0.7), st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), st.floats(-0.15, 0.15))
def test_round_trip_inputs_to_wrench_and_back(u1: float, u2: float, u3: float, u4: float) -> None:
    u = ActuatorInputs(u1, u2, u3, u4)
    out = MIXER.mix_reference(u)
    if out.saturated:
        return
    np.testing.assert_allclose(out.wrench_p, MIXER.wrench_of_inputs(u), atol=1e-9)
    # the motor commands reproduce the set point thrusts through the ESC/motor curve
    np.testing.assert_allclose(
        rotor.rotor_thrust_n(P.rotor_model, out.commands), out.thrust_sp_n, atol=1e-9
    )
    # moment channels invert the thesis maps (without their constant offsets)
    for ch, ui, mi in zip(MIXER.channels, (u2, u3, u4), out.wrench_p[1:]):
        assert ch.input_for(mi) == pytest.approx(ui, abs=1e-6)


def test_zero_moment_inputs_give_equal_commands_equal_to_u1() -> None:
    out = MIXER.mix_reference(ActuatorInputs(0.5, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(out.commands, 0.5, atol=1e-12)
    np.testing.assert_allclose(out.wrench_p[1:], 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("axis", "raised"),
    [
        (1, (1, 2)),  # +U2 (+M_x^P): left rotors (2, 3; y < 0) push harder
        (2, (0, 2)),  # +U3 (+M_y^P): front rotors in P = lower wing (1, 3)
        (3, (0, 1)),  # +U4 (+M_z^P): rotors 1, 2 (reaction torque along +z^P)
    ],
)
def test_sign_of_each_moment_against_rotor_geometry(axis: int, raised: tuple[int, int]) -> None:
    u = [0.5, 0.0, 0.0, 0.0]
    u[axis] = 0.2
    out = MIXER.mix_reference(ActuatorInputs(*u))
    base = MIXER.mix_reference(ActuatorInputs(0.5, 0.0, 0.0, 0.0)).thrust_sp_n
    up = out.thrust_sp_n > base + 1e-9
    assert tuple(np.flatnonzero(up)) == raised
    # the realized moment, recomputed from positions and spins, has the commanded sign
    moment_j = np.zeros(3)
    for r, t in zip(P.rotors, out.thrust_sp_n):
        moment_j += np.cross(
            r.position_frd_m, [t, 0, 0]
        ) - r.spin * P.rotor_model.torque_to_thrust_m * t * np.array([1, 0, 0])
    from flight.model.frames import C_P_FROM_J

    moment_p = C_P_FROM_J @ moment_j
    assert moment_p[axis - 1] > 0
    others = [i for i in range(3) if i != axis - 1]
    np.testing.assert_allclose(moment_p[others], 0.0, atol=1e-9)


def test_torque_to_thrust_ratio_is_a_length_in_metres() -> None:
    """1 N more on rotors 1, 2 and 1 N less on 3, 4 gives 4 x 0.0125 N m of yaw, not 4 x 0.10."""
    b = effectiveness_p(P)
    m_z = b[3] @ np.array([1.0, 1.0, -1.0, -1.0])
    assert m_z == pytest.approx(4 * 0.0125)
    assert 0.005 < P.rotor_model.torque_to_thrust_m < 0.02


def test_saturation_is_reported_and_limits_hold() -> None:
    out = MIXER.mix_reference(ActuatorInputs(0.95, 0.5, 0.5, 0.5))
    assert "roll_pitch" in out.saturated or "yaw" in out.saturated
    assert np.all(out.thrust_sp_n <= P.rotor_model.thrust_max_n + 1e-9)
    assert np.all(out.commands <= 1.0) and np.all(out.commands >= 0.0)
    # yaw at low collective: PX4 raises the collective (up to 15 %) before cutting yaw
    low = MIXER.mix_reference(ActuatorInputs(0.4, 0.0, 0.0, 0.4))
    assert low.wrench_p[3] == pytest.approx(
        MIXER.wrench_of_inputs(ActuatorInputs(0.4, 0, 0, 0.4))[3]
    )
    assert low.wrench_p[0] > MIXER.wrench_of_inputs(ActuatorInputs(0.4, 0, 0, 0))[0]
    assert "u2" in MIXER.mix_reference(ActuatorInputs(0.5, 0.9, 0, 0)).saturated


@settings(max_examples=200, deadline=None)
@given(st.floats(-0.1, 1.1), st.floats(-0.7, 0.7), st.floats(-0.7, 0.7), st.floats(-0.7, 0.7))
def test_compiled_mixer_equals_reference(u1: float, u2: float, u3: float, u4: float) -> None:
    u = ActuatorInputs(u1, u2, u3, u4)
    a, b = COMPILED.mix(u), MIXER.mix_reference(u)
    np.testing.assert_allclose(a.commands, b.commands, atol=1e-9)
    assert a.saturated == b.saturated
