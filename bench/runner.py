"""The stand runner: the only code that executes plans on devices.

It sends U1..U4 through the :class:`~flight.link.vehicle.Vehicle` (PX4 actuator controls group 0,
armed in OFFBOARD; PX4's pre-flight auto-disarm COM_DISARM_PRFLT is set to -1 for the run and
restored after), limits the slew rate, waits the settle time, takes time-averaged samples (mean,
standard deviation, count per cell) and writes every completed step to the journal.

Safety:

- limits are checked before every step (commanded inputs) and on every tick during it (readings:
  thrust, torque, cell temperature; battery hard limits; link heartbeat; stale cells);
- the battery leaving its window suspends the run (outputs zero, disarmed) until it is back, then
  the interrupted step is redone from its start;
- every way out (end, exception, Ctrl-C, stale sensor > ``timing.stale_after_s``, lost link) goes
  through ``finally``: outputs zero, disarm, parameter restored.

Every tick the current (slewed) inputs are sent, so the offboard stream never stops (PX4 needs
> 2 Hz). Waiting is done by a :class:`~bench.clock.Clock`: wall time on a real rig, simulated
time under ``--fast`` (each tick then advances the lockstep simulator by one tick).
"""

from __future__ import annotations

import contextlib
import csv
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from bench.clock import Clock
from bench.devices.base import CellReading, ForceSensor, SensorFault
from bench.fitting.reduce import CellStats, PointResult
from bench.journal import Journal
from bench.plans.base import (
    Mark,
    Plan,
    Prompt,
    Sample,
    SetInputs,
    Settle,
    Step,
    Wait,
    remaining_s,
    step_durations_s,
    step_to_json,
)
from bench.plans.stand import StandPoint
from bench.rig import MOVED_ROTOR, Rig
from flight.errors import LinkError, QrbpError, SafetyError
from flight.link.vehicle import FlightMode, Health, Vehicle
from flight.types import ActuatorInputs

DISARM_PARAM = "COM_DISARM_PRFLT"
STAND_PARAMS: dict[str, float] = {
    DISARM_PARAM: -1.0,  # PX4 disarms 10 s after arming without take-off: off for the stand
    "COM_OBL_RC_ACT": 7,  # offboard stream lost (our link dead): the vehicle disarms itself
    "COM_OF_LOSS_T": 1.0,  # ... after 1 s (PX4 default)
}
"""Set for the run, restored after (in ``finally``)."""


class Operator(Protocol):
    def confirm(self, message: str) -> bool:
        """Ask the operator to do ``message``; True when done, False to abort the run."""
        ...


class AutoOperator:
    """Confirms every prompt at once (simulated stand); ``on_prompt(rotor)`` moves the cells."""

    def __init__(self, on_prompt: Callable[[int], None] | None = None) -> None:
        self._on_prompt = on_prompt
        self.prompts: list[str] = []

    def confirm(self, message: str) -> bool:
        self.prompts.append(message)
        return True

    def moved(self, rotor: int) -> None:
        if self._on_prompt is not None:
            self._on_prompt(rotor)


@dataclass(frozen=True, slots=True)
class RunnerConfig:
    """tick_s: command/poll period; link_timeout_s: heartbeat age that counts as a lost link;
    telemetry_timeout_s: age of the last telemetry sample that counts as a lost link;
    arm: the explicit user consent to arm the vehicle; param_timeout_s: per parameter call."""

    tick_s: float = 0.01
    link_timeout_s: float = 3.0
    telemetry_timeout_s: float = 1.5
    arm: bool = False
    param_timeout_s: float = 2.0
    offboard_lead_s: float = 0.5
    offboard_loss_s: float | None = None
    """COM_OF_LOSS_T for the run (default STAND_PARAMS: 1 s, PX4's default)."""
    hold_tick_s: float | None = None
    """Tick while holding the inputs (Settle, Wait, Sample); default ``tick_s``. ``--fast`` uses
    longer holds per lockstep setpoint (limits and cells are then checked per hold tick)."""


