"""Closed-loop numerical simulation: a FlightController flies a Trajectory on the flight model.

``run_simulation(profile="hover", controller=None, ...) -> SimResult``. No network, no threads:
the controller ticks at ``controller_rate_hz`` on simulated time, sees ``Simulator.estimate()``
and its U1..U4 go through the Pixhawk mixer into the 1 kHz physics.

Controller selection is :func:`flight.control.resolver.resolve_controller` (the one place):
``"cascaded"`` is the plain cascaded controller of :mod:`flight.sim.baseline`; "mrac" and
"baseline" (the thesis's LQR baseline of eq. 3.50 without adaptation) are
:func:`flight.control.build_controller`. ``controller=None`` means :data:`DEFAULT_CONTROLLER`.

Metrics (positions NED metres relative to the start point):

- ``rms_m``: RMS of truth position minus commanded position per axis over the run;
- ``max_abs_pitch_deg``: the largest deviation of the nose from the nose-up hover attitude in the
  vertical plane of the initial heading, |theta - 90 deg| with theta the longitudinal pitch of
  eq. 3.33-3.41 (:func:`flight.model.frames.longitudinal_pitch_rad`); this is the "pitch reached
  about 30 deg" of the thesis's forward flight. ``max_tilt_deg`` is the full angle between the
  thrust axis and the vertical;
- ``rms_deg``: RMS of the attitude error in frame P (roll, pitch, yaw of the Pixhawk frame, or the
  thesis angles against ``attitude_cmd_rad`` when the trajectory commands the attitude);
- ``controller_tick_us``: wall time of ``controller.update`` per tick (p50, p99).
"""

from __future__ import annotations

import enum
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flight.control.resolver import DEFAULT_CONTROLLER, SIM_CONTROLLER, resolve_controller
from flight.errors import ConfigError
from flight.model.frames import (
    quat_to_rotation,
    tilt_from_hover_rad,
)
from flight.model.params import VehicleParams
from flight.outcome import (  # noqa: F401  (re-exported: the bounds of simulate's outcomes)
    ATTITUDE_BOUND_DEG,
    TRACKING_BOUND_M,
    judge,
    tracking_bound_m,
)
from flight.sim import make_simulator
from flight.sim._kernel import NX, X_N, X_POS, X_Q, X_VEL, X_W
from flight.sim.model_error import NOMINAL_VEHICLE, ModelError
from flight.sim.simulator import EstimatorConfig, Simulator
from flight.trajectory.flight_area import FlightArea
from flight.trajectory.preflight import VehicleLimits, check_trajectory
from flight.types import ActuatorInputs, FlightController, Trajectory

Array = NDArray[np.float64]


DIVERGED_POS_M = 100.0
DIVERGED_RATE_RAD_S = 60.0
CRASH_SPEED_M_S = 2.0
CRASH_TILT_RAD = math.radians(60.0)
STAND_STOP_RAD = {
    "gimbal-long": math.radians(35.0),
    "gimbal-rollyaw": math.radians(35.0),
    "pendulum": math.radians(35.0),
    "pendulum-wood": math.radians(35.0),
}
"""Tilt of the thrust axis from upright at which a stand's hard stop holds the vehicle.

Decision (not in the thesis, which gives no range of motion): a tie-rod end, and the gimbal
brackets of Fig. 4.6-4.7, stop at about 35 deg; a run that reaches it has toppled onto the stop
and is ``failed`` (the physics does not model the stop, so nothing after it is meaningful)."""


class SimStatus(enum.Enum):
    """How a simulation ended; ``reason`` is a readable sentence."""

    COMPLETED = "completed"
    DIVERGED = "diverged"
    CRASHED = "crashed"
    FAILED = "failed"
    """did not do what the run was for: toppled onto a stand's hard stop, never left the ground
    when asked to climb, or tracked outside the bound (:func:`outcome`)."""
    CONTROLLER_ERROR = "controller_error"


