"""The simulated autopilot's logic: arming, modes, failsafes, missions, and the inputs it applies.

No IO and no clock of its own: the server passes ``now_s`` (simulated time) and the estimate of
each physics step, and a ``stream_clock`` that times the offboard setpoint stream (simulated time,
or the wall clock in lockstep where simulated time stops when the stream stops; see
:mod:`flight.px4sim.vehicle`). Behaviour follows PX4 as described in ``docs/facts.md``:

- arming runs pre-arm checks (battery, estimate, an offboard stream in OFFBOARD, a mission in
  MISSION); ``force`` (param2 = 21196) skips them; disarming in the air needs ``force``;
- armed without take-off for COM_DISARM_PRFLT seconds -> disarm (PX4's pre-flight auto-disarm;
  on a stand the vehicle never takes off, so a stand run must set it to -1 first);
- landed for COM_DISARM_LAND seconds after a flight or in LAND -> disarm;
- OFFBOARD needs a setpoint stream of more than 2 Hz before the switch; losing it for COM_OF_LOSS_T
  while armed triggers COM_OBL_RC_ACT (0/1/5 hold, 2/4 land, 3 RTL, 6/7 disarm);
- HOLD, TAKEOFF, LAND, RTL and MISSION fly with the internal position controller
  (:mod:`flight.px4sim.control`). Simplifications: RTL and a mission's NAV_LAND switch the reported
  mode to AUTO.LAND for the descent; with no RC, MANUAL/STABILIZED command zero thrust and
  ALTCTL/POSCTL hold position.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from pymavlink.dialects.v20 import common as mavlink2

from flight.link.geo import GeoOrigin, quat_j_to_p, quat_to_euler, to_p_frame
from flight.link.vehicle import FlightMode
from flight.model.frames import tilt_from_hover_rad
from flight.px4sim.control import (
    InternalGains,
    PositionLoopState,
    PositionTarget,
    attitude_control,
    position_control,
)
from flight.px4sim.mission import MissionServer
from flight.px4sim.params import ParamStore
from flight.types import ActuatorInputs, StateEstimate

FORCE_MAGIC = 21196
"""param2 of MAV_CMD_COMPONENT_ARM_DISARM that forces arming/disarming (MAVLink spec)."""
TAKEOFF_HEIGHT_M = 0.15
"""Height above the start point that counts as airborne (land detector)."""
LANDED_HEIGHT_M = 0.08
LANDED_SPEED_M_S = 0.3
IDLE_HOLD_HEIGHT_M = 0.3
"""A hold target lower than this above ground, while landed, keeps the motors idle."""
STREAM_MIN_HZ = 2.0


@dataclass(frozen=True, slots=True)
class ActuatorSetpoint:
    u: ActuatorInputs


@dataclass(frozen=True, slots=True)
class AttitudeSetpoint:
    """Attitude of frame P (None: rates only) and body rates in frame P, thrust 0..1."""

    q_p_wxyz: NDArray[np.float64] | None
    rate_p_rad_s: NDArray[np.float64]
    thrust: float


@dataclass(frozen=True, slots=True)
class PositionSetpoint:
    target: PositionTarget


OffboardSetpoint = ActuatorSetpoint | AttitudeSetpoint | PositionSetpoint


@dataclass(frozen=True, slots=True)
class CommandResult:
    """MAV_RESULT of a command and, when refused, the reason (sent as STATUSTEXT)."""

    result: int
    reason: str = ""

    @property
    def ok(self) -> bool:
        return self.result == mavlink2.MAV_RESULT_ACCEPTED


ACCEPTED = CommandResult(mavlink2.MAV_RESULT_ACCEPTED)


def _denied(reason: str) -> CommandResult:
    return CommandResult(mavlink2.MAV_RESULT_DENIED, reason)


@dataclass(frozen=True, slots=True)
class MissionProgress:
    version: int
    seq: int
    hold_until_s: float | None = None


@dataclass
class _Events:
    """Things the server must send out after a step (drained by the server)."""

    texts: list[tuple[int, str]] = field(default_factory=list)
    reached: list[int] = field(default_factory=list)
    state_changed: bool = False


class Autopilot:
    """PX4-like vehicle state machine around the internal controllers."""

    def __init__(
        self,
        params: ParamStore,
        mission: MissionServer,
        home: GeoOrigin,
        *,
        free_flight: bool,
        stream_clock: Callable[[], float],
        gains: InternalGains | None = None,
    ) -> None:
        self.params = params
        self.mission = mission
        self.home = home
        self.free_flight = free_flight
        self.gains = gains or InternalGains()
        self._stream_clock = stream_clock
        self.armed = False
        self.mode = FlightMode.HOLD
        self.events = _Events()
        self._ground_down_m: float | None = None
        self._armed_at_s = 0.0
        self._took_off = False
        self._landed_since_s: float | None = None
        self._setpoint: OffboardSetpoint | None = None
        self._setpoint_times: deque[float] = deque(maxlen=4)
        self._target: PositionTarget | None = None
        self._loop = PositionLoopState()
        self._progress: MissionProgress | None = None
        self._land_after_target = False

    # ----- sensing ---------------------------------------------------------------------------

    def observe_ground(self, est: StateEstimate) -> None:
        """Remember where the vehicle stands at boot (the land detector's ground)."""
        if self._ground_down_m is None and np.isfinite(est.pos_ned_m[2]):
            self._ground_down_m = float(est.pos_ned_m[2])

    def height_m(self, est: StateEstimate) -> float:
        ground = self._ground_down_m if self._ground_down_m is not None else 0.0
        return ground - float(est.pos_ned_m[2])

    def on_ground(self, est: StateEstimate) -> bool:
        if not self.free_flight:
            return True  # clamped to a stand: never airborne
        speed = float(np.linalg.norm(est.vel_ned_m_s))
        return self.height_m(est) < LANDED_HEIGHT_M and speed < LANDED_SPEED_M_S

    def landed_state(self, est: StateEstimate) -> int:
        if self.on_ground(est) and not (self.armed and self.mode == FlightMode.TAKEOFF):
            return mavlink2.MAV_LANDED_STATE_ON_GROUND
        if self.armed and self.mode == FlightMode.TAKEOFF:
            return mavlink2.MAV_LANDED_STATE_TAKEOFF
        if self.armed and self.mode == FlightMode.LAND:
            return mavlink2.MAV_LANDED_STATE_LANDING
        return mavlink2.MAV_LANDED_STATE_IN_AIR

    def stream_ok(self) -> bool:
        """An offboard stream of more than 2 Hz is live (two setpoints in the last 1 / 2 Hz)."""
        times = self._setpoint_times
        if len(times) < 2:
            return False
        return self._stream_clock() - times[-2] <= 1.0 / STREAM_MIN_HZ

    def prearm_failures(self, est: StateEstimate, battery_remaining: float) -> list[str]:
        failures = []
        if not battery_remaining >= self.params.get_float("BAT_LOW_THR"):
            failures.append(f"battery low ({battery_remaining:.0%})")
        state = np.concatenate([est.pos_ned_m, est.vel_ned_m_s, est.q_wxyz, est.omega_frd_rad_s])
        if not np.all(np.isfinite(state)):
            failures.append("estimate invalid")
        if self.mode == FlightMode.OFFBOARD and not self.stream_ok():
            failures.append("no offboard setpoint stream")
        if self.mode == FlightMode.MISSION and not self.mission.items():
            failures.append("no mission")
        upright = not np.all(np.isfinite(est.q_wxyz)) or tilt_from_hover_rad(est.q_wxyz) < 1.05
        if self.free_flight and not upright:  # 60 deg
            failures.append("vehicle tilted more than 60 deg from upright")
        return failures

    # ----- commands --------------------------------------------------------------------------

    def _say(self, text: str, severity: int = mavlink2.MAV_SEVERITY_INFO) -> None:
        self.events.texts.append((severity, text))

    def arm(self, est: StateEstimate, battery_remaining: float, now_s: float, force: bool):
        if self.armed:
            return ACCEPTED  # idempotent: a retried command must not fail
        failures = [] if force else self.prearm_failures(est, battery_remaining)
        if failures:
            return _denied("Arming denied: " + "; ".join(failures))
        self.armed = True
        self._armed_at_s = now_s
        self._took_off = False
        self._landed_since_s = None
        self._loop = PositionLoopState()
        self._enter_mode(self.mode, est, now_s)
        self.events.state_changed = True
        self._say("Armed")
        return ACCEPTED

    def disarm(self, est: StateEstimate, force: bool, reason: str = "Disarmed") -> CommandResult:
        if not self.armed:
            return ACCEPTED
        if not force and self.free_flight and not self.on_ground(est):
            return _denied("Disarming denied: not landed")
        self.armed = False
        self.events.state_changed = True
        self._say(
            reason,
            mavlink2.MAV_SEVERITY_NOTICE if reason != "Disarmed" else mavlink2.MAV_SEVERITY_INFO,
        )
        return ACCEPTED

    def set_mode(self, mode: FlightMode, est: StateEstimate, now_s: float) -> CommandResult:
        if mode == FlightMode.UNKNOWN:
            return _denied("Mode change denied: unsupported mode")
        if mode == self.mode:
            return ACCEPTED
        if mode == FlightMode.OFFBOARD and not self.stream_ok():
            return _denied("Switching to Offboard denied: no setpoint stream")
        if mode == FlightMode.MISSION and not self.mission.items():
            return _denied("Mission mode denied: no mission")
        self._enter_mode(mode, est, now_s)
        return ACCEPTED

    def _enter_mode(self, mode: FlightMode, est: StateEstimate, now_s: float) -> None:
        changed = mode != self.mode
        self.mode = mode
        self.events.state_changed = self.events.state_changed or changed
        pos = np.array(est.pos_ned_m, dtype=float)
        _, _, yaw = quat_to_euler(quat_j_to_p(est.q_wxyz))  # heading of frame P
        self._land_after_target = False
        if mode in (FlightMode.HOLD, FlightMode.POSCTL, FlightMode.ALTCTL, FlightMode.LAND):
            self._target = PositionTarget(pos, yaw_rad=yaw)
        elif mode == FlightMode.TAKEOFF:
            ground = self._ground_down_m if self._ground_down_m is not None else pos[2]
            alt = self.params.get_float("MIS_TAKEOFF_ALT")
            self._target = PositionTarget(np.array([pos[0], pos[1], ground - alt]), yaw_rad=yaw)
        elif mode == FlightMode.RTL:
            rtl_alt = max(self.height_m(est), self.params.get_float("RTL_RETURN_ALT"))
            ground = self._ground_down_m if self._ground_down_m is not None else 0.0
            self._target = PositionTarget(np.array([0.0, 0.0, ground - rtl_alt]), yaw_rad=yaw)
            self._land_after_target = True
        elif mode == FlightMode.MISSION:
            self._progress = MissionProgress(self.mission.version, self.mission.current_seq)
            self._target = PositionTarget(pos, yaw_rad=yaw)

    def offboard_setpoint(self, setpoint: OffboardSetpoint) -> None:
        self._setpoint = setpoint
        self._setpoint_times.append(self._stream_clock())

    def start_takeoff(
        self, est: StateEstimate, now_s: float, height_m: float | None
    ) -> CommandResult:
        if not self.armed:
            return _denied("Takeoff denied: not armed")
        self._enter_mode(FlightMode.TAKEOFF, est, now_s)
        if height_m is not None and math.isfinite(height_m) and self._target is not None:
            ground = self._ground_down_m if self._ground_down_m is not None else 0.0
            self._target = PositionTarget(
                np.array([self._target.pos_ned_m[0], self._target.pos_ned_m[1], ground - height_m]),
                yaw_rad=self._target.yaw_rad,
            )
        return ACCEPTED

    # ----- per-step logic --------------------------------------------------------------------

    def check_timers(self, est: StateEstimate, now_s: float) -> None:
        """Failsafes and auto-disarms; call every loop pass (also when physics is paused)."""
        if not self.armed:
            return
        if self.free_flight and self.height_m(est) > TAKEOFF_HEIGHT_M:
            self._took_off = True
        prflt = self.params.get_float("COM_DISARM_PRFLT")
        if not self._took_off and prflt > 0 and now_s - self._armed_at_s > prflt:
            self.disarm(est, force=True, reason="Disarmed: no takeoff (COM_DISARM_PRFLT)")
            return
        if self.mode == FlightMode.OFFBOARD:
            last = self._setpoint_times[-1] if self._setpoint_times else -math.inf
            if self._stream_clock() - last > self.params.get_float("COM_OF_LOSS_T"):
                self._offboard_lost(est, now_s)
                return
        self._check_landed(est, now_s)

    def _offboard_lost(self, est: StateEstimate, now_s: float) -> None:
        action = int(self.params.get("COM_OBL_RC_ACT"))
        self._say("Failsafe: offboard setpoints lost", mavlink2.MAV_SEVERITY_WARNING)
        if action in (6, 7):
            self.disarm(est, force=True, reason="Disarmed: offboard lost (COM_OBL_RC_ACT)")
        elif action == 3:
            self._enter_mode(FlightMode.RTL, est, now_s)
        elif action in (2, 4):
            self._enter_mode(FlightMode.LAND, est, now_s)
        else:
            self._enter_mode(FlightMode.HOLD, est, now_s)

    def _check_landed(self, est: StateEstimate, now_s: float) -> None:
        landing = self.mode == FlightMode.LAND
        if not ((self._took_off or landing) and self.on_ground(est)):
            self._landed_since_s = None
            return
        if self._landed_since_s is None:
            self._landed_since_s = now_s
        delay = self.params.get_float("COM_DISARM_LAND")
        if delay >= 0 and now_s - self._landed_since_s >= delay:
            self.disarm(est, force=True, reason="Disarmed: landed")

    def inputs(self, est: StateEstimate, dt_s: float, now_s: float) -> ActuatorInputs:
        """The inputs U1..U4 the vehicle applies during the next ``dt_s``."""
        if not self.armed:
            return ActuatorInputs.zero()
        est_p = to_p_frame(est)  # the controllers work in frame P (same position and velocity)
        if self.mode == FlightMode.OFFBOARD:
            return self._offboard_inputs(est_p, dt_s)
        if self.mode in (FlightMode.MANUAL, FlightMode.STABILIZED):
            return ActuatorInputs.zero()
        if self.mode == FlightMode.MISSION:
            self._advance_mission(est, now_s)
        elif self.mode == FlightMode.LAND:
            self._land_target(est)
        elif self.mode == FlightMode.TAKEOFF:
            self._finish_when_reached(est, now_s, FlightMode.HOLD)
        elif self.mode == FlightMode.RTL:
            self._finish_when_reached(est, now_s, FlightMode.LAND)
        return self._track(est_p, dt_s)

    def _offboard_inputs(self, est: StateEstimate, dt_s: float) -> ActuatorInputs:
        """Inputs from the last offboard setpoint; ``est`` is in frame P."""
        sp = self._setpoint
        if isinstance(sp, ActuatorSetpoint):
            return sp.u.clipped()
        if isinstance(sp, AttitudeSetpoint):
            q = est.q_wxyz if sp.q_p_wxyz is None else sp.q_p_wxyz
            return attitude_control(est, q, sp.thrust, self.gains, sp.rate_p_rad_s)
        if isinstance(sp, PositionSetpoint):
            self._target = sp.target
            return self._track(est, dt_s)
        return ActuatorInputs.zero()

    def _track(self, est: StateEstimate, dt_s: float) -> ActuatorInputs:
        target = self._target
        if target is None:
            return ActuatorInputs.zero()
        ground = self._ground_down_m if self._ground_down_m is not None else 0.0
        target_height = ground - float(target.pos_ned_m[2])
        if (
            self.free_flight
            and self.on_ground(est)
            and (target_height < IDLE_HOLD_HEIGHT_M or self.mode == FlightMode.LAND)
            and not target.vel_only
        ):
            return ActuatorInputs.zero()  # landed and told to stay low: motors idle
        carrot = self._carrot(est, target)
        u, self._loop = position_control(
            est,
            carrot,
            self._loop,
            self.params.get_float("MPC_THR_HOVER"),
            math.radians(self.params.get_float("MPC_TILTMAX_AIR")),
            dt_s,
            self.gains,
        )
        return u

    def _carrot(self, est: StateEstimate, target: PositionTarget) -> PositionTarget:
        """Limit the position error so far targets are approached at cruise speed."""
        if target.vel_only:
            return target
        err = np.asarray(target.pos_ned_m) - np.asarray(est.pos_ned_m)
        max_xy = self.params.get_float("MPC_XY_CRUISE") / self.gains.pos_p
        max_z = self.params.get_float("MPC_Z_V_AUTO_UP") / self.gains.pos_p
        xy = float(np.hypot(err[0], err[1]))
        if xy > max_xy:
            err[:2] *= max_xy / xy
        err[2] = min(max(err[2], -max_z), max_z)
        return PositionTarget(np.asarray(est.pos_ned_m) + err, target.vel_ned_m_s, target.yaw_rad)

    def _land_target(self, est: StateEstimate) -> None:
        target = self._target
        if target is None:
            return
        speed = self.params.get_float("MPC_LAND_SPEED")
        # hold x, y; in z no position error, only the descent speed as velocity target
        here = np.array([target.pos_ned_m[0], target.pos_ned_m[1], est.pos_ned_m[2]])
        self._target = PositionTarget(here, np.array([0.0, 0.0, speed]), target.yaw_rad)

    def _reached(self, est: StateEstimate) -> bool:
        if self._target is None:
            return True
        err = np.asarray(self._target.pos_ned_m) - np.asarray(est.pos_ned_m)
        return bool(np.linalg.norm(err) < self.params.get_float("NAV_ACC_RAD"))

    def _finish_when_reached(self, est: StateEstimate, now_s: float, then: FlightMode) -> None:
        if self._reached(est):
            target = self._target
            self._enter_mode(then, est, now_s)
            if then == FlightMode.HOLD and target is not None:
                self._target = target  # hold the point reached, not where the climb was cut

    def _advance_mission(self, est: StateEstimate, now_s: float) -> None:
        items = self.mission.items()
        prog = self._progress
        if prog is None or prog.version != self.mission.version:
            prog = MissionProgress(self.mission.version, self.mission.current_seq)
        if prog.seq >= len(items):
            self._say("Mission finished, holding")
            self._enter_mode(FlightMode.HOLD, est, now_s)
            return
        item = items[prog.seq]
        if item.command == mavlink2.MAV_CMD_NAV_LAND:
            self._enter_mode(FlightMode.LAND, est, now_s)
            return
        if item.command == mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._enter_mode(FlightMode.RTL, est, now_s)
            return
        if item.command not in (
            mavlink2.MAV_CMD_NAV_WAYPOINT,
            mavlink2.MAV_CMD_NAV_TAKEOFF,
            mavlink2.MAV_CMD_NAV_LOITER_TIME,
        ):  # DO_* and unsupported items are skipped
            self._progress = MissionProgress(prog.version, prog.seq + 1)
            return
        north, east, down = item.local_ned(self.home)
        if item.command == mavlink2.MAV_CMD_NAV_TAKEOFF:
            north, east = float(est.pos_ned_m[0]), float(est.pos_ned_m[1])
        yaw = self._target.yaw_rad if self._target is not None else 0.0
        self._target = PositionTarget(np.array([north, east, down]), yaw_rad=yaw)
        if prog.hold_until_s is None:
            if self._reached(est):
                self.events.reached.append(item.seq)
                prog = MissionProgress(prog.version, prog.seq, now_s + max(item.param1, 0.0))
        elif now_s >= prog.hold_until_s:
            prog = MissionProgress(prog.version, prog.seq + 1)
            self.mission.current_seq = prog.seq
        self._progress = prog
