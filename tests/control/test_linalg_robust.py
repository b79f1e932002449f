"""Riccati / Lyapunov residuals and checks; projection, dead-zone and e-modification."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flight.control.adaptive import (
    RobustOptions,
    adaptive_rate,
    dead_zone_factor,
    integrate_gain,
)
from flight.control.linalg import (
    DesignError,
    common_lyapunov_p,
    lqr,
    lyapunov_margin,
    lyapunov_p,
)
from flight.errors import ConfigError, QrbpError

A_REF = np.array([[0.0, 1.0], [-4.0, -2.8]])


def test_lyapunov_residual_and_sign_convention() -> None:
    q = np.diag([1.0, 3.0])
    sol = lyapunov_p(A_REF, q)
    # eq. 3.12 exactly, not the transposed equation control.lyap(A, Q) solves
    assert np.linalg.norm(sol.p @ A_REF + A_REF.T @ sol.p + q) < 1e-10
    assert sol.residual < 1e-10
    assert sol.min_eig_p > 0
    assert sol.spectral_abscissa < 0
    wrong = np.asarray(__import__("control").lyap(A_REF, q))
    assert np.linalg.norm(wrong @ A_REF + A_REF.T @ wrong + q) > 1e-3


def test_lyapunov_refuses_non_hurwitz_and_non_pd_q() -> None:
    with pytest.raises(DesignError, match="Hurwitz"):
        lyapunov_p(np.array([[0.0, 1.0], [1.0, 0.0]]), np.eye(2))
    with pytest.raises(DesignError, match="positive definite"):
        lyapunov_p(A_REF, -np.eye(2))
    assert issubclass(DesignError, QrbpError)


def test_lqr_residual_pd_and_hurwitz() -> None:
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [0.5]])
    sol = lqr(a, b, np.diag([10.0, 1.0]), np.eye(1))
    p = sol.p
    res = a.T @ p + p @ a + np.diag([10.0, 1.0]) - p @ b @ b.T @ p
    assert np.linalg.norm(res) < 1e-8
    assert sol.min_eig_p > 0
    assert sol.closed_loop_abscissa < 0
    assert np.allclose(sol.k, b.T @ p)


def test_lqr_reproduces_appendix_a_structure() -> None:
    """Integral + double integrator with unit weights gives sqrt(Q_I) as the integral gain,
    the shape of Appendix A's K_x (e.g. 4.4721 = sqrt(20) for the x channel)."""
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    b = np.array([[0.0], [0.0], [1.0 / 2.4]])
    sol = lqr(a, b, np.diag([20.0, 1.0, 1.0]), np.eye(1))
    assert sol.k[0, 0] == pytest.approx(np.sqrt(20.0), rel=1e-6)


def test_common_lyapunov_for_all_modes() -> None:
    a1 = np.array([[-1.0, 1.5], [0.0, -1.0]])
    a2 = np.array([[-1.0, 0.0], [1.5, -1.0]])
    q = 0.1 * np.eye(2)
    p = common_lyapunov_p([a1, a2], q)
    assert lyapunov_margin([a1, a2], p, q) < 0
    assert np.min(np.linalg.eigvalsh(p)) > 0


def test_common_lyapunov_refuses_unstable_mode() -> None:
    with pytest.raises(DesignError):
        common_lyapunov_p([A_REF, np.array([[0.1, 0.0], [0.0, -1.0]])], np.eye(2))


# --------------------------------------------------------------------------- robust options
@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 10_000),
    scale=st.floats(0.1, 1e3),
)
def test_projection_keeps_gains_in_their_set(seed: int, scale: float) -> None:
    rng = np.random.default_rng(seed)
    robust = RobustOptions(projection=True, projection_bound=2.0, projection_tolerance=0.2)
    k = np.zeros((4, 2))
    gamma = np.diag(rng.uniform(0.1, 5.0, 4))
    p = lyapunov_p(A_REF, np.eye(2)).p
    b = np.array([[0.0, 1.0], [1.0, 0.3]])
    for _ in range(200):
        phi = rng.normal(size=4) * scale
        e = rng.normal(size=2) * scale
        k = integrate_gain(k, adaptive_rate(k, gamma, phi, e, p, b, robust), 0.01, robust)
        assert np.all(np.linalg.norm(k, axis=0) <= 2.0 + 1e-9)


