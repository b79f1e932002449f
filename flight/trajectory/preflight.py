"""The pre-flight check of a trajectory (pure): can this vehicle fly it here, with this calibration?

One check for every front end (``qrbp fly`` and the ground station through
:func:`flight.runner.session.prepare_flight`, the ground station's Arm dialog, the attitude fixtures,
``qrbp simulate``). It refuses, before anything arms, with the first violation in time named in one
line: ``NAME: t = 2.00 s: x = 1e+09 m: ... exceeds the limit ...``. What it checks:

- the duration: finite, > 0 and at most :attr:`FlightArea.max_duration_s`;
- every sampled setpoint finite (position, velocity, acceleration, commanded attitude);
- the flight area (:class:`flight.trajectory.flight_area.FlightArea`): the ground (NED ``z`` more
  than ``max_below_start_m`` below the start point), the ceiling (``max_altitude_m``) and the
  horizontal distance from home (``max_horizontal_m``);
- what the vehicle can follow (:class:`VehicleLimits`, derived from the vehicle parameters in
  :func:`VehicleLimits.of`, decisions in ``docs/thesis-decisions.md`` "Pre-flight limits"):
  horizontal and vertical speed (the lower of the vehicle's and the flight area's limit), the
  specific force the rotors must give ``|a - g|``, and the downward acceleration;
- the calibration's valid range over the trajectory's needs (:mod:`flight.control.coverage`, called
  by :func:`calibration_coverage`).

Speed is checked on both the commanded velocity and the distance between successive samples (a
trajectory whose ``sample`` gives no velocity still moves). A *setpoint step* (the position jumps
within :data:`STEP_WINDOW_S`, as the thesis's forward flight steps ``x_cmd`` by 6 m, Fig. 5.3) is
not a speed: the controller is asked to converge to it, not follow it. Steps up to
:attr:`VehicleLimits.max_step_m` are allowed (their instant is left out of the speed and
acceleration checks), larger ones refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from flight.control.coverage import THRUST_MARGIN, Coverage, check_coverage, wrench_needs
from flight.errors import CalibrationError, ConfigError
from flight.model.params import GRAVITY_M_S2
from flight.trajectory.flight_area import FlightArea
from flight.types import Trajectory

FloatArray = NDArray[np.float64]

SAMPLE_DT_S = 0.02
"""Setpoints are sampled every 20 ms (a 50 Hz grid; finer inside suspected steps)."""
MAX_SAMPLES = 20_000
STEP_WINDOW_S = 0.01
"""A position change completed within 10 ms is a setpoint step, not a motion to follow."""
REFINE_SAMPLES = 400


class PreflightError(ConfigError):
    """A trajectory the vehicle cannot fly here (one line: time, axis, value, limit)."""


@dataclass(frozen=True)
class VehicleLimits:
    """What the vehicle can follow (see :func:`of` and ``docs/thesis-decisions.md``)."""

    max_horizontal_speed_m_s: float = 20.0
    max_climb_speed_m_s: float = 3.0
    max_descent_speed_m_s: float = 1.5
    max_specific_force_m_s2: float = 22.7
    max_down_accel_m_s2: float = 0.5 * GRAVITY_M_S2
    max_step_m: float = 6.0

    @staticmethod
    def of(vehicle: object) -> VehicleLimits:
        """The limits of ``vehicle`` (:class:`flight.model.params.VehicleParams`): the specific
        force is the rotors' total maximum thrust over the mass, divided by the margin the
        calibration check keeps for the controller (:data:`flight.control.coverage.THRUST_MARGIN`);
        the speeds are the PX4 defaults the airframe flies under (MPC_Z_VEL_MAX_UP 3 m/s,
        MPC_Z_VEL_MAX_DN 1.5 m/s, FW_AIRSPD_MAX 20 m/s); the step is the thesis's 6 m step."""
        thrust_n = float(vehicle.rotor_model.total_thrust_max_n)  # type: ignore[attr-defined]
        mass_kg = float(vehicle.mass_kg)  # type: ignore[attr-defined]
        return VehicleLimits(max_specific_force_m_s2=thrust_n / mass_kg / THRUST_MARGIN)


@dataclass(frozen=True, order=True)
class Violation:
    t_s: float
    rank: int  # at the same time: values, area, steps, speed and acceleration, duration
    text: str


