"""The simulated PX4 on DDS: ``qrbp sim --dds-domain N`` serves PX4 v1.15's bridge topics.

What PX4 plus the MicroXRCEAgent would put on the domain, around the MAVLink simulated vehicle
(:class:`flight.px4sim.vehicle.SimVehicleServer`, whose autopilot logic it shares):

- out: vehicle_odometry (100 Hz), vehicle_attitude and vehicle_local_position (50 Hz) on
  simulated time; vehicle_status (5 Hz and at once on every arming or mode change) and
  battery_status (1 Hz) on the wall clock; vehicle_command_ack for every vehicle_command. Rates
  are PX4's bridge ``rate_limit`` values (:data:`flight.link.dds.topics.OUT_RATES_HZ`).
- in: offboard_control_mode is PX4's offboard heartbeat: every sample feeds the autopilot's
  setpoint-stream clock, so OFFBOARD is entered only while a fresh stream (> 2 Hz) arrives and
  COM_OF_LOSS_T after it stops the failsafe (COM_OBL_RC_ACT) fires. ``thrust_and_torque``
  setpoints go through PX4's control allocation of this airframe's rotor geometry
  (:mod:`flight.px4sim.allocation`), ``direct_actuator`` ActuatorMotors straight to the motors;
  both then through THR_MDL_FAC's thrust model into the model's motor curve. NaN stops a motor;
  disarmed, every motor is stopped. vehicle_command runs the same commands as over MAVLink
  (arming with its pre-arm checks, modes, land, ...), each answered.

The bridge wraps the server's flight model (:class:`ActuatedModel`): while armed in OFFBOARD
with a DDS setpoint path active, each physics step applies the DDS motor commands instead of
the U1..U4 of the MAVLink path, and after every step the due state topics go out. Lockstep works
as over MAVLink: each complete DDS setpoint (an ActuatorMotors, or a thrust and a torque
setpoint with the same timestamp) advances simulated time by ``lockstep_dt_s``.
"""

from __future__ import annotations

import math
import threading
import time
from typing import Any

import numpy as np

from flight.errors import ConfigError
from flight.link.dds import conventions as cv
from flight.link.dds.node import PX4_READER_QOS, PX4_WRITER_QOS, DdsNode
from flight.link.dds.topics import DEFAULT_PX4_VERSION, OUT_RATES_HZ, TOPICS
from flight.link.dds.types import zero_sample
from flight.link.geo import to_p_frame
from flight.link.vehicle import FlightMode
from flight.px4sim.allocation import ControlAllocator, motor_outputs, rotors_from_airframe
from flight.px4sim.autopilot import ActuatorSetpoint, CommandResult
from flight.px4sim.vehicle import CELL_EMPTY_V, CELL_FULL_V, SimVehicleServer
from flight.types import ActuatorInputs

DDS_COMMANDS = (
    cv.CMD_ARM_DISARM,
    cv.CMD_DO_SET_MODE,
    21,  # NAV_LAND
    20,  # NAV_RETURN_TO_LAUNCH
    17,  # NAV_LOITER_UNLIM
    22,  # NAV_TAKEOFF
    300,  # MISSION_START
    193,  # DO_PAUSE_CONTINUE
    310,  # ACTUATOR_TEST
    209,  # DO_MOTOR_TEST
)
"""Commands served over DDS: those whose execution sends nothing but the ack (the MAVLink-only
request/stream commands are answered UNSUPPORTED here)."""
MAV_TYPE_VTOL_TAILSITTER_QUADROTOR = 20
VEHICLE_TYPE_ROTARY_WING = 1
BATTERY_PERIOD_S = 1.0 / OUT_RATES_HZ["battery_status"]
STATUS_PERIOD_S = 1.0 / OUT_RATES_HZ["vehicle_status"]
PUBLISHED = tuple(t.name for t in TOPICS if t.direction == "out")


class ActuatedModel:
    """The server's flight model with the DDS actuator path spliced in (see the module doc)."""

    def __init__(self, inner: Any, bridge: DdsBridge) -> None:
        self._inner = inner
        self._bridge = bridge

    def __getattr__(self, name: str) -> Any:
        return getattr(self._inner, name)

    def step(self, inputs: ActuatorInputs, duration_s: float) -> Any:
        commands = self._bridge.motor_commands()
        if commands is None:
            out = self._inner.step(inputs, duration_s)
        else:
            out = self._inner.set_motor_commands(commands, duration_s)
        self._bridge.after_step()
        return out

    def set_motor_commands(self, commands: Any, duration_s: float) -> None:
        self._inner.set_motor_commands(commands, duration_s)
        self._bridge.after_step()


