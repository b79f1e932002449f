"""The simulator's model errors reach the physics and not the Pixhawk's allocation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flight.errors import ConfigError
from flight.sim import _kernel as k
from flight.sim.model_error import (
    GUST_LENGTH_S,
    ModelError,
    parse_at,
    parse_rotor_factor,
    parse_triple,
    with_options,
)
from flight.sim.simulator import Simulator
from flight.types import ActuatorInputs

HOVERISH = ActuatorInputs(0.5, 0.0, 0.0, 0.0)


def _settled_thrust(err: ModelError) -> np.ndarray:
    sim = Simulator(stand="thrust", model_error=err)
    sim.step(HOVERISH, 1.0)
    return sim.rotor_thrust_n()


def test_rotor_efficiency_scales_one_rotor_only() -> None:
    nominal = _settled_thrust(ModelError())
    weak = _settled_thrust(ModelError(rotor_efficiency=(0.7, 1.0, 1.0, 1.0)))
    assert weak[0] == pytest.approx(0.7 * nominal[0], rel=3e-3)  # bus voltage: +0.15 %
    # the others see the (slightly higher) bus voltage of a lighter load, nothing else
    assert weak[1:] == pytest.approx(nominal[1:], rel=2e-3)


def test_mixer_keeps_the_nominal_airframe_under_a_cg_offset() -> None:
    nominal = Simulator(stand="thrust")
    shifted = Simulator(stand="thrust", model_error=ModelError(cg_offset_frd_m=(0, 0.03, 0)))
    u = ActuatorInputs(0.5, 0.05, -0.03, 0.02)
    np.testing.assert_allclose(shifted.mixer.mix(u).commands, nominal.mixer.mix(u).commands)


def test_cg_offset_gives_a_moment_in_free_flight() -> None:
    """Equal rotor thrusts about a CG 3 cm off along the span roll the vehicle (about body z
    for a thrust along body x: M = r x F with r = -offset)."""
    sim = Simulator(model_error=ModelError(cg_offset_frd_m=(0.0, 0.03, 0.0)))
    sim.set_state(pos_ned_m=np.array([0.0, 0.0, -2.0]), rotor_thrust_n=np.full(4, 6.0))
    sim.set_motor_commands(sim.motor_outputs(), 0.0)
    before = sim.truth().omega_frd_rad_s
    sim.set_motor_commands(np.full(4, 0.55), 0.05)
    w = sim.truth().omega_frd_rad_s - before
    assert abs(w[2]) > 0.05 and abs(w[2]) > 10 * abs(w[1])
    ref = Simulator()
    ref.set_state(pos_ned_m=np.array([0.0, 0.0, -2.0]), rotor_thrust_n=np.full(4, 6.0))
    ref.set_motor_commands(np.full(4, 0.55), 0.05)
    assert abs(ref.truth().omega_frd_rad_s[2]) < 0.1 * abs(w[2])


def test_payload_release_and_gust_vary_in_time() -> None:
    err = ModelError(payload_kg=0.4, payload_drop_s=5.0, gust_m_s=4.0, gust_start_s=2.0)
    sim = Simulator(model_error=err)
    m0 = sim.params.mass_kg
    sim.apply_model_error(1.0)
    assert sim._p[k.P_MASS] == pytest.approx(m0 + 0.4)
    assert list(sim._p[k.P_WIND : k.P_WIND + 3]) == [0.0, 0.0, 0.0]
    sim.apply_model_error(2.0 + GUST_LENGTH_S / 2)
    assert sim._p[k.P_WIND] == pytest.approx(4.0)
    sim.apply_model_error(6.0)
    assert sim._p[k.P_MASS] == pytest.approx(m0)
    assert sim._p[k.P_WIND] == 0.0


def test_wind_is_airspeed() -> None:
    """Still vehicle in a 5 m/s wind from the north is pushed south like one flying north."""
    windy = Simulator(model_error=ModelError(wind_ned_m_s=(-5.0, 0.0, 0.0)))
    moving = Simulator()
    for sim, v in ((windy, 0.0), (moving, 5.0)):
        sim.set_state(pos_ned_m=np.array([0.0, 0.0, -5.0]), vel_ned_m_s=np.array([v, 0, 0]))
        sim.set_motor_commands(np.zeros(4), 0.01)
    dv_windy = windy.truth().vel_ned_m_s[0]
    dv_moving = moving.truth().vel_ned_m_s[0] - 5.0
    assert dv_windy < 0 and dv_windy == pytest.approx(dv_moving, rel=0.02)


@pytest.mark.parametrize(
    ("kwargs", "word"),
    [
        ({"rotor_efficiency": (0.0, 1, 1, 1)}, "rotor efficiency"),
        ({"cg_offset_frd_m": (0.2, 0, 0)}, "cg offset"),
        ({"payload_kg": -1.0}, "payload"),
        ({"wind_ned_m_s": (math.nan, 0, 0)}, "wind"),
        ({"mass_scale": 0.0}, "mass_scale"),
    ],
)
def test_bad_model_errors_are_config_errors(kwargs: dict, word: str) -> None:
    with pytest.raises(ConfigError, match=word):
        ModelError(**kwargs)


def test_option_parsers_and_overrides() -> None:
    assert parse_triple("--wind-mps", "1,-2,0.5") == (1.0, -2.0, 0.5)
    assert parse_at("--payload-drop-kg", "0.3@7") == (0.3, 7.0)
    assert parse_rotor_factor("--rotor-efficiency", "2=0.8") == (2, 0.8)
    for fn, text in ((parse_triple, "1,2"), (parse_at, "3"), (parse_rotor_factor, "a=1")):
        with pytest.raises(ConfigError, match="--opt"):
            fn("--opt", text)
    err = with_options(ModelError(mass_scale=1.15), rotor_factors=[(3, 0.75)], gust=(2.0, 4.0))
    assert err.mass_scale == 1.15 and err.rotor_efficiency == (1.0, 1.0, 0.75, 1.0)
    assert (err.gust_m_s, err.gust_start_s) == (2.0, 4.0)
    with pytest.raises(ConfigError, match="rotor 5"):
        with_options(ModelError(), rotor_factors=[(5, 0.7)])
