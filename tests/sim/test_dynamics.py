"""Rigid-body physics of the simulator: exact free fall, conservation laws, trim, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from flight.model.frames import euler_zyx_to_quat, quat_to_rotation
from flight.model.params import GRAVITY_M_S2, load_vehicle
from flight.sim import BatchSimulator, EstimatorConfig, Simulator
from flight.types import ActuatorInputs

OFF = ActuatorInputs(0.0, 0.0, 0.0, 0.0)


def test_free_fall_is_exact() -> None:
    sim = Simulator(aero_scale=0.0)
    sim.set_state(pos_ned_m=np.array([0.0, 0.0, -50.0]), vel_ned_m_s=np.array([1.0, -2.0, 0.5]))
    sim.step(OFF, 2.0)
    tr = sim.truth()
    t = 2.0
    expected = np.array([1.0 * t, -2.0 * t, -50.0 + 0.5 * t + 0.5 * GRAVITY_M_S2 * t * t])
    np.testing.assert_allclose(tr.pos_ned_m, expected, atol=1e-9)
    np.testing.assert_allclose(tr.vel_ned_m_s, [1.0, -2.0, 0.5 + GRAVITY_M_S2 * t], atol=1e-9)
    assert tr.t_s == pytest.approx(2.0)


def test_torque_free_motion_conserves_momentum_energy_and_unit_quaternion() -> None:
    sim = Simulator(aero_scale=0.0)
    q0 = euler_zyx_to_quat(0.3, -0.4, 1.1)
    w0 = np.array([2.0, -3.0, 4.0])  # tumbling, not about a principal axis
    sim.set_state(pos_ned_m=np.array([0.0, 0.0, -1000.0]), q_wxyz=q0, omega_frd_rad_s=w0)
    inertia = sim.params.inertia_kgm2

    def invariants() -> tuple[np.ndarray, float]:
        tr = sim.truth()
        r = quat_to_rotation(tr.q_wxyz)
        return (
            r @ inertia @ tr.omega_frd_rad_s,
            0.5 * tr.omega_frd_rad_s @ inertia @ tr.omega_frd_rad_s,
        )

    h0, e0 = invariants()
    for _ in range(30):
        sim.step(OFF, 0.1)
        assert np.linalg.norm(sim.truth().q_wxyz) == pytest.approx(1.0, abs=1e-12)
    h1, e1 = invariants()
    np.testing.assert_allclose(h1, h0, rtol=1e-7, atol=1e-9)
    assert e1 == pytest.approx(e0, rel=1e-7)
    # it really tumbled
    assert not np.allclose(sim.truth().omega_frd_rad_s, w0, atol=0.1)


@pytest.mark.parametrize("aero_scale", [0.0, 1.0])
def test_hover_trim_needs_total_thrust_mg(aero_scale: float) -> None:
    """Held in the air by the baseline controller, the rotors carry the weight."""
    from flight.sim.baseline import build_baseline
    from flight.types import Setpoint

    sim = Simulator(aero_scale=aero_scale, estimator=EstimatorConfig().noiseless())
    ctrl = build_baseline(rate_hz=100.0)
    sim.set_state(pos_ned_m=np.array([0.0, 0.0, -1.0]), rotor_thrust_n=np.full(4, 5.9))
    sp = Setpoint(0.0, np.array([0.0, 0.0, -1.0]))
    ctrl.reset(sim.estimate())
    thrust = []
    for i in range(800):
        sim.step(ctrl.update(sim.estimate(), sp).inputs, 0.01)
        if i >= 500:
            thrust.append(sim.rotor_thrust_n().sum())
    weight = sim.params.mass_kg * GRAVITY_M_S2
    # with wings the blown strips add a little drag along -x (download): within 2 %
    tol = 0.002 if aero_scale == 0.0 else 0.02
    assert np.mean(thrust) == pytest.approx(weight, rel=tol)
    assert np.mean(thrust) >= weight * (1 - 1e-3)
    np.testing.assert_allclose(sim.truth().pos_ned_m, [0.0, 0.0, -1.0], atol=0.015)


def test_same_seed_same_result_and_noise_depends_on_seed() -> None:
    def run(seed: int) -> tuple[np.ndarray, np.ndarray]:
        sim = Simulator(seed=seed)
        ests = []
        for i in range(50):
            sim.step(ActuatorInputs(0.55, 0.02 * np.sin(i), 0.01, 0.0), 0.01)
            ests.append(sim.estimate().pos_ned_m)
        return sim.truth().pos_ned_m, np.array(ests)

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[0], c[0])  # truth does not depend on sensor noise
    assert not np.array_equal(a[1], c[1])


def test_estimate_is_delayed_sampled_and_call_pattern_independent() -> None:
    cfg = EstimatorConfig(rate_hz=250.0, delay_s=0.005).noiseless()
    sim = Simulator(aero_scale=0.0, estimator=cfg)
    sim.set_state(pos_ned_m=np.array([0.0, 0.0, -20.0]))
    sim.step(OFF, 0.1)
    est = sim.estimate()
    # newest sample on the 4 ms grid at least 5 ms old: t = 0.092 s
    assert est.t_s == pytest.approx(0.092)
    z_true_then = -20.0 + 0.5 * GRAVITY_M_S2 * 0.092**2
    assert est.pos_ned_m[2] == pytest.approx(z_true_then, abs=1e-9)
    noisy_a, noisy_b = Simulator(seed=1), Simulator(seed=1)
    noisy_a.step(OFF, 0.05)
    for _ in range(50):
        noisy_b.step(OFF, 0.001)
        noisy_b.estimate()
    np.testing.assert_array_equal(noisy_a.estimate().q_wxyz, noisy_b.estimate().q_wxyz)


def test_batch_matches_single_vehicles() -> None:
    scales = np.array([1.0, 1.2])
    batch = BatchSimulator(2, mass_scale=scales)
    singles = [Simulator(mass_scale=s) for s in scales]
    inputs = [ActuatorInputs(0.6, 0.05, -0.03, 0.02), ActuatorInputs(0.6, 0.05, -0.03, 0.02)]
    for _ in range(30):
        batch.step(inputs, 0.01)
        for sim, u in zip(singles, inputs):
            sim.step(u, 0.01)
    for i, sim in enumerate(singles):
        np.testing.assert_allclose(batch.positions_ned_m()[i], sim.truth().pos_ned_m, atol=1e-12)
    # the heavier one climbed less
    assert batch.positions_ned_m()[1][2] > batch.positions_ned_m()[0][2]


def test_vehicle_rests_on_the_ground_and_ground_is_below_the_tail() -> None:
    sim = Simulator()
    sim.step(OFF, 1.0)
    tr = sim.truth()
    np.testing.assert_allclose(tr.pos_ned_m, [0.0, 0.0, 0.0], atol=2e-3)
    assert sim.ground_contact()
    p = load_vehicle()
    tail = -(p.wings.quarter_chord_x_m - 0.75 * p.wings.chord_m)
    assert sim.ground_z_m == pytest.approx(tail, abs=5e-3)


def test_battery_sags_under_load_and_discharges() -> None:
    sim = Simulator(stand="thrust")
    v_idle = sim.battery_v()
    sim.step(ActuatorInputs(0.9, 0.0, 0.0, 0.0), 1.0)
    v_load = sim.battery_v()
    charge = sim.truth().battery_charge
    assert v_load < v_idle - 0.3  # sag under ~70 N of thrust
    assert charge < sim.params.battery.initial_charge
    sim.step(ActuatorInputs.zero(), 0.5)
    assert sim.battery_v() > v_load  # recovers when unloaded
    full = Simulator(stand="thrust")
    full.set_state(battery_charge=1.0)
    empty = Simulator(stand="thrust")
    empty.set_state(battery_charge=0.05)
    for s in (full, empty):
        s.step(ActuatorInputs(0.5, 0.0, 0.0, 0.0), 0.3)
    assert full.rotor_thrust_n().sum() > 1.05 * empty.rotor_thrust_n().sum()


def test_wing_forces_lift_up_and_drag_back_in_biplane_mode() -> None:
    """Nose level facing north at 12 m/s, sinking 1 m/s (alpha ~ +4.8 deg), rotors off."""
    dt = 0.001
    accel = {}
    for scale in (0.0, 1.0):
        sim = Simulator(aero_scale=scale)
        v0 = np.array([12.0, 0.0, 1.0])
        sim.set_state(
            pos_ned_m=np.array([0.0, 0.0, -30.0]), vel_ned_m_s=v0, q_wxyz=np.array([1.0, 0, 0, 0])
        )
        sim.step(OFF, dt)
        accel[scale] = (sim.truth().vel_ned_m_s - v0) / dt
    a_aero = accel[1.0] - accel[0.0]
    p = load_vehicle()
    q_dyn_area = 0.5 * p.aero.air_density_kg_m3 * 145.0 * p.wings.area_m2
    force = a_aero * p.mass_kg
    v_hat = np.array([12.0, 0.0, 1.0]) / np.hypot(12.0, 1.0)
    lift_hat = np.array([1.0, 0.0, -12.0]) / np.hypot(12.0, 1.0)  # normal to v, upwards
    drag = -force @ v_hat
    lift = force @ lift_hat
    # cl(4.8 deg) ~ 0.21 with the finite-AR biplane slope; drag positive and much smaller
    assert lift == pytest.approx(0.21 * q_dyn_area, rel=0.25)
    assert 0.0 < drag < 0.3 * lift
    assert abs(force[1]) < 1e-9


def test_propeller_slipstream_loads_the_blown_strips() -> None:
    """In hover the wash (momentum theory, ~2 v_i ~ 20 m/s) drags the blown wing strips back."""
    from dataclasses import replace

    p = load_vehicle()
    still = replace(p, aero=replace(p.aero, slipstream_factor=0.0))
    accel = []
    for params in (p, still):
        sim = Simulator(params)
        sim.set_state(pos_ned_m=np.array([0.0, 0.0, -5.0]), rotor_thrust_n=np.full(4, 6.0))
        v0 = sim.truth().vel_ned_m_s
        sim.set_motor_commands(np.full(4, 0.5), 0.001)
        accel.append((sim.truth().vel_ned_m_s - v0)[2] / 0.001)
    download_n = (accel[0] - accel[1]) * p.mass_kg  # > 0: less net lift with the wash
    assert 0.05 < download_n < 0.05 * 24.0  # present, but a few per cent of the thrust at most
