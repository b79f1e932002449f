"""``PymavlinkVehicle``: the :class:`~flight.link.vehicle.Vehicle` protocol over a raw MAVLink link.

A receive thread parses everything into the latest state (heartbeat, SYS_STATUS, battery, ODOMETRY
-> :class:`Telemetry`, converted from the Pixhawk's frame P to frame J at this edge) and hands replies to whoever waits for them; a heartbeat thread sends our
GCS heartbeat at 1 Hz. Requests are synchronous with bounded retries. The telemetry sample is built
from ODOMETRY alone (position, attitude, body velocity and rates of one instant), its ``est.t_s`` is
the vehicle's timestamp and ``received_monotonic_s`` our receive time.
"""

from __future__ import annotations

import contextlib
import math
import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from flight.errors import ConfigError, LinkError, LinkTimeout, SafetyError
from flight.link import px4
from flight.link.errors import CommandDenied
from flight.link.geo import PX4_SITL_HOME, GeoOrigin, estimate_from_wire, quat_to_rotation
from flight.link.link import Link, open_link
from flight.link.mission_items import WireItem, from_wire, to_wire
from flight.link.telemetry_common import Subscribers, sensors_ok_from_sys_status, wait_for_state
from flight.link.urls import LinkUrl
from flight.link.vehicle import FlightMode, Health, MissionItem, ParamInfo, Telemetry, Vehicle
from flight.types import ActuatorInputs

COMMAND_RETRY_S = 0.5
"""Resend an unanswered command after this long (as MAVSDK: 0.5 s, same command, confirmation +1)."""
PARAM_LIST_IDLE_S = 0.3
"""During a parameter list: silence this long ends a burst; missing indices are then read one by one."""
LINK_WINDOW_S = 2.0


class _Waiter:
    def __init__(self, predicate: Callable[[Any], bool]) -> None:
        self.predicate = predicate
        self.inbox: queue.Queue[Any] = queue.Queue()


