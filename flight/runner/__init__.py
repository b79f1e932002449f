"""flight/runner: the real-time controller runner behind ``qrbp fly`` and the ground station.

- :mod:`flight.runner.watchdog`: pure OK / HOLD / ABORT decision per tick (stale, invalid,
  jumping telemetry; overruns);
- :mod:`flight.runner.states`: the state machine and termination reasons;
- :mod:`flight.runner.timing`, :mod:`flight.runner.pacing`: absolute-deadline ticks (real time) or
  lockstep with a simulated vehicle;
- :mod:`flight.runner.runner`: :class:`ControllerRunner` (check, arm, start, hold, land, stop);
- :mod:`flight.runner.ticklog`: per-tick records and their background writer to the MCAP log.
"""

from flight.runner.runner import (
    ControllerRunner,
    LandingConfig,
    RunnerStatus,
    RunResult,
    StartConfig,
)
from flight.runner.states import RunnerState, Termination
from flight.runner.ticklog import TickRecord
from flight.runner.watchdog import Verdict, WatchdogConfig

__all__ = [
    "ControllerRunner",
    "LandingConfig",
    "RunResult",
    "RunnerState",
    "RunnerStatus",
    "StartConfig",
    "Termination",
    "TickRecord",
    "Verdict",
    "WatchdogConfig",
]
