"""Each stand constraint holds (clamped: no motion; pendulum: pivot fixed; gimbals: free axes)."""

from __future__ import annotations

import numpy as np
import pytest

from flight.errors import ConfigError
from flight.model.frames import quat_to_rotation
from flight.sim import Simulator
from flight.sim.stands import STAND_JOINTS
from flight.types import ActuatorInputs

PUSH = ActuatorInputs(0.6, 0.2, -0.15, 0.1)


def test_thrust_stand_is_clamped_and_reads_load_cells() -> None:
    sim = Simulator(stand="thrust")
    start = sim.truth()
    sim.step(PUSH, 1.0)
    tr = sim.truth()
    np.testing.assert_array_equal(tr.pos_ned_m, start.pos_ned_m)
    np.testing.assert_array_equal(tr.q_wxyz, start.q_wxyz)
    np.testing.assert_array_equal(tr.omega_frd_rad_s, np.zeros(3))
    cells = sim.load_cells()
    np.testing.assert_allclose(cells.thrust_n, sim.rotor_thrust_n())
    assert np.all(cells.thrust_n > 1.0)
    c_t = sim.params.rotor_model.torque_to_thrust_m
    np.testing.assert_allclose(np.abs(cells.torque_nm), c_t * cells.thrust_n)
    assert np.all(np.sign(cells.torque_nm) == [1, 1, -1, -1])  # + about z^P for rotors 1, 2


def test_pendulum_pivot_stays_fixed_and_all_rotations_are_free() -> None:
    sim = Simulator(stand="pendulum")
    pivot_b = np.array(STAND_JOINTS["pendulum"].pivot_frd_m)

    def pivot_ned() -> np.ndarray:
        tr = sim.truth()
        return tr.pos_ned_m + quat_to_rotation(tr.q_wxyz) @ pivot_b

    p0 = pivot_ned()
    sim.step(PUSH, 0.6)
    tr = sim.truth()
    np.testing.assert_allclose(pivot_ned(), p0, atol=1e-9)
    assert np.all(np.abs(tr.omega_frd_rad_s) > 0.05)  # three rotations move
    assert np.linalg.norm(tr.pos_ned_m) > 0.01  # the centre of mass swings about the pivot
    # an inverted pendulum: without thrust it falls over from a small tilt
    off = Simulator(stand="pendulum")
    off.set_state(omega_frd_rad_s=np.array([0.0, 0.05, 0.0]))
    off.step(ActuatorInputs.zero(), 1.0)
    assert abs(off.truth().omega_frd_rad_s[1]) > 0.5


def test_wooden_pendulum_friction_holds_small_moments() -> None:
    small = ActuatorInputs(0.5, 0.05, 0.0, 0.0)
    steel, wood = Simulator(stand="pendulum"), Simulator(stand="pendulum-wood")
    for sim in (steel, wood):
        sim.step(small, 0.3)
    assert abs(wood.truth().omega_frd_rad_s[2]) < 0.2 * abs(steel.truth().omega_frd_rad_s[2])


def test_gimbal_long_moves_pitch_only() -> None:
    sim = Simulator(stand="gimbal-long")
    p0 = sim.truth().pos_ned_m
    sim.step(PUSH, 0.5)
    tr = sim.truth()
    np.testing.assert_array_equal(tr.pos_ned_m, p0)
    assert tr.omega_frd_rad_s[0] == 0.0 and tr.omega_frd_rad_s[2] == 0.0
    assert abs(tr.omega_frd_rad_s[1]) > 0.1
    # body y axis never moves
    np.testing.assert_allclose(quat_to_rotation(tr.q_wxyz)[:, 1], [0.0, 1.0, 0.0], atol=1e-9)


def test_gimbal_rollyaw_moves_roll_and_yaw_only() -> None:
    sim = Simulator(stand="gimbal-rollyaw")
    p0 = sim.truth().pos_ned_m
    sim.step(PUSH, 0.5)
    tr = sim.truth()
    np.testing.assert_array_equal(tr.pos_ned_m, p0)
    assert tr.omega_frd_rad_s[1] == 0.0
    assert abs(tr.omega_frd_rad_s[0]) > 0.05 and abs(tr.omega_frd_rad_s[2]) > 0.05


def test_unknown_stand_is_refused() -> None:
    with pytest.raises(ConfigError, match="stand 'bench'"):
        Simulator(stand="bench")