class PymavlinkVehicle:
    """A vehicle reached over a :class:`Link` (any URL but ``sim:``, see ``open_vehicle``).

    Parameters
    ----------
    url:
        Link URL (``udpin:0.0.0.0:14540`` to wait for PX4 SITL or a companion link,
        ``udpout:...``, ``tcp:...``, a serial device).
    signing_key:
        MAVLink 2 signing key (32 bytes) or None.
    telemetry_hz:
        ODOMETRY rate requested from the vehicle at connect (SET_MESSAGE_INTERVAL).
    on_close:
        Called once after the link is closed (``open_vehicle('sim:')`` stops its server here).
    """

    backend = "pymavlink"

    def __init__(
        self,
        url: str | LinkUrl,
        *,
        signing_key: bytes | None = None,
        telemetry_hz: float = 100.0,
        source_system: int = 255,
        source_component: int = 190,
        on_close: Callable[[], None] | None = None,
    ) -> None:
        self.url = str(url)
        self._url = url
        self._signing_key = signing_key
        self._telemetry_hz = telemetry_hz
        self._src = (source_system, source_component)
        self._on_close = on_close
        self.link: Link | None = None
        self.target = (1, px4.AUTOPILOT_COMPONENT_ID)
        self.home = PX4_SITL_HOME
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._waiters: list[_Waiter] = []
        self._subscribers: Subscribers[Telemetry] = Subscribers()
        self._message_listeners: Subscribers[Any] = Subscribers()
        self._last_heartbeat_s = -math.inf
        self._armed = False
        self._mode = FlightMode.UNKNOWN
        self._sys_status: Any = None
        self._battery: Any = None
        self._latest: Telemetry | None = None
        self._texts: deque[str] = deque(maxlen=20)
        self._seq_window: deque[tuple[float, int, int]] = deque()
        self._last_seq: int | None = None
        self._connected = False
        self._closed = False

    # ----- lifecycle ---------------------------------------------------------------------------

    def connect(self, timeout_s: float = 10.0) -> None:
        """Open the link, wait for the autopilot's heartbeat, set up the telemetry streams."""
        if self._connected:
            return
        if self.link is None:
            self.link = open_link(
                self._url,
                source_system=self._src[0],
                source_component=self._src[1],
                signing_key=self._signing_key,
                allow_unsigned=None,
            )
            self._stop.clear()
            for target, name in ((self._receive_loop, "rx"), (self._heartbeat_loop, "hb")):
                t = threading.Thread(target=target, daemon=True, name=f"vehicle-{name}")
                self._threads.append(t)
                t.start()
        deadline = time.monotonic() + timeout_s
        while not self._heartbeat_seen():
            if time.monotonic() > deadline:
                raise LinkTimeout(f"{self.url}: no autopilot heartbeat within {timeout_s:g} s")
            time.sleep(0.02)
        left = max(deadline - time.monotonic(), 1.0)
        interval_us = 1e6 / self._telemetry_hz
        with contextlib.suppress(LinkError):  # refused: the vehicle keeps its own rate
            self._command(
                mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL,
                [mavlink2.MAVLINK_MSG_ID_ODOMETRY, interval_us],
                min(left, 3.0),
            )
        self._fetch_home(min(left, 2.0))
        self._connected = True

    def _heartbeat_seen(self) -> bool:
        return math.isfinite(self._last_heartbeat_s)

    def _fetch_home(self, timeout_s: float) -> None:
        try:
            msg = self._request(
                lambda m: m.get_type() == "HOME_POSITION",
                lambda: self._send_command_long(
                    mavlink2.MAV_CMD_REQUEST_MESSAGE, [mavlink2.MAVLINK_MSG_ID_HOME_POSITION], 0
                ),
                timeout_s,
                "HOME_POSITION",
            )
        except LinkTimeout:
            return  # keep the default home; missions then use PX4 SITL's origin
        self.home = GeoOrigin(msg.latitude * 1e-7, msg.longitude * 1e-7, msg.altitude * 1e-3)

    def close(self) -> None:
        """Stop the threads and close the link (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        for t in self._threads:
            t.join(timeout=1.0)
        if self.link is not None:
            self.link.close()
        if self._on_close is not None:
            self._on_close()

    def __enter__(self) -> PymavlinkVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ----- threads -----------------------------------------------------------------------------

    def _require_link(self) -> Link:
        if self.link is None:
            raise LinkError(f"{self.url}: not connected (call connect() first)")
        return self.link

    def _heartbeat_loop(self) -> None:
        link = self._require_link()
        while not self._stop.is_set():
            link.send(
                mavlink2.MAVLink_heartbeat_message(
                    px4.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, px4.MAV_STATE_ACTIVE, 3
                )
            )
            self._stop.wait(1.0)

    def _receive_loop(self) -> None:
        link = self._require_link()
        while not self._stop.is_set():
            for msg in link.recv(0.05):
                self._dispatch(msg)

    def _from_autopilot(self, msg: Any) -> bool:
        return (msg.get_srcSystem(), msg.get_srcComponent()) == self.target

    def _dispatch(self, msg: Any) -> None:
        self._message_listeners.publish(msg)
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            self._on_heartbeat(msg)
        if not self._from_autopilot(msg):
            return
        self._count_seq(msg.get_seq())
        if kind == "ODOMETRY":
            self._on_odometry(msg)
        elif kind == "SYS_STATUS":
            self._sys_status = msg
        elif kind == "BATTERY_STATUS":
            self._battery = msg
        elif kind == "STATUSTEXT":
            self._texts.append(msg.text)
        with self._lock:
            waiters = list(self._waiters)
        for w in waiters:
            if w.predicate(msg):
                w.inbox.put(msg)

    def _on_heartbeat(self, msg: Any) -> None:
        if msg.autopilot == mavlink2.MAV_AUTOPILOT_INVALID or msg.type == px4.MAV_TYPE_GCS:
            return
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        if not self._heartbeat_seen():
            if src[1] != px4.AUTOPILOT_COMPONENT_ID:
                return
            self.target = src
        if src != self.target:
            return
        with self._lock:
            self._last_heartbeat_s = time.monotonic()
            self._armed = bool(msg.base_mode & px4.MAV_MODE_FLAG_SAFETY_ARMED)
            if msg.autopilot == px4.MAV_AUTOPILOT_PX4:
                self._mode = px4.decode_custom_mode(int(msg.custom_mode))
            else:
                self._mode = FlightMode.UNKNOWN

    def _count_seq(self, seq: int) -> None:
        now = time.monotonic()
        expected = 1 if self._last_seq is None else (seq - self._last_seq) % 256
        self._last_seq = seq
        if expected == 0:
            return  # duplicate
        with self._lock:
            self._seq_window.append((now, 1, expected))
            while self._seq_window and now - self._seq_window[0][0] > LINK_WINDOW_S:
                self._seq_window.popleft()

    def _on_odometry(self, msg: Any) -> None:
        v = np.array([msg.vx, msg.vy, msg.vz], dtype=float)
        if msg.child_frame_id != mavlink2.MAV_FRAME_BODY_FRD:  # velocity given in NED
            v = quat_to_rotation(np.array(msg.q, dtype=float)).T @ v
        est = estimate_from_wire(
            msg.time_usec * 1e-6,
            np.array([msg.x, msg.y, msg.z], dtype=float),
            np.array(msg.q, dtype=float),
            v,
            np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=float),
        )
        with self._lock:
            tel = Telemetry(est, time.monotonic(), self._armed, self._mode)
            self._latest = tel
        self._subscribers.publish(tel)

    # ----- requests ----------------------------------------------------------------------------

    def _request(
        self,
        predicate: Callable[[Any], bool],
        send: Callable[[], None],
        timeout_s: float,
        what: str,
        retry_s: float = COMMAND_RETRY_S,
    ) -> Any:
        """Send, wait for a message matching ``predicate``; resend every ``retry_s``."""
        self._require_link()
        waiter = _Waiter(predicate)
        with self._lock:
            self._waiters.append(waiter)
        try:
            deadline = time.monotonic() + timeout_s
            while True:
                send()
                wait = min(retry_s, deadline - time.monotonic())
                if wait <= 0:
                    break
                try:
                    return waiter.inbox.get(timeout=wait)
                except queue.Empty:
                    if time.monotonic() >= deadline:
                        break
        finally:
            with self._lock:
                self._waiters.remove(waiter)
        raise LinkTimeout(f"{self.url}: no answer to {what} within {timeout_s:g} s")

    def _send_command_long(self, command: int, params: Sequence[float], confirmation: int) -> None:
        p = [*params, *[0.0] * (7 - len(params))]
        self._require_link().send(
            mavlink2.MAVLink_command_long_message(*self.target, command, confirmation, *p)
        )

    def _command(self, command: int, params: Sequence[float], timeout_s: float) -> None:
        """COMMAND_LONG with retries; raises :class:`CommandDenied` unless ACCEPTED."""
        attempt = [0]

        def send() -> None:
            self._send_command_long(command, params, min(attempt[0], 255))
            attempt[0] += 1

        ack = self._request(
            lambda m: m.get_type() == "COMMAND_ACK" and m.command == command,
            send,
            timeout_s,
            f"command {command}",
        )
        if ack.result == mavlink2.MAV_RESULT_IN_PROGRESS:
            ack = self._request(
                lambda m: (
                    m.get_type() == "COMMAND_ACK"
                    and m.command == command
                    and m.result != mavlink2.MAV_RESULT_IN_PROGRESS
                ),
                lambda: None,
                timeout_s,
                f"command {command}",
                retry_s=timeout_s,
            )
        if ack.result != mavlink2.MAV_RESULT_ACCEPTED:
            reason = self._texts[-1] if self._texts else ""
            name = mavlink2.enums["MAV_CMD"].get(command)
            label = name.name if name is not None else str(command)
            result = mavlink2.enums["MAV_RESULT"].get(ack.result)
            result_name = result.name if result is not None else str(ack.result)
            raise CommandDenied(
                f"{self.url}: {label} refused ({result_name}){': ' + reason if reason else ''}",
                int(ack.result),
            )

    def _wait_state(self, check: Callable[[], bool], timeout_s: float, what: str) -> None:
        wait_for_state(str(self.url), check, timeout_s, what)

    # ----- Vehicle protocol --------------------------------------------------------------------

    def health(self) -> Health:
        now = time.monotonic()
        with self._lock:
            age = now - self._last_heartbeat_s
            armed, mode = self._armed, self._mode
            window = list(self._seq_window)
        sys_status, battery = self._sys_status, self._battery
        received = sum(w[1] for w in window)
        expected = sum(w[2] for w in window)
        quality = received / expected if expected else 0.0
        if age > 3.0:
            quality = 0.0
        prearm = bool(
            sys_status and sys_status.onboard_control_sensors_health & px4.SYS_STATUS_PREARM_CHECK
        )
        battery_v, remaining = math.nan, math.nan
        if battery is not None:
            cells = [v for v in battery.voltages if v != 65535]
            battery_v = sum(cells) / 1000.0 if cells else math.nan
            remaining = (
                battery.battery_remaining / 100.0 if battery.battery_remaining >= 0 else math.nan
            )
        elif sys_status is not None:
            battery_v = sys_status.voltage_battery / 1000.0
            if sys_status.battery_remaining >= 0:
                remaining = sys_status.battery_remaining / 100.0
        sensors_ok = sensors_ok_from_sys_status(sys_status)
        return Health(age, armed, mode, prearm, sensors_ok, battery_v, remaining, min(quality, 1.0))

    def arm(self, timeout_s: float = 3.0) -> None:
        self._command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, [1.0], timeout_s)
        self._wait_state(lambda: self._armed, timeout_s, "armed state")

    def disarm(self, force: bool = False, timeout_s: float = 3.0) -> None:
        params = [0.0, 21196.0] if force else [0.0]
        self._command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, params, timeout_s)
        self._wait_state(lambda: not self._armed, timeout_s, "disarmed state")

    def set_mode(self, mode: FlightMode, timeout_s: float = 3.0) -> None:
        main, sub = px4.mode_to_main_sub(mode)
        self._command(
            mavlink2.MAV_CMD_DO_SET_MODE,
            [float(px4.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)],
            timeout_s,
        )
        self._wait_state(lambda: self._mode == mode, timeout_s, f"mode {mode.value}")

    def send_actuator_controls(self, u: ActuatorInputs) -> None:
        """SET_ACTUATOR_CONTROL_TARGET, group 0 = (roll, pitch, yaw, thrust) = (U2, U3, U4, U1)."""
        if not u.is_finite():
            raise SafetyError(f"actuator controls {u}: not finite; not sent")
        controls = [u.u2, u.u3, u.u4, u.u1, 0.0, 0.0, 0.0, 0.0]
        self._require_link().send(
            mavlink2.MAVLink_set_actuator_control_target_message(
                int(time.monotonic() * 1e6), 0, *self.target, controls
            )
        )

    def latest(self) -> Telemetry | None:
        with self._lock:
            return self._latest

    def subscribe(self, callback: Callable[[Telemetry], None]) -> Callable[[], None]:
        return self._subscribers.add(callback)

    # ----- parameters --------------------------------------------------------------------------

    def _read_param(self, name: str, timeout_s: float) -> Any:
        def send() -> None:
            self._require_link().send(
                mavlink2.MAVLink_param_request_read_message(*self.target, name.encode(), -1)
            )

        return self._request(
            lambda m: m.get_type() == "PARAM_VALUE" and px4.param_id_to_str(m.param_id) == name,
            send,
            timeout_s,
            f"parameter {name}",
        )

    @staticmethod
    def _decode_param(msg: Any) -> float | int:
        if msg.param_type == px4.MAV_PARAM_TYPE_INT32:
            return px4.wire_to_int32(msg.param_value)
        return float(msg.param_value)

    def get_param(self, name: str, timeout_s: float = 3.0) -> float | int:
        return self._decode_param(self._read_param(name, timeout_s))

    def set_param(self, name: str, value: float | int, timeout_s: float = 3.0) -> None:
        deadline = time.monotonic() + timeout_s
        current = self._read_param(name, timeout_s)
        is_int = current.param_type == px4.MAV_PARAM_TYPE_INT32
        if is_int and int(value) != value:
            raise ConfigError(f"parameter {name} is an integer; cannot set {value!r}")
        wire = px4.int32_to_wire(int(value)) if is_int else float(value)
        expected: float | int = int(value) if is_int else float(value)

        def send() -> None:
            self._require_link().send(
                mavlink2.MAVLink_param_set_message(
                    *self.target, name.encode(), wire, current.param_type
                )
            )

        def matches(m: Any) -> bool:
            if m.get_type() != "PARAM_VALUE" or px4.param_id_to_str(m.param_id) != name:
                return False
            got = self._decode_param(m)
            return got == expected or (not is_int and math.isclose(got, expected, rel_tol=1e-6))

        self._request(matches, send, max(deadline - time.monotonic(), 0.5), f"set {name}")

    # ----- missions ----------------------------------------------------------------------------

    def upload_mission(self, items: Sequence[MissionItem], timeout_s: float = 10.0) -> None:
        link = self._require_link()
        wire = to_wire(list(items), self.home)
        mtype = mavlink2.MAV_MISSION_TYPE_MISSION

        def is_reply(m: Any) -> bool:
            return m.get_type() in ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK")

        waiter = _Waiter(is_reply)
        with self._lock:
            self._waiters.append(waiter)
        try:
            self._upload_dialogue(link, waiter, wire, mtype, timeout_s)
        finally:
            with self._lock:
                self._waiters.remove(waiter)

    def _upload_dialogue(
        self, link: Link, waiter: _Waiter, wire: list[WireItem], mtype: int, timeout_s: float
    ) -> None:
        deadline = time.monotonic() + timeout_s
        count_msg = mavlink2.MAVLink_mission_count_message(*self.target, len(wire), mtype)
        link.send(count_msg)
        started = False
        while time.monotonic() < deadline:
            try:
                msg = waiter.inbox.get(timeout=min(1.0, max(deadline - time.monotonic(), 0.01)))
            except queue.Empty:
                if not started:
                    link.send(count_msg)  # the vehicle drives the upload; nudge it if silent
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == mavlink2.MAV_MISSION_ACCEPTED:
                    return
                raise CommandDenied(
                    f"{self.url}: mission upload refused (result {msg.type})", msg.type
                )
            started = True
            if 0 <= msg.seq < len(wire):
                w = wire[msg.seq]
                link.send(
                    mavlink2.MAVLink_mission_item_int_message(
                        *self.target,
                        w.seq,
                        w.frame,
                        w.command,
                        int(w.seq == 0),
                        1,
                        w.param1,
                        0.0,
                        0.0,
                        math.nan,
                        w.x,
                        w.y,
                        w.z,
                        mtype,
                    )  # fmt: skip
                )
        raise LinkTimeout(f"{self.url}: mission upload not acknowledged within {timeout_s:g} s")

    def download_mission(self, timeout_s: float = 10.0) -> list[MissionItem]:
        link = self._require_link()
        deadline = time.monotonic() + timeout_s
        mtype = mavlink2.MAV_MISSION_TYPE_MISSION
        count = self._request(
            lambda m: m.get_type() == "MISSION_COUNT",
            lambda: link.send(mavlink2.MAVLink_mission_request_list_message(*self.target, mtype)),
            timeout_s,
            "MISSION_REQUEST_LIST",
        ).count
        items = [
            self._fetch_item(link, seq, mtype, max(deadline - time.monotonic(), 0.5))
            for seq in range(count)
        ]
        link.send(
            mavlink2.MAVLink_mission_ack_message(*self.target, mavlink2.MAV_MISSION_ACCEPTED, mtype)
        )
        return items

    def _fetch_item(self, link: Link, seq: int, mtype: int, timeout_s: float) -> MissionItem:
        def send() -> None:
            link.send(mavlink2.MAVLink_mission_request_int_message(*self.target, seq, mtype))

        msg = self._request(
            lambda m: m.get_type() == "MISSION_ITEM_INT" and m.seq == seq,
            send,
            timeout_s,
            f"mission item {seq}",
        )
        wire = WireItem(msg.seq, msg.frame, msg.command, msg.param1, msg.x, msg.y, msg.z)
        return from_wire(wire, self.home)

    def clear_mission(self, timeout_s: float = 5.0) -> None:
        link = self._require_link()
        mtype = mavlink2.MAV_MISSION_TYPE_MISSION
        ack = self._request(
            lambda m: m.get_type() == "MISSION_ACK",
            lambda: link.send(mavlink2.MAVLink_mission_clear_all_message(*self.target, mtype)),
            timeout_s,
            "MISSION_CLEAR_ALL",
        )
        if ack.type != mavlink2.MAV_MISSION_ACCEPTED:
            raise CommandDenied(f"{self.url}: mission clear refused (result {ack.type})", ack.type)

    # ----- extras (not in the protocol) --------------------------------------------------------

    def start_mission(self, timeout_s: float = 3.0) -> None:
        """Switch to MISSION (MAV_CMD_MISSION_START) and wait for the heartbeat to show it."""
        self._command(mavlink2.MAV_CMD_MISSION_START, [0.0, 0.0], timeout_s)
        self._wait_state(lambda: self._mode == FlightMode.MISSION, timeout_s, "mode AUTO.MISSION")

    def list_params(self, timeout_s: float = 15.0) -> list[ParamInfo]:
        """Every parameter of the autopilot, in index order (the MAVLink parameter protocol).

        PARAM_REQUEST_LIST, then each index still missing once the burst falls silent is read
        with PARAM_REQUEST_READ (a lossy link loses some PARAM_VALUEs), until all
        ``param_count`` are in or ``timeout_s`` passes (:class:`LinkTimeout` naming how many).
        """
        link = self._require_link()
        got: dict[int, ParamInfo] = {}
        count: list[int] = []
        waiter = _Waiter(lambda m: m.get_type() == "PARAM_VALUE")
        with self._lock:
            self._waiters.append(waiter)
        try:
            deadline = time.monotonic() + timeout_s
            link.send(mavlink2.MAVLink_param_request_list_message(*self.target))
            while time.monotonic() < deadline:
                try:
                    msg = waiter.inbox.get(timeout=PARAM_LIST_IDLE_S)
                except queue.Empty:
                    missing = [i for i in range(count[0]) if i not in got] if count else []
                    if not count:
                        link.send(mavlink2.MAVLink_param_request_list_message(*self.target))
                    for index in missing[:20]:  # a bounded burst of reads per silence
                        link.send(
                            mavlink2.MAVLink_param_request_read_message(*self.target, b"", index)
                        )
                    continue
                if not count:
                    count.append(int(msg.param_count))
                index = int(msg.param_index)
                if 0 <= index < count[0]:
                    name = px4.param_id_to_str(msg.param_id)
                    got[index] = ParamInfo(name, self._decode_param(msg), msg.param_type, index)
                if len(got) >= count[0]:
                    return [got[i] for i in sorted(got)]
        finally:
            with self._lock:
                self._waiters.remove(waiter)
        total = count[0] if count else "?"
        raise LinkTimeout(
            f"{self.url}: parameter list incomplete after {timeout_s:g} s ({len(got)} of {total})"
        )

    def add_message_listener(self, callback: Callable[[Any], None]) -> Callable[[], None]:
        """Call ``callback(msg)`` on the receive thread for every message parsed from the link
        (any sender); returns an unsubscribe function. Keep it cheap: it runs per message."""
        return self._message_listeners.add(callback)

    def actuator_test(self, motor: int, value: float, timeout_s: float) -> None:
        """MAV_CMD_ACTUATOR_TEST (310) for motor ``motor`` (1-based, output function MOTORn):
        ``value`` 0..1 (NaN: stop) for ``timeout_s`` (PX4 caps it at 3 s); raises
        :class:`CommandDenied` when the autopilot refuses (armed, tests disabled, ...)."""
        self._command(
            mavlink2.MAV_CMD_ACTUATOR_TEST, [value, timeout_s, 0.0, 0.0, float(motor)], 3.0
        )

    def status_texts(self) -> list[str]:
        """The last STATUSTEXT messages of the vehicle (newest last)."""
        return list(self._texts)


if TYPE_CHECKING:  # mypy checks that this backend satisfies the Vehicle protocol

    def _satisfies_protocol(vehicle: PymavlinkVehicle) -> Vehicle:
        return vehicle
