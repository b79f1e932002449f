"""The compiled controller: :class:`FastMracController`, the same controller as
:class:`flight.control.MracController` with its tick in one numba kernel (:mod:`._kernel`).

The readable reference stays :func:`flight.control.controller.step`; this module only packs its
:class:`~flight.control.controller.ControllerParams` and
:class:`~flight.control.controller.ControllerState` into flat float vectors once (parameters) or
per reset / state load (state), and unpacks each tick's outputs into the same
:class:`~flight.types.ControllerOutput` (inputs, saturation names, diagnostics). The initial state
is the reference's own :func:`~flight.control.controller.initial_controller_state`.
``tests/control/test_fast_controller.py`` holds the two to the same outputs tick by tick.

``build_controller(..., fast=True)`` returns it; ``qrbp simulate`` uses it by default
(:func:`flight.simulate.run_simulation`, ``fast_controller=False`` for the reference).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from flight.control import MracController
from flight.control import controller as ref
from flight.control.fast import _kernel as k
from flight.control.output_mrac import OutputMracState
from flight.control.thrust_maps import MAP_NAMES
from flight.errors import CalibrationError
from flight.types import ActuatorInputs, ControllerOutput, Setpoint, StateEstimate

Vec = NDArray[np.float64]

DIAGNOSTICS = (
    "mode",
    "switches",
    "theta_rad",
    "theta_cmd_rad",
    "psi_cmd_rad",
    "phi_cmd_rad",
    "err_phi_rad",
    "err_theta_rad",
    "err_psi_rad",
    "f_x_n",
    "f_y_n",
    "f_z_n",
    "thrust_n",
    "moment_x_nm",
    "moment_y_nm",
    "moment_z_nm",
    "t_upper_n",
    "t_lower_n",
    "e_long_norm",
    "k_long_norm",
    "k_lat_norm",
    "k_dyn_norm",
    "moment_x_ad_nm",
    "moment_z_ad_nm",
    "lyapunov_dyn",
)
"""Keys of the diagnostics, in the kernel's output order (the reference's dict order)."""

_FLAG_NAMES = (
    *(f"{n}_map" for n in MAP_NAMES),
    "u1",
    "u2",
    "u3",
    "u4",
    "rotor_thrust",
    "thrust_split",
)
_BIPLANE_REGRESSOR = {"off": 0.0, "bias": 1.0, "full": 2.0}


class NotCompilable(ValueError):
    """Parameters the kernel's fixed layout cannot hold (e.g. a thrust map of more than
    ``MAX_COEFS`` terms): :func:`flight.control.build_controller` then gives the reference."""


def _robust(robust: Any) -> list[float]:
    return [
        float(robust.projection),
        float(robust.projection_bound),
        float(robust.projection_tolerance),
        float(robust.dead_zone),
        float(robust.dead_zone_e0),
        float(robust.dead_zone_delta),
        float(robust.e_modification),
        float(robust.e_mod_sigma),
    ]


def _put(p: Vec, offset: int, values: Any, size: int) -> None:
    flat = np.asarray(values, dtype=np.float64).ravel()
    if flat.size != size:
        raise NotCompilable(f"expected {size} values at offset {offset}, got {flat.size}")
    p[offset : offset + size] = flat


def pack_params(params: ref.ControllerParams) -> Vec:
    """The kernel's parameter vector (layout ``_kernel.P_*``)."""
    g = params.gains
    la, lim, ms, model, lg = g.lateral, g.limits, g.mode_switch, g.model, g.longitudinal
    long = params.longitudinal
    p = np.zeros(k.P_SIZE)
    p[k.P_MASS] = params.mass_kg
    p[k.P_RHO] = params.air_density_kg_m3
    p[k.P_AREA] = params.wing_area_m2
    p[k.P_CHORD] = params.chord_m
    p[k.P_TMAX] = params.rotor_thrust_max_n
    p[k.P_LM] = params.geometry.l_m
    p[k.P_ADAPT] = float(params.adaptation)
    _put(p, k.P_ROBUST, _robust(params.robust), 8)
    _put(p, k.P_DYN_ROBUST, _robust(params.dyn_robust), 8)
    _put(p, k.P_LONG_ROBUST, _robust(long.robust), 8)
    _put(
        p,
        k.P_MS,
        [
            ms.dwell_s,
            ms.to_biplane_below_rad,
            ms.to_quad_above_rad,
            ms.to_biplane_min_speed_m_s,
            float(ms.adaptive_policy == "reset_rotational"),
        ],
        5,
    )
    _put(
        p,
        k.P_LIM,
        [
            lim.position_error_max_m,
            lim.integral_band_m,
            lim.integral_band_rad,
            lim.horizontal_accel_max_m_s2,
            lim.tilt_free_speed_m_s[0],
            lim.tilt_free_speed_m_s[1],
            lim.tilt_max_rad,
            lim.biplane_brake_pitch_rad,
            lim.biplane_brake_pitch_max_rad,
        ],
        9,
    )
    _put(
        p,
        k.P_MODEL,
        [
            model.cl_alpha_per_rad,
            model.cl_stall_rad,
            model.cd0,
            model.cd90,
            model.cm0,
            model.cm_alpha_per_rad,
        ],
        6,
    )
    _put(p, k.P_LONG, [lg.epsilon_x_n, lg.epsilon_z_n, lg.theta_max_rad, lg.split_theta_max_rad], 4)
    _put(p, k.P_LAT, [la.k_p_a, la.k_d_a, la.epsilon_y_n, _BIPLANE_REGRESSOR[la.dyn_biplane_regressor]], 4)  # fmt: skip
    for offset, rl in ((k.P_RL_BIPLANE, la.biplane), (k.P_RL_QUAD, la.quad)):
        _put(p, offset, [rl.k_p_phi, rl.k_d_phi, rl.k_p_psi, rl.k_d_psi], 4)
        _put(p, offset + 4, rl.a_dyn_ref, 4)
    if long.k_x.shape != (3, 9) or long.n_regressor != 7:
        raise NotCompilable(f"longitudinal K_x {long.k_x.shape} is not (3, 9)")
    _put(p, k.P_KX, long.k_x, 27)
    _put(p, k.P_AREF, long.a_ref, 81)
    _put(p, k.P_C, long.c, 27)
    _put(p, k.P_B, long.b, 27)
    _put(p, k.P_PY, long.p_y, 81)
    gamma = np.asarray(long.gamma, dtype=np.float64)
    p[k.P_GAMMA_DIAG] = float(gamma.ndim == 1)
    _put(p, k.P_GAMMA, np.diag(gamma) if gamma.ndim == 1 else gamma, 100)
    _put(p, k.P_LAT_AREF, params.lat_a_ref, 4)
    _put(p, k.P_LAT_B, params.lat_b, 2)
    _put(p, k.P_LAT_P, params.lat_p, 4)
    _put(p, k.P_LAT_GAMMA, params.lat_gamma, 4)
    _put(p, k.P_LAT_THETA, params.lat_theta_hat, 4)
    _put(p, k.P_DYN_B, params.dyn_b, 4)
    _put(p, k.P_DYN_BINV, params.dyn_b_inv, 4)
    _put(p, k.P_DYN_P, params.dyn_p, 4)
    _put(p, k.P_DYN_GAMMA, params.dyn_gamma, 5)
    _put(p, k.P_LAT_GAMMA_FULL, np.diag(np.asarray(params.lat_gamma, dtype=float)), 16)
    _put(p, k.P_DYN_GAMMA_FULL, np.diag(np.asarray(params.dyn_gamma, dtype=float)), 25)
    _put(p, k.P_KPKIN, params.k_p_kin, 4)
    _put(p, k.P_MIXINV, params.mixer_inverse, 16)
    _put(p, k.P_BKIN, params.b_kin_inverses[0], 4)
    _put(p, k.P_BKIN + 4, params.b_kin_inverses[1], 4)
    for i, name in enumerate(MAP_NAMES):
        m = params.calibration.maps[name]
        coefs = tuple(float(c) for c in m.coefficients)
        if len(coefs) > k.MAX_COEFS:
            raise NotCompilable(f"map {name} has more than {k.MAX_COEFS} terms")
        o = k.P_MAPS + i * k.MAP_STRIDE
        lo, hi = m.domain
        p[o], p[o + 1], p[o + 2] = lo, hi, len(coefs)
        p[o + 3 : o + 3 + len(coefs)] = coefs
    return p