@dataclass(frozen=True, slots=True)
class Progress:
    index: int
    total: int
    label: str
    eta_s: float
    readings: dict[str, float]
    suspended: bool = False


@dataclass
class RunResult:
    """How a run ended and what it measured (``results`` include resumed steps)."""

    status: str  # "completed", "aborted", "interrupted"
    reason: str
    steps_total: int
    steps_done: int
    results: list[PointResult]
    wall_s: float
    run_s: float
    waiting_wall_s: float
    executed_steps: int
    zero_latency_s: float | None
    suspensions: int
    loop_wall_s: float = 0.0
    loop_waiting_s: float = 0.0
    loop_polling_s: float = 0.0
    events: list[str] = field(default_factory=list)

    @property
    def overhead_per_step_s(self) -> float:
        """Wall time per executed step beyond settle and averaging: the step loop's wall time
        minus the clock's waits (settling and averaging time; simulated under ``--fast``) and minus
        reading the cells' frames (the averaging itself), per executed step. What is left is the
        runner's own cost: commanding, limit and link checks, journaling, logging."""
        if self.executed_steps == 0:
            return float("nan")
        own = self.loop_wall_s - self.loop_waiting_s - self.loop_polling_s
        return own / self.executed_steps


class _Suspend(Exception):
    """Battery left its window: internal, handled by the step executor."""