class _Due:
    """A periodic topic: next due time on its clock."""

    def __init__(self, period_s: float) -> None:
        self.period_s = period_s
        self.next_s = -math.inf

    def due(self, now_s: float) -> bool:
        if now_s + 1e-9 < self.next_s:
            return False
        self.next_s = max(self.next_s + self.period_s, now_s + 0.5 * self.period_s)
        return True


class DdsBridge:
    """Serves the bridge topics of ``server`` on ``domain_id`` (start after the server)."""

    def __init__(
        self,
        server: SimVehicleServer,
        domain_id: int,
        *,
        px4_version: str = DEFAULT_PX4_VERSION,
        namespace: str = "",
        interface: str | None = None,
    ) -> None:
        self.server = server
        self.domain_id = int(domain_id)
        self.px4_version = px4_version
        params = getattr(server.simulator, "params", None)
        if params is None or not hasattr(params, "rotors"):
            raise ConfigError("DDS bridge: the flight model has no rotor geometry (params.rotors)")
        self.allocator = ControlAllocator(rotors_from_airframe(params))
        self._node = DdsNode(
            self.domain_id, px4_version=px4_version, namespace=namespace, interface=interface
        )
        self._w: dict[str, Any] = {}
        self._lock = threading.Lock()  # DDS setpoint state, between receive and physics threads
        self._path: str | None = None  # "thrust_and_torque" | "direct_actuator" | None
        self._controls: np.ndarray | None = None  # motor thrust fractions / ActuatorMotors
        self._pending: dict[str, tuple[int, list[float]]] = {}
        self._streams = {
            name: _Due(1.0 / OUT_RATES_HZ[name])
            for name in ("vehicle_odometry", "vehicle_attitude", "vehicle_local_position")
        }
        self._published_state: tuple[bool, FlightMode] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._muted: set[str] = set()
        self.commands_received = 0
        self.publish_errors = 0
        self.last_error: Exception | None = None
        self._battery = (math.nan, 1.0, 0)  # volts, fraction, cells: refreshed by the steps
        self._battery_next_s = -math.inf
        self.setpoints_received = 0

    # ----- lifecycle ---------------------------------------------------------------------------

    def start(self) -> DdsBridge:
        node = self._node
        try:
            for name in PUBLISHED:
                self._w[name] = node.writer(name, PX4_WRITER_QOS)
            node.reader("offboard_control_mode", PX4_READER_QOS, self._on_mode)
            node.reader("vehicle_thrust_setpoint", PX4_READER_QOS, self._on_thrust)
            node.reader("vehicle_torque_setpoint", PX4_READER_QOS, self._on_torque)
            node.reader("actuator_motors", PX4_READER_QOS, self._on_motors)
            node.reader("vehicle_command", PX4_READER_QOS, self._on_command)
        except BaseException:
            node.close()
            raise
        self.server.simulator = ActuatedModel(self.server.simulator, self)
        node.start("sim-dds-rx")
        self._thread = threading.Thread(
            target=self._status_loop, daemon=True, name="sim-dds-status"
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._node.close()
        sim = self.server.simulator
        if isinstance(sim, ActuatedModel):
            self.server.simulator = sim._inner

    def set_topic_enabled(self, name: str, enabled: bool) -> None:
        """Stop or resume one published topic (a dead sensor or estimator, for failsafe tests;
        the DDS counterpart of SET_MESSAGE_INTERVAL -1)."""
        if name not in PUBLISHED:
            raise ConfigError(f"DDS topic {name!r}: not published by the simulated vehicle")
        if enabled:
            self._muted.discard(name)
        else:
            self._muted.add(name)

    def _write(self, name: str, sample: Any) -> None:
        if name not in self._muted:
            self._w[name].write(sample)

    @property
    def bad_samples(self) -> int:
        return self._node.bad_samples + self._node.callback_errors

    def describe(self) -> str:
        return (f"DDS bridge (PX4 v{self.px4_version} topics, e.g. "
                f"{self._node.topic_name('vehicle_odometry')}) on domain {self.domain_id}")  # fmt: skip

    # ----- the actuator path (physics thread) --------------------------------------------------

    def motor_commands(self) -> np.ndarray | None:
        """ESC commands for the next physics step, or None to fly the MAVLink path's inputs."""
        ap = self.server.autopilot
        with self._lock:
            path, controls = self._path, self._controls
        if path is None:
            return None
        n = len(self.allocator.rotors)
        if not (ap.armed and ap.mode == FlightMode.OFFBOARD) or controls is None:
            return np.zeros(n) if ap.armed and ap.mode == FlightMode.OFFBOARD else None
        fac = self.server.params.get_float("THR_MDL_FAC")
        return motor_outputs(controls[:n], fac)

    def after_step(self) -> None:
        """Publish the state topics due at the new simulated time (inside the model lock)."""
        sim = self.server.simulator
        inner = sim._inner if isinstance(sim, ActuatedModel) else sim
        t_s = float(inner.t_s)
        due = [name for name, d in self._streams.items() if d.due(t_s)]
        if due:
            try:
                self._publish_state(inner.estimate(), due)
            except Exception as err:  # noqa: BLE001 - telemetry must never stop the physics
                self.publish_errors += 1
                self.last_error = err
        if t_s >= self._battery_next_s:
            self._battery_next_s = t_s + 0.1
            self._refresh_battery(inner)
        self._publish_status_if_changed()

    def _publish_state(self, est: Any, names: list[str]) -> None:
        v = self.px4_version
        p = to_p_frame(est)  # on the wire as a Pixhawk mounted per thesis Fig. 4.3 reports it
        ts = int(round(float(est.t_s) * 1e6))
        q = [float(x) for x in p.q_wxyz]
        pos = [float(x) for x in p.pos_ned_m]
        vel = [float(x) for x in p.vel_ned_m_s]
        if "vehicle_odometry" in names:
            self._write("vehicle_odometry", zero_sample(
                "VehicleOdometry", v, timestamp=ts, timestamp_sample=ts, pose_frame=1,
                position=pos, q=q, velocity_frame=1, velocity=vel,
                angular_velocity=[float(x) for x in p.omega_frd_rad_s],
                position_variance=[1e-4] * 3, orientation_variance=[1e-5] * 3,
                velocity_variance=[1e-3] * 3, quality=100,
            ))  # fmt: skip
        if "vehicle_attitude" in names:
            self._write("vehicle_attitude", zero_sample(
                "VehicleAttitude", v, timestamp=ts, timestamp_sample=ts, q=q,
                delta_q_reset=[1.0, 0.0, 0.0, 0.0],
            ))  # fmt: skip
        if "vehicle_local_position" in names:
            heading = math.atan2(2 * (q[0] * q[3] + q[1] * q[2]), 1 - 2 * (q[2] ** 2 + q[3] ** 2))
            home = self.server.home
            self._write("vehicle_local_position", zero_sample(
                "VehicleLocalPosition", v, timestamp=ts, timestamp_sample=ts, xy_valid=True,
                z_valid=True, v_xy_valid=True, v_z_valid=True, x=pos[0], y=pos[1], z=pos[2],
                vx=vel[0], vy=vel[1], vz=vel[2], z_deriv=vel[2], heading=heading,
                heading_good_for_control=True, xy_global=True, z_global=True, ref_timestamp=0,
                ref_lat=home.lat_deg, ref_lon=home.lon_deg, ref_alt=home.alt_m, eph=0.1,
                epv=0.1, evh=0.1, evv=0.1, vxy_max=math.inf, vz_max=math.inf,
                hagl_min=math.inf, hagl_max=math.inf,
            ))  # fmt: skip

    # ----- status (wall clock) -----------------------------------------------------------------

    def _status_loop(self) -> None:
        status, battery = _Due(STATUS_PERIOD_S), _Due(BATTERY_PERIOD_S)
        while not self._stop.wait(0.02):
            now = time.monotonic()
            if status.due(now):
                self._publish_status()
            if battery.due(now):
                self._publish_battery()

    def _publish_status_if_changed(self) -> None:
        ap = self.server.autopilot
        if self._published_state != (ap.armed, ap.mode):
            self._publish_status()

    def _sim_us(self) -> int:
        est = self.server._est  # the latest estimate's time: no model access
        return int(round(float(est.t_s) * 1e6)) if est is not None else 0

    def _publish_status(self) -> None:
        ap = self.server.autopilot
        armed, mode = ap.armed, ap.mode
        self._published_state = (armed, mode)
        est = self.server._current_est()  # the latest estimate, no model access
        prearm = armed or not ap.prearm_failures(est, self._remaining)
        ts = self._sim_us()
        self._write("vehicle_status", zero_sample(
            "VehicleStatus", self.px4_version, timestamp=ts,
            arming_state=cv.ARMING_STATE_ARMED if armed else cv.ARMING_STATE_DISARMED,
            nav_state=cv.NAV_STATE.get(mode, 0), nav_state_user_intention=cv.NAV_STATE.get(mode, 0),
            nav_state_timestamp=ts, vehicle_type=VEHICLE_TYPE_ROTARY_WING, is_vtol=True,
            is_vtol_tailsitter=True, system_type=MAV_TYPE_VTOL_TAILSITTER_QUADROTOR,
            system_id=self.server.system_id, component_id=1, safety_off=True,
            power_input_valid=True, pre_flight_checks_pass=prearm,
        ))  # fmt: skip

    def _refresh_battery(self, inner: Any) -> None:
        """Battery state for the wall-clock topics, read inside the physics step (the status
        thread never waits for the model lock: the first step compiles the model for seconds)."""
        n_cells = int(self.server.params.get("BAT_N_CELLS"))
        volts = float(inner.battery_v())
        cell = volts / max(n_cells, 1)
        frac = (cell - CELL_EMPTY_V) / (CELL_FULL_V - CELL_EMPTY_V)
        self._battery = (volts, min(max(frac, 0.0), 1.0), n_cells)

    @property
    def _remaining(self) -> float:
        return self._battery[1]

    def _publish_battery(self) -> None:
        volts, remaining, n_cells = self._battery
        self._write("battery_status", zero_sample(
            "BatteryStatus", self.px4_version, timestamp=self._sim_us(), connected=True,
            voltage_v=volts, current_a=-1.0, current_average_a=-1.0, discharged_mah=-1.0,
            remaining=remaining, time_remaining_s=math.nan, temperature=math.nan,
            cell_count=n_cells,
        ))  # fmt: skip

    # ----- receiving (DDS thread) --------------------------------------------------------------

    def _on_mode(self, msg: Any) -> None:
        if msg.thrust_and_torque:
            path = "thrust_and_torque"
        elif msg.direct_actuator:
            path = "direct_actuator"
        else:
            return  # position/velocity/attitude/rate offboard: not served over DDS here
        with self._lock:
            if path != self._path:
                self._controls = None
                self._pending.clear()
            self._path = path
        with self.server._state_lock:
            self.server.autopilot.offboard_setpoint(ActuatorSetpoint(ActuatorInputs.zero()))

    def _on_thrust(self, msg: Any) -> None:
        self._on_half("thrust", int(msg.timestamp), [float(x) for x in msg.xyz])

    def _on_torque(self, msg: Any) -> None:
        self._on_half("torque", int(msg.timestamp), [float(x) for x in msg.xyz])

    def _on_half(self, kind: str, ts: int, xyz: list[float]) -> None:
        """A thrust or torque setpoint; the pair of one timestamp is one setpoint."""
        with self._lock:
            if self._path != "thrust_and_torque":
                return
            self._pending[kind] = (ts, xyz)
            thrust, torque = self._pending.get("thrust"), self._pending.get("torque")
            if thrust is None or torque is None or thrust[0] != torque[0]:
                return
            self._pending.clear()
        values = np.array(torque[1] + thrust[1], dtype=float)
        if not np.all(np.isfinite(values)):
            return  # PX4 ignores invalid setpoints; the loss failsafe catches a dead stream
        controls = self.allocator.allocate(np.clip(values[:3], -1, 1), np.clip(values[3:], -1, 1))
        self._apply(controls)

    def _on_motors(self, msg: Any) -> None:
        with self._lock:
            if self._path != "direct_actuator":
                return
        controls = np.array(msg.control, dtype=float)
        if np.any(np.isinf(controls)):
            return
        self._apply(controls)

    def _apply(self, controls: np.ndarray) -> None:
        with self._lock:
            self._controls = controls
        self.setpoints_received += 1
        with self.server._state_lock:
            self.server._after_setpoint()  # lockstep: advance one step with it

    def _on_command(self, msg: Any) -> None:
        self.commands_received += 1
        if int(msg.target_system) not in (0, self.server.system_id):
            return
        command = int(msg.command)
        params = [float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4),
                  float(msg.param5), float(msg.param6), float(msg.param7)]  # fmt: skip
        if command in DDS_COMMANDS:
            with self.server._state_lock:
                result = self.server._execute(None, None, command, params)  # type: ignore[arg-type]
                self.server._flush_events()
        else:
            result = CommandResult(cv.RESULT_UNSUPPORTED)
        self._write("vehicle_command_ack", zero_sample(
            "VehicleCommandAck", self.px4_version, timestamp=self._sim_us(), command=command,
            result=int(result.result), target_system=int(msg.source_system),
            target_component=int(msg.source_component),
        ))  # fmt: skip
        self._publish_status_if_changed()
