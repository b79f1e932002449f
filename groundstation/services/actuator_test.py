"""The actuator (motor) test on a stand: interlocks, a time limit, and a stop anyone may press.

A test spins one motor or all four at a fixed command for at most ``max_duration_s`` (default
:data:`MAX_DURATION_S`) through the backend's ``actuator_test`` (MAV_CMD_ACTUATOR_TEST, 310, over
MAVLink; PX4's VehicleCommand 310 over DDS). Each command carries a timeout of at most
:data:`COMMAND_TIMEOUT_S` and is re-sent every :data:`RESEND_S` while the test lasts (PX4 holds a
test only as long as its last command's timeout, at most 3 s), so a station that stops
sending leaves the motors spinning for at most 1.5 s. Starting it is refused unless:

- the browser holds control (:class:`~groundstation.services.session.ControlSession`);
- the operator confirmed that the propellers are off;
- the vehicle is on a stand: the session's stand (``qrbp gcs --stand NAME``, for the embedded
  simulated vehicle and a vehicle reached by URL alike; ``free`` means free flight) is not
  ``free`` (``docs/groundstation-tools.md``). The simulated PX4 checks its own stand too and
  denies the command in free flight; a real PX4 has no notion of a stand, so the session's
  declaration is the interlock there;
- the vehicle reports disarmed, and no test is already running;
- value 0..1, duration above 0 and at most ``max_duration_s``, motors among 1..4.

It ends by itself: the holding thread sends the stop (value NaN, timeout 0, per motor) when the
duration is up, and the vehicle stops at the last command's timeout even if that stop is lost. :meth:`stop` needs
no control (any browser, like the emergency stop) and always sends the stop.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from flight.errors import ConfigError, LinkError
from groundstation.services.connection import VehicleConnection
from groundstation.services.errors import ActionRefused
from groundstation.services.notifications import NotificationCenter
from groundstation.services.session import ControlSession

MAX_DURATION_S = 3.0
"""Longest test the page offers by default (PX4's own cap for one command, ``docs/facts.md``)."""
COMMAND_TIMEOUT_S = 1.5
"""Timeout of each command: how long the vehicle goes on if the station falls silent."""
RESEND_S = 1.0
"""The commands are re-sent this often while a test lasts."""
N_MOTORS = 4
REASON_WAIT_S = 0.5
"""How long a refusal waits for the vehicle's STATUSTEXT that names its reason."""


@dataclass(frozen=True, slots=True)
class ActuatorTestRequest:
    motors: tuple[int, ...]  # 1-based
    value: float  # 0..1
    duration_s: float
    propellers_off: bool


@dataclass(frozen=True, slots=True)
class ActuatorTestStatus:
    running: bool
    motors: tuple[int, ...]
    value: float
    remaining_s: float
    last: str  # what happened last, for the page

    def describe(self) -> str:
        if self.running:
            which = ", ".join(str(m) for m in self.motors)
            return (
                f"**RUNNING**: motor(s) {which} at {self.value:.2f}, {self.remaining_s:.1f} s left"
            )
        return f"Idle. {self.last}" if self.last else "Idle."


def motors_from_choice(choice: str) -> tuple[int, ...]:
    """``all`` or a motor number as shown in the page -> 1-based motor numbers."""
    if choice.strip().lower() == "all":
        return tuple(range(1, N_MOTORS + 1))
    try:
        motor = int(choice)
    except ValueError:
        raise ConfigError(f"motor {choice!r}: expected 'all' or 1..{N_MOTORS}") from None
    return (motor,)


class ActuatorTestService:
    """Start (holder of control only) and stop (anyone) the motor test; thread-safe."""

    def __init__(
        self,
        connection: VehicleConnection,
        session: ControlSession,
        notices: NotificationCenter,
        clock: Callable[[], float] = time.monotonic,
        max_duration_s: float = MAX_DURATION_S,
    ) -> None:
        self.max_duration_s = max_duration_s
        self.connection = connection
        self.session = session
        self.notices = notices
        self._clock = clock
        self._lock = threading.Lock()
        self._running: ActuatorTestRequest | None = None
        self._until_s = 0.0
        self._generation = 0
        self._wake = threading.Event()
        self._last = ""

    # ---------------------------------------------------------------- checks
    def check(self, client_id: int, request: ActuatorTestRequest) -> Any:
        """Every interlock, in order; returns the vehicle, or raises with a one-line reason."""
        self.session.require(client_id, "actuator test")
        if not request.propellers_off:
            raise ActionRefused(
                "'actuator test' refused: confirm that the propellers are off first"
            )
        stand = self.connection.stand
        if stand == "free":
            raise ActionRefused(
                "'actuator test' refused: the vehicle is in free flight (stand: free); "
                "it runs only on a stand (qrbp gcs --stand NAME)"
            )
        vehicle = self.connection.vehicle  # ActionRefused when not connected
        if not hasattr(vehicle, "actuator_test"):
            backend = getattr(vehicle, "backend", type(vehicle).__name__)
            raise ActionRefused(f"'actuator test' refused: not supported by the {backend} backend")
        try:
            armed = vehicle.health().armed
        except LinkError as err:
            raise ActionRefused(f"'actuator test' refused: {err}") from None
        if armed:
            raise ActionRefused("'actuator test' refused: the vehicle is armed; disarm first")
        if self.status().running:
            raise ActionRefused("'actuator test' refused: a test is running; stop it first")
        if not request.motors or any(not 1 <= m <= N_MOTORS for m in request.motors):
            raise ConfigError(f"motors {list(request.motors)}: expected 1..{N_MOTORS}")
        if not (math.isfinite(request.value) and 0.0 <= request.value <= 1.0):
            raise ConfigError(f"value {request.value!r}: expected 0..1")
        if not (
            math.isfinite(request.duration_s) and 0.0 < request.duration_s <= self.max_duration_s
        ):
            raise ConfigError(
                f"duration {request.duration_s!r} s: expected more than 0 and at most "
                f"{self.max_duration_s:g} s"
            )
        return vehicle

    # ---------------------------------------------------------------- start / stop
    def start(self, client_id: int, request: ActuatorTestRequest) -> None:
        vehicle = self.check(client_id, request)
        texts_before = _texts(vehicle)
        sent: list[int] = []
        first_timeout = min(request.duration_s, COMMAND_TIMEOUT_S)
        try:
            for motor in request.motors:
                vehicle.actuator_test(motor, request.value, first_timeout)
                sent.append(motor)
        except LinkError as err:
            self._send_stop(vehicle, sent)
            reason = _new_text(vehicle, texts_before)
            self._set_last(f"Refused by the vehicle: {reason or err}")
            raise ActionRefused(
                f"'actuator test' refused by the vehicle: {reason or err}"
            ) from None
        with self._lock:
            self._generation += 1
            generation = self._generation
            self._running = request
            self._until_s = self._clock() + request.duration_s
            self._last = ""
            self._wake = wake = threading.Event()
        threading.Thread(
            target=self._hold, args=(generation, request, vehicle, wake), daemon=True,
            name="actuator-test",
        ).start()  # fmt: skip
        which = ", ".join(str(m) for m in request.motors)
        self.notices.warning(
            "Actuator test",
            f"motor(s) {which} at {request.value:.2f} for {request.duration_s:g} s "
            f"(browser #{client_id})",
        )

    def _remaining(self, generation: int) -> float | None:
        """Seconds left of test ``generation`` (None: stopped or replaced)."""
        with self._lock:
            if generation != self._generation or self._running is None:
                return None
            return self._until_s - self._clock()

    def _hold(
        self, generation: int, request: ActuatorTestRequest, vehicle: Any, wake: threading.Event
    ) -> None:
        """Re-send the commands every RESEND_S until the duration is up, then stop."""
        while True:
            left = self._remaining(generation)
            if left is None:
                return  # stopped: stop() sent the stop
            if left <= 0:
                break
            if wake.wait(min(RESEND_S, left)):
                return
            left = self._remaining(generation)
            if left is None:
                return
            if left <= 0:
                break
            try:
                for motor in request.motors:
                    vehicle.actuator_test(motor, request.value, min(left, COMMAND_TIMEOUT_S))
            except LinkError as err:
                with self._lock:
                    if generation == self._generation:
                        self._running = None
                self._send_stop(vehicle, request.motors)
                self._set_last(f"Ended: the vehicle stopped accepting the test ({err}).")
                return
        self._time_out(generation)

    def stop(self, client_id: int | None = None) -> None:
        """Stop now (any browser, no control needed); always sends the stop to every motor."""
        with self._lock:
            was = self._running
            self._running = None
            self._generation += 1
            self._wake.set()
        with contextlib.suppress(ActionRefused):
            self._send_stop(self.connection.vehicle, range(1, N_MOTORS + 1))
        who = f"browser #{client_id}" if client_id is not None else "the station"
        if was is not None:
            self._set_last(f"Stopped by {who}.")
            self.notices.info("Actuator test", f"stopped by {who}")

    def _time_out(self, generation: int) -> None:
        with self._lock:
            if generation != self._generation or self._running is None:
                return  # stopped (or restarted) meanwhile
            request = self._running
            self._running = None
        with contextlib.suppress(ActionRefused):
            self._send_stop(self.connection.vehicle, request.motors)
        self._set_last(f"Timed out after {request.duration_s:g} s; motors stopped.")

    def _send_stop(self, vehicle: Any, motors: Sequence[int] | range) -> None:
        for motor in motors:
            with contextlib.suppress(LinkError):
                vehicle.actuator_test(motor, math.nan, 0.0)

    def _set_last(self, text: str) -> None:
        with self._lock:
            self._last = text

    def status(self) -> ActuatorTestStatus:
        with self._lock:
            r, until, last = self._running, self._until_s, self._last
        if r is None:
            return ActuatorTestStatus(False, (), 0.0, 0.0, last)
        return ActuatorTestStatus(True, r.motors, r.value, max(until - self._clock(), 0.0), last)


def _texts(vehicle: Any) -> list[str]:
    fn = getattr(vehicle, "status_texts", None)
    return list(fn()) if callable(fn) else []


def _new_text(vehicle: Any, before: list[str]) -> str:
    """The vehicle's newest STATUSTEXT since ``before`` (PX4 sends the reason beside the ack)."""
    deadline = time.monotonic() + REASON_WAIT_S
    while time.monotonic() < deadline:
        now = _texts(vehicle)
        if now != before and now:
            return now[-1]
        time.sleep(0.02)
    return ""
