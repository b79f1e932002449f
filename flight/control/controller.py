"""The QRBP flight controller of thesis Ch. 3 as one pure step function.

``step(params, state, measurement, reference, dt_s) -> (state, command, diagnostics)`` runs, once
per tick (default 100 Hz, 50-400 Hz):

1. mode switch (hysteresis + dwell, :mod:`flight.control.mode_switch`);
2. longitudinal output-tracking MRAC (eq. 3.42-3.55) on the tracking errors in the heading frame,
   plus the trajectory's acceleration and the estimated aerodynamics as feedforward;
3. lateral y MRAC (eq. 3.59-3.70);
4. attitude command from the force demand (eq. 3.46, 3.71-3.72; :mod:`flight.control.attitude`),
   thrust magnitude (eq. 3.56), rate commands (eq. 3.76, 3.84-3.85) and moments (eq. 3.86-3.87);
5. upper/lower split (eq. 3.57-3.58), mixers (eq. 3.89-3.90, 4.1-4.2) and thrust maps (eq.
   4.3-4.6) to U1..U4, every clamp reported in ``saturated``.

Decision (tracking-error coordinates): eq. 3.51 feeds the position command to the reference model
through the output integral only, so a ramp or step is followed with the LQR's slow integral
dynamics. The state of the MRAC here is the *tracking error* x_p - x_p,cmd (positions and
velocities of the trajectory, theta_cmd), the trajectory's acceleration times the estimated mass
is fed forward, and the reference model runs on the error (``y_cmd = 0``). The structure of eq.
3.50-3.55 (LQR baseline, integral augmentation, adaptive law with P_y) is unchanged; the nominal
weight m g enters through the feedforward (the laboratory's coded weight, docs/facts.md), so the
integral and adaptive terms only absorb the model error (about 14 % on the real vehicle).

The one-tick delay of theta_cmd (the inner loop tracks the command computed at the previous
tick) removes the algebraic loop between eq. 3.46 and the coupled adaptive law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from flight.control import lateral as lat
from flight.control import longitudinal as lon
from flight.control.adaptive import NO_ROBUST, RobustOptions, adaptive_rate, integrate_gain
from flight.control.attitude import (
    commanded_rotation,
    heading_rotation,
    rotation_error,
    thrust_angles,
)
from flight.control.gains import GainSet, Limits
from flight.control.linalg import common_lyapunov_p, lyapunov_p
from flight.control.mixer import MixerGeometry, pixhawk_wrench
from flight.control.mode_switch import QUAD, ModeState, next_mode
from flight.control.output_mrac import (
    OutputMracParams,
    OutputMracState,
    initial_state,
    output_mrac_step,
)
from flight.control.thrust_maps import Calibration
from flight.model.frames import quat_to_rotation, wrap_pi
from flight.types import (
    U1_RANGE,
    U_MOMENT_RANGE,
    ActuatorInputs,
    ControllerOutput,
    Setpoint,
    StateEstimate,
)

Mat = NDArray[np.float64]
GRAVITY = lon.GRAVITY_M_S2
#: wing-borne thrust floor as a fraction of the weight (rotors kept spinning for pitch authority)
BIPLANE_THRUST_FLOOR = 0.1
#: quadcopter mode: least upward force used for the thrust direction, fraction of the weight
QUAD_ATTITUDE_UP_FLOOR = 0.1
#: quadcopter mode: largest pitch of the nose back beyond the vertical (braking)
QUAD_BACK_TILT_MAX_RAD = 0.35
#: after a wing-borne phase the adaptive laws resume below this speed
ADAPT_RESUME_SPEED_M_S = 3.0
#: largest pitch tracking error fed to the longitudinal loop
PITCH_ERROR_MAX_RAD = 0.35


@dataclass(frozen=True)
class ControllerParams:
    """Everything fixed during a flight: gains, the controller's model, designs, calibration."""

    gains: GainSet
    mass_kg: float
    inertia_kgm2: Mat
    air_density_kg_m3: float
    wing_area_m2: float
    chord_m: float
    rotor_thrust_max_n: float
    geometry: MixerGeometry
    calibration: Calibration
    longitudinal: OutputMracParams
    lat_a_ref: Mat
    lat_b: Mat
    lat_p: Mat
    lat_gamma: Mat
    lat_theta_hat: Mat
    """(4,) estimate of eq. 3.60's Theta (with the 1/2 of a dynamic pressure), 0 for the bias."""
    dyn_b: Mat
    dyn_b_inv: Mat
    dyn_p: Mat
    dyn_gamma: Mat
    k_p_kin: Mat
    mixer_inverse: Mat
    """M^-1 of eq. 3.89 (precomputed)."""
    b_kin_inverses: tuple[Mat, Mat]
    """eq. 3.77, 3.78 for modes 1 and 2 (precomputed)."""
    adaptation: bool = True
    robust: RobustOptions = NO_ROBUST
    rate_hz: float = 100.0


