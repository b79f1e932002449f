"""The runner's state machine and its termination reasons (pure).

::

    IDLE --check--> CHECKED --arm (explicit)--> ARMED --start--> STARTING --offboard ack--> RUNNING
    RUNNING --hold--> HOLDING            RUNNING|HOLDING --land / trajectory end--> LANDING
    LANDING --on the ground, outputs zero--> DISARMED
    any state --stop / watchdog ABORT / exception--> ABORTED

``STARTING`` is the pre-offboard phase: zero-thrust actuator controls are streamed above 2 Hz
(PX4 refuses OFFBOARD without a live setpoint stream) until the mode switch is acknowledged.
DISARMED and ABORTED are final; every way into them has driven the outputs to zero and disarmed.
"""

from __future__ import annotations

import enum

from flight.errors import SafetyError


class RunnerState(enum.Enum):
    IDLE = "IDLE"
    CHECKED = "CHECKED"
    ARMED = "ARMED"
    STARTING = "STARTING"
    RUNNING = "RUNNING"
    HOLDING = "HOLDING"
    LANDING = "LANDING"
    DISARMED = "DISARMED"
    ABORTED = "ABORTED"

    @property
    def final(self) -> bool:
        return self in (RunnerState.DISARMED, RunnerState.ABORTED)

    @property
    def flying(self) -> bool:
        """States in which the controller drives the outputs."""
        return self in (RunnerState.RUNNING, RunnerState.HOLDING, RunnerState.LANDING)


class Termination(enum.Enum):
    """Why a run ended; ``value`` is the readable reason printed and logged."""

    COMPLETED = "trajectory completed, landed and disarmed"
    LANDED_ON_REQUEST = "landed on request and disarmed"
    STOPPED = "emergency stop requested: outputs zeroed, disarmed"
    WATCHDOG = "watchdog abort: outputs zeroed, disarmed"
    LINK_LOST = "vehicle link lost: outputs zeroed, disarm attempted"
    VEHICLE_REFUSED = "vehicle refused a command (arm, mode or offboard)"
    VEHICLE_LEFT_OFFBOARD = "vehicle left OFFBOARD or disarmed itself (PX4 failsafe or pilot)"
    INTERRUPTED = "interrupted (Ctrl-C): outputs zeroed, disarmed"
    ERROR = "internal error: outputs zeroed, disarmed"

    @property
    def success(self) -> bool:
        return self in (Termination.COMPLETED, Termination.LANDED_ON_REQUEST)


_ALLOWED: dict[RunnerState, frozenset[RunnerState]] = {
    RunnerState.IDLE: frozenset({RunnerState.CHECKED}),
    RunnerState.CHECKED: frozenset({RunnerState.ARMED, RunnerState.CHECKED}),
    RunnerState.ARMED: frozenset({RunnerState.STARTING, RunnerState.DISARMED}),
    RunnerState.STARTING: frozenset({RunnerState.RUNNING, RunnerState.DISARMED}),
    RunnerState.RUNNING: frozenset({RunnerState.HOLDING, RunnerState.LANDING}),
    RunnerState.HOLDING: frozenset({RunnerState.LANDING}),
    RunnerState.LANDING: frozenset({RunnerState.DISARMED}),
    RunnerState.DISARMED: frozenset(),
    RunnerState.ABORTED: frozenset(),
}


def can_transition(current: RunnerState, target: RunnerState) -> bool:
    """Whether ``current`` -> ``target`` is allowed (ABORTED is reachable from every live state)."""
    if target is RunnerState.ABORTED:
        return not current.final
    return target in _ALLOWED[current]


def transition(current: RunnerState, target: RunnerState) -> RunnerState:
    """Return ``target`` or raise :class:`SafetyError` naming the refused transition."""
    if not can_transition(current, target):
        raise SafetyError(f"runner cannot go from {current.value} to {target.value}")
    return target