def test_projection_leaves_interior_untouched_and_is_off_by_default() -> None:
    p = lyapunov_p(A_REF, np.eye(2)).p
    b = np.array([[0.0], [1.0]])
    k = np.zeros((2, 1))
    phi, e = np.array([1.0, -2.0]), np.array([0.3, 0.1])
    raw = adaptive_rate(k, np.eye(2), phi, e, p, b)
    proj = adaptive_rate(k, np.eye(2), phi, e, p, b, RobustOptions(projection=True))
    assert np.allclose(raw, proj)
    big = integrate_gain(np.full((2, 1), 100.0), raw, 0.01)
    assert np.linalg.norm(big) > 100  # no projection unless asked for


def test_dead_zone_is_continuous_and_monotone() -> None:
    e0, delta = 0.02, 0.5
    es = np.linspace(0.0, 0.05, 20001)
    mu = np.array([dead_zone_factor(float(e), e0, delta) for e in es])
    assert mu[0] == 0.0 and mu[-1] == 1.0
    assert np.max(np.abs(np.diff(mu))) < 1e-3  # no jump anywhere (step 2.5e-6)
    assert np.all(np.diff(mu) >= 0)
    assert dead_zone_factor(delta * e0 * 0.99, e0, delta) == 0.0


def test_dead_zone_stops_adaptation_for_small_errors() -> None:
    p = lyapunov_p(A_REF, np.eye(2)).p
    b = np.array([[0.0], [1.0]])
    robust = RobustOptions(dead_zone=True, dead_zone_e0=0.1, dead_zone_delta=0.5)
    small = adaptive_rate(
        np.zeros((2, 1)), np.eye(2), np.ones(2), np.array([0.01, 0.0]), p, b, robust
    )
    large = adaptive_rate(
        np.zeros((2, 1)), np.eye(2), np.ones(2), np.array([1.0, 0.0]), p, b, robust
    )
    assert np.all(small == 0)
    assert np.any(large != 0)


def test_e_modification_leaks_gain_towards_zero() -> None:
    p = lyapunov_p(A_REF, np.eye(2)).p
    b = np.array([[0.0], [1.0]])
    k = np.array([[5.0], [-3.0]])
    e = np.array([0.2, 0.1])
    phi = np.zeros(2)  # no regressor excitation: only the leakage acts
    rate = adaptive_rate(
        k, np.eye(2), phi, e, p, b, RobustOptions(e_modification=True, e_mod_sigma=0.5)
    )
    assert float(rate.ravel() @ k.ravel()) < 0
    assert np.all(adaptive_rate(k, np.eye(2), phi, e, p, b) == 0)


def test_robust_options_validate_with_field_names() -> None:
    with pytest.raises(ConfigError, match="dead_zone_delta"):
        RobustOptions(dead_zone_delta=1.5)
    with pytest.raises(ConfigError, match="projection_bound"):
        RobustOptions(projection_bound=0.0)


def test_output_mrac_step_is_one_euler_step_of_the_derivatives() -> None:
    from flight.control.output_mrac import (
        OutputMracParams,
        OutputMracState,
        output_mrac_control,
        output_mrac_derivatives,
        output_mrac_step,
    )

    a_p = np.array([[0.0, 1.0], [0.0, 0.0]])
    params = OutputMracParams.design(
        a_p,
        np.array([[0.0], [0.5]]),
        np.array([[1.0, 0.0]]),
        np.eye(3),
        np.eye(1) * 0.3,
        np.eye(2) * 0.2,
        q_lqr=np.diag([4.0, 2.0, 1.0]),
        r_lqr=np.eye(1),
    )
    rng = np.random.default_rng(4)
    st = OutputMracState(rng.normal(size=1), rng.normal(size=3), rng.normal(size=(3, 1)))
    x_p, y_cmd, phi, dt = rng.normal(size=2), rng.normal(size=1), rng.normal(size=2), 0.01
    new, u, _ = output_mrac_step(params, st, x_p, y_cmd, phi, dt)
    u_ref, _, _ = output_mrac_control(params, st, x_p, phi)
    d = output_mrac_derivatives(params, st, x_p, y_cmd, phi)
    assert np.allclose(u, u_ref)
    assert np.allclose(new.e_yi, st.e_yi + dt * d.e_yi)
    assert np.allclose(new.x_ref, st.x_ref + dt * d.x_ref)
    assert np.allclose(new.k_tilde, st.k_tilde + dt * d.k_tilde)