@dataclass(frozen=True)
class ControllerState:
    """All integrated and remembered quantities of the controller, by name."""

    t_s: float
    longitudinal: OutputMracState
    theta_cmd_rad: float
    lat_e_ref: Mat
    """(2,) reference model of the y-error (eq. 3.63 in error coordinates)."""
    lat_k: Mat
    """(4, 1) K^ of eq. 3.68-3.69 (3 drag terms + constant)."""
    rate_ref: Mat
    """(2,) [p_ref, r_ref] of eq. 3.83."""
    k_dyn: Mat
    """(4, 2) K^_dyn of eq. 3.86-3.87."""
    mode: ModeState = field(default_factory=ModeState)
    phi_cmd_rad: float = 0.0
    phi_rate_cmd_rad_s: float = 0.0


def design(
    gains: GainSet,
    *,
    mass_kg: float,
    inertia_kgm2: Mat,
    air_density_kg_m3: float,
    wing_area_m2: float,
    chord_m: float,
    rotor_thrust_max_n: float,
    geometry: MixerGeometry,
    calibration: Calibration,
    adaptation: bool = True,
    robust: RobustOptions = NO_ROBUST,
    rate_hz: float = 100.0,
) -> ControllerParams:
    """Solve the Lyapunov equations (checked) and bundle the parameters."""
    lg, la = gains.longitudinal, gains.lateral
    i_x, i_y, i_z = (float(inertia_kgm2[i][i]) for i in range(3))
    a_p, b_p, c_p = lon.plant_matrices(mass_kg, i_y)
    long_design = OutputMracParams.design(
        a_p,
        b_p,
        c_p,
        np.diag(lg.q_y_diag),
        np.diag(lg.gamma_lqr),
        np.diag(lg.gamma_regressor),
        k_x=lg.k_x,
        robust=robust,
    )
    lat_a_ref = np.array([[0.0, 1.0], [-la.k_p_a, -la.k_d_a]])  # eq. 3.63
    lat_p = lyapunov_p(lat_a_ref, np.diag(la.q_y_diag), "lateral y (eq. 3.70)").p
    dyn_b = lat.b_dyn(i_x, i_z)
    dyn_p = common_lyapunov_p(  # eq. 3.88: one P_dyn for both modes
        [la.biplane.a_dyn_ref, la.quad.a_dyn_ref], np.diag(la.q_dyn_diag), "rate loop (eq. 3.88)"
    )
    theta_hat = np.append(  # eq. 3.60 (no estimate of the constant entry)
        -0.5 * air_density_kg_m3 * wing_area_m2 * gains.model.lateral_cd, 0.0
    )
    return ControllerParams(
        gains=gains,
        mass_kg=mass_kg,
        inertia_kgm2=np.asarray(inertia_kgm2, dtype=float),
        air_density_kg_m3=air_density_kg_m3,
        wing_area_m2=wing_area_m2,
        chord_m=chord_m,
        rotor_thrust_max_n=rotor_thrust_max_n,
        geometry=geometry,
        calibration=calibration,
        longitudinal=long_design,
        lat_a_ref=lat_a_ref,
        lat_b=np.array([[0.0], [1.0 / mass_kg]]),
        lat_p=lat_p,
        lat_gamma=np.append(la.gamma_lat, la.gamma_lat_bias),  # diagonal
        lat_theta_hat=theta_hat,
        dyn_b=dyn_b,
        dyn_b_inv=np.asarray(np.linalg.inv(dyn_b), dtype=np.float64),
        dyn_p=dyn_p,
        dyn_gamma=np.asarray(la.gamma_dyn, dtype=np.float64),  # diagonal
        k_p_kin=np.diag([la.k_p_kin_phi, la.k_p_kin_psi]),
        mixer_inverse=np.asarray(np.linalg.inv(geometry.matrix()), dtype=np.float64),
        b_kin_inverses=(
            lat.b_kin_inverse(1, la.theta_trim_biplane_rad),
            lat.b_kin_inverse(QUAD, la.theta_trim_biplane_rad),
        ),
        adaptation=adaptation,
        robust=robust,
        rate_hz=rate_hz,
    )


