"""The appendix-a gain set is Appendix A (Table A.1/A.2, eq. A.1) as printed."""

from __future__ import annotations

import numpy as np

from flight.control import build_controller, load_gain_set

EQ_A1 = [
    [2.0234, 0, 0, 1.1096, 0.2895, 0, 0, 0, 0],
    [0, 4.4721, 0, 0, 0, 7.5969, 0, 5.3345, 0],
    [0, 0, 77.4597, 0, 0, 0, 49.8308, 0, 16.0271],
]


def test_appendix_a_set_has_the_printed_numbers() -> None:
    g = load_gain_set("appendix-a")
    lg, la = g.longitudinal, g.lateral
    np.testing.assert_array_equal(lg.k_x, EQ_A1)
    assert (lg.epsilon_x_n, lg.epsilon_z_n) == (0.15, 30.0)
    np.testing.assert_array_equal(lg.gamma_lqr, [0.1, 3e-3, 3e-3])
    np.testing.assert_array_equal(lg.gamma_regressor, [2e-3] * 7)
    assert (la.epsilon_y_n, la.k_p_a, la.k_d_a, la.k_p_kin_phi, la.k_p_kin_psi) == (
        0.15, 5.0, 1.5, 2.0, 2.0
    )  # fmt: skip
    b, q = la.biplane, la.quad
    assert (b.k_p_phi, b.k_d_phi, b.k_p_psi, b.k_d_psi) == (0.06, -0.10, 1.12, 0.15)
    assert (q.k_p_phi, q.k_d_phi, q.k_p_psi, q.k_d_psi) == (0.80, -0.10, 1.12, 0.25)
    np.testing.assert_array_equal(la.gamma_lat, [1e-3] * 3)
    np.testing.assert_array_equal(la.gamma_dyn, [0.1, 0.1, 1e-2, 1e-2])
    assert la.gamma_lat_bias == 0.0 and la.gamma_dyn_bias == 0.0  # no entries the thesis lacks
    build_controller("mrac", gain_set="appendix-a")  # designs (Lyapunov equations solve)
