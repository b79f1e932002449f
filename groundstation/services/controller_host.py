"""Controller host: the flight procedure behind the control panel, on the flight runner's ControllerRunner.

One flight at a time: ``arm`` (with the confirmation the page asks for) assembles the flight
through :mod:`flight.runner.session` as ``qrbp fly`` does (controller and gain set, the picked
calibration checked against the trajectory, flight area, log metadata), opens the log when
recording is on, creates the runner for the selected trajectory and runs its checks and arming; ``start``, ``hold``, ``land`` and ``stop`` go to the
runner; ``emergency_stop`` blocks the runner's outputs and force-disarms the vehicle directly, so it
works with or without a runner and even if the runner is stuck. Every tick the runner reports is
turned into the commanded half of the live plots.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

import flight.control
from flight.control.resolver import DEFAULT_GAIN_SET, uses_calibration
from flight.errors import LinkError, QrbpError, SafetyError
from flight.link.vehicle import FlightMode
from flight.model.params import load_vehicle
from flight.runner.selection import UNNAMED_GAIN_SETS
from flight.runner.session import FlightRequest, prepare_flight
from flight.runner.states import RunnerState
from groundstation.services.calibrations import CalibrationCatalog
from groundstation.services.connection import VehicleConnection
from groundstation.services.errors import ActionRefused
from groundstation.services.notifications import NotificationCenter
from groundstation.services.recording import RecordingControl
from groundstation.services.telemetry import N_CH, TelemetryHistory
from groundstation.services.trajectories import TrajectoryStore

DEFAULT_PROFILE = "hover"
"""The trajectory selected when the ground station starts."""

SELF_DISARM_S = 0.5
"""How long the vehicle must report disarmed while the runner waits for Start before the run is
ended (PX4 disarms a vehicle armed on the ground that does not take off, COM_DISARM_PRFLT)."""

#: Diagnostic keys a controller may use for its attitude commands (roll, pitch, yaw), by priority.
ATTITUDE_CMD_KEYS = (
    ("phi_cmd_rad", "theta_cmd_rad", "psi_cmd_rad"),
    ("roll_cmd_rad", "pitch_cmd_rad", "yaw_cmd_rad"),
)


PRIORITY_NOTICE = "Normal priority"
"""Title of the notice that the asked real-time priority was refused (``qrbp gcs`` prints it)."""


@dataclass(frozen=True, slots=True)
class ControllerChoice:
    name: str = "mrac"
    gain_set: str = "hover"
    adaptation: bool = True


@dataclass(frozen=True, slots=True)
class ArmCheck:
    """What the arm confirmation shows: whether arming may proceed and why not."""

    ok: bool
    problems: tuple[str, ...]
    summary: str


@dataclass(frozen=True, slots=True)
class HostStatus:
    state: str  # the runner's state, or "NO RUN"
    t_s: float
    reason: str
    trajectory: str
    controller: str
    recording: str


def controller_options() -> dict[str, tuple[str, ...]]:
    """Controller names and their gain sets.

    ``mrac`` is the thesis's adaptive controller with the gain sets in ``flight/control/gains``;
    ``baseline`` is the same without adaptation, with the same gain sets (each by the name the
    flight log records: "default" is offered as what it flies, :data:`DEFAULT_GAIN_SET`).
    """
    assert flight.control.__file__ is not None  # a package imported from its folder
    gains_dir = Path(flight.control.__file__).parent / "gains"
    sets = tuple(sorted(p.stem for p in gains_dir.glob("*.toml")))
    return {"mrac": sets, "baseline": sets}


class ControllerHost:
    """Runs flights for the ground station (see the module docstring)."""

    def __init__(
        self,
        connection: VehicleConnection,
        store: TrajectoryStore,
        history: TelemetryHistory,
        notices: NotificationCenter,
        recording: RecordingControl,
        calibrations: CalibrationCatalog,
        rate_hz: float = 100.0,
        realtime_priority: int | None = None,
    ) -> None:
        self.connection = connection
        self.store = store
        self.history = history
        self.notices = notices
        self.recording = recording
        self.rate_hz = rate_hz
        self.realtime_priority = realtime_priority
        self.calibrations = calibrations
        self._lock = threading.RLock()
        self._runner: Any = None
        self._choice = ControllerChoice()
        self._trajectory_name = ""
        self._commanded = np.full(N_CH, np.nan)
        self._commanded_until_s = -np.inf
        self._priority_reported_for: Any = None
        self.last_command_monotonic_s = float("nan")
        """When the last control action reached the vehicle (for the click-to-link benchmark)."""
        self.estop_at_s: float | None = None
        """Wall-clock time of the last emergency stop since the last arm (None: none)."""
        connection.add_sample_listener(self._on_sample)
        self._select_default_trajectory()

    def _select_default_trajectory(self) -> None:
        """The built-in hover profile with its defaults is selected until another is chosen,
        so a flight needs no trajectory step."""
        if self.store.selected is None:
            with contextlib.suppress(QrbpError):
                self.store.select(self.store.add_profile(DEFAULT_PROFILE).entry_id)

    # ---------------------------------------------------------------- selection
    def choose(self, choice: ControllerChoice) -> None:
        """The next flight's controller; "default" (or no gain set) is stored as the name the
        flight flies and logs, so the page, the status and the log say the same."""
        if choice.gain_set in UNNAMED_GAIN_SETS:
            choice = replace(choice, gain_set=DEFAULT_GAIN_SET)
        with self._lock:
            if self._runner is not None and not self._runner.state.final:
                raise ActionRefused(
                    "a flight is in progress; the controller applies to the next one"
                )
            self._choice = choice

    @property
    def choice(self) -> ControllerChoice:
        return self._choice

    def options(self) -> dict[str, tuple[str, ...]]:
        """:func:`controller_options` plus the current choice's gain set (a TOML file named on
        the command line), so the page offers, and keeps, exactly what was asked for."""
        opts = controller_options()
        c = self._choice
        if c.name in opts and c.gain_set not in opts[c.name]:
            opts[c.name] = (*opts[c.name], c.gain_set)
        return opts

    # ---------------------------------------------------------------- arming
    def arm_check(self) -> ArmCheck:
        """Everything the confirmation dialog shows before arming."""
        problems = []
        entry = self.store.selected
        if entry is None:
            problems.append("no trajectory selected")
        if not self.connection.connected:
            problems.append("no vehicle connected")
        else:
            h = self.connection.health()
            if h.armed:
                problems.append("vehicle is already armed")
            # a disarmed vehicle left in OFFBOARD fails PX4's pre-arm (no setpoint stream);
            # arm() switches it to HOLD first, so that failure is not a reason to refuse
            if not h.prearm_ok and not (h.mode is FlightMode.OFFBOARD and not h.armed):
                problems.append("vehicle pre-arm checks failing")
            if h.heartbeat_age_s > 3.0:
                problems.append(f"no heartbeat for {h.heartbeat_age_s:.1f} s")
        with self._lock:
            if self._runner is not None and not self._runner.state.final:
                problems.append(f"a flight is in progress ({self._runner.state.value})")
        c = self._choice
        calibration, warnings = self._calibration_check(entry, problems)
        summary = (
            f"Arm {self.connection.label} with {c.name}/{c.gain_set}"
            f"{'' if c.adaptation else ' (adaptation off)'} for "
            f"{entry.name if entry else '(none)'}"
            f"{' — ' + entry.summary if entry else ''}; "
            f"calibration {calibration}; "
            f"recording {'on' if self.recording.enabled else 'off'}. "
            + "".join(f"Warning: {w}. " for w in warnings)
            + "Press Start soon after arming: like PX4, the vehicle disarms itself when armed "
            "on the ground without taking off."
        )
        return ArmCheck(not problems, tuple(problems), summary)

    def _calibration_check(self, entry: Any, problems: list[str]) -> tuple[str, tuple[str, ...]]:
        """The next flight assembled as :meth:`arm` will (the one pre-flight check of the
        trajectory, the choice, the calibration against the trajectory); what it refuses is a
        problem, its warnings are shown."""
        path = self.calibrations.selected_path
        if entry is None:
            return path.name, ()
        try:
            flight = prepare_flight(self.flight_request(entry), load_vehicle())
        except QrbpError as err:
            problems.append(str(err))
            return path.name, ()
        if not uses_calibration(self._choice.name):
            return "(none: the controller flies no thrust maps)", ()
        return path.name, flight.coverage.warnings

    def flight_request(self, entry: Any) -> FlightRequest:
        """What the next flight asks for, in the terms ``qrbp fly`` uses (same log metadata)."""
        c = self._choice
        return FlightRequest(
            trajectory=entry.trajectory,
            trajectory_source=entry.source,
            trajectory_files=entry.files,
            vehicle_url=self.connection.url,
            backend=self.connection.backend,
            controller=c.name,
            gain_set=c.gain_set,
            adaptation=c.adaptation,
            calibration=self.calibrations.selected,
            rate_hz=self.rate_hz,
            lockstep=self.connection.lockstep,
            realtime_priority=self.realtime_priority,
            flight_area=self.store.area,
        )

    def arm(self, confirmed: bool) -> None:
        """Build controller and runner, check, arm. ``confirmed`` is the user's explicit yes."""
        if not confirmed:
            raise SafetyError("arming needs an explicit confirmation")
        check = self.arm_check()
        if not check.ok:
            raise ActionRefused("cannot arm: " + "; ".join(check.problems))
        entry = self.store.selected
        assert entry is not None
        flight = prepare_flight(self.flight_request(entry))
        self._leave_offboard()
        recorder = self.recording.open(entry.name, flight.metadata, flight.attachments)
        runner = flight.runner(self.connection.vehicle, recorder)
        try:
            runner.check()
            runner.arm()
        except QrbpError:
            self.recording.close()
            raise
        runner.subscribe(self._on_tick)
        with self._lock:
            self._runner = runner
            self._trajectory_name = entry.name
        self.estop_at_s = None
        self.last_command_monotonic_s = time.monotonic()
        threading.Thread(target=self._await_end, args=(runner,), daemon=True).start()
        self.notices.warning("Armed", check.summary)

    def _leave_offboard(self) -> None:
        """Disarmed in OFFBOARD (after a flight) -> HOLD, as PX4 refuses to arm in OFFBOARD
        without a setpoint stream; the runner requests OFFBOARD itself after its pre-roll."""
        vehicle = self.connection.vehicle
        h = vehicle.health()
        if h.mode is FlightMode.OFFBOARD and not h.armed:
            vehicle.set_mode(FlightMode.HOLD)
            deadline = time.monotonic() + 3.0
            while not vehicle.health().prearm_ok and time.monotonic() < deadline:
                time.sleep(0.05)

    # ---------------------------------------------------------------- flight commands
    def _active(self, action: str) -> Any:
        with self._lock:
            runner = self._runner
        if runner is None or runner.state.final:
            raise ActionRefused(f"'{action}' refused: no flight armed (arm first)")
        return runner

    def start(self) -> None:
        self._active("start").start()
        self.last_command_monotonic_s = time.monotonic()
        self.notices.info("Started", f"flying {self._trajectory_name}")

    def hold(self) -> None:
        self._active("hold").hold()
        self.last_command_monotonic_s = time.monotonic()
        self.notices.info("Hold", "holding the current position")

    def land(self) -> None:
        self._active("land").land()
        self.last_command_monotonic_s = time.monotonic()
        self.notices.info("Landing", "descending to the start height, then disarming")

    def stop(self) -> None:
        self._active("stop").stop("stop requested from the ground station")
        self.last_command_monotonic_s = time.monotonic()
        self.notices.warning("Stopped", "outputs zeroed, vehicle disarmed")

    def emergency_stop(self) -> str:
        """Zero the outputs and force-disarm, with or without a runner. Returns what was done."""
        done = []
        with self._lock:
            runner = self._runner
        if runner is not None and not runner.state.final:
            runner.stop("EMERGENCY STOP from the ground station")
            done.append("runner stopped (outputs zeroed)")
        if self.connection.connected:
            try:
                self.connection.vehicle.disarm(force=True)
                done.append("vehicle force-disarmed")
            except (LinkError, OSError) as err:
                done.append(f"force-disarm failed: {err}")
        self.last_command_monotonic_s = time.monotonic()
        self.estop_at_s = time.time()
        text = "; ".join(done) or "nothing to stop (no vehicle connected)"
        self.notices.error("EMERGENCY STOP", text)
        return text

    # ---------------------------------------------------------------- status and plots
    def status(self) -> HostStatus:
        with self._lock:
            runner = self._runner
        c = self._choice
        rec = self.recording.active_path
        recording = (
            f"recording to {rec.name}"
            if rec
            else ("on (next flight)" if self.recording.enabled else "off")
        )
        if runner is None:
            return HostStatus("NO RUN", 0.0, "", "", f"{c.name}/{c.gain_set}", recording)
        s = runner.status()
        return HostStatus(
            s.state.value,
            s.t_s,
            s.reason,
            self._trajectory_name,
            f"{c.name}/{c.gain_set}",
            recording,
        )

    @property
    def runner(self) -> Any:
        return self._runner

    def _watch_until_end(self, runner: Any) -> Any:
        """Wait for the run to end; while it waits for Start, follow the vehicle: a vehicle that
        disarmed itself ends the run (zero, disarm, final state), so the page leaves ARMED and
        the next Arm is accepted."""
        disarmed_since: float | None = None
        while True:
            result = runner.wait(0.1)
            if result is not None or runner.state.final:
                return result
            if runner.state is not RunnerState.ARMED:
                disarmed_since = None
                continue
            try:
                armed = self.connection.health().armed
            except (LinkError, OSError, QrbpError):
                continue
            now = time.monotonic()
            if armed:
                disarmed_since = None
            elif disarmed_since is None:
                disarmed_since = now
            elif now - disarmed_since >= SELF_DISARM_S:
                runner.stop("the vehicle disarmed itself before Start (armed without taking off)")
                return runner.wait(5.0)

    def _on_tick(self, rec: Any) -> None:
        """Runner thread: remember the commanded half of the plot rows (keep it short)."""
        cmd = np.full(N_CH, np.nan)
        cmd[0:3] = np.asarray(rec.setpoint.pos_ned_m, dtype=float)
        att = rec.setpoint.attitude_cmd_rad
        if att is not None:
            cmd[3:6] = att
        else:
            diag = rec.diagnostics
            for keys in ATTITUDE_CMD_KEYS:
                if keys[0] in diag or keys[1] in diag:
                    cmd[3:6] = [diag.get(k, np.nan) for k in keys]
                    break
            if np.isnan(cmd[5]):
                cmd[5] = rec.setpoint.yaw_rad
        with self._lock:
            self._commanded = cmd
            self._commanded_until_s = time.monotonic() + 0.5
        if math.isfinite(rec.setpoint.yaw_rad):
            self.connection.heading_rad = float(rec.setpoint.yaw_rad)
        self._report_priority_refusal()

    def _report_priority_refusal(self) -> None:
        """Once per flight: the asked real-time priority was refused (the flight goes on)."""
        runner = self._runner
        refused = getattr(runner, "realtime_refused", None)
        if refused and runner is not self._priority_reported_for:
            self._priority_reported_for = runner
            self.notices.warning(
                PRIORITY_NOTICE, f"{refused}; the controller runs at normal priority"
            )

    def commanded_now(self) -> np.ndarray | None:
        with self._lock:
            if time.monotonic() > self._commanded_until_s:
                return None
            return self._commanded.copy()

    def _on_sample(self, t_s: float, measured: np.ndarray) -> None:
        self.history.append(t_s, measured, self.commanded_now())

    def _await_end(self, runner: Any) -> None:
        result = self._watch_until_end(runner)
        path = self.recording.close()
        with contextlib.suppress(QrbpError, OSError):  # best effort: ready for the next arm
            self._leave_offboard()
        if result is None:
            return
        saved = f" Log: {path}" if path else ""
        if result.success:
            self.notices.success("Flight ended", f"{result.termination.value}.{saved}")
        else:
            self.notices.error(
                "Flight aborted", f"{result.termination.value}: {result.reason}.{saved}"
            )