@dataclass(frozen=True)
class SimResult:
    """Time history and outcome of one closed-loop simulation (arrays: one row per tick)."""

    status: SimStatus
    reason: str
    profile: str
    controller: str
    stand: str
    seed: int
    t_s: Array
    pos_ned_m: Array
    vel_ned_m_s: Array
    q_wxyz: Array
    omega_frd_rad_s: Array
    pos_sp_ned_m: Array
    inputs_u: Array
    motor_outputs: Array
    rotor_thrust_n: Array
    battery_v: Array
    tick_us: Array
    modes: tuple[str, ...]
    attitude_cmd_rad: Array
    wall_s: float
    params: VehicleParams = field(repr=False)
    model_error: ModelError = NOMINAL_VEHICLE
    diagnostics: dict[str, Array] = field(default_factory=dict, repr=False)
    """Per-tick numeric diagnostics of the controller (adaptive-gain norms, Lyapunov function,
    ...), one array per key, aligned with ``t_s``; keys missing on a tick are NaN."""

    @property
    def sim_s(self) -> float:
        return float(self.t_s[-1]) if len(self.t_s) else 0.0

    def rms_m(self) -> dict[str, float]:
        err = self.pos_ned_m - self.pos_sp_ned_m
        rms = np.sqrt(np.mean(err**2, axis=0)) if len(err) else np.zeros(3)
        return {"x": float(rms[0]), "y": float(rms[1]), "z": float(rms[2])}

    def pitch_from_hover_deg(self) -> Array:
        """|theta - 90 deg| per tick, theta of :func:`flight.model.frames.longitudinal_pitch_rad`
        (heading 0), for all ticks at once."""
        r = _rotations(self.q_wxyz)
        theta = np.arctan2(-r[:, 2, 0], r[:, 0, 0])
        return np.abs(np.degrees(theta - math.pi / 2))

    def tilt_from_hover_deg(self) -> Array:
        """:func:`flight.model.frames.tilt_from_hover_rad` per tick, degrees."""
        r = _rotations(self.q_wxyz)
        return np.degrees(np.arccos(np.clip(-r[:, 2, 0], -1.0, 1.0)))

    def rms_deg(self) -> dict[str, float]:
        # Against a commanded attitude the error is the rotation vector of R_cmd^T R in
        # J axes (x: phi, y: theta, z: psi; flight.control.attitude): Euler angles of J are
        # singular at the pendulum's theta = 90 deg and would report phi errors of ~100 deg.
        from flight.control.attitude import commanded_rotation, rotation_error
        from flight.control.mode_switch import QUAD

        n = len(self.q_wxyz)
        ang = _p_euler(self.q_wxyz) if n else np.zeros((0, 3))
        commanded = np.all(np.isfinite(self.attitude_cmd_rad), axis=1) if n else []
        for i in np.flatnonzero(commanded):
            cmd = self.attitude_cmd_rad[i]
            r_cmd = commanded_rotation(QUAD, float(cmd[1]), float(cmd[2]), float(cmd[0]), 0.0)
            ang[i] = rotation_error(r_cmd, quat_to_rotation(self.q_wxyz[i]))
        e = np.degrees(np.angle(np.exp(1j * ang))) if n else np.zeros((1, 3))
        rms = np.sqrt(np.mean(e**2, axis=0))
        return {"roll": float(rms[0]), "pitch": float(rms[1]), "yaw": float(rms[2])}

    def switches(self) -> int:
        return sum(1 for a, b in zip(self.modes, self.modes[1:]) if a != b)

    def summary(self) -> dict[str, Any]:
        """The JSON object of ``qrbp simulate --json`` (the metrics of the module docstring)."""
        tick = self.tick_us if len(self.tick_us) else np.zeros(1)
        final = self.pos_ned_m[-1] if len(self.pos_ned_m) else np.zeros(3)
        out: dict[str, Any] = {
            "sim_s": round(self.sim_s, 6),
            "wall_s": round(self.wall_s, 4),
            "status": self.status.value,
            "reason": self.reason,
            "profile": self.profile,
            "controller": self.controller,
            "stand": self.stand,
            "seed": self.seed,
            "rms_m": {k: round(v, 5) for k, v in self.rms_m().items()},
            "max_abs_pitch_deg": round(float(np.max(self.pitch_from_hover_deg(), initial=0.0)), 3),
            "max_tilt_deg": round(float(np.max(self.tilt_from_hover_deg(), initial=0.0)), 3),
            "final_pos_m": {"x": float(final[0]), "y": float(final[1]), "z": float(final[2])},
            "controller_tick_us": {
                "p50": round(float(np.percentile(tick, 50)), 2),
                "p99": round(float(np.percentile(tick, 99)), 2),
            },
            "rms_deg": {k: round(v, 4) for k, v in self.rms_deg().items()},
            "realtime_factor": round(self.sim_s / self.wall_s, 2) if self.wall_s > 0 else None,
        }
        if any(self.modes):
            out["switches"] = self.switches()
        out["uncertainty"] = self.model_error.as_dict()
        return out

    def max_error_m(self) -> float:
        """Largest distance between the truth and the commanded position over the run."""
        err = self.pos_ned_m - self.pos_sp_ned_m
        return float(np.max(np.linalg.norm(err, axis=1), initial=0.0))