def check_trajectory(
    traj: Trajectory, name: str, area: FlightArea, limits: VehicleLimits | None = None
) -> str:
    """Raise :class:`PreflightError` at the first violation; return a one-line summary."""
    lim = limits or VehicleLimits()
    duration = float(traj.duration_s)
    if not (math.isfinite(duration) and duration > 0):
        raise PreflightError(f"{name}: duration {duration:g} s; expected a finite duration > 0 s")
    found: list[Violation] = []
    if duration > area.max_duration_s:
        found.append(
            Violation(
                area.max_duration_s,
                4,
                f"t = {area.max_duration_s:g} s: duration {duration:.6g} s exceeds the limit "
                f"{area.max_duration_s:g} s",
            )
        )
    times = _grid(duration, area.max_duration_s)
    pos, vel, acc, att = _samples(traj, times)
    found += _non_finite(times, pos, vel, acc, att)
    if found and found[0].rank == 0:  # non-finite values: nothing else can be computed
        raise PreflightError(f"{name}: {min(found).text}")
    found += _area(times, pos, area)
    steps, excluded = _steps(traj, times, pos, lim, area)
    found += steps
    found += _speeds(times, pos, vel, excluded, lim, area)
    found += _accelerations(times, acc, excluded, lim)
    if found:
        raise PreflightError(f"{name}: {min(found).text}")
    horiz = float(np.max(np.hypot(pos[:, 0], pos[:, 1])))
    up = float(np.max(-pos[:, 2])) + 0.0  # no "-0.00"
    speed = float(np.max(np.linalg.norm(np.where(excluded[:, None], 0.0, vel), axis=1)))
    return f"{duration:.1f} s, up to {up:.2f} m high, {horiz:.2f} m away, max {speed:.2f} m/s"


def calibration_coverage(
    calibration: object, path: object, traj: Trajectory, vehicle: object
) -> Coverage:
    """The calibration against what ``traj`` needs (:mod:`flight.control.coverage`); a map
    folding back or decreasing where needed raises :class:`CalibrationError` naming ``path``."""
    needs = wrench_needs(traj, float(vehicle.mass_kg), vehicle.inertia_kgm2)  # type: ignore[attr-defined]
    coverage = check_coverage(calibration, needs)  # type: ignore[arg-type]
    if coverage.refusals:
        raise CalibrationError(f"{path}: {coverage.refusals[0]}; refusing to fly it")
    return coverage


# ------------------------------------------------------------------------------------- helpers
def _grid(duration: float, max_duration: float) -> FloatArray:
    """About every SAMPLE_DT_S up to the duration limit (at most MAX_SAMPLES), coarser beyond."""
    dense_end = min(duration, max_duration)
    # intervals of at least SAMPLE_DT_S (> STEP_WINDOW_S: a motion over a whole interval is no step)
    n = int(min(MAX_SAMPLES, max(1, math.floor(dense_end / SAMPLE_DT_S)))) + 1
    t = np.linspace(0.0, dense_end, n)
    if duration > dense_end:
        t = np.concatenate([t, np.linspace(dense_end, duration, 200)[1:]])
    return t


def _samples(traj: Trajectory, times: FloatArray) -> tuple[FloatArray, ...]:
    n = len(times)
    pos, vel, acc, att = (np.zeros((n, 3)) for _ in range(4))
    for i, t in enumerate(times):
        sp = traj.sample(float(t))
        pos[i] = sp.pos_ned_m
        vel[i] = sp.vel_ned_m_s
        acc[i] = sp.acc_ned_m_s2
        if sp.attitude_cmd_rad is not None:
            att[i] = sp.attitude_cmd_rad
    return pos, vel, acc, att


def _non_finite(times: FloatArray, *arrays: FloatArray) -> list[Violation]:
    out = []
    for what, arr in zip(("position", "velocity", "acceleration", "attitude"), arrays):
        bad = np.flatnonzero(~np.all(np.isfinite(arr), axis=1))
        if bad.size:
            i = int(bad[0])
            axis = "xyz"[int(np.flatnonzero(~np.isfinite(arr[i]))[0])]
            out.append(
                Violation(
                    float(times[i]),
                    0,
                    f"t = {times[i]:.2f} s: {what} {axis} = {arr[i][int('xyz'.index(axis))]}; "
                    "expected a finite number",
                )
            )
    return out


def _first(times: FloatArray, excess: FloatArray) -> int | None:
    bad = np.flatnonzero(excess > 0)
    return int(bad[0]) if bad.size else None


def _area(times: FloatArray, pos: FloatArray, area: FlightArea) -> list[Violation]:
    out = []
    horiz = np.hypot(pos[:, 0], pos[:, 1])
    checks = (
        (pos[:, 2], area.max_below_start_m, "z", "below the ground: z (NED, down)", "the limit"),
        (-pos[:, 2], area.max_altitude_m, "z", "above the ceiling: altitude", "the ceiling"),
        (horiz, area.max_horizontal_m, "x-y", "distance from home", "the limit"),
    )
    for value, limit, axis, what, lim_name in checks:
        i = _first(times, value - limit)
        if i is not None:
            out.append(
                Violation(
                    float(times[i]),
                    1,
                    f"t = {times[i]:.2f} s: {axis}: {what} {value[i]:.6g} m exceeds {lim_name} "
                    f"{limit:g} m (flight area)",
                )
            )
    return out