class StandRunner:
    """Execute a stand plan on a vehicle and a force sensor (see module doc).

    Parameters
    ----------
    rig, plan
        The rig (limits, timing, slew) and the plan to run.
    vehicle
        The connected vehicle (``flight.connect.open_vehicle(url)``).
    sensor
        The load cells.
    clock
        Wall or simulated time.
    journal
        Where completed steps go; on resume its completed steps are skipped.
    operator
        Answers Prompt steps (moving a cell); ``AutoOperator`` on the simulated stand.
    recorder
        Optional ``flight.log.recorder.Recorder``; channels /command, /bench/loadcell,
        /bench/step, /battery, /events.
    csv_path
        Optional CSV of the samples with ``Name (unit)`` columns.
    stop
        Set it to stop the run safely (as Ctrl-C does).
    on_progress
        Called after every step.
    """

    def __init__(
        self,
        rig: Rig,
        plan: Plan,
        vehicle: Vehicle,
        sensor: ForceSensor,
        clock: Clock,
        journal: Journal,
        *,
        operator: Operator | None = None,
        recorder: Any = None,
        csv_path: Path | None = None,
        config: RunnerConfig | None = None,
        stop: threading.Event | None = None,
        on_progress: Callable[[Progress], None] | None = None,
    ) -> None:
        self.rig, self.plan, self.vehicle, self.sensor = rig, plan, vehicle, sensor
        self.clock, self.journal = clock, journal
        self.operator = operator or AutoOperator()
        self.recorder = recorder
        self.csv_path = csv_path
        self.config = config or RunnerConfig()
        self.stop = stop or threading.Event()
        self.on_progress = on_progress
        self._u = ActuatorInputs.zero()
        self._target = ActuatorInputs.zero()
        self._mounted = 1
        self._armed = False
        self._saved_params: dict[str, float | int] = {}
        self._t0 = clock.now()
        self._waiting_wall_s = 0.0
        self._polling_wall_s = 0.0
        self._last_send_wall = -1e9
        self._stream_resumed_wall = -1e9
        self._latest: dict[str, CellReading] = {}
        self._events: list[str] = []
        self._suspensions = 0
        self._zero_latency_s: float | None = None
        self._fault_t: float | None = None
        self._csv_file: Any = None
        self._loop_wall_s = 0.0
        self._loop_wait_s = 0.0
        self._loop_poll_s = 0.0
        self._csv: Any = None

    # ----- public ------------------------------------------------------------------------------

    def run(self) -> RunResult:
        steps = self.plan.steps()
        done = self.journal.state.completed
        results = [_result_from_json(r["result"]) for r in done.values() if r.get("result")]
        start_idx = next((i for i in range(len(steps)) if i not in done), len(steps))
        durations = step_durations_s(
            steps, self.rig.slew_rate_per_s, self.rig.timing.prompt_estimate_s
        )
        wall0 = time.perf_counter()
        status, reason, executed = "completed", "", 0
        self._open_csv(resume=bool(done))
        try:
            self._preflight()
            self._prepare_vehicle()
            if start_idx > 0 and start_idx < len(steps):
                self._restore(steps, start_idx)
            loop_wall0, loop_wait0 = time.perf_counter(), self._waiting_wall_s
            loop_poll0 = self._polling_wall_s
            predicted_done_s = 0.0
            for i in range(start_idx, len(steps)):
                if i in done:
                    continue
                result = self._execute(steps[i])
                executed += 1
                res_json = _result_to_json(result) if result is not None else None
                self.journal.step_done(i, step_to_json(steps[i]), res_json)
                if result is not None:
                    results.append(result)
                    self._write_sample(i, result)
                predicted_done_s += durations[i]
                eta_s = remaining_s(predicted_done_s, time.perf_counter() - loop_wall0,
                                    sum(durations[i + 1 :]))  # fmt: skip
                self._progress(i, len(steps), steps[i], eta_s)
                self._loop_wall_s = time.perf_counter() - loop_wall0
                self._loop_wait_s = self._waiting_wall_s - loop_wait0
                self._loop_poll_s = self._polling_wall_s - loop_poll0
            self._ramp_to(ActuatorInputs.zero())
            self.journal.finish()
        except KeyboardInterrupt:
            status, reason = "interrupted", "interrupted by the operator (Ctrl-C / SIGINT)"
            self._note_fault()
            raise
        except (SafetyError, LinkError, QrbpError) as err:
            status, reason = "aborted", str(err)
            self._note_fault()
        except BaseException as err:
            status, reason = "aborted", f"{type(err).__name__}: {err}"
            self._note_fault()
            raise
        finally:
            self._safe_exit(reason)
            self._close_csv()
            self._last_result = RunResult(
                status=status,
                reason=reason,
                steps_total=len(steps),
                steps_done=len(self.journal.state.completed),
                results=results,
                wall_s=time.perf_counter() - wall0,
                run_s=self.clock.now() - self._t0,
                waiting_wall_s=self._waiting_wall_s,
                executed_steps=executed,
                zero_latency_s=self._zero_latency_s,
                loop_wall_s=self._loop_wall_s,
                loop_waiting_s=self._loop_wait_s,
                loop_polling_s=self._loop_poll_s,
                suspensions=self._suspensions,
                events=list(self._events),
            )
        return self._last_result

    @property
    def last_result(self) -> RunResult:
        return self._last_result

    # ----- setup and teardown --------------------------------------------------------------------

    def _preflight(self) -> None:
        """Checks before anything is commanded: link, battery limits, cells alive."""
        self.sensor.clear_faults()
        self._wait_for_link()
        v = self._battery_v()
        lim = self.rig.limits
        if math.isfinite(v) and not lim.min_voltage_v <= v <= lim.max_voltage_v:
            raise SafetyError(
                f"battery {v:.2f} V outside the rig limits [{lim.min_voltage_v}, "
                f"{lim.max_voltage_v}] V: not starting"
            )
        self._wait_for_cells()

    def _wait_for_link(self) -> None:
        """A link that just came back needs a heartbeat before the run may start."""
        deadline = time.monotonic() + 2 * self.config.link_timeout_s
        while True:
            try:
                self._check_link()
                return
            except LinkError:
                if time.monotonic() > deadline:
                    raise
            # zero setpoints are safe and keep a lockstep vehicle (and its telemetry) going
            self.vehicle.send_actuator_controls(ActuatorInputs.zero())
            time.sleep(0.05)

    def _wait_for_cells(self) -> None:
        """Give the cells up to the stale timeout (plus a margin) to send their first frames."""
        deadline = self.clock.now() + max(1.0, 4 * self.rig.timing.stale_after_s)
        while True:
            self._poll_cells()
            try:
                self.sensor.check(self._active_cells())
                return
            except SensorFault:
                if self.clock.now() > deadline:
                    raise
            self._send(ActuatorInputs.zero())
            self._sleep(self.config.tick_s)

    def _prepare_vehicle(self) -> None:
        """Disable PX4's pre-flight auto-disarm, start the stream, OFFBOARD, arm."""
        if not self.config.arm:
            raise SafetyError(
                "arming needs an explicit user action: pass --arm (the props will spin)"
            )
        wanted = dict(STAND_PARAMS)
        if self.config.offboard_loss_s is not None:
            wanted["COM_OF_LOSS_T"] = self.config.offboard_loss_s
        for name, value in wanted.items():
            try:
                self._saved_params[name] = self.vehicle.get_param(name, self.config.param_timeout_s)
            except QrbpError as err:
                if name == DISARM_PARAM:
                    raise SafetyError(f"cannot read {name} to restore it later: {err}") from err
                self._event(f"vehicle has no {name} ({err}); left alone")
                continue
            self.vehicle.set_param(name, value, self.config.param_timeout_s)
        # a resumed run restores what the first attempt found, not the stand values it left
        self.journal.original_params(self._saved_params)
        for name, value in self.journal.state.params.items():
            if name in self._saved_params:
                self._saved_params[name] = value
        self._hold(self.config.offboard_lead_s)
        self._streaming(lambda: self.vehicle.set_mode(FlightMode.OFFBOARD))
        self._arm()

    def _arm(self) -> None:
        self._streaming(self.vehicle.arm)
        self._armed = True
        self._event("armed")

    def _streaming(self, call: Callable[[], Any]) -> Any:
        """Run a blocking vehicle call while the setpoint stream goes on (PX4 refuses OFFBOARD
        without a live stream, and a lockstep vehicle only advances with setpoints)."""
        out: list[Any] = []
        errors: list[BaseException] = []

        def work() -> None:
            try:
                out.append(call())
            except BaseException as err:  # handed to the caller below
                errors.append(err)

        worker = threading.Thread(target=work, daemon=True)
        worker.start()
        while worker.is_alive():
            self._tick(self.config.tick_s, check_cells=False, check_battery=False)
        if errors:
            raise errors[0]
        return out[0] if out else None

    def _safe_exit(self, reason: str) -> None:
        """Zero outputs, disarm, restore the parameter; each part even if another failed."""
        with contextlib.suppress(Exception):
            zero_t = self.clock.now()
            prepare = getattr(self.clock, "prepare", None)
            if prepare is not None:
                prepare(self.config.tick_s)
            for _ in range(3):
                self._u = self._target = ActuatorInputs.zero()
                self.vehicle.send_actuator_controls(self._u)
            if self.recorder is not None:
                self.recorder.write("/command", self.clock.now() - self._t0, {"u": [0.0] * 4})
            if self._fault_t is not None and self._zero_latency_s is None:
                self._zero_latency_s = max(zero_t - self._fault_t, 0.0)
        if self._armed:
            try:
                self.vehicle.disarm(force=True, timeout_s=1.0)
                self._armed = False
            except Exception as err:  # the link may be gone; outputs were zeroed above
                self._event(f"disarm failed: {err}")
        for name, value in self._saved_params.items():
            try:
                self.vehicle.set_param(name, value, 1.0)
            except Exception as err:
                self._event(f"could not restore {name}={value}: {err}")
        self._event(f"safe: outputs zero, disarmed ({reason or 'run finished'})")
        with contextlib.suppress(Exception):
            self.journal.event(f"stopped: {reason or 'finished'}")

    def _note_fault(self) -> None:
        if self._fault_t is None:
            self._fault_t = self.clock.now()

    def request_stop(self) -> None:
        """Stop safely at the next tick (Ctrl-C, SIGTERM, UI); the zero latency counts from here."""
        if self._fault_t is None:
            self._fault_t = self.clock.now()
        self.stop.set()

    def _restore(self, steps: Sequence[Step], start_idx: int) -> None:
        """Resuming: re-prompt for the cell position and go back to the last target."""
        prompt = next((s for s in reversed(steps[:start_idx]) if isinstance(s, Prompt)), None)
        if prompt is not None:
            self._prompt(prompt)
        target = next(
            (s.inputs for s in reversed(steps[:start_idx]) if isinstance(s, SetInputs)), None
        )
        if target is not None:
            self._event(f"resuming at step {start_idx + 1}")
            self._ramp_to(target)
            self._hold(self.rig.timing.settle_s)

    # ----- steps --------------------------------------------------------------------------------

    def _execute(self, step: Step) -> PointResult | None:
        while True:
            try:
                return self._execute_once(step)
            except _Suspend:
                self._suspend()

    def _execute_once(self, step: Step) -> PointResult | None:
        if isinstance(step, SetInputs):
            self._check_inputs(step.inputs)
            self._ramp_to(step.inputs)
        elif isinstance(step, Settle | Wait):
            self._hold(step.duration_s)
        elif isinstance(step, Sample):
            return self._sample(step)
        elif isinstance(step, Prompt):
            self._prompt(step)
        elif isinstance(step, Mark):
            self._event(f"{step.name}: {step.detail}")
        return None

    def _check_inputs(self, u: ActuatorInputs) -> None:
        lim = self.rig.limits
        if not u.is_finite():
            raise SafetyError(f"refusing non-finite inputs {u}")
        if not 0.0 <= u.u1 <= lim.max_u1:
            raise SafetyError(f"refusing U1 = {u.u1}: outside [0, {lim.max_u1}] (rig limits)")
        worst = max(abs(u.u2), abs(u.u3), abs(u.u4))
        if worst > lim.max_u_moment:
            raise SafetyError(f"refusing |U2..U4| = {worst} > {lim.max_u_moment} (rig limits)")
        self._check_readings(list(self._latest.values()))

    def _ramp_to(self, target: ActuatorInputs) -> None:
        self._target = target
        while self._u != target:
            step_max = self.rig.slew_rate_per_s * self.config.tick_s
            cur, tgt = self._u.as_array(), target.as_array()
            nxt = cur + np.clip(tgt - cur, -step_max, step_max)
            self._u = target if np.allclose(nxt, tgt, atol=1e-12) else ActuatorInputs(*nxt)
            self._tick()

    def _hold(
        self, duration_s: float, on_readings: Callable[[list[CellReading]], None] | None = None
    ):
        end = self.clock.now() + duration_s
        tick = self.config.hold_tick_s or self.config.tick_s
        while True:
            remaining = end - self.clock.now()
            if remaining <= 1e-6:
                return
            self._tick(min(tick, remaining), on_readings)

    def _sample(self, step: Sample) -> PointResult:
        point: StandPoint = step.point
        values: dict[int, list[float]] = {r: [] for r in point.rotors}

        def collect(readings: list[CellReading]) -> None:
            for r in readings:
                if r.axis != point.axis:
                    continue
                rotor = self._mounted if r.rotor == MOVED_ROTOR else r.rotor
                if rotor in values:
                    values[rotor].append(r.quantity)

        t_start = self.clock.now()
        self._hold(step.duration_s, collect)
        if step.duration_s <= 0 or any(not v for v in values.values()):
            # a zero-length sample (or one that fell between frames) takes one frame per cell
            end = self.clock.now() + 2 * self.rig.timing.stale_after_s
            while any(not v for v in values.values()) and self.clock.now() < end:
                self._tick(self.config.tick_s, collect)
        cells = tuple(
            CellStats(
                rotor,
                point.axis,
                float(np.mean(v)) if v else float("nan"),
                float(np.std(v, ddof=1)) if len(v) > 1 else 0.0,
                len(v),
            )
            for rotor, v in values.items()
        )
        if any(c.count == 0 for c in cells):
            raise SensorFault(f"no readings during sample {step.label!r}")
        return PointResult(point, cells, self._battery_v(), t_start - self._t0)

    def _prompt(self, step: Prompt) -> None:
        """Zero, disarm, ask the operator, re-arm (the confirmation is the explicit action)."""
        self._ramp_to(ActuatorInputs.zero())
        if self._armed:
            self._streaming(
                lambda: self.vehicle.disarm(force=True, timeout_s=self.config.param_timeout_s)
            )
            self._armed = False
        answer: list[bool] = []
        worker = threading.Thread(
            target=lambda: answer.append(self.operator.confirm(step.message)), daemon=True
        )
        worker.start()
        while worker.is_alive():
            self._tick(self.config.tick_s, check_cells=False)
        if not answer or not answer[0]:
            raise SafetyError(f"operator declined: {step.message}")
        self._mounted = step.rotor or self._mounted
        if isinstance(self.operator, AutoOperator):
            self.operator.moved(self._mounted)
        self._event(f"cells on rotor {self._mounted}")
        self._latest.clear()
        self._wait_for_cells()
        self._arm()

    def _suspend(self) -> None:
        """Battery out of its window: zero, wait until it is back (or give up), restore target."""
        self._suspensions += 1
        target = self._target
        bat = self.rig.battery
        self._event(
            f"battery {self._battery_v():.2f} V outside [{bat.min_v}, {bat.max_v}] V: suspended"
        )
        self._u = ActuatorInputs.zero()
        self._target = self._u
        waited_from = self.clock.now()
        while not bat.resumable(self._battery_v()):
            if self.clock.now() - waited_from > bat.max_wait_s:
                raise SafetyError(
                    f"battery {self._battery_v():.2f} V did not come back into "
                    f"[{bat.min_v}, {bat.max_v}] V within {bat.max_wait_s} s"
                )
            self._tick(self.config.tick_s, check_battery=False)
        self._event(f"battery {self._battery_v():.2f} V back in the window: resuming")
        self._ramp_to(target)
        self._hold(self.rig.timing.settle_s)

    # ----- the tick -------------------------------------------------------------------------------

    def _tick(
        self,
        dt_s: float | None = None,
        on_readings: Callable[[list[CellReading]], None] | None = None,
        check_cells: bool = True,
        check_battery: bool = True,
    ) -> None:
        """Send the inputs, wait one tick, read and check everything."""
        if self.stop.is_set():
            raise KeyboardInterrupt
        dt = self.config.tick_s if dt_s is None else dt_s
        prepare = getattr(self.clock, "prepare", None)
        if prepare is not None:
            prepare(dt)  # a lockstep clock: the next setpoint advances the model by dt
        self._send(self._u)
        self._sleep(dt)
        t_poll = time.perf_counter()
        readings = self._poll_cells()
        self._polling_wall_s += time.perf_counter() - t_poll
        self._check_readings(readings)
        if on_readings is not None:
            on_readings(readings)
        if check_cells:
            self.sensor.check(self._active_cells())
        health = self._check_link()
        if check_battery and self._target != ActuatorInputs.zero():
            if not self.rig.battery.contains(float(health.battery_v)):
                raise _Suspend
        elif check_battery:
            self._check_battery_hard(float(health.battery_v))

    def _sleep(self, dt_s: float) -> None:
        t = time.perf_counter()
        self.clock.sleep(dt_s)
        self._waiting_wall_s += time.perf_counter() - t

    def _send(self, u: ActuatorInputs) -> None:
        now = time.monotonic()
        if now - self._last_send_wall > 0.2:
            # a pause in our own stream (parameter calls, prompts): a lockstep vehicle sends no
            # telemetry without setpoints, so its telemetry age counts from here
            self._stream_resumed_wall = now
        self._last_send_wall = now
        self.vehicle.send_actuator_controls(u)
        if self.recorder is not None:
            self.recorder.write("/command", self.clock.now() - self._t0, {"u": list(u.as_array())})

    def _poll_cells(self) -> list[CellReading]:
        readings = self.sensor.poll()
        for r in readings:
            self._latest[r.cell] = r
        if readings and self.recorder is not None:
            self.recorder.write(
                "/bench/loadcell",
                self.clock.now() - self._t0,
                {
                    "cell_index": [float(self._cell_index(r.cell)) for r in readings],
                    "quantity": [r.quantity for r in readings],
                },
            )
        return readings

    def _cell_index(self, name: str) -> int:
        return next(i for i, c in enumerate(self.rig.cells) if c.name == name)

    def _active_cells(self) -> list[str]:
        return [c.name for c in self.rig.cells]

    def _check_readings(self, readings: list[CellReading]) -> None:
        lim = self.rig.limits
        for r in readings:
            if r.axis == "thrust" and abs(r.quantity) > lim.max_thrust_n:
                raise SafetyError(
                    f"cell {r.cell}: thrust {r.quantity:.2f} N above the limit {lim.max_thrust_n} N"
                )
            if r.axis == "torque" and abs(r.quantity) > lim.max_torque_nm:
                raise SafetyError(
                    f"cell {r.cell}: torque {r.quantity:.3f} N m above the limit "
                    f"{lim.max_torque_nm} N m"
                )
            if r.temperature_c > lim.max_temperature_c:
                raise SafetyError(
                    f"cell {r.cell}: {r.temperature_c:.0f} C above {lim.max_temperature_c} C"
                )

    def _check_link(self) -> Health:
        h = self.vehicle.health()
        if h.heartbeat_age_s > self.config.link_timeout_s:
            raise LinkError(
                f"vehicle link lost: no heartbeat for {h.heartbeat_age_s:.2f} s "
                f"(> {self.config.link_timeout_s} s)"
            )
        tel = self.vehicle.latest()
        if tel is not None:
            age = time.monotonic() - max(tel.received_monotonic_s, self._stream_resumed_wall)
            if age > self.config.telemetry_timeout_s:
                raise LinkError(
                    f"vehicle link lost: no telemetry for {age:.2f} s "
                    f"(> {self.config.telemetry_timeout_s} s)"
                )
        if self._armed and not h.armed and h.heartbeat_age_s < 0.5:
            self._armed_lost_ticks = getattr(self, "_armed_lost_ticks", 0) + 1
            if self._armed_lost_ticks > int(1.5 / self.config.tick_s):
                raise SafetyError("the vehicle disarmed by itself during the run")
        else:
            self._armed_lost_ticks = 0
        return h

    def _battery_v(self) -> float:
        return float(self.vehicle.health().battery_v)

    def _check_battery_hard(self, v: float) -> None:
        lim = self.rig.limits
        if math.isfinite(v) and not lim.min_voltage_v <= v <= lim.max_voltage_v:
            raise SafetyError(f"battery {v:.2f} V outside the hard limits")

    # ----- records ----------------------------------------------------------------------------

    def _event(self, text: str) -> None:
        self._events.append(text)
        if self.recorder is not None:
            with contextlib.suppress(Exception):
                self.recorder.write(
                    "/events", self.clock.now() - self._t0, {"level": "info", "text": text}
                )

    def _progress(self, i: int, n: int, step: Step, eta_s: float) -> None:
        if self.on_progress is None:
            return
        readings = {k: r.quantity for k, r in sorted(self._latest.items())}
        self.on_progress(Progress(i + 1, n, _short(step), eta_s, readings))

    def _open_csv(self, resume: bool) -> None:
        if self.csv_path is None:
            return
        exists = Path(self.csv_path).exists()
        mode = "a" if resume and exists else "w"
        self._csv_file = Path(self.csv_path).open(mode, newline="")  # noqa: SIM115 - closed in run()
        self._csv = csv.writer(self._csv_file)
        if not (resume and exists):
            self._csv.writerow(csv_header(self.rig.rotors))

    def _write_sample(self, index: int, r: PointResult) -> None:
        if self.recorder is not None:
            self.recorder.write("/bench/step", r.t_s, sample_record(index, r))
        if self._csv is not None:
            self._csv.writerow(csv_row(r, self.rig.rotors))
            self._csv_file.flush()

    def _close_csv(self) -> None:
        if self._csv_file is not None:
            self._csv_file.close()


