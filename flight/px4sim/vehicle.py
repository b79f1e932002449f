"""``SimVehicleServer``: the flight model behind a PX4-like MAVLink 2 endpoint.

Any MAVLink client (MAVSDK, pymavlink, MAVProxy, QGroundControl) accepts it as a PX4 autopilot
(system 1, component 1, MAV_AUTOPILOT_PX4, PX4 mode encoding). What it implements, and why, is
in ``docs/facts.md``; the autopilot logic (arming, modes, failsafes, missions) is
:mod:`flight.px4sim.autopilot`, the protocol pieces are :mod:`flight.px4sim.params`,
:mod:`flight.px4sim.mission` and :mod:`flight.px4sim.telemetry`.

Clocks
------
*Simulated time* is the flight model's ``t_s``; every telemetry timestamp is simulated time.

- Real time (``lockstep=False``): simulated time follows the wall clock times ``speed``; the model is
  stepped every ``step_s`` of simulated time (default :data:`STEP_S`) with the inputs of the current
  mode; state streams go out at most once per step, so ask for ``step_s=0.0025`` to give a 400 Hz
  controller a new sample every tick.
- Lockstep (``lockstep=True``): **while the vehicle is disarmed or in OFFBOARD, simulated time
  advances only when an offboard setpoint arrives (SET_ACTUATOR_CONTROL_TARGET, SET_ATTITUDE_TARGET
  or SET_POSITION_TARGET_LOCAL_NED): each one advances it by exactly ``lockstep_dt_s`` (default
  0.01 s, one 100 Hz controller period) with that setpoint applied, and the state streams that
  fall due (ODOMETRY every step at the default rates) are sent before the next message is read.**
  In every other armed mode (HOLD, LAND, RTL, MISSION, ...) the vehicle flies itself and time runs as
  in real time (``speed``), so failsafes and missions finish. The offboard stream itself (the
  >2 Hz check and the COM_OF_LOSS_T failsafe) is timed on the wall clock in lockstep, since
  simulated time stops when the stream stops. A closed loop that sends one setpoint per
  received ODOMETRY is therefore deterministic and runs as fast as both sides compute.

State streams (ODOMETRY, ATTITUDE, ATTITUDE_QUATERNION, LOCAL_POSITION_NED, GLOBAL_POSITION_INT,
HIGHRES_IMU, ACTUATOR_OUTPUT_STATUS, ESC_STATUS) are scheduled on simulated time; HEARTBEAT (1 Hz,
and at once after any arm or mode change), SYS_STATUS, BATTERY_STATUS, EXTENDED_SYS_STATE,
HOME_POSITION and MISSION_CURRENT on the wall clock. SET_MESSAGE_INTERVAL sets any of them;
REQUEST_DATA_STREAM (MAVProxy) may only raise rates, so one ground station cannot starve a
controller of ODOMETRY.

Several clients: every URL is one link (default: send to 14540 and 14550 like PX4 SITL); replies
go back on the link a request came in on, telemetry goes out on all of them.

Bench motor tests: MAV_CMD_ACTUATOR_TEST (310) and MAV_CMD_DO_MOTOR_TEST (209, percent) drive
single motors past the mixer while disarmed, with COM_MOT_TEST_EN, for at most 3 s per command
(the timeout in the command, capped), and only on a stand: a simulated vehicle in free flight
denies them ("not on a stand"), the vehicle side of the ground station's interlock
(``docs/groundstation-tools.md``). A value of NaN (or 0) stops that motor; a timeout of 0 ends
the test.

Signing: with ``signing_key`` everything sent is signed and only HEARTBEAT and RADIO_STATUS are
accepted unsigned; unsigned or wrongly signed commands are dropped unanswered (the client times
out), as PX4 does.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from flight.errors import ConfigError
from flight.link import px4
from flight.link.geo import PX4_SITL_HOME, GeoOrigin, quat_j_to_p, quat_to_rotation, to_p_frame
from flight.link.link import Link, open_link
from flight.link.vehicle import FlightMode
from flight.px4sim import telemetry as tm
from flight.px4sim.autopilot import (
    FORCE_MAGIC,
    ActuatorSetpoint,
    AttitudeSetpoint,
    Autopilot,
    CommandResult,
    PositionSetpoint,
)
from flight.px4sim.control import GRAVITY_M_S2, PositionTarget
from flight.px4sim.mission import MissionServer
from flight.px4sim.params import ParamStore
from flight.types import ActuatorInputs, StateEstimate

DEFAULT_URLS = ("udpout:127.0.0.1:14540", "udpout:127.0.0.1:14550")
"""Where PX4 SITL sends: the offboard API port and the ground-station port."""
STEP_S = 0.004
"""Physics step of the real-time loop (250 Hz, PX4's rate-controller period)."""
MAX_LAG_S = 0.25
"""If the model falls further behind the wall clock than this, skip ahead (counted in overruns)."""
HEARTBEAT_PERIOD_S = 1.0
UNSIGNED_OK = (mavlink2.MAVLINK_MSG_ID_HEARTBEAT, mavlink2.MAVLINK_MSG_ID_RADIO_STATUS)
PX4_VERSION = (1 << 24) | (13 << 16) | (3 << 8) | 255
"""AUTOPILOT_VERSION.flight_sw_version: v1.13.3 release, the last PX4 that flies actuator controls."""
CAPABILITIES = (
    mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink2.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink2.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink2.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
MOTOR_TEST_MAX_S = 3.0
"""PX4 ends a motor test after at most 3 s (re-send the command to hold it)."""
FTP_NAK = 129
FTP_ERR_UNKNOWN_COMMAND = 7
FTP_ERR_FILE_NOT_FOUND = 10
DATA_STREAM_GROUPS: dict[int, tuple[int, ...]] = {
    mavlink2.MAV_DATA_STREAM_RAW_SENSORS: (mavlink2.MAVLINK_MSG_ID_HIGHRES_IMU,),
    mavlink2.MAV_DATA_STREAM_EXTENDED_STATUS: (
        mavlink2.MAVLINK_MSG_ID_SYS_STATUS,
        mavlink2.MAVLINK_MSG_ID_BATTERY_STATUS,
        mavlink2.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    ),
    mavlink2.MAV_DATA_STREAM_RAW_CONTROLLER: (mavlink2.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS,),
    mavlink2.MAV_DATA_STREAM_POSITION: (
        mavlink2.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        mavlink2.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    ),
    mavlink2.MAV_DATA_STREAM_EXTRA1: (
        mavlink2.MAVLINK_MSG_ID_ATTITUDE,
        mavlink2.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    ),
    mavlink2.MAV_DATA_STREAM_EXTRA3: (tm.MAVLink_esc_status_message.id,),
}
CELL_EMPTY_V = 3.5
CELL_FULL_V = 4.2


class SimulatorLike(Protocol):
    """What the server needs of ``flight.sim.Simulator``."""

    @property
    def t_s(self) -> float: ...

    def step(self, inputs: ActuatorInputs, duration_s: float) -> Any: ...

    def estimate(self) -> StateEstimate: ...

    def motor_outputs(self) -> Any: ...

    def battery_v(self) -> float: ...


@dataclass
class _Stream:
    """One periodic message: interval (None = off), next due time, default interval."""

    interval_s: float | None
    next_s: float
    default_s: float | None


def _make_streams(rates_hz: dict[int, float], start_s: float) -> dict[int, _Stream]:
    return {mid: _Stream(1.0 / hz, start_s, 1.0 / hz) for mid, hz in rates_hz.items()}


def _due(streams: dict[int, _Stream], now_s: float) -> list[int]:
    """Ids due at ``now_s``; each fires at most once per call (no bursts after a jump)."""
    out = []
    for mid, s in streams.items():
        if s.interval_s is not None and now_s >= s.next_s - 1e-9:
            out.append(mid)
            s.next_s = max(s.next_s + s.interval_s, now_s + s.interval_s * 0.5)
    return out


class SimVehicleServer:
    """A simulated PX4-like vehicle serving MAVLink 2 on one or more URLs.

    Parameters
    ----------
    simulator:
        The flight model (``flight.sim.Simulator``), already configured for its stand.
    urls:
        Link URLs to serve (``udpout:`` like PX4 SITL, or ``udpin:``/``tcpin:`` to wait for clients).
    lockstep, speed:
        Clock modes, see the module docstring.
    seed:
        Seeds the server's own randomness (the vehicle UID); the flight model has its own seed.
    signing_key:
        32-byte MAVLink 2 signing key, or None.
    param_file:
        JSON file the parameters are loaded from and saved to (per vehicle), or None.
    lockstep_dt_s:
        Simulated time each offboard setpoint advances in lockstep.
    home:
        Geodetic origin of local NED (PX4 SITL's default).
    step_s:
        Physics step of the real-time clock (and the finest state-stream period).
    """

    def __init__(
        self,
        simulator: SimulatorLike,
        urls: Sequence[str] = DEFAULT_URLS,
        *,
        lockstep: bool = False,
        speed: float = 1.0,
        seed: int = 0,
        signing_key: bytes | None = None,
        param_file: str | Path | None = None,
        lockstep_dt_s: float = 0.01,
        home: GeoOrigin = PX4_SITL_HOME,
        step_s: float = STEP_S,
    ) -> None:
        if not (speed > 0 and math.isfinite(speed)):
            raise ConfigError(f"speed: expected a positive number, got {speed!r}")
        if not lockstep_dt_s > 0:
            raise ConfigError(f"lockstep_dt_s: expected > 0, got {lockstep_dt_s!r}")
        if not 0.0005 <= step_s <= 0.05:
            raise ConfigError(f"step_s: expected 0.0005..0.05 s, got {step_s!r}")
        if not urls:
            raise ConfigError("urls: expected at least one link URL")
        self.simulator = simulator
        self.lock = threading.Lock()
        """Held around every simulator access; the bench's simulated load cells take it too."""
        self.urls = tuple(urls)
        self.lockstep = lockstep
        self.speed = float(speed)
        self.lockstep_dt_s = float(lockstep_dt_s)
        self.step_s = float(step_s)
        self.home = home
        self.stand = str(getattr(simulator, "stand", "free"))
        self.params = ParamStore(param_file)
        self.system_id = int(self.params.get("MAV_SYS_ID"))
        self.mission = MissionServer()
        self.autopilot = Autopilot(
            self.params,
            self.mission,
            home,
            free_flight=self.stand == "free",
            stream_clock=self._stream_clock,
        )
        self.uid = int(np.random.default_rng(seed).integers(1, 2**63))
        self.links: list[Link] = []
        self.overruns = 0
        self.steps = 0
        self.bad_messages = 0
        self._signing_key = signing_key
        self._inbox: queue.Queue[tuple[Link, Any]] = queue.Queue(maxsize=10_000)
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._state_lock = threading.Lock()  # autopilot + streams, between loop and handlers
        self._est: StateEstimate | None = None
        self._motor_test: tuple[np.ndarray, float] | None = None  # (commands 0..1, until sim s)
        self._prev_vel = np.zeros(3)
        self._accel_frd = np.array([0.0, 0.0, -GRAVITY_M_S2])
        self._state_streams = _make_streams(tm.STATE_STREAMS_HZ, 0.0)
        self._status_streams = _make_streams(tm.STATUS_STREAMS_HZ, 0.0)
        self._mission_current_next_s = 0.0
        self._mission_link: Link | None = None
        self._heartbeat_next_s = 0.0
        self._anchor = (time.monotonic(), 0.0)  # (wall, simulated) at the last re-anchoring

    # ----- lifecycle ---------------------------------------------------------------------------

    def start(self) -> SimVehicleServer:
        """Open the links and start the background threads; returns self."""
        if self._threads:
            return self
        self._stop.clear()
        try:
            for url in self.urls:
                self.links.append(
                    open_link(
                        url,
                        source_system=self.system_id,
                        source_component=px4.AUTOPILOT_COMPONENT_ID,
                        signing_key=self._signing_key,
                        allow_unsigned=lambda msg_id: msg_id in UNSIGNED_OK,
                    )
                )
        except BaseException:
            self._close_links()
            raise
        with self.lock:
            self._est = self.simulator.estimate()
        self._prev_vel = np.array(self._est.vel_ned_m_s, dtype=float)
        self.autopilot.observe_ground(self._est)
        sim_t = self._sim_t()
        self._state_streams = _make_streams(tm.STATE_STREAMS_HZ, sim_t)
        self._status_streams = _make_streams(tm.STATUS_STREAMS_HZ, time.monotonic())
        self._anchor = (time.monotonic(), sim_t)
        for link in self.links:
            t = threading.Thread(target=self._receive, args=(link,), daemon=True,
                                 name=f"sim-rx {link.description}")  # fmt: skip
            self._threads.append(t)
        self._threads.append(threading.Thread(target=self._run, daemon=True, name="sim-vehicle"))
        self._threads.append(
            threading.Thread(target=self._heartbeats, daemon=True, name="sim-heartbeat")
        )
        for t in self._threads:
            t.start()
        return self

    def stop(self) -> None:
        """Stop the threads, leave the model disarmed, close the links."""
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2.0)
        self._threads = []
        with self._state_lock:
            if self._est is not None:
                self.autopilot.disarm(self._est, force=True, reason="Disarmed: simulator stopped")
        self._close_links()

    def _close_links(self) -> None:
        for link in self.links:
            link.close()
        self.links = []

    def __enter__(self) -> SimVehicleServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def ports(self) -> list[int]:
        """Local ports of the listening links (``udpin:``/``tcpin:`` with port 0 pick a free one)."""
        return [int(p) for link in self.links if (p := getattr(link.transport, "port", None))]

    @property
    def armed(self) -> bool:
        return self.autopilot.armed

    @property
    def mode(self) -> FlightMode:
        return self.autopilot.mode

    def describe(self) -> str:
        clock = (
            f"lockstep {self.lockstep_dt_s * 1000:g} ms/setpoint"
            if self.lockstep
            else (f"real time x{self.speed:g}")
        )
        links = ", ".join(link.description for link in self.links) or ", ".join(self.urls)
        signing = "signed" if self._signing_key else "unsigned"
        return (f"simulated PX4 vehicle (sys {self.system_id}, stand {self.stand}, {clock}, "
                f"{signing}) on {links}")  # fmt: skip

    # ----- clocks ------------------------------------------------------------------------------

    def _sim_t(self) -> float:
        return float(self.simulator.t_s)

    def _stream_clock(self) -> float:
        return time.monotonic() if self.lockstep else self._sim_t()

    def _setpoint_driven(self) -> bool:
        ap = self.autopilot
        idle = not ap.armed and self._motor_test is None
        return self.lockstep and (idle or (ap.armed and ap.mode == FlightMode.OFFBOARD))

    # ----- threads -----------------------------------------------------------------------------

    def _receive(self, link: Link) -> None:
        while not self._stop.is_set():
            for msg in link.recv(0.05):
                try:
                    self._inbox.put_nowait((link, msg))
                except queue.Full:
                    self.overruns += 1

    def _heartbeats(self) -> None:
        """1 Hz heartbeat on its own thread, as PX4: the vehicle stays visible while the model
        is busy (the numba kernels compile on first use, which can take seconds)."""
        while not self._stop.wait(max(self._heartbeat_next_s - time.monotonic(), 0.0)):
            if time.monotonic() >= self._heartbeat_next_s:
                self._send_heartbeat()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                link, msg = self._inbox.get(timeout=self._idle_timeout())
            except queue.Empty:
                pass
            else:
                self._handle(link, msg)
                while True:
                    try:
                        link, msg = self._inbox.get_nowait()
                    except queue.Empty:
                        break
                    self._handle(link, msg)
            with self._state_lock:
                self._advance_clock()
                self._periodic()

    def _idle_timeout(self) -> float:
        if self._setpoint_driven():
            return 0.02
        return max(0.0, min(self.step_s / self.speed, 0.02))

    def _advance_clock(self) -> None:
        now = time.monotonic()
        if self._setpoint_driven():
            self._anchor = (now, self._sim_t())
            return
        wall0, sim0 = self._anchor
        target = sim0 + (now - wall0) * self.speed
        if target - self._sim_t() > MAX_LAG_S:
            self.overruns += 1
            self._anchor = (now, self._sim_t())
            target = self._sim_t() + self.step_s
        while self._sim_t() + self.step_s * 0.5 <= target and not self._stop.is_set():
            self._step(self.step_s)

    def _step(self, dt_s: float) -> None:
        """One physics step with the current mode's inputs, then the state streams due."""
        est = self._current_est()
        ap = self.autopilot
        test = self._motor_test
        if test is not None and (ap.armed or self._sim_t() >= test[1]):
            test = self._motor_test = None  # a motor test ends on arming or after its timeout
        u = ap.inputs(est, dt_s, self._sim_t())
        with self.lock:
            if test is not None:
                self.simulator.set_motor_commands(test[0], dt_s)  # type: ignore[attr-defined]
            else:
                self.simulator.step(u, dt_s)
            est = self.simulator.estimate()
        self.steps += 1
        self._est = est
        vel = np.array(est.vel_ned_m_s, dtype=float)
        acc_ned = (vel - self._prev_vel) / dt_s
        self._prev_vel = vel
        if np.all(np.isfinite(acc_ned)) and np.all(np.isfinite(est.q_wxyz)):
            r_p = quat_to_rotation(quat_j_to_p(est.q_wxyz))  # the IMU sits in frame P
            self._accel_frd = r_p.T @ (acc_ned - np.array([0.0, 0.0, GRAVITY_M_S2]))
        ap.check_timers(est, self._sim_t())
        self._flush_events()
        self._send_streams(self._state_streams, self._sim_t())

    def _current_est(self) -> StateEstimate:
        if self._est is None:
            with self.lock:
                self._est = self.simulator.estimate()
        return self._est

    def _periodic(self) -> None:
        now = time.monotonic()
        est = self._current_est()
        self.autopilot.check_timers(est, self._sim_t())
        self._flush_events()
        self._send_streams(self._status_streams, now)
        if now >= self._mission_current_next_s:
            self._mission_current_next_s = now + 1.0
            self._broadcast([self._mission_current()])
        link = self._mission_link
        for reply in self.mission.poll(now):  # a lost item is asked for again on its link
            if link is not None:
                link.send(reply)

    # ----- sending -----------------------------------------------------------------------------

    def _broadcast(self, msgs: Iterable[Any]) -> None:
        for msg in msgs:
            for link in self.links:
                link.send(msg)

    def snapshot(self) -> tm.Snapshot:
        est = self._current_est()
        with self.lock:
            outputs = np.asarray(self.simulator.motor_outputs(), dtype=float)
            battery_v = float(self.simulator.battery_v())
        n_cells = int(self.params.get("BAT_N_CELLS"))
        cell_v = battery_v / max(n_cells, 1)
        remaining = min(max((cell_v - CELL_EMPTY_V) / (CELL_FULL_V - CELL_EMPTY_V), 0.0), 1.0)
        ap = self.autopilot
        prearm_ok = ap.armed or not ap.prearm_failures(est, remaining)
        return tm.Snapshot(
            t_s=float(est.t_s),
            est=to_p_frame(est),  # on the wire as a Pixhawk reports it
            accel_frd_m_s2=self._accel_frd,
            motor_outputs=outputs,
            battery_v=battery_v,
            battery_remaining=remaining,
            prearm_ok=prearm_ok,
            landed_state=ap.landed_state(est),
            home=self.home,
            n_cells=n_cells,
        )

    def _send_streams(self, streams: dict[int, _Stream], now: float) -> None:
        due = _due(streams, now)
        if not due:
            return
        snap = self.snapshot()
        self._broadcast(tm.BUILDERS[mid](snap) for mid in due)

    def _heartbeat(self) -> Any:
        ap = self.autopilot
        base = px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if ap.armed:
            base |= px4.MAV_MODE_FLAG_SAFETY_ARMED
        return mavlink2.MAVLink_heartbeat_message(
            px4.MAV_TYPE_VTOL_TAILSITTER_QUADROTOR,
            px4.MAV_AUTOPILOT_PX4,
            base,
            px4.encode_custom_mode(ap.mode),
            px4.MAV_STATE_ACTIVE if ap.armed else px4.MAV_STATE_STANDBY,
            3,
        )

    def _send_heartbeat(self) -> None:
        self._heartbeat_next_s = time.monotonic() + HEARTBEAT_PERIOD_S
        self._broadcast([self._heartbeat()])  # Link.send is thread-safe

    def _flush_events(self) -> None:
        ev = self.autopilot.events
        if not (ev.texts or ev.reached or ev.state_changed):
            return
        msgs: list[Any] = []
        for seq in ev.reached:
            msgs.append(mavlink2.MAVLink_mission_item_reached_message(seq))
        for severity, text in ev.texts:
            msgs.append(mavlink2.MAVLink_statustext_message(severity, text[:50].encode()))
        changed = ev.state_changed
        ev.texts.clear()
        ev.reached.clear()
        ev.state_changed = False
        self._broadcast(msgs)
        if changed:  # a mode or arming change must show in the very next heartbeat
            self._send_heartbeat()

    def _mission_current(self) -> Any:
        items = self.mission.items()
        if not items:
            state = mavlink2.MISSION_STATE_NO_MISSION
        elif self.autopilot.mode == FlightMode.MISSION:
            state = mavlink2.MISSION_STATE_ACTIVE
        else:
            state = mavlink2.MISSION_STATE_NOT_STARTED
        return mavlink2.MAVLink_mission_current_message(
            self.mission.current_seq, len(items), state, 0
        )

    # ----- receiving ---------------------------------------------------------------------------

    def _for_us(self, msg: Any) -> bool:
        target_sys = getattr(msg, "target_system", 0)
        target_comp = getattr(msg, "target_component", 0)
        return target_sys in (0, self.system_id) and target_comp in (0, px4.AUTOPILOT_COMPONENT_ID)

    def _handle(self, link: Link, msg: Any) -> None:
        kind = msg.get_type()
        if kind == "HEARTBEAT" or not self._for_us(msg):
            return
        handler = _HANDLERS.get(kind)
        try:
            if handler is not None:
                with self._state_lock:
                    handler(self, link, msg)
            elif kind.startswith("MISSION_"):
                self._mission_link = link
                with self._state_lock:
                    for reply in self.mission.handle(msg, time.monotonic()):
                        link.send(reply)
        except (ValueError, TypeError, OverflowError, IndexError, KeyError, ZeroDivisionError):
            self.bad_messages += 1  # well-framed but nonsensical content: drop it, keep serving

    # ----- offboard setpoints ------------------------------------------------------------------

    def _after_setpoint(self) -> None:
        if self._setpoint_driven():
            self._step(self.lockstep_dt_s)

    def _on_actuator_control(self, link: Link, msg: Any) -> None:
        if msg.group_mlx != 0:
            return
        c = msg.controls  # PX4 v1.13 actuator_controls_0: roll, pitch, yaw, thrust
        u = ActuatorInputs(float(c[3]), float(c[0]), float(c[1]), float(c[2]))
        if not u.is_finite():
            return  # PX4 ignores invalid setpoints; the loss failsafe then catches a dead stream
        self.autopilot.offboard_setpoint(ActuatorSetpoint(u))
        self._after_setpoint()

    def _on_attitude_target(self, link: Link, msg: Any) -> None:
        mask = int(msg.type_mask)
        q = None if mask & 128 else np.array(msg.q, dtype=float)
        rates = np.array(
            [0.0 if mask & bit else float(r) for bit, r in zip((1, 2, 4), (
                msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate))]
        )  # fmt: skip
        thrust = 0.0 if mask & 64 else float(msg.thrust)
        values = np.concatenate([rates, [thrust], q if q is not None else []])
        if not np.all(np.isfinite(values)) or (q is not None and np.linalg.norm(q) < 0.5):
            return
        q_p = None if q is None else q / np.linalg.norm(q)  # PX4: attitude and rates of frame P
        self.autopilot.offboard_setpoint(AttitudeSetpoint(q_p, rates, thrust))
        self._after_setpoint()

    def _on_position_target(self, link: Link, msg: Any) -> None:
        mask = int(msg.type_mask)
        est = self._current_est()
        pos_ignored = mask & 0b111 == 0b111
        pos = np.array(est.pos_ned_m if pos_ignored else (msg.x, msg.y, msg.z), dtype=float)
        vel = np.zeros(3) if mask & 0b111000 == 0b111000 else np.array((msg.vx, msg.vy, msg.vz))
        yaw = float(msg.yaw) if not mask & 1024 and math.isfinite(msg.yaw) else 0.0
        if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
            return
        target = PositionTarget(pos, vel.astype(float), yaw, vel_only=pos_ignored)
        self.autopilot.offboard_setpoint(PositionSetpoint(target))
        self._after_setpoint()

    # ----- commands ----------------------------------------------------------------------------

    def _ack(self, link: Link, msg: Any, command: int, result: CommandResult) -> None:
        link.send(mavlink2.MAVLink_command_ack_message(
            command, result.result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()))  # fmt: skip
        if result.reason:
            self._say(link, result.reason)
        self._flush_events()

    def _say(self, link: Link, text: str) -> None:
        link.send(mavlink2.MAVLink_statustext_message(
            mavlink2.MAV_SEVERITY_WARNING, text[:50].encode()))  # fmt: skip

    def _on_command(self, link: Link, msg: Any) -> None:
        params = [float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4)]
        if msg.get_type() == "COMMAND_INT":
            params += [float(msg.x), float(msg.y), float(msg.z)]
        else:
            params += [float(msg.param5), float(msg.param6), float(msg.param7)]
        command = int(msg.command)
        result = self._execute(link, msg, command, params)
        self._ack(link, msg, command, result)

    def _execute(self, link: Link, msg: Any, command: int, p: list[float]) -> CommandResult:
        ap, est, now = self.autopilot, self._current_est(), self._sim_t()
        unsupported = CommandResult(mavlink2.MAV_RESULT_UNSUPPORTED)
        accepted = CommandResult(mavlink2.MAV_RESULT_ACCEPTED)
        if command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM:
            force = int(round(p[1])) == FORCE_MAGIC if math.isfinite(p[1]) else False
            if p[0] == 1.0:
                return ap.arm(est, self.snapshot().battery_remaining, now, force)
            if p[0] == 0.0:
                return ap.disarm(est, force)
            return CommandResult(mavlink2.MAV_RESULT_DENIED, "Arming: param1 must be 0 or 1")
        if command == mavlink2.MAV_CMD_DO_SET_MODE:
            if not int(p[0]) & px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return CommandResult(mavlink2.MAV_RESULT_DENIED, "Mode: custom mode flag not set")
            return ap.set_mode(px4.decode_main_sub(int(p[1]), int(p[2])), est, now)
        if command == mavlink2.MAV_CMD_NAV_LAND:
            return ap.set_mode(FlightMode.LAND, est, now)
        if command == mavlink2.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return ap.set_mode(FlightMode.RTL, est, now)
        if command == mavlink2.MAV_CMD_NAV_LOITER_UNLIM:
            return ap.set_mode(FlightMode.HOLD, est, now)
        if command == mavlink2.MAV_CMD_NAV_TAKEOFF:
            height = p[6] - self.home.alt_m if math.isfinite(p[6]) else None
            return ap.start_takeoff(est, now, height)
        if command == mavlink2.MAV_CMD_MISSION_START:
            return ap.set_mode(FlightMode.MISSION, est, now)
        if command == mavlink2.MAV_CMD_DO_PAUSE_CONTINUE:
            mode = FlightMode.MISSION if p[0] == 1.0 else FlightMode.HOLD
            return ap.set_mode(mode, est, now)
        if command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._set_interval(int(p[0]), p[1])
        if command == mavlink2.MAV_CMD_GET_MESSAGE_INTERVAL:
            return self._report_interval(link, int(p[0]))
        if command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
            return self._send_requested(link, int(p[0]))
        if command == mavlink2.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return self._send_requested(link, mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        if command == mavlink2.MAV_CMD_GET_HOME_POSITION:
            return self._send_requested(link, mavlink2.MAVLINK_MSG_ID_HOME_POSITION)
        if command == mavlink2.MAV_CMD_ACTUATOR_TEST:
            # param1 value -1..1 (NaN: off), param2 timeout s, param5 output function (1 = motor 1)
            value = p[0] if math.isfinite(p[0]) else 0.0
            return self._start_motor_test(int(p[4]) - 1, max(value, 0.0), p[1])
        if command == mavlink2.MAV_CMD_DO_MOTOR_TEST:
            # param1 motor (1-based), param2 throttle type, param3 value, param4 timeout s
            if int(p[1]) != mavlink2.MOTOR_TEST_THROTTLE_PERCENT:
                return CommandResult(mavlink2.MAV_RESULT_UNSUPPORTED, "Motor test: percent only")
            return self._start_motor_test(int(p[0]) - 1, p[2] / 100.0, p[3])
        if command == mavlink2.MAV_CMD_DO_SET_HOME:
            return accepted if p[0] == 1.0 else unsupported
        return unsupported  # every command gets an answer, unknown ones included

    def _start_motor_test(self, motor: int, value: float, timeout_s: float) -> CommandResult:
        """PX4 bench motor test: one motor, bypassing the mixer, disarmed only, at most 3 s."""
        if self.autopilot.armed:
            return CommandResult(mavlink2.MAV_RESULT_DENIED, "Motor test denied: armed")
        if self.stand == "free":
            return CommandResult(mavlink2.MAV_RESULT_DENIED, "Motor test denied: not on a stand")
        if not int(self.params.get("COM_MOT_TEST_EN")):
            return CommandResult(mavlink2.MAV_RESULT_DENIED, "Motor test denied: COM_MOT_TEST_EN")
        if not hasattr(self.simulator, "set_motor_commands"):
            return CommandResult(mavlink2.MAV_RESULT_UNSUPPORTED)
        n = len(np.asarray(self.simulator.motor_outputs()))
        if not (0 <= motor < n and math.isfinite(value) and math.isfinite(timeout_s)):
            return CommandResult(mavlink2.MAV_RESULT_DENIED, f"Motor test: no motor {motor + 1}")
        commands = np.zeros(n) if self._motor_test is None else self._motor_test[0].copy()
        commands[motor] = min(max(value, 0.0), 1.0)
        duration = min(max(timeout_s, 0.0), MOTOR_TEST_MAX_S)
        self._motor_test = (commands, self._sim_t() + duration)
        return CommandResult(mavlink2.MAV_RESULT_ACCEPTED)

    def _set_interval(self, msg_id: int, interval_us: float) -> CommandResult:
        if msg_id == mavlink2.MAVLINK_MSG_ID_HEARTBEAT:
            return CommandResult(mavlink2.MAV_RESULT_ACCEPTED)
        stream = self._state_streams.get(msg_id) or self._status_streams.get(msg_id)
        if stream is None or not math.isfinite(interval_us):
            return CommandResult(mavlink2.MAV_RESULT_DENIED, f"no stream for message {msg_id}")
        if interval_us < 0:
            stream.interval_s = None
        elif interval_us == 0:
            stream.interval_s = stream.default_s
        else:
            stream.interval_s = max(interval_us * 1e-6, 1e-4)
        return CommandResult(mavlink2.MAV_RESULT_ACCEPTED)

    def _report_interval(self, link: Link, msg_id: int) -> CommandResult:
        stream = self._state_streams.get(msg_id) or self._status_streams.get(msg_id)
        if stream is None:
            return CommandResult(mavlink2.MAV_RESULT_DENIED)
        interval = -1 if stream.interval_s is None else int(stream.interval_s * 1e6)
        link.send(mavlink2.MAVLink_message_interval_message(msg_id, interval))
        return CommandResult(mavlink2.MAV_RESULT_ACCEPTED)

    def _send_requested(self, link: Link, msg_id: int) -> CommandResult:
        if msg_id == mavlink2.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            link.send(self._autopilot_version())
        elif msg_id == mavlink2.MAVLINK_MSG_ID_HEARTBEAT:
            link.send(self._heartbeat())
        elif msg_id == mavlink2.MAVLINK_MSG_ID_MISSION_CURRENT:
            link.send(self._mission_current())
        elif msg_id in tm.BUILDERS:
            link.send(tm.BUILDERS[msg_id](self.snapshot()))
        else:
            return CommandResult(mavlink2.MAV_RESULT_DENIED)
        return CommandResult(mavlink2.MAV_RESULT_ACCEPTED)

    def _autopilot_version(self) -> Any:
        return mavlink2.MAVLink_autopilot_version_message(
            CAPABILITIES, PX4_VERSION, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0x26AC, 0x0011,
            self.uid, [0] * 18,
        )  # fmt: skip

    def _on_request_data_stream(self, link: Link, msg: Any) -> None:
        if not msg.start_stop or msg.req_message_rate <= 0:
            return  # never lower or stop a stream another client may depend on
        group = int(msg.req_stream_id)
        ids: Iterable[int] = (
            (*tm.STATE_STREAMS_HZ, *tm.STATUS_STREAMS_HZ)
            if group == mavlink2.MAV_DATA_STREAM_ALL
            else DATA_STREAM_GROUPS.get(group, ())
        )
        interval = 1.0 / float(msg.req_message_rate)
        for mid in ids:
            stream = self._state_streams.get(mid) or self._status_streams.get(mid)
            if stream is not None and (stream.interval_s is None or stream.interval_s > interval):
                stream.interval_s = interval

    # ----- parameters --------------------------------------------------------------------------

    def _param_value(self, name: str) -> Any:
        store = self.params
        value = store.get(name)
        wire = px4.int32_to_wire(int(value)) if store.is_int(name) else float(value)
        return mavlink2.MAVLink_param_value_message(
            name.encode(), wire, store.param_type(name), len(store), store.index(name)
        )

    def _on_param_request_list(self, link: Link, msg: Any) -> None:
        for name in self.params.names():
            link.send(self._param_value(name))

    def _on_param_request_read(self, link: Link, msg: Any) -> None:
        index = int(msg.param_index)
        name = self.params.name_at(index) if index >= 0 else px4.param_id_to_str(msg.param_id)
        if name is not None and self.params.has(name):
            link.send(self._param_value(name))  # unknown name: no reply, as PX4

    def _on_param_set(self, link: Link, msg: Any) -> None:
        name = px4.param_id_to_str(msg.param_id)
        if not self.params.has(name):
            return
        raw = float(msg.param_value)
        value: float | int = px4.wire_to_int32(raw) if self.params.is_int(name) else raw
        if self.params.is_int(name) or math.isfinite(raw):
            self.params.set(name, value)
        self._broadcast([self._param_value(name)])

    # ----- small protocols ---------------------------------------------------------------------

    def _on_ping(self, link: Link, msg: Any) -> None:
        if msg.target_system == 0 and msg.target_component == 0:  # a request, not a reply
            link.send(mavlink2.MAVLink_ping_message(
                msg.time_usec, msg.seq, msg.get_srcSystem(), msg.get_srcComponent()))  # fmt: skip

    def _on_timesync(self, link: Link, msg: Any) -> None:
        if msg.tc1 == 0:
            link.send(mavlink2.MAVLink_timesync_message(int(self._sim_t() * 1e9), msg.ts1))

    def _on_ftp(self, link: Link, msg: Any) -> None:
        """NAK every MAVLink FTP request, so clients fall back to the parameter protocol at once."""
        payload = bytes(msg.payload)
        if len(payload) < 12:
            return
        seq = int.from_bytes(payload[0:2], "little")
        session, opcode = payload[2], payload[3]
        error = FTP_ERR_FILE_NOT_FOUND if opcode in (3, 4, 5, 6, 7) else FTP_ERR_UNKNOWN_COMMAND
        reply = bytearray(251)
        reply[0:2] = ((seq + 1) & 0xFFFF).to_bytes(2, "little")
        reply[2], reply[3], reply[4], reply[5] = session, FTP_NAK, 1, opcode
        reply[12] = error
        link.send(mavlink2.MAVLink_file_transfer_protocol_message(
            0, msg.get_srcSystem(), msg.get_srcComponent(), list(reply)))  # fmt: skip


_HANDLERS = {
    "COMMAND_LONG": SimVehicleServer._on_command,
    "COMMAND_INT": SimVehicleServer._on_command,
    "SET_ACTUATOR_CONTROL_TARGET": SimVehicleServer._on_actuator_control,
    "SET_ATTITUDE_TARGET": SimVehicleServer._on_attitude_target,
    "SET_POSITION_TARGET_LOCAL_NED": SimVehicleServer._on_position_target,
    "PARAM_REQUEST_LIST": SimVehicleServer._on_param_request_list,
    "PARAM_REQUEST_READ": SimVehicleServer._on_param_request_read,
    "PARAM_SET": SimVehicleServer._on_param_set,
    "PING": SimVehicleServer._on_ping,
    "TIMESYNC": SimVehicleServer._on_timesync,
    "FILE_TRANSFER_PROTOCOL": SimVehicleServer._on_ftp,
    "REQUEST_DATA_STREAM": SimVehicleServer._on_request_data_stream,
}
