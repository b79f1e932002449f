"""``DdsVehicle``: the :class:`~flight.link.vehicle.Vehicle` protocol over PX4's uXRCE-DDS bridge.

PX4 v1.14 and newer ignore SET_ACTUATOR_CONTROL_TARGET (``docs/facts.md``), so on a current PX4
U1..U4 reach the motors only through the bridge, on one of two offboard paths:

- ``thrust-torque`` (``OffboardControlMode.thrust_and_torque``): U1 -> VehicleThrustSetpoint
  ``xyz = (0, 0, -U1)`` and U2..U4 -> VehicleTorqueSetpoint ``xyz = (U2, U3, U4)``, body FRD of
  the Pixhawk (frame P), normalized; PX4's control allocator mixes them as the Pixhawk mixer did
  in the thesis, so U1..U4 keep their meaning;
- ``motors`` (``OffboardControlMode.direct_actuator``): qrbp's own mixer (eq. 3.89-3.90 in frame
  P, with the thrust map eq. 4.3; :class:`flight.model.mixer.PixhawkMixer`) turns U1..U4 into
  four ActuatorMotors commands, NaN for the unused outputs. PX4 applies THR_MDL_FAC to them in
  its output driver: set it to 0 on this path, the map already is the motor curve.

Every setpoint goes out with an OffboardControlMode of its path, so the mode stream is exactly
as fresh as the controller: a hung controller lets PX4's COM_OF_LOSS_T failsafe trip (no
background re-sending, unlike MAVSDK). Arming and modes are VehicleCommand 400 / 176 answered by
VehicleCommandAck; telemetry is VehicleOdometry (converted from frame P to J at this edge, as the
MAVLink backends do), armed state and mode are VehicleStatus, the battery BatteryStatus.
VehicleStatus plays the heartbeat: its age is ``Health.heartbeat_age_s``.

PX4 v1.15's bridge carries no parameters and no missions: with ``mavlink=URL`` in the ``dds:``
URL those go over a MAVLink link beside it; without one they raise :class:`LinkError` saying so.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from flight.errors import LinkError, LinkTimeout, SafetyError
from flight.link.dds import conventions as cv
from flight.link.dds.node import (
    CLIENT_COMMAND_QOS,
    CLIENT_READER_QOS,
    CLIENT_STREAM_QOS,
    DdsNode,
)
from flight.link.dds.types import zero_sample
from flight.link.dds.url import DdsOptions, dds_options
from flight.link.errors import CommandDenied
from flight.link.geo import estimate_from_wire, quat_to_rotation
from flight.link.telemetry_common import Subscribers, wait_for_state
from flight.link.urls import LinkUrl, parse_url
from flight.link.vehicle import FlightMode, Health, MissionItem, ParamInfo, Telemetry, Vehicle
from flight.types import ActuatorInputs

COMMAND_RETRY_S = 0.5
STATUS_WINDOW_S = 2.0
STATUS_RATE_HZ = 5.0
"""PX4's bridge rate of vehicle_status (link quality = received / expected in the window)."""
VELOCITY_FRAME_NED = 1


