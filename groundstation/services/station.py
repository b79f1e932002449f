"""The ground station's services wired together (no viser): what the panels and the CLI use."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from flight.outputs import logs_dir
from groundstation.services.actuator_test import ActuatorTestService
from groundstation.services.calibrations import CalibrationCatalog
from groundstation.services.connection import VehicleConnection
from groundstation.services.controller_host import ControllerChoice, ControllerHost
from groundstation.services.errors import ActionRefused
from groundstation.services.inspector import MessageInspector
from groundstation.services.notifications import NotificationCenter
from groundstation.services.parameters import ParameterService
from groundstation.services.recording import RecordingControl
from groundstation.services.session import ControlSession
from groundstation.services.telemetry import TelemetryHistory
from groundstation.services.trajectories import TrajectoryStore


@dataclass(frozen=True)
class StationConfig:
    """How ``qrbp gcs`` was asked to run."""

    connect_url: str | None = None  # None: the embedded simulated vehicle
    backend: str = "pymavlink"
    stand: str = "free"  # what the vehicle is on; anything but free allows the actuator test
    sim_speed: float = 1.0
    record_dir: Path = field(default_factory=logs_dir)
    record: bool = True
    rate_hz: float = 100.0
    realtime_priority: int | None = None  # SCHED_FIFO level for the runner's flights (None: off)
    controller: str = "mrac"
    gain_set: str = "hover"
    calibration: Path | None = None  # None: calib_data/default.json
    calib_dir: Path = Path("calib_data")  # what the calibration picker lists


class Station:
    """All services of one ground-station process."""

    def __init__(self, config: StationConfig) -> None:
        self.config = config
        self.session = ControlSession()
        self.notices = NotificationCenter()
        self.connection = VehicleConnection()
        self.store = TrajectoryStore()
        self.history = TelemetryHistory()
        self.recording = RecordingControl(config.record_dir, enabled=config.record)
        self.calibrations = CalibrationCatalog(config.calib_dir, config.calibration)
        self.host = ControllerHost(
            self.connection,
            self.store,
            self.history,
            self.notices,
            self.recording,
            self.calibrations,
            rate_hz=config.rate_hz,
            realtime_priority=config.realtime_priority,
        )
        self.host.choose(ControllerChoice(config.controller, config.gain_set))
        self.parameters = ParameterService(
            self.connection, self.notices, config.record_dir / "parameter-changes.jsonl"
        )
        self.inspector = MessageInspector()
        self.connection.on_vehicle(self.inspector.attach)
        self.actuator_test = ActuatorTestService(self.connection, self.session, self.notices)

    def open_vehicle(self) -> None:
        """Connect as configured (simulated by default)."""
        cfg = self.config
        if cfg.connect_url:
            self.connection.connect(cfg.connect_url, backend=cfg.backend, stand=cfg.stand)
        else:
            self.connection.start_simulated(stand=cfg.stand, speed=cfg.sim_speed)
        self.notices.success("Connected", self.connection.label)

    def connect(self, url: str) -> None:
        """Connect to the vehicle at ``url`` (refused while a flight runs)."""
        self._refuse_during_flight("connect")
        self.connection.connect(url, backend=self.config.backend, stand=self.config.stand)
        self.notices.success("Connected", self.connection.label)

    def start_simulated(self) -> None:
        self._refuse_during_flight("start simulated vehicle")
        self.connection.start_simulated(stand=self.config.stand, speed=self.config.sim_speed)
        self.notices.success("Connected", self.connection.label)

    def disconnect(self) -> None:
        self._refuse_during_flight("disconnect")
        self.connection.close()
        self.notices.info("Disconnected", "no vehicle")

    def _refuse_during_flight(self, action: str) -> None:
        runner = self.host.runner
        if runner is not None and not runner.state.final:
            raise ActionRefused(
                f"'{action}' refused: a flight is in progress ({runner.state.value})"
            )

    def close(self) -> None:
        """Safe shutdown: stop any flight (zero, disarm), close the log and the link."""
        self.actuator_test.stop()
        runner = self.host.runner
        if runner is not None and not runner.state.final:
            runner.stop("ground station shutting down")
            runner.wait(5.0)
        self.recording.close()
        self.connection.close()