def pack_state(state: ref.ControllerState) -> Vec:
    """The kernel's state vector (layout ``_kernel.S_*``)."""
    s = np.zeros(k.S_SIZE)
    lo = state.longitudinal
    s[k.S_T] = state.t_s
    _put(s, k.S_EYI, lo.e_yi, 3)
    _put(s, k.S_XREF, lo.x_ref, 9)
    _put(s, k.S_KT, lo.k_tilde, 30)
    s[k.S_THCMD] = state.theta_cmd_rad
    _put(s, k.S_LAT_EREF, state.lat_e_ref, 2)
    _put(s, k.S_LAT_K, state.lat_k, 4)
    _put(s, k.S_RATE_REF, state.rate_ref, 2)
    _put(s, k.S_KDYN, state.k_dyn, 10)
    s[k.S_MODE] = state.mode.mode
    s[k.S_TIME_IN_MODE] = state.mode.time_in_mode_s
    s[k.S_SWITCHES] = state.mode.switches
    s[k.S_PHI_CMD] = state.phi_cmd_rad
    s[k.S_PHI_RATE] = state.phi_rate_cmd_rad_s
    return s


def unpack_state(s: Vec) -> ref.ControllerState:
    """Inverse of :func:`pack_state`."""
    return ref.ControllerState(
        t_s=float(s[k.S_T]),
        longitudinal=OutputMracState(
            e_yi=s[k.S_EYI : k.S_EYI + 3].copy(),
            x_ref=s[k.S_XREF : k.S_XREF + 9].copy(),
            k_tilde=s[k.S_KT : k.S_KT + 30].reshape(10, 3).copy(),
        ),
        theta_cmd_rad=float(s[k.S_THCMD]),
        lat_e_ref=s[k.S_LAT_EREF : k.S_LAT_EREF + 2].copy(),
        lat_k=s[k.S_LAT_K : k.S_LAT_K + 4].reshape(4, 1).copy(),
        rate_ref=s[k.S_RATE_REF : k.S_RATE_REF + 2].copy(),
        k_dyn=s[k.S_KDYN : k.S_KDYN + 10].reshape(5, 2).copy(),
        mode=ref.ModeState(
            mode=int(s[k.S_MODE]),
            time_in_mode_s=float(s[k.S_TIME_IN_MODE]),
            switches=int(s[k.S_SWITCHES]),
        ),
        phi_cmd_rad=float(s[k.S_PHI_CMD]),
        phi_rate_cmd_rad_s=float(s[k.S_PHI_RATE]),
    )