class DdsVehicle:
    """A PX4 reached over its DDS bridge (``dds:DOMAIN[?options]``, see ``flight.link.dds.url``).

    Parameters
    ----------
    url:
        The ``dds:`` URL.
    setpoints:
        ``thrust-torque`` or ``motors``; overrides the URL's ``setpoints=``.
    mixer:
        For ``motors``: ``mix(ActuatorInputs) -> object with .commands`` (4 motor commands 0..1);
        default :class:`flight.model.mixer.PixhawkMixer` of the default vehicle.
    telemetry_hz:
        Accepted for the common ``open_vehicle`` signature; the bridge's rates are PX4's.
    on_close:
        Called once after closing (a simulated vehicle started for this link stops there).
    """

    backend = "dds"

    def __init__(
        self,
        url: str | LinkUrl,
        *,
        setpoints: str | None = None,
        mixer: Any = None,
        telemetry_hz: float = 100.0,
        on_close: Callable[[], None] | None = None,
        source_system: int = 255,
        **_: Any,
    ) -> None:
        parsed = parse_url(url) if isinstance(url, str) else url
        opts = dds_options(parsed)
        if setpoints is not None:
            opts = dds_options(
                LinkUrl("dds", port=parsed.port, options={**parsed.options, "setpoints": setpoints})
            )
        self.options: DdsOptions = opts
        self.url = str(parsed)
        self.setpoints = opts.setpoints
        self.target_system = 1
        self._source_system = source_system
        self._mixer = mixer
        self._on_close = on_close
        self._node: DdsNode | None = None
        self._writers: dict[str, Any] = {}
        self._samples: dict[str, Any] = {}
        self._send_lock = threading.Lock()
        self._mavlink: Any = None
        self._lock = threading.Lock()
        self._subscribers: Subscribers[Telemetry] = Subscribers()
        self._topic_listeners: Subscribers[tuple[str, Any]] = Subscribers()
        self._acks: deque[Any] = deque(maxlen=32)
        self._ack_event = threading.Condition(self._lock)
        self._status: Any = None
        self._status_times: deque[float] = deque()
        self._last_status_s = -math.inf
        self._battery: Any = None
        self._latest: Telemetry | None = None
        self.samples_received = 0
        self._connected = False
        self._closed = False

    # ----- lifecycle ---------------------------------------------------------------------------

    def connect(self, timeout_s: float = 10.0) -> None:
        """Join the domain, wait for the vehicle's vehicle_status (its heartbeat on the bridge)."""
        if self._connected:
            return
        if self._node is None:
            self._open_node()
        deadline = time.monotonic() + timeout_s
        while not math.isfinite(self._last_status_s):
            if time.monotonic() > deadline:
                assert self._node is not None
                raise LinkTimeout(
                    f"{self.url}: no {self._node.topic_name('vehicle_status')} on DDS domain "
                    f"{self.options.domain_id} within {timeout_s:g} s (is the MicroXRCEAgent "
                    "running, on this domain and namespace?)"
                )
            time.sleep(0.01)
        if self.options.mavlink_url and self._mavlink is None:
            self._open_mavlink(max(deadline - time.monotonic(), 2.0))
        self._connected = True

    def _open_node(self) -> None:
        o = self.options
        node = DdsNode(
            o.domain_id, px4_version=o.px4_version, namespace=o.namespace, interface=o.interface
        )
        try:
            for topic, handler in (
                ("vehicle_odometry", self._on_odometry),
                ("vehicle_status", self._on_status),
                ("battery_status", self._on_battery),
                ("vehicle_command_ack", self._on_ack),
            ):
                node.reader(topic, CLIENT_READER_QOS, self._tapped(topic, handler))
            for name in ("offboard_control_mode", "vehicle_thrust_setpoint",
                         "vehicle_torque_setpoint", "actuator_motors"):  # fmt: skip
                self._writers[name] = node.writer(name, CLIENT_STREAM_QOS)
            self._writers["vehicle_command"] = node.writer("vehicle_command", CLIENT_COMMAND_QOS)
            node.start("dds-vehicle-rx")
        except BaseException:
            node.close()
            raise
        self._node = node

    def _open_mavlink(self, timeout_s: float) -> None:
        from flight.link.pymavlink_vehicle import PymavlinkVehicle

        side = PymavlinkVehicle(self.options.mavlink_url or "")
        try:
            side.connect(timeout_s)
        except BaseException:
            side.close()
            raise
        self._mavlink = side

    def close(self) -> None:
        """Stop the motors (motors path: NaN), leave the domain (idempotent)."""
        if self._closed:
            return
        self._closed = True
        if self._node is not None:
            if self.setpoints == "motors":
                self._publish_motors([math.nan] * 4)
            self._writers.clear()
            self._samples.clear()
            self._node.close()
        if self._mavlink is not None:
            self._mavlink.close()
        if self._on_close is not None:
            self._on_close()

    def __enter__(self) -> DdsVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def node(self) -> DdsNode:
        if self._node is None:
            raise LinkError(f"{self.url}: not connected (call connect() first)")
        return self._node

    # ----- receiving ---------------------------------------------------------------------------

    def _tapped(self, topic: str, handler: Callable[[Any], None]) -> Callable[[Any], None]:
        """``handler`` that first shows the sample to the topic listeners (the inspector)."""

        def receive(sample: Any) -> None:
            self._topic_listeners.publish((topic, sample))
            handler(sample)

        return receive

    def add_topic_listener(self, callback: Callable[[tuple[str, Any]], None]) -> Callable[[], None]:
        """Call ``callback((topic, sample))`` on the receive thread for every sample of the topics
        this backend reads (vehicle_odometry, vehicle_status, battery_status,
        vehicle_command_ack); returns an unsubscribe function."""
        return self._topic_listeners.add(callback)

    def _on_status(self, msg: Any) -> None:
        now = time.monotonic()
        with self._lock:
            self._status = msg
            self._last_status_s = now
            self._status_times.append(now)
            while self._status_times and now - self._status_times[0] > STATUS_WINDOW_S:
                self._status_times.popleft()

    def _on_battery(self, msg: Any) -> None:
        self._battery = msg

    def _on_ack(self, msg: Any) -> None:
        with self._ack_event:
            self._acks.append(msg)
            self._ack_event.notify_all()

    def _armed_and_mode(self) -> tuple[bool, FlightMode]:
        status = self._status
        if status is None:
            return False, FlightMode.UNKNOWN
        armed = int(status.arming_state) == cv.ARMING_STATE_ARMED
        return armed, cv.mode_of_nav_state(int(status.nav_state))

    def _on_odometry(self, msg: Any) -> None:
        q = np.array(msg.q, dtype=float)
        v = np.array(msg.velocity, dtype=float)
        if int(msg.velocity_frame) == VELOCITY_FRAME_NED and np.all(np.isfinite(q)):
            v = quat_to_rotation(q).T @ v  # estimate_from_wire takes body (P) velocity
        est = estimate_from_wire(
            int(msg.timestamp_sample) * 1e-6,
            np.array(msg.position, dtype=float),
            q,
            v,
            np.array(msg.angular_velocity, dtype=float),
        )
        armed, mode = self._armed_and_mode()
        tel = Telemetry(est, time.monotonic(), armed, mode)
        with self._lock:
            self._latest = tel
            self.samples_received += 1
        self._subscribers.publish(tel)

    # ----- commands ----------------------------------------------------------------------------

    def _timestamp_us(self) -> int:
        return int(time.monotonic() * 1e6)

    def _command(self, command: int, params: Sequence[float], timeout_s: float) -> None:
        """VehicleCommand with retries until its VehicleCommandAck; CommandDenied unless ACCEPTED."""
        _ = self.node  # raises when not connected
        writer = self._writers.get("vehicle_command")
        if writer is None:
            raise LinkError(f"{self.url}: closed")
        with self._ack_event:
            self._acks.clear()
        deadline = time.monotonic() + timeout_s
        attempt = 0
        while time.monotonic() < deadline:
            writer.write(
                cv.command_sample(
                    command,
                    params,
                    timestamp_us=self._timestamp_us(),
                    target_system=self.target_system,
                    source_system=self._source_system,
                    confirmation=attempt,
                    px4_version=self.options.px4_version,
                )
            )
            attempt += 1
            ack = self._wait_ack(command, min(COMMAND_RETRY_S, deadline - time.monotonic()))
            if ack is None:
                continue
            if int(ack.result) == cv.RESULT_ACCEPTED:
                return
            name = cv.RESULT_NAMES.get(int(ack.result), str(ack.result))
            raise CommandDenied(f"{self.url}: command {command} refused ({name})", int(ack.result))
        raise LinkTimeout(
            f"{self.url}: no vehicle_command_ack for command {command} within {timeout_s:g} s"
        )

    def _wait_ack(self, command: int, timeout_s: float) -> Any:
        end = time.monotonic() + max(timeout_s, 0.0)
        with self._ack_event:
            while True:
                for ack in self._acks:
                    if int(ack.command) == command and int(ack.target_system) in (
                        0,
                        self._source_system,
                    ):
                        self._acks.remove(ack)
                        return ack
                left = end - time.monotonic()
                if left <= 0:
                    return None
                self._ack_event.wait(left)

    def _wait_state(self, check: Callable[[], bool], timeout_s: float, what: str) -> None:
        wait_for_state(str(self.url), check, timeout_s, what)

    # ----- Vehicle protocol --------------------------------------------------------------------

    def health(self) -> Health:
        now = time.monotonic()
        with self._lock:
            age = now - self._last_status_s
            n_status = len(self._status_times)
            status, battery = self._status, self._battery
        armed, mode = self._armed_and_mode()
        quality = min(n_status / (STATUS_WINDOW_S * STATUS_RATE_HZ), 1.0) if age < 3.0 else 0.0
        prearm = bool(status is not None and status.pre_flight_checks_pass)
        battery_v, remaining = math.nan, math.nan
        if battery is not None and battery.connected:
            battery_v = float(battery.voltage_v)
            remaining = float(battery.remaining) if battery.remaining >= 0 else math.nan
        # v1.15's vehicle_status has no per-sensor health: PX4's pre-flight checks cover them
        sensors_ok = prearm or armed
        return Health(age, armed, mode, prearm, sensors_ok, battery_v, remaining, quality)

    def arm(self, timeout_s: float = 3.0) -> None:
        self._command(cv.CMD_ARM_DISARM, [1.0], timeout_s)
        self._wait_state(lambda: self._armed_and_mode()[0], timeout_s, "armed state")

    def disarm(self, force: bool = False, timeout_s: float = 3.0) -> None:
        """Motors path: NaN (stopped) first; then the disarm command."""
        if self.setpoints == "motors" and self._node is not None:
            self._publish_motors([math.nan] * 4)
        params = [0.0, cv.FORCE_MAGIC] if force else [0.0]
        self._command(cv.CMD_ARM_DISARM, params, timeout_s)
        self._wait_state(lambda: not self._armed_and_mode()[0], timeout_s, "disarmed state")

    def set_mode(self, mode: FlightMode, timeout_s: float = 3.0) -> None:
        if mode not in cv.NAV_STATE:
            raise LinkError(f"{self.url}: mode {mode.value} has no PX4 navigation state")
        self._command(cv.CMD_DO_SET_MODE, cv.set_mode_params(mode), timeout_s)
        self._wait_state(lambda: self._armed_and_mode()[1] == mode, timeout_s, f"mode {mode.value}")

    def send_actuator_controls(self, u: ActuatorInputs) -> None:
        """U1..U4 on the configured path, each with its OffboardControlMode."""
        if not u.is_finite():
            raise SafetyError(f"actuator controls {u}: not finite; not sent")
        if self.setpoints == "motors":
            commands = np.asarray(self._motor_mixer().mix(u).commands, dtype=float)
            self._publish_motors(commands.tolist())
            return
        with self._send_lock:
            ts = self._timestamp_us()
            self._publish_mode(ts, thrust_and_torque=True)
            self._put("vehicle_thrust_setpoint", "VehicleThrustSetpoint", timestamp=ts,
                      timestamp_sample=ts, xyz=[0.0, 0.0, -float(u.u1)])  # fmt: skip
            self._put("vehicle_torque_setpoint", "VehicleTorqueSetpoint", timestamp=ts,
                      timestamp_sample=ts, xyz=[float(u.u2), float(u.u3), float(u.u4)])  # fmt: skip

    def send_motor_commands(self, commands: Sequence[float]) -> None:
        """Direct motor commands (0..1 each, NaN = stopped), bypassing qrbp's mixer (stand sweeps).

        Only on the ``motors`` path (PX4 takes ActuatorMotors only in direct_actuator offboard).
        """
        if self.setpoints != "motors":
            raise LinkError(f"{self.url}: motor commands need setpoints=motors")
        values = [float(c) for c in commands]
        if any(math.isfinite(c) and not 0.0 <= c <= 1.0 for c in values) or any(
            math.isinf(c) for c in values
        ):
            raise SafetyError(f"motor commands {values}: expected 0..1 or NaN (stop)")
        self._publish_motors(values)

    def _put(self, topic: str, msg: str, **values: Any) -> None:
        """Write ``values`` into this topic's reusable sample and publish it (the caller holds
        ``_send_lock``; a sample is serialized by ``write``, so reusing it is safe)."""
        writer = self._writers.get(topic)
        if writer is None:
            raise LinkError(f"{self.url}: not connected (closed, or connect() not called)")
        sample = self._samples.get(topic)
        if sample is None:
            sample = self._samples[topic] = zero_sample(msg, self.options.px4_version)
        for name, value in values.items():
            setattr(sample, name, value)
        writer.write(sample)

    def _publish_mode(self, ts: int, **flags: bool) -> None:
        paths = {"thrust_and_torque": False, "direct_actuator": False, **flags}
        self._put("offboard_control_mode", "OffboardControlMode", timestamp=ts, **paths)

    def _publish_motors(self, commands: Sequence[float]) -> None:
        with self._send_lock:
            ts = self._timestamp_us()
            self._publish_mode(ts, direct_actuator=True)
            self._put("actuator_motors", "ActuatorMotors", timestamp=ts, timestamp_sample=ts,
                      control=cv.motor_controls(commands))  # fmt: skip

    def _motor_mixer(self) -> Any:
        if self._mixer is None:
            from flight.model.mixer import PixhawkMixer
            from flight.model.params import load_vehicle

            self._mixer = PixhawkMixer(load_vehicle())
        return self._mixer

    def latest(self) -> Telemetry | None:
        with self._lock:
            return self._latest

    def subscribe(self, callback: Callable[[Telemetry], None]) -> Callable[[], None]:
        return self._subscribers.add(callback)

    # ----- what the bridge does not carry (a MAVLink link beside it does) ---------------------

    def _side_link(self, what: str) -> Any:
        if self._mavlink is None:
            raise LinkError(
                f"{self.url}: {what} are not on PX4 v1.15's DDS bridge; add a MAVLink link "
                "beside it, e.g. dds:0?mavlink=udpin:0.0.0.0:14540"
            )
        return self._mavlink

    def get_param(self, name: str, timeout_s: float = 3.0) -> float | int:
        return self._side_link("parameters").get_param(name, timeout_s)  # type: ignore[no-any-return]

    def set_param(self, name: str, value: float | int, timeout_s: float = 3.0) -> None:
        self._side_link("parameters").set_param(name, value, timeout_s)

    def list_params(self, timeout_s: float = 15.0) -> list[ParamInfo]:
        return self._side_link("parameters").list_params(timeout_s)  # type: ignore[no-any-return]

    def actuator_test(self, motor: int, value: float, timeout_s: float) -> None:
        """The bench motor test as PX4's VehicleCommand 310 (ACTUATOR_TEST) on the bridge: the
        same interlocks as over MAVLink (disarmed, COM_MOT_TEST_EN, at most 3 s). ActuatorMotors
        setpoints are not used for it: PX4 takes them only armed, in direct-actuator offboard."""
        self._command(cv.CMD_ACTUATOR_TEST, [value, timeout_s, 0.0, 0.0, float(motor)], 3.0)

    def upload_mission(self, items: Sequence[MissionItem], timeout_s: float = 10.0) -> None:
        self._side_link("missions").upload_mission(items, timeout_s)

    def download_mission(self, timeout_s: float = 10.0) -> list[MissionItem]:
        return self._side_link("missions").download_mission(timeout_s)  # type: ignore[no-any-return]

    def clear_mission(self, timeout_s: float = 5.0) -> None:
        self._side_link("missions").clear_mission(timeout_s)


if TYPE_CHECKING:  # mypy checks that this backend satisfies the Vehicle protocol

    def _satisfies_protocol(vehicle: DdsVehicle) -> Vehicle:
        return vehicle
