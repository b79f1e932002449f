"""The runner's own watchdog: a pure decision per tick (OK / HOLD / ABORT, with a reason).

Why the runner needs its own (docs/facts.md, MAVLink/PX4/MAVSDK): MAVSDK re-sends the last offboard
setpoint by itself at 20 Hz, so a hung or late controller never trips PX4's offboard-loss failsafe
(COM_OF_LOSS_T). The vehicle cannot tell a fresh command from a stale one; only the controller side
can. This module decides, from what the loop observed on one tick, whether the controller may act:

- **stale telemetry** (age of the newest sample on the receiving clock): HOLD after ``stale_hold_s``
  (do not step the controller on old data, repeat the last command), ABORT after ``stale_abort_s``;
- **invalid telemetry**: NaN or inf anywhere, a quaternion far from unit norm, speeds or rates beyond
  the physical limits -> ABORT at once (a CRC-checked MAVLink message carrying NaN means the
  estimator itself failed);
- **jumps**: a position or attitude change since the last accepted sample larger than the physical
  limits allow in the elapsed time -> HOLD (the sample is rejected), ABORT after
  ``jump_abort_count`` rejections in a row (an estimator reset mid-flight is not flyable);
- **overruns**: a tick later than ``overrun_periods`` periods counts as an overrun; HOLD on one,
  ABORT after ``overrun_abort_count`` in a row, and at once when late by more than ``hang_abort_s``.

Everything here is pure: a frozen :class:`WatchdogState` goes in with one :class:`TickObservation`
and a new state comes out with a :class:`WatchdogDecision`. The loop and the tests drive it alike.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

import numpy as np

from flight.errors import ConfigError
from flight.types import StateEstimate


class Verdict(enum.IntEnum):
    """What the loop may do this tick; ordered by severity so ``max`` combines checks."""

    OK = 0
    HOLD = 1
    ABORT = 2


@dataclass(frozen=True, slots=True)
class WatchdogConfig:
    """Thresholds of the watchdog (seconds, metres, radians).

    The defaults suit the thesis vehicle (about 1 kg, flights below 10 m/s) with PX4's own
    failsafe ``COM_OF_LOSS_T`` = 1 s as the outer bound: the runner must give up before PX4 does.
    """

    stale_hold_s: float = 0.05
    stale_abort_s: float = 0.5
    max_speed_m_s: float = 20.0
    max_rate_rad_s: float = 35.0  # about 2000 deg/s, a typical gyro's full range
    pos_jump_margin_m: float = 0.5
    att_jump_margin_rad: float = 0.35
    quat_norm_tol: float = 0.05
    jump_abort_count: int = 5
    overrun_periods: float = 3.0
    overrun_abort_count: int = 5
    hang_abort_s: float = 0.5
    lockstep_timeout_s: float = 2.0
    """Lockstep only: wall time to wait for the simulated vehicle's next answer. Simulated time
    stands still meanwhile, so a slow answer (a loaded machine) is harmless; none is a loss."""

    def __post_init__(self) -> None:
        for name in (
            "stale_hold_s",
            "stale_abort_s",
            "max_speed_m_s",
            "max_rate_rad_s",
            "overrun_periods",
            "hang_abort_s",
            "lockstep_timeout_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ConfigError(f"watchdog {name} = {value!r}; expected a positive number")
        if self.stale_abort_s < self.stale_hold_s:
            raise ConfigError(
                f"watchdog stale_abort_s = {self.stale_abort_s} is below stale_hold_s = "
                f"{self.stale_hold_s}; expected stale_hold_s <= stale_abort_s"
            )
        for name in ("jump_abort_count", "overrun_abort_count"):
            if getattr(self, name) < 1:
                raise ConfigError(f"watchdog {name} = {getattr(self, name)}; expected >= 1")


@dataclass(frozen=True, slots=True)
class TickObservation:
    """What the loop saw on one tick.

    Parameters
    ----------
    now_s
        Time of the check on the receiving clock (the clock of ``received_s``).
    period_s
        Nominal tick period.
    lateness_s
        How late this tick started against its absolute deadline (>= 0).
    est
        Newest telemetry estimate, or None when none has arrived yet.
    received_s
        When ``est`` was received (same clock as ``now_s``); ignored when ``est`` is None.
    """

    now_s: float
    period_s: float
    lateness_s: float
    est: StateEstimate | None
    received_s: float = float("nan")


@dataclass(frozen=True, slots=True)
class WatchdogState:
    """What the watchdog remembers between ticks: the last accepted sample and counters."""

    last_good: StateEstimate | None = None
    jump_count: int = 0
    overrun_count: int = 0


@dataclass(frozen=True, slots=True)
class WatchdogDecision:
    """The verdict of one tick, why, and whether ``est`` may be used by the controller."""

    verdict: Verdict
    reason: str = ""
    use_sample: bool = False


def assess(
    cfg: WatchdogConfig, state: WatchdogState, obs: TickObservation
) -> tuple[WatchdogState, WatchdogDecision]:
    """Decide OK / HOLD / ABORT for one tick (pure).

    The most severe verdict of the timing and telemetry checks wins; its reason is reported.
    """
    state, timing = _check_timing(cfg, state, obs)
    state, telemetry = _check_telemetry(cfg, state, obs)
    worst = max((timing, telemetry), key=lambda d: d.verdict)
    return state, WatchdogDecision(worst.verdict, worst.reason, telemetry.use_sample)


def _check_timing(
    cfg: WatchdogConfig, state: WatchdogState, obs: TickObservation
) -> tuple[WatchdogState, WatchdogDecision]:
    if obs.lateness_s > cfg.hang_abort_s:
        return replace(state, overrun_count=state.overrun_count + 1), WatchdogDecision(
            Verdict.ABORT,
            f"controller loop stalled: tick {obs.lateness_s * 1e3:.0f} ms late "
            f"(limit {cfg.hang_abort_s * 1e3:.0f} ms)",
        )
    if obs.lateness_s <= cfg.overrun_periods * obs.period_s:
        return replace(state, overrun_count=0), WatchdogDecision(Verdict.OK)
    count = state.overrun_count + 1
    state = replace(state, overrun_count=count)
    late = f"tick {obs.lateness_s * 1e3:.1f} ms late (> {cfg.overrun_periods:g} periods)"
    if count >= cfg.overrun_abort_count:
        return state, WatchdogDecision(
            Verdict.ABORT, f"controller overrun {count} ticks in a row: {late}"
        )
    return state, WatchdogDecision(Verdict.HOLD, f"controller overrun: {late}")


def _check_telemetry(
    cfg: WatchdogConfig, state: WatchdogState, obs: TickObservation
) -> tuple[WatchdogState, WatchdogDecision]:
    est = obs.est
    if est is None:
        return state, WatchdogDecision(Verdict.ABORT, "no telemetry received")
    invalid = invalid_reason(cfg, est)
    if invalid:
        return state, WatchdogDecision(Verdict.ABORT, f"invalid telemetry: {invalid}")
    age_s = obs.now_s - obs.received_s
    if not math.isfinite(age_s) or age_s > cfg.stale_abort_s:
        return state, WatchdogDecision(
            Verdict.ABORT,
            f"telemetry lost: newest sample {age_s * 1e3:.0f} ms old "
            f"(limit {cfg.stale_abort_s * 1e3:.0f} ms)",
        )
    if age_s > cfg.stale_hold_s:
        return state, WatchdogDecision(
            Verdict.HOLD,
            f"stale telemetry: newest sample {age_s * 1e3:.0f} ms old "
            f"(hold above {cfg.stale_hold_s * 1e3:.0f} ms)",
        )
    jump = jump_reason(cfg, state.last_good, est)
    if jump:
        count = state.jump_count + 1
        state = replace(state, jump_count=count)
        if count >= cfg.jump_abort_count:
            return state, WatchdogDecision(
                Verdict.ABORT, f"telemetry jumps {count} samples in a row: {jump}"
            )
        return state, WatchdogDecision(Verdict.HOLD, f"telemetry jump rejected: {jump}")
    return replace(state, last_good=est, jump_count=0), WatchdogDecision(
        Verdict.OK, use_sample=True
    )


def invalid_reason(cfg: WatchdogConfig, est: StateEstimate) -> str:
    """Why ``est`` cannot be a physical state ('' when it can)."""
    fields = {
        "t_s": np.asarray([est.t_s], dtype=float),
        "pos_ned_m": np.asarray(est.pos_ned_m, dtype=float),
        "vel_ned_m_s": np.asarray(est.vel_ned_m_s, dtype=float),
        "q_wxyz": np.asarray(est.q_wxyz, dtype=float),
        "omega_frd_rad_s": np.asarray(est.omega_frd_rad_s, dtype=float),
    }
    for name, value in fields.items():
        if not np.all(np.isfinite(value)):
            return f"{name} = {np.array2string(value, precision=3)} is not finite"
    q_norm = float(np.linalg.norm(fields["q_wxyz"]))
    if abs(q_norm - 1.0) > cfg.quat_norm_tol:
        return f"|q_wxyz| = {q_norm:.3f}; expected 1 +- {cfg.quat_norm_tol}"
    speed = float(np.linalg.norm(fields["vel_ned_m_s"]))
    if speed > cfg.max_speed_m_s:
        return f"speed {speed:.1f} m/s beyond the limit {cfg.max_speed_m_s:g} m/s"
    rate = float(np.linalg.norm(fields["omega_frd_rad_s"]))
    if rate > cfg.max_rate_rad_s:
        return f"body rate {rate:.1f} rad/s beyond the limit {cfg.max_rate_rad_s:g} rad/s"
    return ""


def jump_reason(cfg: WatchdogConfig, prev: StateEstimate | None, est: StateEstimate) -> str:
    """Why the step ``prev`` -> ``est`` is physically impossible ('' when it is possible).

    The allowed change is what the speed and rate limits give over the elapsed vehicle time plus a
    margin for estimator corrections (GPS/vision fusion steps the position by a few decimetres).
    """
    if prev is None:
        return ""
    dt_s = est.t_s - prev.t_s
    if dt_s < 0:
        return f"vehicle time went back {-dt_s * 1e3:.1f} ms"
    dpos_m = float(np.linalg.norm(np.asarray(est.pos_ned_m) - np.asarray(prev.pos_ned_m)))
    max_dpos_m = cfg.max_speed_m_s * dt_s + cfg.pos_jump_margin_m
    if dpos_m > max_dpos_m:
        return f"position moved {dpos_m:.2f} m in {dt_s * 1e3:.1f} ms (limit {max_dpos_m:.2f} m)"
    dang_rad = quat_angle_rad(np.asarray(prev.q_wxyz), np.asarray(est.q_wxyz))
    max_dang_rad = cfg.max_rate_rad_s * dt_s + cfg.att_jump_margin_rad
    if dang_rad > max_dang_rad:
        return (
            f"attitude turned {math.degrees(dang_rad):.0f} deg in {dt_s * 1e3:.1f} ms "
            f"(limit {math.degrees(max_dang_rad):.0f} deg)"
        )
    return ""


def quat_angle_rad(q_a: np.ndarray, q_b: np.ndarray) -> float:
    """Rotation angle between two attitudes (radians, in [0, pi]); sign of q does not matter."""
    dot = abs(float(np.dot(q_a, q_b)) / (float(np.linalg.norm(q_a)) * float(np.linalg.norm(q_b))))
    return 2.0 * math.acos(min(1.0, dot))