@dataclass(frozen=True)
class _Frame:
    """Measurement expressed in the heading frame (forward, right, down)."""

    rot: Mat
    pos_err: Mat
    vel_err: Mat
    acc_cmd: Mat
    vel: Mat
    heading: Mat
    theta_rad: float


def _frame(est: StateEstimate, sp: Setpoint) -> _Frame:
    rot = quat_to_rotation(est.q_wxyz)
    h = heading_rotation(sp.yaw_rad)
    # longitudinal pitch of the nose in the heading's vertical plane (= frames.
    # longitudinal_pitch_rad, without a second quaternion -> matrix conversion)
    forward = rot[0, 0] * h[0, 0] + rot[1, 0] * h[1, 0]
    theta = math.atan2(-rot[2, 0], forward)
    return _Frame(
        rot=rot,
        pos_err=h.T @ (np.asarray(est.pos_ned_m) - np.asarray(sp.pos_ned_m)),
        vel_err=h.T @ (np.asarray(est.vel_ned_m_s) - np.asarray(sp.vel_ned_m_s)),
        acc_cmd=h.T @ np.asarray(sp.acc_ned_m_s2),
        vel=h.T @ np.asarray(est.vel_ned_m_s),
        heading=h,
        theta_rad=theta,
    )


def initial_controller_state(
    params: ControllerParams, est: StateEstimate, sp: Setpoint
) -> ControllerState:
    """States at t0: zero integrals and gains, reference models at the measured errors."""
    fr = _frame(est, sp)
    x_p = np.array(
        [0.0, est.omega_frd_rad_s[1], fr.pos_err[0], fr.pos_err[2], fr.vel_err[0], fr.vel_err[2]]
    )
    rates = np.array([est.omega_frd_rad_s[0], est.omega_frd_rad_s[2]])
    phi_cmd = sp.attitude_cmd_rad[0] if sp.attitude_cmd_rad is not None else 0.0
    mode = QUAD if fr.theta_rad > params.gains.mode_switch.to_biplane_below_rad else 1
    return ControllerState(
        t_s=est.t_s,
        longitudinal=initial_state(params.longitudinal, x_p),
        theta_cmd_rad=fr.theta_rad,
        lat_e_ref=np.array([fr.pos_err[1], fr.vel_err[1]]),
        lat_k=np.zeros((4, 1)),
        rate_ref=rates,
        k_dyn=np.zeros((4, 2)),
        mode=ModeState(mode=mode),
        phi_cmd_rad=phi_cmd,
    )


def _limit_tilt(
    limits: Limits, f_x: float, f_y: float, f_up: float, speed_m_s: float
) -> tuple[float, float]:
    lo, hi = limits.tilt_free_speed_m_s
    frac = min(1.0, max(0.0, (speed_m_s - lo) / (hi - lo)))
    tilt_max = limits.tilt_max_rad + frac * (0.5 * math.pi - limits.tilt_max_rad)
    if tilt_max >= 0.5 * math.pi - 1e-6:
        return f_x, f_y
    f_h = math.hypot(f_x, f_y)
    allowed = max(f_up, 0.0) * math.tan(tilt_max)
    if f_h <= allowed:
        return f_x, f_y
    k = allowed / f_h
    return f_x * k, f_y * k


