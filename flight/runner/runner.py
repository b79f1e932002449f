"""The real-time controller runner: read telemetry, step the controller, send U1..U4, log.

Usage (the CLI ``qrbp fly`` and the ground station drive it the same way)::

    runner = ControllerRunner(vehicle, controller, trajectory, recorder=rec, rate_hz=100)
    runner.check()        # IDLE -> CHECKED: link, health, pre-arm, telemetry valid
    runner.arm()          # CHECKED -> ARMED: only on an explicit user request
    runner.start()        # streams zero setpoints (> 2 Hz, PX4 needs it), OFFBOARD, flies
    result = runner.wait()

``hold()``, ``land()`` and ``stop()`` are thread-safe (button callbacks). Every way out of a flight
(end of trajectory, ``land``, ``stop``, watchdog abort, lost link, exception, Ctrl-C) passes the
same ``finally``: outputs are blocked to zero and sent as zero, then the vehicle is disarmed. A
guard thread does the same if the loop itself hangs (a controller stuck in ``update``), because
MAVSDK-style setpoint re-sending would hide a hung loop from PX4 (docs/facts.md).
"""

from __future__ import annotations

import contextlib
import enum
import os
import sys
import threading
import time
from array import array
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from flight.errors import LinkError, QrbpError, SafetyError
from flight.link.vehicle import FlightMode, Telemetry, Vehicle
from flight.runner.pacing import LockstepPacer, Pacer, Tick, WallPacer
from flight.runner.states import RunnerState, Termination, can_transition
from flight.runner.ticklog import RecorderLike, TickLogger, TickRecord
from flight.runner.timing import Clock, TimingStats
from flight.runner.watchdog import (
    TickObservation,
    Verdict,
    WatchdogConfig,
    WatchdogState,
    assess,
    invalid_reason,
)
from flight.types import ActuatorInputs, FlightController, Setpoint, StateEstimate, Trajectory


@dataclass(frozen=True, slots=True)
class LandingConfig:
    """How a flight ends: descend to the start height, then ramp the outputs to zero.

    ``descent_m_s`` is the thesis's 0.5 m/s (Ch. 5); the ramp starts when the reference reaches the
    ground or the estimate is within ``ground_tol_m`` of it; the outputs go linearly to zero in
    ``ramp_s`` while the controller still tracks the ground point.
    """

    descent_m_s: float = 0.5
    ramp_s: float = 1.0
    ground_tol_m: float = 0.05


@dataclass(frozen=True, slots=True)
class StartConfig:
    """Pre-offboard streaming and mode-switch checks.

    PX4 refuses OFFBOARD unless setpoints arrive faster than 2 Hz; ``preroll_s`` of zero-thrust
    actuator controls at the loop rate precede the request. The vehicle's reported mode may lag
    the acknowledgement by one heartbeat; leaving OFFBOARD for longer than ``mode_grace_s`` ends
    the flight. The flight area is the box spanned by the trajectory (relative to the start point)
    grown by ``fence_margin_m`` on every side; leaving it aborts. (A tracking-error limit would
    abort the thesis's own 6 m step of the forward flight, whose error is the step itself.)
    """

    preroll_s: float = 0.5
    mode_timeout_s: float = 3.0
    mode_grace_s: float = 1.5
    fence_margin_m: float = 3.0


@dataclass(frozen=True, slots=True)
class RunnerStatus:
    """Snapshot for a UI: where the runner is and why."""

    state: RunnerState
    t_s: float
    last_lateness_s: float
    n_ticks: int
    verdict: str
    reason: str
    termination: Termination | None


@dataclass(frozen=True)
class RunResult:
    """What a finished run returns: why it ended, the ticks kept, timing statistics.

    ``ticks`` are the newest ``max_history_ticks`` of the run (all of a thesis-length flight);
    ``n_ticks`` counts every tick, and ``timing`` and ``wall_s`` cover all of them. The flight
    log has every tick whatever the cap.
    """

    termination: Termination
    reason: str
    state: RunnerState
    ticks: tuple[TickRecord, ...]
    timing: TimingStats
    wall_s: float
    outputs_zeroed: bool
    disarmed: bool
    errors: tuple[str, ...] = field(default_factory=tuple)
    origin_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    n_ticks: int = 0

    @property
    def ticks_dropped(self) -> int:
        """Ticks older than the kept window (0 unless the run outlasted the history cap)."""
        return max(0, self.n_ticks - len(self.ticks))

    @property
    def success(self) -> bool:
        return self.termination.success and self.disarmed


class _Phase(enum.Enum):
    TRAJECTORY = "trajectory"
    HOLD = "hold"
    DESCENT = "descent"
    RAMP = "ramp"