class FastMracController(MracController):
    """:class:`flight.control.MracController` with the compiled tick (module docstring)."""

    def __init__(self, params: ref.ControllerParams, name: str = "mrac") -> None:
        super().__init__(params, name)
        self._p = pack_params(params)
        self._s: Vec | None = None
        self._s_next = np.zeros(k.S_SIZE)
        self._meas = np.zeros(k.M_SIZE)
        self._out = np.zeros(k.O_SIZE)
        self._dt = 1.0 / params.rate_hz
        self._flag_names: dict[int, tuple[str, ...]] = {}

    @property
    def state(self) -> ref.ControllerState | None:
        return None if self._s is None else unpack_state(self._s)

    def reset(self, est: StateEstimate, sp: Setpoint | None = None) -> None:
        super().reset(est, sp)
        assert self._state is not None
        self._s = pack_state(self._state)
        self._state = None  # the vector is the state from here on

    def load_state_dict(self, data: dict[str, Any]) -> None:
        super().load_state_dict(data)
        assert self._state is not None
        self._s = pack_state(self._state)
        self._state = None

    def state_dict(self) -> dict[str, Any]:
        if self._s is not None:
            self._state = unpack_state(self._s)
        try:
            return super().state_dict()
        finally:
            self._state = None

    def _saturated(self, flags: int) -> tuple[str, ...]:
        names = self._flag_names.get(flags)
        if names is None:
            names = tuple(n for i, n in enumerate(_FLAG_NAMES) if flags & (1 << i))
            self._flag_names[flags] = names
        return names

    def update(self, est: StateEstimate, sp: Setpoint) -> ControllerOutput:
        if self._s is None:
            self.reset(est, sp)
        assert self._s is not None
        m = self._meas
        m[k.M_T] = est.t_s
        m[k.M_POS : k.M_POS + 3] = est.pos_ned_m
        m[k.M_VEL : k.M_VEL + 3] = est.vel_ned_m_s
        m[k.M_Q : k.M_Q + 4] = est.q_wxyz
        m[k.M_OMEGA : k.M_OMEGA + 3] = est.omega_frd_rad_s
        m[k.M_SP_POS : k.M_SP_POS + 3] = sp.pos_ned_m
        m[k.M_SP_VEL : k.M_SP_VEL + 3] = sp.vel_ned_m_s
        m[k.M_SP_ACC : k.M_SP_ACC + 3] = sp.acc_ned_m_s2
        m[k.M_YAW] = sp.yaw_rad
        if sp.attitude_cmd_rad is None:
            m[k.M_ATT_FLAG] = 0.0
        else:
            m[k.M_ATT_FLAG] = 1.0
            m[k.M_ATT : k.M_ATT + 3] = sp.attitude_cmd_rad
        out = self._out
        if not k.step(self._p, self._s, m, self._dt, self._s_next, out):
            i = int(out[k.O_ERROR]) - 1
            pm = self.params.calibration.maps[MAP_NAMES[i]]
            raise CalibrationError(
                f"map {pm.name}: input {pm.input}={out[k.O_ERROR_VALUE]} is not finite"
            )
        self._s, self._s_next = self._s_next, self._s
        vals = out.tolist()
        diag = dict(zip(DIAGNOSTICS, vals[k.O_DIAG :]))
        self.last_diagnostics = diag
        return ControllerOutput(
            ActuatorInputs(vals[0], vals[1], vals[2], vals[3]),
            self._saturated(int(vals[k.O_FLAGS])),
            diag,
        )