def _wing_borne_pitch(
    params: ControllerParams, air: lon.AirData, f_up_total: float, gamma_cmd_rad: float
) -> float:
    """Biplane mode: the pitch that gives the demanded upward force as wing lift.

    Decision: eq. 3.46 points the thrust along the force demand, which in wing-borne flight (the
    weight on the wings) leaves the pitch to a small residual of the lift estimate and, in
    simulation, lets the speed run away. In biplane mode the demanded upward force is obtained
    by the angle of attack of the controller's own lift model: theta_cmd = gamma_cmd + alpha_req
    with the *commanded* flight-path angle (the measured one would feed a sink back into a lower
    nose: a spiral dive) and alpha_req within [-0.05, 0.9 stall]; the thrust carries the forward
    demand.
    """
    m = params.gains.model
    q_s = 0.5 * params.air_density_kg_m3 * max(air.speed_sq, 1.0) * params.wing_area_m2
    alpha = f_up_total / (q_s * max(m.cl_alpha_per_rad, 1e-6))
    alpha = max(-0.05, min(0.9 * m.cl_stall_rad, alpha))
    return gamma_cmd_rad + alpha


def _brake_pitch(limits: Limits, f_x: float, weight: float) -> float:
    """Biplane mode: nose-up pitch for a forward demand below the thrust floor.

    Decision (not in the thesis): wing-borne, the thrust only pushes forward and has a floor
    (``BIPLANE_THRUST_FLOOR`` of the weight, plus what the upper/lower split adds for the pitch
    moment), so a demand to slow down below it cannot be met by the rotors; in simulation the
    vehicle then ran away in speed and never came back. The missing braking is asked of the
    wings' drag: the pitch rises with the deficit (``limits.biplane_brake_pitch_rad`` per weight,
    at most ``limits.biplane_brake_pitch_max_rad``). A sustained deficit (the trajectory's
    deceleration) lifts the nose past the quadcopter threshold, which ends biplane mode: the
    back-transition, after which eq. 3.46 points the thrust against the motion.
    """
    deficit = max(0.0, BIPLANE_THRUST_FLOOR * weight - f_x)
    return min(
        limits.biplane_brake_pitch_max_rad, limits.biplane_brake_pitch_rad * deficit / weight
    )


def _clip_inputs(u: ActuatorInputs) -> tuple[ActuatorInputs, list[str]]:
    """Clip to the Pixhawk's ranges (flight.types) and name what was clipped (pure Python:
    four scalars, np.clip costs more than the rest of the tick's mixing)."""
    lo1, hi1 = U1_RANGE
    lo, hi = U_MOMENT_RANGE
    vals = (u.u1, u.u2, u.u3, u.u4)
    bounds = ((lo1, hi1), (lo, hi), (lo, hi), (lo, hi))
    out = [min(b_hi, max(b_lo, v)) for v, (b_lo, b_hi) in zip(vals, bounds)]
    names = [n for n, v, c in zip(("u1", "u2", "u3", "u4"), vals, out) if v != c]
    return ActuatorInputs(*out), names


def _norm(a: Mat) -> float:
    return math.sqrt(float(np.vdot(a, a)))