def _short(step: Step) -> str:
    return step.label if isinstance(step, Sample) else type(step).__name__


def sample_record(index: int, r: PointResult) -> dict[str, Any]:
    """The /bench/step record of one sample (what ``qrbp bench fit LOG`` reads back)."""
    p = r.point
    return {
        "index": index,
        "experiment": p.experiment,
        "direction": p.direction,
        "axis": p.axis,
        "u": [p.u1, p.u2, p.u3, p.u4],
        "swept": p.swept,
        "rotors": [float(c.rotor) for c in r.cells],
        "mean": [c.mean for c in r.cells],
        "std": [c.std for c in r.cells],
        "count": [float(c.count) for c in r.cells],
        "battery_v": r.battery_v,
    }


def result_from_record(rec: dict[str, Any]) -> PointResult:
    """Inverse of :func:`sample_record`."""
    u = rec["u"]
    rotors = tuple(int(x) for x in rec["rotors"])
    point = StandPoint(
        rec["experiment"],
        u[0],
        u[1],
        u[2],
        u[3],
        rec["swept"],
        rec["direction"],
        rotors,
        rec["axis"],
    )
    cells = tuple(
        CellStats(int(ro), rec["axis"], float(m), float(s), int(n))
        for ro, m, s, n in zip(rec["rotors"], rec["mean"], rec["std"], rec["count"])
    )
    return PointResult(point, cells, float(rec.get("battery_v") or "nan"), float(rec["t_s"]))