def _speed_limits(lim: VehicleLimits, area: FlightArea) -> tuple[float, float, float]:
    return (
        min(lim.max_horizontal_speed_m_s, area.max_speed_m_s),
        min(lim.max_climb_speed_m_s, area.max_speed_m_s),
        min(lim.max_descent_speed_m_s, area.max_speed_m_s),
    )


def _too_fast(
    d_pos: FloatArray, dt: FloatArray, lim: VehicleLimits, area: FlightArea
) -> NDArray[np.bool_]:
    """Per interval: True where the mean velocity breaks a speed limit."""
    h_max, up_max, down_max = _speed_limits(lim, area)
    v = d_pos / dt[:, None]
    return (np.hypot(v[:, 0], v[:, 1]) > h_max) | (-v[:, 2] > up_max) | (v[:, 2] > down_max)


def _steps(
    traj: Trajectory, times: FloatArray, pos: FloatArray, lim: VehicleLimits, area: FlightArea
) -> tuple[list[Violation], NDArray[np.bool_]]:
    """Setpoint steps (see the module docstring): violations for steps larger than allowed, and
    the samples at an allowed step (left out of the speed and acceleration checks)."""
    excluded = np.zeros(len(times), dtype=bool)
    out: list[Violation] = []
    fast = _too_fast(np.diff(pos, axis=0), np.diff(times), lim, area)
    for k in np.flatnonzero(fast):
        # the first fast interval that is no step is a speed violation (reported by _speeds):
        # nothing later can come first, so the search ends there
        t_fine = np.linspace(times[k], times[k + 1], REFINE_SAMPLES)
        p_fine, *_ = _samples(traj, t_fine)
        if not np.all(np.isfinite(p_fine)):
            break
        sub = np.flatnonzero(_too_fast(np.diff(p_fine, axis=0), np.diff(t_fine), lim, area))
        if not sub.size:
            continue  # fast only between the coarse samples' rounding: not a motion
        a, b = int(sub[0]), int(sub[-1]) + 1
        if t_fine[b] - t_fine[a] > STEP_WINDOW_S:
            break
        size = float(np.linalg.norm(p_fine[b] - p_fine[a]))
        excluded[k] = excluded[k + 1] = True
        if size > lim.max_step_m:
            out.append(
                Violation(
                    float(t_fine[a]),
                    2,
                    f"t = {t_fine[a]:.2f} s: xyz: setpoint step of {size:.6g} m exceeds the "
                    f"limit {lim.max_step_m:g} m",
                )
            )
            break
    return out, excluded


def _speeds(
    times: FloatArray,
    pos: FloatArray,
    vel: FloatArray,
    excluded: NDArray[np.bool_],
    lim: VehicleLimits,
    area: FlightArea,
) -> list[Violation]:
    """Commanded velocity at each sample and the mean velocity of each interval."""
    mean_v = np.diff(pos, axis=0) / np.diff(times)[:, None]
    keep = ~(excluded[:-1] | excluded[1:])
    mean_v = np.where(keep[:, None], mean_v, 0.0)
    cmd_v = np.where(excluded[:, None], 0.0, vel)
    h_max, up_max, down_max = _speed_limits(lim, area)
    out = []
    for v, t in ((cmd_v, times), (mean_v, times[:-1])):
        for value, limit, axis, what in (
            (np.hypot(v[:, 0], v[:, 1]), h_max, "x-y", "horizontal speed"),
            (-v[:, 2], up_max, "z", "climb speed"),
            (v[:, 2], down_max, "z", "descent speed"),
        ):
            i = _first(t, value - limit)
            if i is not None:
                out.append(
                    Violation(
                        float(t[i]),
                        3,
                        f"t = {t[i]:.2f} s: {axis}: {what} {value[i]:.6g} m/s exceeds the limit "
                        f"{limit:g} m/s",
                    )
                )
    return out


def _accelerations(
    times: FloatArray, acc: FloatArray, excluded: NDArray[np.bool_], lim: VehicleLimits
) -> list[Violation]:
    a = np.where(excluded[:, None], 0.0, acc)
    specific = np.linalg.norm(a - np.array([0.0, 0.0, GRAVITY_M_S2]), axis=1)
    out = []
    for value, limit, axis, what in (
        (specific, lim.max_specific_force_m_s2, "xyz", "thrust per mass |a - g|"),
        (a[:, 2], lim.max_down_accel_m_s2, "z", "downward acceleration"),
    ):
        i = _first(times, value - limit)
        if i is not None:
            out.append(
                Violation(
                    float(times[i]),
                    3,
                    f"t = {times[i]:.2f} s: {axis}: {what} {value[i]:.6g} m/s^2 exceeds the limit "
                    f"{limit:.3g} m/s^2",
                )
            )
    return out