@dataclass(frozen=True, slots=True)
class _Reference:
    """The active reference source (immutable; replaced on hold/land)."""

    phase: _Phase
    t_start_s: float = 0.0
    pos_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    yaw_rad: float = 0.0
    descent_s: float = 0.0
    attitude_cmd_rad: tuple[float, float, float] | None = None
    """Kept from the trajectory (fixture protocols command the attitude, not the position)."""


class _Abort(Exception):
    def __init__(self, termination: Termination, reason: str):
        super().__init__(reason)
        self.termination = termination
        self.reason = reason


DEFAULT_MAX_HISTORY_TICKS = 30_000
"""Tick records a runner keeps in memory: 5 min at 100 Hz (the thesis's flights are 20-30 s)."""


class ControllerRunner:
    """Flies ``controller`` along ``trajectory`` on ``vehicle``; see the module docstring.

    Parameters
    ----------
    vehicle
        A connected :class:`flight.link.vehicle.Vehicle`.
    controller
        A :class:`flight.types.FlightController`; stepped once per tick on valid telemetry.
    trajectory
        Reference in NED metres relative to the start point (the position when OFFBOARD starts).
    recorder
        Optional flight log (``flight.log.recorder.Recorder``); every tick is written to it on a
        background thread. The caller opens and closes it.
    rate_hz
        Loop rate (100 Hz as the thesis's controllers; up to 400 Hz tested).
    watchdog
        Thresholds of :mod:`flight.runner.watchdog`.
    clock
        Monotonic clock in seconds; must be the clock of ``Telemetry.received_monotonic_s``.
    lockstep
        Pace the loop by the vehicle's answers instead of the wall clock (simulated vehicle in
        lockstep mode): each command is followed by a wait for the next step's telemetry.
    realtime_priority
        Opt-in: run the loop thread under Linux ``SCHED_FIFO`` at this priority (1..99) so other
        processes cannot delay ticks (needs CAP_SYS_NICE; refused -> an event is logged and the
        loop runs at normal priority). The loop sleeps every tick, so it cannot starve the CPU.
    max_history_ticks
        Tick records kept in memory (the newest; default 5 min at 100 Hz). A record is a few
        kilobytes, so an unbounded hour at 100 Hz would hold gigabytes; the timing statistics
        still cover every tick (two floats each), and the recorder writes every tick.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        controller: FlightController,
        trajectory: Trajectory,
        recorder: RecorderLike | None = None,
        rate_hz: float = 100.0,
        watchdog: WatchdogConfig = WatchdogConfig(),  # noqa: B008 (frozen, immutable)
        clock: Clock = time.monotonic,
        lockstep: bool = False,
        landing: LandingConfig = LandingConfig(),  # noqa: B008
        start: StartConfig = StartConfig(),  # noqa: B008
        realtime_priority: int | None = None,
        max_history_ticks: int = DEFAULT_MAX_HISTORY_TICKS,
    ):
        if not (np.isfinite(rate_hz) and 1.0 <= rate_hz <= 2000.0):
            raise SafetyError(f"runner rate_hz = {rate_hz!r}; expected 1..2000 Hz")
        if max_history_ticks < 1:
            raise SafetyError(f"runner max_history_ticks = {max_history_ticks!r}; expected >= 1")
        self._vehicle = vehicle
        self._controller = controller
        self._trajectory = trajectory
        self._recorder = recorder
        self.rate_hz = float(rate_hz)
        self.watchdog = watchdog
        self.landing = landing
        self.start_cfg = start
        self.lockstep = lockstep
        self.realtime_priority = realtime_priority
        #: why the asked real-time priority was refused (None: not asked, or granted)
        self.realtime_refused: str | None = None
        self._clock = clock
        self._lock = threading.RLock()
        self._send_lock = threading.Lock()
        self._outputs_blocked = False
        self._last_sent = ActuatorInputs.zero()
        self._state = RunnerState.IDLE
        self._reason = ""
        self._verdict = Verdict.OK.name
        self._termination: Termination | None = None
        self._abort_request: _Abort | None = None
        self._hold_request = False
        self._land_request = False
        self._t_s = 0.0
        self._run_t_s = 0.0
        self._run_t0: float | None = None
        self._origin = (0.0, 0.0, 0.0)
        self._last_lateness_s = 0.0
        self._last_tick_end_s = clock()
        self._ticks: deque[TickRecord] = deque(maxlen=int(max_history_ticks))
        self._n_ticks = 0
        self._first_wall_s: float | None = None
        self._lateness_s = array("d")  # every tick's, for the run's timing statistics
        self._compute_s = array("d")  # every stepped tick's controller time
        self._subscribers: list[Callable[[TickRecord], None]] = []
        self._thread: threading.Thread | None = None
        self._result: RunResult | None = None
        self._done = threading.Event()
        self._log = TickLogger(recorder)

    # ------------------------------------------------------------------ public, thread-safe
    @property
    def state(self) -> RunnerState:
        with self._lock:
            return self._state

    def status(self) -> RunnerStatus:
        with self._lock:
            return RunnerStatus(
                state=self._state,
                t_s=self._t_s,
                last_lateness_s=self._last_lateness_s,
                n_ticks=self._n_ticks,
                verdict=self._verdict,
                reason=self._reason,
                termination=self._termination,
            )

    def subscribe(self, callback: Callable[[TickRecord], None]) -> Callable[[], None]:
        """Call ``callback(TickRecord)`` on the loop thread after every tick (keep it short).

        A callback that raises is removed (the flight goes on). Returns an unsubscribe function.
        """
        with self._lock:
            self._subscribers.append(callback)

        def unsubscribe() -> None:
            with self._lock:
                if callback in self._subscribers:
                    self._subscribers.remove(callback)

        return unsubscribe

    def history(self, last_n: int | None = None) -> list[TickRecord]:
        """The tick records so far (the newest ``last_n`` if given)."""
        with self._lock:
            ticks = list(self._ticks)
        return ticks if last_n is None else ticks[-last_n:]

    def check(self, settle_s: float = 3.0) -> None:
        """IDLE -> CHECKED: the vehicle answers, is healthy, disarmed, and its telemetry is valid.

        Right after connecting, health (SYS_STATUS) and telemetry may not have arrived yet, so the
        checks are repeated for up to ``settle_s`` until they pass. Raises :class:`SafetyError`
        naming every failed check.
        """
        with self._lock:
            self._require(RunnerState.CHECKED)
        # telemetry first: right after connecting the vehicle may still be starting up
        tel = self._vehicle.latest() or self._prime_telemetry()
        deadline = self._clock() + settle_s
        while True:
            problems = self._preflight_problems(tel)
            if not problems or self._clock() > deadline:
                break
            time.sleep(0.05)
            tel = self._vehicle.latest() or tel
        if problems:
            raise SafetyError("pre-flight check failed: " + "; ".join(problems))
        assert tel is not None
        self._warm_up(tel.est)
        self._set_state(RunnerState.CHECKED, "pre-flight checks passed")

    def _preflight_problems(self, tel: Telemetry | None) -> list[str]:
        try:
            health = self._vehicle.health()
        except LinkError as err:
            return [f"vehicle link: {err}"]
        problems = []
        if not (health.heartbeat_age_s < 3.0):
            problems.append(f"no heartbeat for {health.heartbeat_age_s:.1f} s")
        if health.armed:
            problems.append("vehicle is already armed (disarm it first)")
        if not health.sensors_ok:
            problems.append("sensors unhealthy (SYS_STATUS)")
        if not health.prearm_ok:
            problems.append("pre-arm checks failing (SYS_STATUS bit 28)")
        if tel is None:
            problems.append("no telemetry received")
        else:
            bad = invalid_reason(self.watchdog, tel.est)
            if bad:
                problems.append(f"invalid telemetry: {bad}")
        return problems

    def _warm_up(self, est: StateEstimate) -> None:
        """One ``update`` before flight, then ``reset`` again at OFFBOARD start.

        The first call of a numba-compiled controller compiles it (hundreds of ms): inside the
        loop that would be a stall the watchdog must abort on. A controller that fails here
        fails before arming.
        """
        sp = self._trajectory.sample(0.0)
        sp = replace(sp, pos_ned_m=np.asarray(sp.pos_ned_m, dtype=float) + est.pos_ned_m)
        try:
            self._controller.reset(est)
            out = self._controller.update(est, sp)
        except Exception as err:  # reported as a failed check, before anything is armed
            raise SafetyError(
                f"pre-flight check failed: controller {type(self._controller).__name__} "
                f"raised {type(err).__name__}: {err}"
            ) from err
        if not out.inputs.is_finite():
            raise SafetyError(
                f"pre-flight check failed: controller output not finite: {out.inputs}"
            )

    def _prime_telemetry(self, timeout_s: float = 10.0) -> Telemetry | None:
        """Wait (bounded) for the first telemetry sample right after connecting.

        In lockstep the simulated vehicle's time (and telemetry) advance only with setpoints
        while disarmed (flight.px4sim.vehicle), so zero actuator controls are sent meanwhile;
        zero inputs to a disarmed vehicle move nothing.
        """
        deadline = self._clock() + timeout_s
        while self._clock() < deadline:
            if self.lockstep:
                self._send(ActuatorInputs.zero())
            time.sleep(0.005)
            tel = self._vehicle.latest()
            if tel is not None:
                return tel
        return None

    def arm(self) -> None:
        """CHECKED -> ARMED. Arming needs this explicit call (``qrbp fly --arm``)."""
        with self._lock:
            self._require(RunnerState.ARMED)
        try:
            self._vehicle.arm()
        except LinkError as err:
            raise SafetyError(f"vehicle refused to arm: {err}") from err
        self._set_state(RunnerState.ARMED, "armed on request")

    def start(self) -> None:
        """ARMED -> STARTING on a background thread; returns at once (see :meth:`wait`)."""
        with self._lock:
            self._require(RunnerState.STARTING)
            self._thread = threading.Thread(target=self._run_safely, name="runner", daemon=True)
            self._set_state_locked(RunnerState.STARTING, "streaming setpoints before OFFBOARD")
        self._thread.start()

    def run(self) -> RunResult:
        """ARMED -> ... on the calling thread (Ctrl-C lands in the loop's ``finally``)."""
        with self._lock:
            self._require(RunnerState.STARTING)
            self._set_state_locked(RunnerState.STARTING, "streaming setpoints before OFFBOARD")
        self._run_safely()
        assert self._result is not None
        return self._result

    def wait(self, timeout_s: float | None = None) -> RunResult | None:
        """The result once the run has ended (None on timeout)."""
        if not self._done.wait(timeout_s):
            return None
        return self._result

    def hold(self) -> None:
        """Hold the current position (RUNNING -> HOLDING); ``land`` or ``stop`` end it."""
        with self._lock:
            if self._state is RunnerState.RUNNING:
                self._hold_request = True

    def land(self) -> None:
        """Descend at ``landing.descent_m_s`` to the start height, ramp down, disarm."""
        with self._lock:
            if self._state.flying or self._state is RunnerState.STARTING:
                self._land_request = True
            elif self._state is RunnerState.ARMED:
                self._abort_request = _Abort(Termination.LANDED_ON_REQUEST, "land before start")
        if self.state is RunnerState.ARMED:
            self._finish_without_loop()

    def stop(self, reason: str = "emergency stop", interrupted: bool = False) -> None:
        """Emergency: outputs to zero at once and disarm (forced), from any state.

        ``interrupted`` marks a Ctrl-C (termination INTERRUPTED instead of STOPPED).
        """
        how = Termination.INTERRUPTED if interrupted else Termination.STOPPED
        with self._lock:
            if self._state.final:
                return
            self._abort_request = _Abort(how, reason)
            loop_alive = self._thread is not None and self._thread.is_alive()
        self._block_outputs()
        if not loop_alive and self.state is not RunnerState.STARTING:
            self._finish_without_loop()

    # ------------------------------------------------------------------ state helpers
    def _require(self, target: RunnerState) -> None:
        if not can_transition(self._state, target):
            hint = ""
            if target is RunnerState.STARTING and self._state is RunnerState.CHECKED:
                hint = " (arm first: qrbp fly --arm)"
            raise SafetyError(f"runner is {self._state.value}; cannot go to {target.value}{hint}")

    def _set_state(self, state: RunnerState, reason: str) -> None:
        with self._lock:
            self._set_state_locked(state, reason)

    def _set_state_locked(self, state: RunnerState, reason: str) -> None:
        if not can_transition(self._state, state) and state is not self._state:
            raise SafetyError(f"runner cannot go from {self._state.value} to {state.value}")
        self._state = state
        self._reason = reason
        self._log.event(self._run_t_s, "info", f"{state.value}: {reason}")

    # ------------------------------------------------------------------ outputs
    def _send(self, u: ActuatorInputs) -> None:
        with self._send_lock:
            u = ActuatorInputs.zero() if self._outputs_blocked else u
            self._vehicle.send_actuator_controls(u)
            self._last_sent = u

    def _resend_last(self) -> None:
        with self._send_lock:
            last = self._last_sent
        self._send(last)

    def _block_outputs(self) -> bool:
        """Block all further non-zero commands and send zero; True when the zero went out."""
        with self._send_lock:
            self._outputs_blocked = True
            try:
                for _ in range(3):  # UDP: send the zero a few times
                    self._vehicle.send_actuator_controls(ActuatorInputs.zero())
            except (LinkError, OSError):
                return False
        return True

    def _disarm(self, force: bool) -> tuple[bool, str]:
        try:
            self._vehicle.disarm(force=force)
        except (LinkError, OSError) as err:
            if not force:
                return self._disarm(force=True)
            return False, f"disarm failed: {err}"
        return True, ""

    def _finish_without_loop(self) -> None:
        """Safe end when no loop runs (ARMED or CHECKED): zero, disarm, final state."""
        with self._lock:
            if self._state.final:
                return
            abort = self._abort_request or _Abort(Termination.STOPPED, "stopped")
        zeroed = self._block_outputs()
        disarmed, err = self._disarm(force=True)
        self._finalize(abort.termination, abort.reason, zeroed, disarmed, [err] if err else [])

    # ------------------------------------------------------------------ the loop
    def _run_safely(self) -> None:
        termination, reason = Termination.ERROR, "runner ended without a reason"
        errors: list[str] = []
        graceful = False
        guard_stop = threading.Event()
        guard = threading.Thread(target=self._guard, args=(guard_stop,), daemon=True)
        self._last_tick_end_s = self._clock()
        guard.start()
        pacer: Pacer | None = None
        restore_sched = self._enter_realtime()
        try:
            pacer = self._make_pacer()
            termination, reason = self._loop(pacer)
            graceful = True
        except _Abort as ab:
            termination, reason = ab.termination, ab.reason
        except LinkError as err:
            termination, reason = Termination.LINK_LOST, f"vehicle link: {err}"
        except KeyboardInterrupt:
            termination, reason = Termination.INTERRUPTED, "interrupted (Ctrl-C)"
        except QrbpError as err:
            termination, reason = Termination.ERROR, str(err)
        except Exception as err:  # any bug must still end in a safe state; re-raised? no: reported
            termination, reason = Termination.ERROR, f"{type(err).__name__}: {err}"
        finally:
            guard_stop.set()
            zeroed = self._block_outputs()
            restore_sched()
            disarmed, err_text = self._disarm(force=not graceful)
            if err_text:
                errors.append(err_text)
            if pacer is not None:
                pacer.close()
            guard.join(timeout=1.0)
            with self._lock:
                if self._abort_request is not None and not graceful:
                    termination, reason = (
                        self._abort_request.termination,
                        self._abort_request.reason,
                    )
            self._finalize(termination, reason, zeroed, disarmed, errors)

    def _finalize(
        self,
        termination: Termination,
        reason: str,
        zeroed: bool,
        disarmed: bool,
        errors: list[str],
    ) -> None:
        final = RunnerState.DISARMED if termination.success else RunnerState.ABORTED
        text = f"{termination.value}: {reason}" if reason else termination.value
        with self._lock:
            self._termination = termination
            self._state = final
            self._reason = text
            ticks = tuple(self._ticks)
            n_ticks, first_wall_s = self._n_ticks, self._first_wall_s
            timing = TimingStats.from_samples(self._lateness_s, self._compute_s)
        self._log.event(
            self._run_t_s,
            "info" if termination.success else "error",
            f"{final.value} ({termination.name}): {text}; outputs zeroed: {zeroed}; "
            f"disarmed: {disarmed}",
        )
        try:
            self._log.close()
        except Exception as err:  # the log failing must not hide the flight's result
            errors.append(f"log write failed: {type(err).__name__}: {err}")
        self._result = RunResult(
            termination=termination,
            reason=reason,
            state=final,
            ticks=ticks,
            timing=timing,
            wall_s=(ticks[-1].wall_s - first_wall_s) if ticks and first_wall_s is not None else 0.0,
            outputs_zeroed=zeroed,
            disarmed=disarmed,
            errors=tuple(errors),
            origin_ned_m=self._origin,
            n_ticks=n_ticks,
        )
        self._done.set()

    def _enter_realtime(self) -> Callable[[], None]:
        """SCHED_FIFO for this process's threads if asked; returns how to undo it.

        All Python threads, not only the loop: the loop needs the GIL, and a normal-priority
        thread holding it (the telemetry receiver) would otherwise be preempted by other processes
        while the loop waits (priority inversion). Threads started later keep normal priority. The loop thread gets ``prio``, the others
        ``prio - 1``; the GIL switch interval drops to 0.5 ms so a busy thread hands it over fast.
        Every thread sleeps most of the time, so this cannot starve the machine.
        """
        prio = self.realtime_priority
        if prio is None or not hasattr(os, "sched_setscheduler"):
            return lambda: None
        me = threading.get_native_id()
        # Python threads only: native worker pools (OpenBLAS, numba) may busy-wait and must not
        # run above normal processes.
        tids = sorted({t.native_id for t in threading.enumerate() if t.native_id} | {me})
        before: list[tuple[int, int, Any]] = []
        try:
            for tid in tids:
                before.append((tid, os.sched_getscheduler(tid), os.sched_getparam(tid)))
                level = int(prio) if tid == me else max(1, int(prio) - 1)
                os.sched_setscheduler(tid, os.SCHED_FIFO, os.sched_param(level))
        except (PermissionError, OSError) as err:
            self.realtime_refused = f"real-time priority {prio} refused: {err}"
            self._log.event(0.0, "warning", self.realtime_refused)
            _restore_sched(before)
            return lambda: None
        interval = sys.getswitchinterval()
        sys.setswitchinterval(min(interval, 0.0005))

        def restore() -> None:
            sys.setswitchinterval(interval)
            _restore_sched(before)

        return restore

    def _make_pacer(self) -> Pacer:
        if self.lockstep:
            return LockstepPacer(
                self._vehicle,
                self.rate_hz,
                self.watchdog.lockstep_timeout_s,
                self._clock,
                nudge=self._resend_last,
            )
        return WallPacer(self._vehicle, self.rate_hz, self._clock)

    def _guard(self, stop: threading.Event) -> None:
        """Zero and disarm from outside the loop when the loop stops ticking."""
        limit_s = self.watchdog.hang_abort_s
        if self.lockstep:
            limit_s += self.watchdog.lockstep_timeout_s
        while not stop.wait(0.02):
            silent_s = self._clock() - self._last_tick_end_s
            if silent_s > limit_s + 1.0 / self.rate_hz:
                reason = f"controller loop hung: no tick for {silent_s * 1e3:.0f} ms"
                with self._lock:
                    if self._abort_request is None:
                        self._abort_request = _Abort(Termination.WATCHDOG, reason)
                self._block_outputs()
                self._disarm(force=True)
                return

    def _loop(self, pacer: Pacer) -> tuple[Termination, str]:
        """STARTING -> RUNNING/HOLDING -> LANDING; returns how the flight ended."""
        wd = WatchdogState()
        self._preroll(pacer)
        t0 = pacer.wait_next()
        if t0.telemetry is None:
            raise _Abort(Termination.WATCHDOG, "no telemetry at OFFBOARD start")
        origin = np.asarray(t0.telemetry.est.pos_ned_m, dtype=float).copy()
        self._origin = (float(origin[0]), float(origin[1]), float(origin[2]))
        fence = self._fence(origin)
        self._controller.reset(t0.telemetry.est)
        ref = _Reference(_Phase.TRAJECTORY)
        last_u = ActuatorInputs.zero()
        off_mode_since: float | None = None
        landed_on_request = False
        tick = t0
        while True:
            t_s = pacer.time_s(tick) - pacer.time_s(t0)
            self._check_requests()
            ref, landed_on_request = self._update_reference(
                ref, t_s, tick, origin, landed_on_request
            )
            if ref.phase is _Phase.RAMP and t_s - ref.t_start_s >= self.landing.ramp_s:
                how = Termination.LANDED_ON_REQUEST if landed_on_request else Termination.COMPLETED
                return how, "landed"
            wd, decision = assess(self.watchdog, wd, self._observe(tick, pacer.period_s))
            if decision.verdict is Verdict.ABORT:
                raise _Abort(Termination.WATCHDOG, decision.reason)
            if self._landed_by_vehicle(ref, tick.telemetry):
                how = Termination.LANDED_ON_REQUEST if landed_on_request else Termination.COMPLETED
                return how, "the vehicle detected the landing and disarmed (COM_DISARM_LAND)"
            off_mode_since = self._check_mode(tick.telemetry, tick.now_s, off_mode_since)
            sp = self._setpoint(ref, t_s, origin)
            est = tick.telemetry.est if tick.telemetry is not None else None
            compute_s = 0.0
            saturated: tuple[str, ...] = ()
            diagnostics: dict[str, float] = {}
            if decision.use_sample and est is not None:
                self._check_fence(est, fence)
                c0 = time.perf_counter()
                out = self._controller.update(est, sp)
                compute_s = time.perf_counter() - c0
                if not out.inputs.is_finite():
                    raise _Abort(Termination.ERROR, f"controller output not finite: {out.inputs}")
                last_u, saturated, diagnostics = out.inputs, out.saturated, out.diagnostics
            u = self._limit(last_u, ref, t_s)
            self._send(u)
            self._record(
                TickRecord(
                    run_t_s=self._run_time(pacer, tick),
                    t_s=t_s,
                    wall_s=tick.now_s,
                    period_s=pacer.period_s,
                    late=tick.lateness_s > self.watchdog.overrun_periods * pacer.period_s,
                    lateness_s=tick.lateness_s,
                    compute_s=compute_s,
                    state=self.state.value,
                    verdict=decision.verdict.name,
                    reason=decision.reason,
                    est=est,
                    setpoint=sp,
                    command=u,
                    saturated=saturated,
                    diagnostics=diagnostics,
                )
            )
            tick = pacer.wait_next()

    def _preroll(self, pacer: Pacer) -> Tick:
        """Stream zero setpoints, request OFFBOARD on a helper thread, keep streaming until ack."""
        wd = WatchdogState()
        n_pre = max(3, int(np.ceil(self.start_cfg.preroll_s * self.rate_hz)))
        outcome: list[BaseException | None] = []
        helper: threading.Thread | None = None
        deadline_s = float("inf")
        k = 0
        while True:
            tick = pacer.wait_next()
            self._check_requests(starting=True)
            wd, decision = assess(self.watchdog, wd, self._observe(tick, pacer.period_s))
            if decision.verdict is Verdict.ABORT:
                raise _Abort(Termination.WATCHDOG, decision.reason)
            self._send(ActuatorInputs.zero())
            self._record_preroll(pacer, tick, decision.verdict.name, decision.reason)
            k += 1
            if k == n_pre:
                helper = threading.Thread(
                    target=self._request_offboard, args=(outcome,), daemon=True
                )
                helper.start()
                deadline_s = tick.now_s + self.start_cfg.mode_timeout_s + 1.0
            if outcome:
                err = outcome[0]
                if err is not None:
                    raise _Abort(Termination.VEHICLE_REFUSED, f"OFFBOARD refused: {err}")
                self._set_state(RunnerState.RUNNING, "OFFBOARD: flying the trajectory")
                return tick
            if tick.now_s > deadline_s:
                raise _Abort(Termination.VEHICLE_REFUSED, "no answer to the OFFBOARD request")

    def _request_offboard(self, outcome: list[BaseException | None]) -> None:
        try:
            self._vehicle.set_mode(FlightMode.OFFBOARD, timeout_s=self.start_cfg.mode_timeout_s)
        except Exception as err:  # handed to the loop thread, which aborts safely
            outcome.append(err)
            return
        outcome.append(None)

    def _check_requests(self, starting: bool = False) -> None:
        with self._lock:
            if self._abort_request is not None:
                raise self._abort_request
            if starting and self._land_request:
                raise _Abort(Termination.LANDED_ON_REQUEST, "land requested before OFFBOARD")

    def _update_reference(
        self, ref: _Reference, t_s: float, tick: Tick, origin: np.ndarray, on_request: bool
    ) -> tuple[_Reference, bool]:
        with self._lock:
            hold, land = self._hold_request, self._land_request
            self._hold_request = False
        est_pos = (
            np.asarray(tick.telemetry.est.pos_ned_m, dtype=float)
            if tick.telemetry is not None
            else origin
        )
        current = self._setpoint(ref, t_s, origin)
        if land and ref.phase in (_Phase.TRAJECTORY, _Phase.HOLD):
            start = est_pos if ref.phase is _Phase.TRAJECTORY else np.asarray(ref.pos_ned_m)
            self._set_state(RunnerState.LANDING, "landing on request")
            return self._descent(start, current, t_s, origin), True
        if hold and ref.phase is _Phase.TRAJECTORY:
            self._set_state(RunnerState.HOLDING, "holding position on request")
            pos = (float(est_pos[0]), float(est_pos[1]), float(est_pos[2]))
            hold_ref = _Reference(_Phase.HOLD, t_s, pos, current.yaw_rad)
            return replace(hold_ref, attitude_cmd_rad=current.attitude_cmd_rad), on_request
        if ref.phase is _Phase.TRAJECTORY and t_s >= self._trajectory.duration_s:
            self._set_state(RunnerState.LANDING, "trajectory ended: landing")
            return self._descent(np.asarray(current.pos_ned_m), current, t_s, origin), False
        if ref.phase is _Phase.DESCENT:
            near_ground = est_pos[2] >= origin[2] - self.landing.ground_tol_m
            if t_s - ref.t_start_s >= ref.descent_s or near_ground:
                ground = (ref.pos_ned_m[0], ref.pos_ned_m[1], float(origin[2]))
                ramp = replace(ref, phase=_Phase.RAMP, t_start_s=t_s, pos_ned_m=ground)
                return ramp, on_request
        return ref, on_request

    def _descent(
        self, start_ned_m: np.ndarray, current: Setpoint, t_s: float, origin: np.ndarray
    ) -> _Reference:
        height_m = max(0.0, float(origin[2] - start_ned_m[2]))
        pos = (float(start_ned_m[0]), float(start_ned_m[1]), float(start_ned_m[2]))
        return _Reference(
            _Phase.DESCENT,
            t_s,
            pos,
            current.yaw_rad,
            height_m / self.landing.descent_m_s,
            current.attitude_cmd_rad,
        )

    def _setpoint(self, ref: _Reference, t_s: float, origin: np.ndarray) -> Setpoint:
        """The absolute NED reference of this tick for the active phase."""
        if ref.phase is _Phase.TRAJECTORY:
            sp = self._trajectory.sample(min(t_s, self._trajectory.duration_s))
            return replace(sp, t_s=t_s, pos_ned_m=np.asarray(sp.pos_ned_m, dtype=float) + origin)
        pos = np.asarray(ref.pos_ned_m, dtype=float)
        vel = np.zeros(3)
        if ref.phase is _Phase.DESCENT:
            dz = min(self.landing.descent_m_s * (t_s - ref.t_start_s), origin[2] - pos[2])
            pos = pos + np.array([0.0, 0.0, max(0.0, dz)])
            if t_s - ref.t_start_s < ref.descent_s:
                vel = np.array([0.0, 0.0, self.landing.descent_m_s])
        return Setpoint(
            t_s=t_s,
            pos_ned_m=pos,
            vel_ned_m_s=vel,
            yaw_rad=ref.yaw_rad,
            attitude_cmd_rad=ref.attitude_cmd_rad,
        )

    def _limit(self, u: ActuatorInputs, ref: _Reference, t_s: float) -> ActuatorInputs:
        """Clip to the input ranges; during the final ramp scale everything towards zero."""
        u = u.clipped()
        if ref.phase is _Phase.RAMP:
            f = max(0.0, 1.0 - (t_s - ref.t_start_s) / self.landing.ramp_s)
            u = ActuatorInputs(u.u1 * f, u.u2 * f, u.u3 * f, u.u4 * f)
        return u

    def _fence(self, origin: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(low, high) NED corners of the flight area: trajectory box + margin, absolute."""
        n = max(2, int(self._trajectory.duration_s * 20) + 1)
        times = np.linspace(0.0, self._trajectory.duration_s, n)
        pts = np.array(
            [np.asarray(self._trajectory.sample(t).pos_ned_m, dtype=float) for t in times]
        )
        margin = self.start_cfg.fence_margin_m
        return origin + pts.min(axis=0) - margin, origin + pts.max(axis=0) + margin

    def _check_fence(self, est: StateEstimate, fence: tuple[np.ndarray, np.ndarray]) -> None:
        pos = np.asarray(est.pos_ned_m, dtype=float)
        low, high = fence
        if np.any(pos < low) or np.any(pos > high):
            raise _Abort(
                Termination.WATCHDOG,
                f"left the flight area: position {np.array2string(pos, precision=2)} m outside "
                f"[{np.array2string(low, precision=2)}, {np.array2string(high, precision=2)}] "
                f"(trajectory box + {self.start_cfg.fence_margin_m:g} m)",
            )

    def _landed_by_vehicle(self, ref: _Reference, tel: Telemetry | None) -> bool:
        """PX4 disarms by itself once landed (COM_DISARM_LAND): during landing that is the end."""
        return ref.phase in (_Phase.DESCENT, _Phase.RAMP) and tel is not None and not tel.armed

    def _check_mode(self, tel: Telemetry | None, now_s: float, since: float | None) -> float | None:
        if tel is None:
            return since
        if not tel.armed:
            raise _Abort(Termination.VEHICLE_LEFT_OFFBOARD, "vehicle reports disarmed")
        if tel.mode is FlightMode.OFFBOARD:
            return None
        since = now_s if since is None else since
        if now_s - since > self.start_cfg.mode_grace_s:
            raise _Abort(
                Termination.VEHICLE_LEFT_OFFBOARD, f"vehicle reports mode {tel.mode.value}"
            )
        return since

    def _observe(self, tick: Tick, period_s: float) -> TickObservation:
        est = tick.telemetry.est if tick.telemetry is not None else None
        return TickObservation(
            now_s=tick.now_s,
            period_s=period_s,
            lateness_s=tick.lateness_s,
            est=est,
            received_s=tick.now_s - tick.sample_age_s,
        )

    def _run_time(self, pacer: Pacer, tick: Tick) -> float:
        base = pacer.time_s(tick)
        if self._run_t0 is None:
            self._run_t0 = base
        return max(0.0, base - self._run_t0)

    def _record_preroll(self, pacer: Pacer, tick: Tick, verdict: str, reason: str) -> None:
        est = tick.telemetry.est if tick.telemetry is not None else None
        pos = np.asarray(est.pos_ned_m, dtype=float) if est is not None else np.zeros(3)
        self._record(
            TickRecord(
                run_t_s=self._run_time(pacer, tick),
                t_s=0.0,
                wall_s=tick.now_s,
                period_s=pacer.period_s,
                late=False,
                lateness_s=tick.lateness_s,
                compute_s=0.0,
                state=RunnerState.STARTING.value,
                verdict=verdict,
                reason=reason,
                est=est,
                setpoint=Setpoint(t_s=0.0, pos_ned_m=pos),
                command=ActuatorInputs.zero(),
            )
        )

    def _record(self, rec: TickRecord) -> None:
        with self._lock:
            self._ticks.append(rec)
            self._n_ticks += 1
            if self._first_wall_s is None:
                self._first_wall_s = rec.wall_s
            self._lateness_s.append(rec.lateness_s)
            if rec.compute_s > 0:
                self._compute_s.append(rec.compute_s)
            self._t_s = rec.t_s
            self._run_t_s = rec.run_t_s
            self._last_lateness_s = rec.lateness_s
            self._verdict = rec.verdict
            if rec.reason:
                self._reason = rec.reason
            subscribers = list(self._subscribers)
        self._last_tick_end_s = self._clock()
        self._log.tick(rec)
        for cb in subscribers:
            try:
                cb(rec)
            except Exception:  # a broken UI callback must not end the flight
                with self._lock:
                    if cb in self._subscribers:
                        self._subscribers.remove(cb)


def _restore_sched(before: list[tuple[int, int, Any]]) -> None:
    for tid, policy, param in before:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(tid, policy, param)