def _result_to_json(r: PointResult) -> dict[str, Any]:
    return {"t_s": r.t_s, **sample_record(-1, r)}


def _result_from_json(d: dict[str, Any]) -> PointResult:
    return result_from_record(d)


def csv_header(rotors: int) -> list[str]:
    """Columns as thrust-stand software writes them: ``Name (unit)``."""
    cols = [
        "Time (s)",
        "Experiment ()",
        "Direction ()",
        "U1 ()",
        "U2 ()",
        "U3 ()",
        "U4 ()",
        "Axis ()",
    ]
    for i in range(1, rotors + 1):
        cols += [f"Rotor {i} mean (N or N m)", f"Rotor {i} std (N or N m)", f"Rotor {i} samples ()"]
    return cols + ["Voltage (V)"]


def csv_row(r: PointResult, rotors: int) -> list[Any]:
    p = r.point
    row: list[Any] = [f"{r.t_s:.3f}", p.experiment, p.direction, p.u1, p.u2, p.u3, p.u4, p.axis]
    by = {c.rotor: c for c in r.cells}
    for i in range(1, rotors + 1):
        c = by.get(i)
        row += [f"{c.mean:.6g}", f"{c.std:.3g}", c.count] if c else ["", "", ""]
    return row + [f"{r.battery_v:.3f}"]


def journal_header(rig: Rig, plan: Plan) -> dict[str, Any]:
    from bench.plans.stand import expected_samples

    return {
        "rig": rig.name,
        "plan": plan.name,
        "fingerprint": plan.fingerprint(),
        "steps": len(plan.steps()),
        "timing": asdict(rig.timing),
        "expected_samples": expected_samples(plan),  # per experiment: a fit checks it has all
    }