def _rotations(q_wxyz: Array) -> Array:
    """:func:`flight.model.frames.quat_to_rotation` of every row of ``q_wxyz`` (n, 3, 3): the
    summary's metrics over a whole flight without a Python call per tick."""
    q = np.asarray(q_wxyz, dtype=float).reshape(-1, 4)
    q = q / np.linalg.norm(q, axis=1)[:, None]
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = 1 - 2 * (y * y + z * z)
    r[:, 0, 1] = 2 * (x * y - w * z)
    r[:, 0, 2] = 2 * (x * z + w * y)
    r[:, 1, 0] = 2 * (x * y + w * z)
    r[:, 1, 1] = 1 - 2 * (x * x + z * z)
    r[:, 1, 2] = 2 * (y * z - w * x)
    r[:, 2, 0] = 2 * (x * z - w * y)
    r[:, 2, 1] = 2 * (y * z + w * x)
    r[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return r


def _p_euler(q_wxyz: Array) -> Array:
    """:func:`flight.model.frames.quat_to_p_euler` of every row (n, 3): roll, pitch, yaw of
    R_P = R C_P_FROM_J^T, whose columns are R's third, second and minus first."""
    r = _rotations(q_wxyz)
    rp00, rp01, rp10, rp11 = r[:, 0, 2], r[:, 0, 1], r[:, 1, 2], r[:, 1, 1]
    rp20, rp21, rp22 = r[:, 2, 2], r[:, 2, 1], -r[:, 2, 0]
    pitch = np.arcsin(np.clip(-rp20, -1.0, 1.0))
    singular = np.abs(rp20) > 1.0 - 1e-9
    roll = np.where(singular, 0.0, np.arctan2(rp21, rp22))
    yaw = np.where(singular, np.arctan2(-rp01, rp11), np.arctan2(rp10, rp00))
    return np.column_stack([roll, pitch, yaw])


def _trajectory(profile: str | Trajectory) -> tuple[str, Trajectory]:
    if isinstance(profile, str):
        from flight.trajectory.profiles import get_profile

        return profile, get_profile(profile)
    return getattr(profile, "name", type(profile).__name__), profile


def run_simulation(
    profile: str | Trajectory = "hover",
    controller: str | FlightController | None = None,
    seed: int = 0,
    stand: str = "free",
    controller_rate_hz: float = 100.0,
    *,
    mass_scale: float = 1.0,
    inertia_scale: float = 1.0,
    aero_scale: float = 1.0,
    model_error: ModelError | None = None,
    params: VehicleParams | None = None,
    physics_hz: float = 1000.0,
    estimator: EstimatorConfig | None = None,
    extra_s: float = 0.0,
    progress: Callable[[float, float], None] | None = None,
    controller_options: dict[str, Any] | None = None,
    fast_controller: bool = True,
) -> SimResult:
    """Fly ``profile`` with ``controller`` on the simulated vehicle; never raises for a bad flight
    (the status says what happened), only for bad arguments (ConfigError).

    ``fast_controller``: a controller named here flies its compiled tick
    (:mod:`flight.control.fast`, the same outputs); False flies the readable reference."""
    if not (math.isfinite(controller_rate_hz) and 1.0 <= controller_rate_hz <= physics_hz):
        raise ConfigError(f"controller rate {controller_rate_hz} Hz: expected 1..{physics_hz} Hz")
    steps_per_tick = physics_hz / controller_rate_hz
    if abs(steps_per_tick - round(steps_per_tick)) > 1e-9:
        # Simulator.step rounds to whole physics steps: a rate that does not divide the physics
        # rate would let simulated time drift from the controller's clock (measured: z RMS
        # 2.1 -> 3.4 cm at 400 Hz on 1 kHz physics).
        raise ConfigError(
            f"controller rate {controller_rate_hz:g} Hz must divide the physics rate "
            f"{physics_hz:g} Hz (e.g. 50, 100, 200, 250, 500 Hz at 1 kHz; or set --physics-hz)"
        )
    sim = make_simulator(
        stand,
        seed,
        params=params,
        physics_hz=physics_hz,
        estimator=estimator,
        model_error=_combined(model_error, mass_scale, inertia_scale, aero_scale),
    )
    name, traj = _trajectory(profile)
    # the controller knows the nominal vehicle, not the scaled one
    nominal = _nominal(params)
    # the one pre-flight check; a simulated vehicle has no field around it (ground and duration
    # hold, and what the vehicle can follow)
    check_trajectory(traj, name, FlightArea.simulation(), VehicleLimits.of(nominal))
    if isinstance(controller, str) or controller is None:
        options = dict(controller_options or {})
        if (controller or DEFAULT_CONTROLLER) != SIM_CONTROLLER:
            # each profile is flown with its gain set (forward -> forward, ...)
            from flight.control.studies import gain_set_for_profile

            options.setdefault("gain_set", gain_set_for_profile(name))
            options.setdefault("fast", fast_controller)
        ctrl = resolve_controller(controller, controller_rate_hz, nominal, **options)
        ctrl_name = controller or DEFAULT_CONTROLLER
    else:
        ctrl = controller
        ctrl_name = type(controller).__name__
    return _fly(sim, ctrl, ctrl_name, name, traj, controller_rate_hz, extra_s, progress)


def _combined(
    err: ModelError | None, mass_scale: float, inertia_scale: float, aero_scale: float
) -> ModelError:
    """One ModelError holding the three scales (the Simulator then gets no separate scales)."""
    base = err or NOMINAL_VEHICLE
    return replace(
        base,
        mass_scale=base.mass_scale * mass_scale,
        inertia_scale=base.inertia_scale * inertia_scale,
        aero_scale=base.aero_scale * aero_scale,
    )


def _nominal(params: VehicleParams | None) -> VehicleParams:
    if params is not None:
        return params
    from flight.model.params import load_vehicle

    return load_vehicle()


def _fly(
    sim: Simulator,
    ctrl: FlightController,
    ctrl_name: str,
    profile_name: str,
    traj: Trajectory,
    rate_hz: float,
    extra_s: float,
    progress: Callable[[float, float], None] | None,
) -> SimResult:
    dt = 1.0 / rate_hz
    extent_m = float(getattr(traj, "extent_m", 0.0))  # long profiles (transition)
    duration_s = traj.duration_s  # a property of some trajectories: read once, not per tick
    n_ticks = int(math.floor((duration_s + extra_s) / dt + 1e-9)) + 1
    states: list[Array] = []
    rows: list[tuple[float, ...]] = []
    motors: list[Array] = []
    modes: list[str] = []
    diags: list[dict[str, Any]] = []
    varying = sim.model_error.is_time_varying
    status, reason = SimStatus.COMPLETED, "flew the whole trajectory within its tracking bound"
    airborne = False
    wall0 = time.perf_counter()
    ctrl.reset(sim.estimate())
    for i in range(n_ticks):
        t = i * dt
        est = sim.estimate()
        sp = traj.sample(min(t, duration_s))
        t0 = time.perf_counter_ns()
        try:
            out = ctrl.update(est, sp)
        except Exception as err:  # a controller bug ends the flight safely, reported
            status = SimStatus.CONTROLLER_ERROR
            reason = f"controller raised {type(err).__name__}: {err}"
            break
        tick_us = (time.perf_counter_ns() - t0) / 1000.0
        x = sim.state_vector()
        u = out.inputs
        att = sp.attitude_cmd_rad if sp.attitude_cmd_rad is not None else (math.nan,) * 3
        p_sp = sp.pos_ned_m
        states.append(x)
        motors.append(sim.motor_outputs())
        rows.append(
            (
                t,
                float(p_sp[0]),
                float(p_sp[1]),
                float(p_sp[2]),
                u.u1,
                u.u2,
                u.u3,
                u.u4,
                tick_us,
                *att,
            )
        )
        modes.append(str(out.diagnostics.get("mode", "")) if out.diagnostics else "")
        diags.append(out.diagnostics or {})
        contact = sim.ground_contact()
        ended = _check(sim, x, t, contact, airborne, extent_m)
        airborne = airborne or not contact
        if ended is not None:
            status, reason = ended
            break
        if varying:
            sim.apply_model_error(t)
        sim.step(out.inputs, dt)
        if progress is not None and i % 100 == 0:
            progress(t, duration_s + extra_s)
    sim.step(ActuatorInputs.zero(), 0.0)  # safe state: motors stopped
    wall = time.perf_counter() - wall0
    xs = np.array(states).reshape(len(states), NX)
    tab = np.array(rows, dtype=float).reshape(len(rows), 12)
    n_rot = xs[:, X_N : X_N + 4]
    result = SimResult(
        status=status,
        reason=reason,
        profile=profile_name,
        controller=ctrl_name,
        stand=sim.stand,
        seed=sim.seed,
        t_s=tab[:, 0],
        pos_ned_m=xs[:, X_POS : X_POS + 3],
        vel_ned_m_s=xs[:, X_VEL : X_VEL + 3],
        q_wxyz=xs[:, X_Q : X_Q + 4],
        omega_frd_rad_s=xs[:, X_W : X_W + 3],
        pos_sp_ned_m=tab[:, 1:4],
        inputs_u=tab[:, 4:8],
        motor_outputs=np.array(motors).reshape(len(motors), 4),
        rotor_thrust_n=sim.params.rotor_model.thrust_max_n * n_rot**2,
        battery_v=np.array([sim.battery_v_of(x) for x in xs]),
        tick_us=tab[:, 8],
        modes=tuple(modes),
        attitude_cmd_rad=tab[:, 9:12],
        wall_s=wall,
        params=sim.params,
        model_error=sim.model_error,
        diagnostics=_diagnostic_arrays(diags),
    )
    if status is SimStatus.COMPLETED:
        failed = outcome(result)
        if failed is not None:
            result = replace(result, status=SimStatus.FAILED, reason=failed)
    return result


def outcome(r: SimResult) -> str | None:
    """Why a run that flew to its end did not do what it was for, or None (it did):
    :func:`flight.outcome.judge` on the truth, the commands and the attitude RMS."""
    if not len(r.t_s):
        return "no controller tick ran"
    commands_attitude = bool(np.any(np.all(np.isfinite(r.attitude_cmd_rad), axis=1)))
    return judge(
        r.profile,
        r.stand,
        r.pos_ned_m,
        r.pos_sp_ned_m,
        r.rms_deg() if commands_attitude else None,
    )


def _diagnostic_arrays(rows: list[dict[str, Any]]) -> dict[str, Array]:
    if rows and all(isinstance(v, float) for v in rows[0].values()):
        # every tick with the first tick's keys, all floats (the controllers of flight.control):
        # one table instead of a dict lookup per key and tick
        first = tuple(rows[0])
        if all(tuple(r) == first for r in rows):
            try:
                table = np.array([list(r.values()) for r in rows], dtype=float)
            except (TypeError, ValueError):
                pass
            else:
                order = sorted(range(len(first)), key=first.__getitem__)
                return {first[j]: table[:, j].copy() for j in order}
    keys = sorted({k for r in rows for k, v in r.items() if isinstance(v, (int, float))})
    return {k: np.array([float(r.get(k, math.nan)) for r in rows]) for k in keys}


def _check(
    sim: Simulator, x: Array, t_s: float, contact: bool, airborne: bool, extent_m: float = 0.0
) -> tuple[SimStatus, str] | None:
    # the sum is finite whenever every entry is (one reduction instead of a mask per tick)
    if not math.isfinite(float(x.sum())) and not np.isfinite(x).all():
        return SimStatus.DIVERGED, f"state not finite at t = {t_s:.2f} s"
    limit_m = DIVERGED_POS_M + extent_m
    if math.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2) > limit_m:
        return (
            SimStatus.DIVERGED,
            f"more than {limit_m:.0f} m from the start at t = {t_s:.2f} s",
        )
    if math.sqrt(x[X_W] ** 2 + x[X_W + 1] ** 2 + x[X_W + 2] ** 2) > DIVERGED_RATE_RAD_S:
        return (
            SimStatus.DIVERGED,
            f"body rate above {DIVERGED_RATE_RAD_S:.0f} rad/s at t = {t_s:.2f} s",
        )
    stop = STAND_STOP_RAD.get(sim.stand)
    if stop is not None:
        tilt = tilt_from_hover_rad(x[X_Q : X_Q + 4])
        if tilt >= stop:
            return SimStatus.FAILED, (
                f"toppled onto the {sim.stand} stand's hard stop ({math.degrees(tilt):.0f} deg "
                f"from upright) at t = {t_s:.2f} s"
            )
    if contact:
        q = x[X_Q : X_Q + 4]
        tilt = tilt_from_hover_rad(q)
        speed = math.sqrt(x[X_VEL] ** 2 + x[X_VEL + 1] ** 2 + x[X_VEL + 2] ** 2)
        if tilt > CRASH_TILT_RAD:
            return SimStatus.CRASHED, (
                f"hit the ground tilted {math.degrees(tilt):.0f} deg from upright at t = {t_s:.2f} s"
            )
        if airborne and speed > CRASH_SPEED_M_S:
            return SimStatus.CRASHED, f"hit the ground at {speed:.1f} m/s at t = {t_s:.2f} s"
    return None