def step(
    params: ControllerParams,
    state: ControllerState,
    est: StateEstimate,
    sp: Setpoint,
    dt_s: float,
) -> tuple[ControllerState, ControllerOutput, dict[str, float]]:
    """One controller tick (see the module docstring). Pure: no input is modified."""
    g = params.gains
    fr = _frame(est, sp)
    omega = np.asarray(est.omega_frd_rad_s, dtype=float)
    attitude_only = sp.attitude_cmd_rad is not None
    adapt = params.adaptation

    # 1. mode switch
    speed = _norm(np.asarray(sp.vel_ned_m_s, dtype=float))  # the commanded speed
    mode_state = next_mode(g.mode_switch, state.mode, fr.theta_rad, dt_s, speed)
    mode = mode_state.mode
    switched = mode_state.switches != state.mode.switches
    # Decision (switch policy): the adaptive laws run in quadcopter mode only, and after a
    # wing-borne phase only once the vehicle is slow again (< ADAPT_RESUME_SPEED_M_S): they assume
    # the hover plant; adapting wing-borne, or in the back-transition's flare at speed, wound the
    # gains up and the vehicle climbed away (simulation, default model error).
    slow = _norm(np.asarray(est.vel_ned_m_s, dtype=float)) < ADAPT_RESUME_SPEED_M_S
    adapt = adapt and mode == QUAD and (mode_state.switches == 0 or slow)

    # 2. longitudinal MRAC on the tracking errors
    # the pitch error the loop sees is limited (a pitch-rate limit): a step of the command by
    # 90 deg (the switch back to quadcopter mode) otherwise asked for a pitch moment the split
    # of eq. 3.57-3.58 could only give with full collective thrust, and the vehicle shot up
    e_theta = wrap_pi(fr.theta_rad - state.theta_cmd_rad)
    e_theta = max(-PITCH_ERROR_MAX_RAD, min(PITCH_ERROR_MAX_RAD, e_theta))
    lim = g.limits.position_error_max_m
    pos_err = [max(-lim, min(lim, float(v))) for v in fr.pos_err]  # command limit: gains.Limits
    if attitude_only:  # position control off (Sec. 4.3.4)
        x_p = np.array([e_theta, omega[1], 0.0, 0.0, 0.0, 0.0])
    else:
        x_p = np.array([e_theta, omega[1], pos_err[0], pos_err[2], fr.vel_err[0], fr.vel_err[2]])
    band = g.limits.integral_band_m
    integrate = np.array(
        [
            abs(e_theta) <= g.limits.integral_band_rad,
            abs(fr.pos_err[0]) <= band,
            abs(fr.pos_err[2]) <= band,
        ]
    )
    air = lon.air_data(fr.vel[0], fr.vel[2], fr.theta_rad)
    phi_long = lon.regressor(air)
    # Decision (switch policy, longitudinal part): wing-borne, z is flown through the angle of
    # attack (``_wing_borne_pitch``), not through the thrust of eq. 3.44 that the adaptive law of
    # eq. 3.54 assumes; adapting (and applying K~) there wound the pitch moment up and the speed
    # ran away (29 m/s for 16 commanded). Biplane mode flies the LQR baseline of eq. 3.50 with
    # the reference model of eq. 3.51 kept at the plant (no stale tracking error to adapt on
    # afterwards); K~ restarts from zero when quadcopter mode is re-entered (below).
    long_state, u, e_long = output_mrac_step(
        params.longitudinal,
        state.longitudinal,
        x_p,
        np.zeros(3),
        phi_long,
        dt_s,
        adapt,
        integrate,
    )
    if mode != QUAD:  # the reference model follows the plant while nothing adapts
        long_state = replace(long_state, x_ref=np.concatenate([long_state.e_yi, x_p]))
    elif switched:
        long_state = replace(long_state, k_tilde=np.zeros_like(long_state.k_tilde))
    f_h_max = params.mass_kg * g.limits.horizontal_accel_max_m_s2
    fx_c, mfz_c, my_c = lon.aero_compensation(
        g.model, air, params.air_density_kg_m3, params.wing_area_m2, params.chord_m
    )
    m_hat = params.mass_kg
    weight = m_hat * GRAVITY
    moment_y = float(u[0]) + my_c  # eq. 3.48
    if attitude_only:
        f_x, f_up = 0.0, weight
    else:
        f_x = float(u[1]) + m_hat * fr.acc_cmd[0] + fx_c  # eq. 3.43
        f_x = max(-f_h_max, min(f_h_max, f_x))
        f_up = -(float(u[2]) + m_hat * (fr.acc_cmd[2] - GRAVITY) + mfz_c)  # eq. 3.44

    # 3. lateral y MRAC (eq. 3.59-3.70)
    la = g.lateral
    e_y = np.array([pos_err[1], fr.vel_err[1]])
    r_hb = fr.heading.T @ fr.rot
    phi_y = lat.drag_regressor(r_hb, fr.rot.T @ np.asarray(est.vel_ned_m_s, dtype=float))
    lat_k, lat_e_ref = state.lat_k, state.lat_e_ref
    if attitude_only:
        f_y = 0.0
    else:
        f_y = (
            m_hat * (-la.k_p_a * e_y[0] - la.k_d_a * e_y[1] + fr.acc_cmd[1])
            - float(params.lat_theta_hat @ phi_y)
            + (float(lat_k[:, 0] @ phi_y) if adapt else 0.0)
        )  # eq. 3.68
        f_y = max(-f_h_max, min(f_h_max, f_y))
        if adapt:
            rate_k = adaptive_rate(  # eq. 3.69
                lat_k,
                params.lat_gamma,
                phi_y,
                e_y - lat_e_ref,
                params.lat_p,
                params.lat_b,
                params.robust,
            )
            lat_k = integrate_gain(lat_k, rate_k, dt_s, params.robust)
        lat_e_ref = lat_e_ref + dt_s * (params.lat_a_ref @ lat_e_ref)

    # tilt limit of the demanded force (gains.Limits), relaxed with airspeed
    if not attitude_only:
        f_x, f_y = _limit_tilt(g.limits, f_x, f_y, f_up, math.sqrt(air.speed_sq))

    # 4. attitude command and thrust
    if attitude_only:
        assert sp.attitude_cmd_rad is not None
        phi_cmd, theta_cmd, psi_cmd = (float(v) for v in sp.attitude_cmd_rad)
        f_fwd, f_right, f_upc = 0.0, 0.0, weight
    else:
        f_fwd, f_right, f_upc = lon.condition_forces(  # eq. 3.46, 3.72
            f_x,
            f_y,
            f_up,
            weight,
            g.longitudinal.epsilon_x_n,
            la.epsilon_y_n,
            g.longitudinal.epsilon_z_n,
        )
        if mode != QUAD:
            # biplane: the thrust can only point forward; slowing down is less thrust, never
            # turning the nose around (atan2(0, -F) = pi would flip the vehicle)
            f_fwd = max(f_fwd, 0.0)
        if mode == QUAD:
            # Decision: the direction (not the magnitude) of the thrust is computed with an
            # upward force of at least QUAD_ATTITUDE_UP_FLOOR weights, and the nose goes back
            # beyond the vertical by at most QUAD_BACK_TILT_MAX_RAD. With the upward demand
            # clamped at 0 (above the reference at speed, in the back-transition's flare) eq.
            # 3.46 gives 0 or 180 deg, and the vehicle flipped.
            f_dir_up = max(f_upc, QUAD_ATTITUDE_UP_FLOOR * weight)
            theta_cmd, psi_cmd = thrust_angles(mode, f_fwd, f_right, f_dir_up)
            theta_cmd = min(theta_cmd, 0.5 * math.pi + QUAD_BACK_TILT_MAX_RAD)
        else:
            theta_cmd, psi_cmd = thrust_angles(mode, f_fwd, f_right, f_upc)
        phi_cmd = 0.0
        if mode != QUAD:
            v_cmd = fr.heading.T @ np.asarray(sp.vel_ned_m_s, dtype=float)
            gamma_cmd = math.atan2(-v_cmd[2], v_cmd[0]) if v_cmd[0] > 1.0 else 0.0
            theta_cmd = _wing_borne_pitch(params, air, f_up + mfz_c, gamma_cmd)
            theta_cmd += _brake_pitch(g.limits, f_x, weight)
    biplane_thrust = None
    if mode != QUAD and not attitude_only:
        # wing-borne: the thrust only carries the forward demand (drag + acceleration)
        biplane_thrust = max(f_x, BIPLANE_THRUST_FLOOR * weight)
    phi_rate_cmd = (phi_cmd - state.phi_cmd_rad) / dt_s
    phi_acc_cmd = (phi_rate_cmd - state.phi_rate_cmd_rad_s) / dt_s
    r_cmd = commanded_rotation(mode, theta_cmd, psi_cmd, phi_cmd, sp.yaw_rad)
    e_att = rotation_error(r_cmd, fr.rot)
    force_ned = fr.heading @ np.array([f_fwd, f_right, -f_upc])
    force_norm = _norm(force_ned)
    if force_norm > 1e-9:
        cos_tilt = float(fr.rot[:, 0] @ force_ned) / force_norm
        tilt_err = math.acos(max(-1.0, min(1.0, cos_tilt)))
    else:
        tilt_err = 0.0
    thrust = lon.thrust_magnitude(force_norm, tilt_err, g.longitudinal.theta_max_rad)  # eq. 3.56
    if biplane_thrust is not None:
        thrust = biplane_thrust

    # 5. rate loop (eq. 3.76-3.88)
    rl = la.quad if mode == QUAD else la.biplane
    bk_inv = params.b_kin_inverses[mode - 1]
    ang_err = np.array([e_att[0], e_att[2]])
    ang_rate_cmd = np.array([phi_rate_cmd, 0.0])
    rates = np.array([omega[0], omega[2]])
    rate_cmd = lat.rate_command(bk_inv, params.k_p_kin, ang_err, ang_rate_cmd)
    rate_cmd_dot = lat.rate_command_derivative(
        bk_inv, params.k_p_kin, rates, ang_rate_cmd, np.array([phi_acc_cmd, 0.0])
    )
    rho = lat.rho_command(params.dyn_b_inv, rl.a_dyn_ref, rate_cmd, rate_cmd_dot)
    omega_dyn = np.concatenate([rates, rho])
    k_dyn, rate_ref = state.k_dyn, state.rate_ref
    m_pd = -np.array(
        [
            rl.k_p_phi * ang_err[0] + rl.k_d_phi * (rates[0] - rate_cmd[0]),
            rl.k_p_psi * ang_err[1] + rl.k_d_psi * (rates[1] - rate_cmd[1]),
        ]
    )
    m_ad = k_dyn.T @ omega_dyn if adapt else np.zeros(2)
    moments_xz = m_pd + m_ad  # eq. 3.86
    if adapt:
        rate_kd = adaptive_rate(  # eq. 3.87 (Gamma, not Gamma^-1: docs/thesis-decisions.md #7)
            k_dyn,
            params.dyn_gamma,
            omega_dyn,
            rates - rate_ref,
            params.dyn_p,
            params.dyn_b,
            params.robust,
        )
        k_dyn = integrate_gain(k_dyn, rate_kd, dt_s, params.robust)
    rate_ref = rate_ref + dt_s * (rl.a_dyn_ref @ rate_ref + params.dyn_b @ rho)  # eq. 3.83
    if switched and g.mode_switch.adaptive_policy == "reset_rotational":
        k_dyn, rate_ref = np.zeros_like(k_dyn), rates.copy()

    # 6. split, mixers, maps (eq. 3.57-3.58, 3.89-3.90, 4.1-4.6)
    t_upper, t_lower, moment_priority = lon.thrust_split(
        thrust, moment_y, params.geometry.l_m, -e_theta, g.longitudinal.split_theta_max_rad
    )
    wrench_j = np.array([t_upper, t_lower, moments_xz[0], moments_xz[1]])
    rotors = params.mixer_inverse @ wrench_j  # eq. 3.89
    t_tot, mxp, myp, mzp = pixhawk_wrench(params.geometry, wrench_j)
    inputs, flagged = params.calibration.u_from_wrench(t_tot, mxp, myp, mzp)
    clipped, clip_names = _clip_inputs(inputs)
    saturated = list(flagged) + clip_names
    per_rotor_max = params.rotor_thrust_max_n
    if float(rotors.min()) < 0.0 or float(rotors.max()) > per_rotor_max:
        saturated.append("rotor_thrust")
    if moment_priority:
        saturated.append("thrust_split")

    new_state = ControllerState(
        t_s=est.t_s,
        longitudinal=long_state,
        theta_cmd_rad=theta_cmd,
        lat_e_ref=lat_e_ref,
        lat_k=lat_k,
        rate_ref=rate_ref,
        k_dyn=k_dyn,
        mode=mode_state,
        phi_cmd_rad=phi_cmd,
        phi_rate_cmd_rad_s=phi_rate_cmd,
    )
    diagnostics = {
        "mode": float(mode),
        "switches": float(mode_state.switches),
        "theta_rad": fr.theta_rad,
        "theta_cmd_rad": theta_cmd,
        "psi_cmd_rad": psi_cmd,
        "phi_cmd_rad": phi_cmd,
        "err_phi_rad": float(e_att[0]),
        "err_theta_rad": float(e_att[1]),
        "err_psi_rad": float(e_att[2]),
        "f_x_n": f_x,
        "f_y_n": f_y,
        "f_z_n": f_up,
        "thrust_n": thrust,
        "moment_x_nm": float(moments_xz[0]),
        "moment_y_nm": moment_y,
        "moment_z_nm": float(moments_xz[1]),
        "t_upper_n": t_upper,
        "t_lower_n": t_lower,
        "e_long_norm": _norm(e_long),
        "k_long_norm": _norm(long_state.k_tilde),
        "k_lat_norm": _norm(lat_k),
        "k_dyn_norm": _norm(k_dyn),
    }
    return new_state, ControllerOutput(clipped, tuple(saturated)), diagnostics


def with_time(state: ControllerState, t_s: float) -> ControllerState:
    return replace(state, t_s=t_s)
