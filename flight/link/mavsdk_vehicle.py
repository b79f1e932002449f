"""``MavsdkVehicle``: the :class:`~flight.link.vehicle.Vehicle` protocol over MAVSDK 4.x.

MAVSDK 4 is a ctypes binding to the bundled C library (no gRPC server). Its asyncio API runs on
an event loop in a background thread; the synchronous protocol methods submit coroutines to it and
wait with a bounded timeout. MAVSDK errors are translated at this edge: a ``*Result.TIMEOUT``
becomes :class:`LinkTimeout`, any other refusal :class:`CommandDenied` (``raise ... from err``).

Telemetry samples come from ODOMETRY (MAVSDK ``subscribe_odometry``), HEARTBEAT times from
``mavlink_direct`` (MAVSDK does not expose the heartbeat age). Actuator controls go out through
``mavlink_direct`` from the caller's thread, one SET_ACTUATOR_CONTROL_TARGET per call, and OFFBOARD
is entered with MAV_CMD_DO_SET_MODE: MAVSDK's offboard plugin would send the first setpoint, then
only re-send the last one at 20 Hz (measured here: nothing for 0.3 s, then 20 Hz), capping a 100 Hz
controller at 20 Hz and hiding a hung one from PX4's offboard-loss failsafe. MAVSDK has no MAVLink
2 signing (``docs/facts.md``).
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import contextlib
import json
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Coroutine, Sequence
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from flight.errors import ConfigError, LinkError, LinkTimeout, SafetyError
from flight.link import px4
from flight.link.errors import CommandDenied
from flight.link.geo import PX4_SITL_HOME, GeoOrigin, estimate_from_wire
from flight.link.mission_items import WireItem, from_wire, to_wire
from flight.link.telemetry_common import Subscribers
from flight.link.urls import LinkUrl, parse_url
from flight.link.vehicle import FlightMode, Health, MissionItem, Telemetry, Vehicle
from flight.types import ActuatorInputs

T = TypeVar("T")

MAVSDK_MODES: dict[str, FlightMode] = {
    "HOLD": FlightMode.HOLD,
    "MISSION": FlightMode.MISSION,
    "RETURN_TO_LAUNCH": FlightMode.RTL,
    "LAND": FlightMode.LAND,
    "TAKEOFF": FlightMode.TAKEOFF,
    "OFFBOARD": FlightMode.OFFBOARD,
    "MANUAL": FlightMode.MANUAL,
    "ALTCTL": FlightMode.ALTCTL,
    "POSCTL": FlightMode.POSCTL,
    "STABILIZED": FlightMode.STABILIZED,
}
"""MAVSDK telemetry FlightMode names -> ours (others are UNKNOWN)."""
RATE_WINDOW_S = 1.0


def _translate(err: Exception, what: str) -> LinkError:
    """A MAVSDK error as ours: TIMEOUT -> LinkTimeout, everything else -> CommandDenied."""
    result = getattr(err, "result", None)
    name = getattr(result, "name", str(result))
    if "TIMEOUT" in str(name).upper():
        return LinkTimeout(f"{what}: no answer from the vehicle (MAVSDK {name})")
    return CommandDenied(f"{what}: refused (MAVSDK {name})", int(getattr(result, "value", -1)))


class MavsdkVehicle:
    """A vehicle reached through MAVSDK (``open_vehicle(url, backend="mavsdk")``).

    Parameters
    ----------
    url:
        Link URL (ours, converted to MAVSDK's ``udpin://`` style).
    signing_key:
        Must be None: MAVSDK has no MAVLink 2 signing.
    telemetry_hz:
        ODOMETRY rate asked of the vehicle (MAVSDK ``set_rate_odometry``).
    on_close:
        Called once after MAVSDK is destroyed.
    """

    backend = "mavsdk"

    def __init__(
        self,
        url: str | LinkUrl,
        *,
        signing_key: bytes | None = None,
        telemetry_hz: float = 100.0,
        on_close: Callable[[], None] | None = None,
    ) -> None:
        if signing_key is not None:
            raise ConfigError(
                "backend mavsdk: MAVSDK has no MAVLink 2 signing; use backend pymavlink"
            )
        self._url = parse_url(url) if isinstance(url, str) else url
        self.url = str(self._url)
        self._telemetry_hz = float(telemetry_hz)
        self._on_close = on_close
        self.home = PX4_SITL_HOME
        self._lock = threading.Lock()
        self._subscribers: Subscribers[Telemetry] = Subscribers()
        self._loop = asyncio.new_event_loop()
        self._thread = threading.Thread(target=self._loop.run_forever, daemon=True, name="mavsdk")
        self._thread.start()
        self._mavsdk: Any = None
        self._system: Any = None
        self._plugins: dict[str, Any] = {}
        self._tasks: list[asyncio.Task[Any]] = []
        self._latest: Telemetry | None = None
        self._armed = False
        self._mode = FlightMode.UNKNOWN
        self._health: Any = None
        self._battery: Any = None
        self._last_heartbeat_s = -math.inf
        self._odometry_times: deque[float] = deque()
        self._param_is_int: dict[str, bool] = {}
        self._texts: deque[str] = deque(maxlen=20)
        self._connected = False
        self._closed = False

    # ----- plumbing ----------------------------------------------------------------------------

    def _run(self, coro: Coroutine[Any, Any, T], timeout_s: float, what: str) -> T:
        """Run ``coro`` on the MAVSDK loop; MAVSDK errors translated, bounded by ``timeout_s``."""
        from mavsdk.asyncio import MavsdkError

        if self._closed:
            raise LinkError(f"{self.url}: vehicle closed")
        future = asyncio.run_coroutine_threadsafe(coro, self._loop)
        try:
            return future.result(timeout=timeout_s)
        except concurrent.futures.TimeoutError as err:
            future.cancel()
            raise LinkTimeout(f"{self.url}: {what}: no answer within {timeout_s:g} s") from err
        except MavsdkError as err:
            raise _translate(err, f"{self.url}: {what}") from err

    def _plugin(self, name: str) -> Any:
        if self._system is None:
            raise LinkError(f"{self.url}: not connected (call connect() first)")
        return self._plugins[name]

    # ----- lifecycle ---------------------------------------------------------------------------

    def connect(self, timeout_s: float = 10.0) -> None:
        if self._connected:
            return
        deadline = time.monotonic() + timeout_s
        self._run(self._connect(timeout_s), timeout_s + 2.0, "connect")
        left = max(deadline - time.monotonic(), 1.0)
        telemetry = self._plugin("telemetry")
        # refused or unanswered (a signed vehicle): it keeps its own rate, telemetry still flows
        with contextlib.suppress(LinkError):
            self._run(
                telemetry.set_rate_odometry(self._telemetry_hz), min(left, 3.0), "odometry rate"
            )
        self._fetch_home(min(left, 2.5))
        self._connected = True

    async def _connect(self, timeout_s: float) -> None:
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync
        from mavsdk.asyncio.plugins.param import ParamAsync
        from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

        if self._mavsdk is None:
            config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
            self._mavsdk = Mavsdk(config)
            try:
                await self._mavsdk.add_any_connection(self._url.mavsdk_url())
            except Exception as err:  # noqa: BLE001 - MavsdkConnectionError and ctypes errors
                raise LinkError(f"{self.url}: MAVSDK cannot open the connection ({err})") from err
        system = await self._mavsdk.first_autopilot(timeout_s=timeout_s)
        if system is None:
            raise LinkTimeout(f"{self.url}: no autopilot heartbeat within {timeout_s:g} s")
        self._system = system
        self._plugins = {
            "telemetry": TelemetryAsync(system),
            "action": ActionAsync(system),
            "offboard": OffboardAsync(system),
            "param": ParamAsync(system),
            "mission_raw": MissionRawAsync(system),
            "direct": MavlinkDirectAsync(system),
        }
        self._last_heartbeat_s = time.monotonic()
        tel = self._plugins["telemetry"]
        watchers: list[Coroutine[Any, Any, None]] = [
            self._watch(tel.subscribe_odometry(), self._on_odometry),
            self._watch(tel.subscribe_armed(), self._on_armed),
            self._watch(tel.subscribe_flight_mode(), self._on_mode),
            self._watch(tel.subscribe_health(), self._on_health),
            self._watch(tel.subscribe_battery(), self._on_battery),
            self._watch(self._plugins["direct"].subscribe_message("HEARTBEAT"), self._on_heartbeat),
            self._watch(tel.subscribe_status_text(), self._on_status_text),
        ]
        self._tasks = [asyncio.ensure_future(w) for w in watchers]
        # subscriptions report changes; read the current values once
        for getter, handler in (
            (tel.armed, self._on_armed),
            (tel.flight_mode, self._on_mode),
            (tel.health, self._on_health),
            (tel.battery, self._on_battery),
        ):
            with contextlib.suppress(asyncio.TimeoutError):
                handler(await asyncio.wait_for(getter(), timeout=2.0))

    @staticmethod
    async def _watch(stream: Any, handler: Callable[[Any], None]) -> None:
        async for item in stream:
            handler(item)

    def _fetch_home(self, timeout_s: float) -> None:
        try:
            home = self._run(self._plugin("telemetry").home(), timeout_s, "home position")
        except (LinkError, ValueError):
            return  # keep PX4 SITL's default origin
        if all(
            math.isfinite(v)
            for v in (home.latitude_deg, home.longitude_deg, home.absolute_altitude_m)
        ):
            self.home = GeoOrigin(home.latitude_deg, home.longitude_deg, home.absolute_altitude_m)

    def close(self) -> None:
        if self._closed:
            return

        async def shutdown() -> None:
            for task in self._tasks:
                task.cancel()
            await asyncio.gather(*self._tasks, return_exceptions=True)
            if self._mavsdk is not None:
                self._mavsdk.destroy()

        with contextlib.suppress(concurrent.futures.TimeoutError, RuntimeError):
            asyncio.run_coroutine_threadsafe(shutdown(), self._loop).result(timeout=5.0)
        self._closed = True
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=2.0)
        if self._on_close is not None:
            self._on_close()

    def __enter__(self) -> MavsdkVehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ----- telemetry handlers (on the loop thread) ---------------------------------------------

    def _on_heartbeat(self, msg: Any) -> None:
        if (msg.system_id, msg.component_id) != (1, px4.AUTOPILOT_COMPONENT_ID):
            try:
                fields = json.loads(msg.fields_json)
            except ValueError:
                return
            if fields.get("autopilot") in (None, 8) or msg.component_id != 1:
                return
        with self._lock:
            self._last_heartbeat_s = time.monotonic()

    def _on_odometry(self, odo: Any) -> None:
        w = odo.angular_velocity_body
        est = estimate_from_wire(  # PX4 reports frame P; convert to J at this edge
            odo.time_usec * 1e-6,
            np.array([odo.position_body.x_m, odo.position_body.y_m, odo.position_body.z_m]),
            np.array([odo.q.w, odo.q.x, odo.q.y, odo.q.z], dtype=float),
            np.array([odo.velocity_body.x_m_s, odo.velocity_body.y_m_s, odo.velocity_body.z_m_s]),
            np.array([w.roll_rad_s, w.pitch_rad_s, w.yaw_rad_s], dtype=float),
        )
        now = time.monotonic()
        with self._lock:
            tel = Telemetry(est, now, self._armed, self._mode)
            self._latest = tel
            self._odometry_times.append(now)
            while self._odometry_times and now - self._odometry_times[0] > RATE_WINDOW_S:
                self._odometry_times.popleft()
        self._subscribers.publish(tel)

    def _on_armed(self, armed: bool) -> None:
        with self._lock:
            self._armed = bool(armed)

    def _on_mode(self, mode: Any) -> None:
        with self._lock:
            self._mode = MAVSDK_MODES.get(getattr(mode, "name", ""), FlightMode.UNKNOWN)

    def _on_status_text(self, status: Any) -> None:
        self._texts.append(str(status.text))

    def _on_health(self, health: Any) -> None:
        self._health = health

    def _on_battery(self, battery: Any) -> None:
        self._battery = battery

    # ----- Vehicle protocol --------------------------------------------------------------------

    def health(self) -> Health:
        now = time.monotonic()
        with self._lock:
            age = now - self._last_heartbeat_s
            armed, mode = self._armed, self._mode
            n = len(self._odometry_times)
        h, b = self._health, self._battery
        prearm = bool(h is not None and h.is_armable)
        sensors = bool(
            h is not None
            and h.is_gyrometer_calibration_ok
            and h.is_accelerometer_calibration_ok
            and h.is_local_position_ok
        )
        voltage = float(b.voltage_v) if b is not None else math.nan
        remaining = float(b.remaining_percent) / 100.0 if b is not None else math.nan
        quality = min(n / (self._telemetry_hz * RATE_WINDOW_S), 1.0) if age < 3.0 else 0.0
        return Health(age, armed, mode, prearm, sensors, voltage, remaining, quality)

    def _wait_state(self, check: Callable[[], bool], timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not check():
            if time.monotonic() > deadline:
                raise LinkTimeout(f"{self.url}: {what} not reported within {timeout_s:g} s")
            time.sleep(0.005)

    def arm(self, timeout_s: float = 3.0) -> None:
        self._run(self._plugin("action").arm(), timeout_s, "arm")
        self._wait_state(lambda: self._armed, timeout_s, "armed state")

    def disarm(self, force: bool = False, timeout_s: float = 3.0) -> None:
        action = self._plugin("action")
        if force:
            self._command_long(
                400, [0.0, 21196.0], timeout_s, "forced disarm"
            )  # MAVSDK's kill() would also stop a flying vehicle's motors; this is disarm
        else:
            self._run(action.disarm(), timeout_s, "disarm")
        self._wait_state(lambda: not self._armed, timeout_s, "disarmed state")

    def _command_long(
        self, command: int, params: Sequence[float], timeout_s: float, what: str
    ) -> None:
        from mavsdk.plugins.mavlink_direct import MavlinkMessage

        fields: dict[str, float] = {
            "target_system": 1,
            "target_component": 1,
            "command": command,
            "confirmation": 0,
        }
        p = [*params, *[0.0] * (7 - len(params))]
        fields.update({f"param{i + 1}": float(v) for i, v in enumerate(p)})
        msg = MavlinkMessage(
            message_name="COMMAND_LONG",
            system_id=0,
            component_id=0,
            target_system_id=1,
            target_component_id=1,
            fields_json=json.dumps(fields),
        )
        ack = self._run(self._plugin("direct").send_command(msg), timeout_s + 1.0, what)
        try:
            result = int(json.loads(ack.fields_json).get("result", -1))
        except (ValueError, AttributeError) as err:
            raise LinkTimeout(f"{self.url}: {what}: no COMMAND_ACK") from err
        if result != 0:
            raise CommandDenied(f"{self.url}: {what} refused (MAV_RESULT {result})", result)

    def set_mode(self, mode: FlightMode, timeout_s: float = 3.0) -> None:
        action = self._plugin("action")
        what = f"mode {mode.value}"
        if mode == FlightMode.HOLD:
            self._run(action.hold(), timeout_s, what)
        elif mode == FlightMode.LAND:
            self._run(action.land(), timeout_s, what)
        elif mode == FlightMode.RTL:
            self._run(action.return_to_launch(), timeout_s, what)
        elif mode == FlightMode.TAKEOFF:
            self._run(action.takeoff(), timeout_s, what)
        elif mode == FlightMode.MISSION:
            self._run(self._plugin("mission_raw").start_mission(), timeout_s, what)
        else:
            main, sub = px4.mode_to_main_sub(mode)
            self._command_long(176, [1.0, float(main), float(sub)], timeout_s, what)
        self._wait_state(lambda: self._mode == mode, timeout_s, what)

    def send_actuator_controls(self, u: ActuatorInputs) -> None:
        """SET_ACTUATOR_CONTROL_TARGET, group 0 = (roll, pitch, yaw, thrust) = (U2, U3, U4, U1).

        Sent through ``mavlink_direct`` from the caller's thread, one message per call: MAVSDK's
        offboard ``set_actuator_control`` sends the first setpoint and then only re-sends the last
        one at 20 Hz, which would cap a 100 Hz controller at 20 Hz and hide a hung one.
        """
        from mavsdk.plugins.mavlink_direct import MavlinkMessage

        if not u.is_finite():
            raise SafetyError(f"actuator controls {u}: not finite; not sent")
        fields = {
            "time_usec": int(time.monotonic() * 1e6),
            "group_mlx": 0,
            "target_system": 1,
            "target_component": 1,
            "controls": [u.u2, u.u3, u.u4, u.u1, 0.0, 0.0, 0.0, 0.0],
        }
        msg = MavlinkMessage("SET_ACTUATOR_CONTROL_TARGET", 0, 0, 1, 1, json.dumps(fields))
        direct = self._plugin("direct")._plugin  # the blocking C call, from this thread
        try:
            direct.send_message(msg)
        except Exception as err:  # noqa: BLE001 - MavlinkDirectError, ctypes errors
            raise _translate(err, f"{self.url}: actuator controls") from err

    def latest(self) -> Telemetry | None:
        with self._lock:
            return self._latest

    def subscribe(self, callback: Callable[[Telemetry], None]) -> Callable[[], None]:
        return self._subscribers.add(callback)

    # ----- parameters --------------------------------------------------------------------------

    def _param_type(self, name: str, timeout_s: float) -> tuple[bool, float | int]:
        """(is_int, value) of ``name``: int first, float when MAVSDK reports the wrong type."""
        param = self._plugin("param")
        known = self._param_is_int.get(name)
        if known is not False:
            try:
                value = self._run(param.get_param_int(name), timeout_s, f"parameter {name}")
                self._param_is_int[name] = True
                return True, int(value)
            except CommandDenied as err:
                if known:
                    raise
                del err
        value = self._run(param.get_param_float(name), timeout_s, f"parameter {name}")
        self._param_is_int[name] = False
        return False, float(value)

    def get_param(self, name: str, timeout_s: float = 3.0) -> float | int:
        return self._param_type(name, timeout_s)[1]

    def set_param(self, name: str, value: float | int, timeout_s: float = 3.0) -> None:
        is_int, _ = self._param_type(name, timeout_s)
        param = self._plugin("param")
        if is_int:
            if int(value) != value:
                raise ConfigError(f"parameter {name} is an integer; cannot set {value!r}")
            self._run(param.set_param_int(name, int(value)), timeout_s, f"set {name}")
        else:
            self._run(param.set_param_float(name, float(value)), timeout_s, f"set {name}")

    # ----- missions ----------------------------------------------------------------------------

    def upload_mission(self, items: Sequence[MissionItem], timeout_s: float = 10.0) -> None:
        from mavsdk.plugins.mission_raw import MissionItem as RawItem

        raw = [
            RawItem(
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
                0,
            )  # fmt: skip
            for w in to_wire(list(items), self.home)
        ]
        self._run(self._plugin("mission_raw").upload_mission(raw), timeout_s, "mission upload")

    def download_mission(self, timeout_s: float = 10.0) -> list[MissionItem]:
        raw = self._run(
            self._plugin("mission_raw").download_mission(), timeout_s, "mission download"
        )
        return [
            from_wire(WireItem(r.seq, r.frame, r.command, r.param1, r.x, r.y, r.z), self.home)
            for r in raw
        ]

    def clear_mission(self, timeout_s: float = 5.0) -> None:
        self._run(self._plugin("mission_raw").clear_mission(), timeout_s, "mission clear")

    # ----- extras (not in the protocol; the pymavlink backend has them too) --------------------

    def start_mission(self, timeout_s: float = 3.0) -> None:
        """Switch to MISSION and wait for the heartbeat to show it."""
        self.set_mode(FlightMode.MISSION, timeout_s)

    def status_texts(self) -> list[str]:
        """The last STATUSTEXT messages of the vehicle (newest last)."""
        return list(self._texts)


if TYPE_CHECKING:  # mypy checks that this backend satisfies the Vehicle protocol

    def _satisfies_protocol(vehicle: MavsdkVehicle) -> Vehicle:
        return vehicle
