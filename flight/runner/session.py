"""One way to assemble a flight, for ``qrbp fly`` and the ground station alike.

:func:`prepare_flight` turns a :class:`FlightRequest` (controller and gain set, calibration file,
trajectory, vehicle URL, loop settings) into a :class:`PreparedFlight`: the controller through the
one resolver (:mod:`flight.control.resolver`), the calibration read and validated through the one
format (:mod:`flight.control.calibration_file`) and checked against what the trajectory needs
(:mod:`flight.control.coverage`: refused in one line when a map folds back where needed, warned
when the flight would reach beyond a map), the trajectory through the one pre-flight check
(:mod:`flight.trajectory.preflight`: flight area, what the vehicle can follow, duration, finite
values), and the log's metadata and attachments. Everything is
refused before anything arms. The same request gives the same metadata whichever front end made
it; :meth:`PreparedFlight.open_recorder` and :meth:`PreparedFlight.runner` then use it.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from flight.control.calibration_file import ATTACHMENT_NAME, CalibrationFile, read_calibration_file
from flight.control.coverage import Coverage
from flight.control.resolver import resolve_controller, uses_calibration
from flight.errors import ConfigError
from flight.runner.runner import ControllerRunner, LandingConfig, StartConfig
from flight.runner.selection import Selection, check_selection
from flight.runner.watchdog import WatchdogConfig
from flight.trajectory.flight_area import FlightArea
from flight.trajectory.preflight import VehicleLimits, calibration_coverage, check_trajectory
from flight.types import FlightController, Trajectory

CONFIG_ATTACHMENT = "config.json"
GAIN_SET_ATTACHMENT = "gain_set.toml"


@dataclass(frozen=True)
class FlightRequest:
    """What a front end asks to fly (``calibration=None``: ``calib_data/default.json``).

    ``trajectory_source`` names where the trajectory came from (``{"profile": name, "params": ...}``
    or ``{"file": file name}``); ``trajectory_files`` are the bytes of trajectory files, attached to
    the log with their hashes in the metadata.
    """

    trajectory: Trajectory
    trajectory_source: Mapping[str, Any]
    vehicle_url: str
    controller: str | None = None
    gain_set: str | None = None
    adaptation: bool = True
    calibration: Path | None = None
    rate_hz: float = 100.0
    lockstep: bool = False
    realtime_priority: int | None = None
    backend: str = "pymavlink"
    trajectory_files: Mapping[str, bytes] = field(default_factory=dict)
    flight_area: FlightArea = field(default_factory=FlightArea)
    watchdog: WatchdogConfig = field(default_factory=WatchdogConfig)
    landing: LandingConfig = field(default_factory=LandingConfig)
    start: StartConfig = field(default_factory=StartConfig)


@dataclass(frozen=True)
class PreparedFlight:
    """A checked flight: controller, calibration, its coverage, and the log's contents."""

    request: FlightRequest
    controller: FlightController
    calibration: CalibrationFile | None
    coverage: Coverage
    area_summary: str
    metadata: dict[str, Any]
    attachments: dict[str, bytes]

    @property
    def warnings(self) -> tuple[str, ...]:
        """What the user is told before arming (the flight may go on)."""
        return coverage_warnings(self.calibration, self.coverage) + setpoint_path_warnings(
            self.request.vehicle_url, self.request.controller
        )

    def open_recorder(self, path: Path) -> Any:
        """The flight log at ``path`` with this flight's metadata and attachments."""
        from flight.log.recorder import Recorder

        try:
            return Recorder(path, "flight", self.metadata, self.attachments)
        except OSError as err:
            raise ConfigError(f"{path}: cannot write the flight log: {err.strerror}") from err

    def runner(self, vehicle: Any, recorder: Any) -> ControllerRunner:
        """The runner of this flight on a connected ``vehicle`` (``recorder`` may be None)."""
        r = self.request
        return ControllerRunner(
            vehicle,
            self.controller,
            r.trajectory,
            recorder,
            rate_hz=r.rate_hz,
            watchdog=r.watchdog,
            lockstep=r.lockstep,
            landing=r.landing,
            start=r.start,
            realtime_priority=r.realtime_priority,
        )


def setpoint_path_warnings(vehicle_url: str, controller: str | None) -> tuple[str, ...]:
    """A warning when U2..U4 go through PX4's control allocation (``dds:`` thrust-and-torque)
    while the controller's maps were fitted through the thesis's Pixhawk mixer: the moment per
    unit U then differs (docs/facts.md, "thrust-and-torque and the thesis maps")."""
    from flight.link.urls import parse_url

    try:
        url = parse_url(vehicle_url)
    except ConfigError:
        return ()
    if url.scheme != "dds" or url.options.get("setpoints", "thrust-torque") == "motors":
        return ()
    if not uses_calibration(controller):
        return ()
    return (
        f"vehicle {vehicle_url}: thrust-and-torque setpoints go through PX4's control allocation, "
        "not the Pixhawk mixer the calibration's U2..U4 maps were fitted through (on the "
        "simulated vehicle 7.3x / 5.8x / 1.4x the moment per unit U); fly --setpoints motors, or "
        "fit the maps on this path (docs/facts.md)",
    )


def coverage_warnings(cal: CalibrationFile | None, coverage: Coverage) -> tuple[str, ...]:
    """The coverage warnings as one line each, naming the file."""
    where = cal.path if cal else ""
    return tuple(f"calibration {where}: {w}" for w in coverage.warnings)


def load_checked_calibration(
    path: Path | None, trajectory: Trajectory, vehicle: Any
) -> tuple[CalibrationFile, Coverage]:
    """Read ``path`` and check it covers ``trajectory``; a map folding back where needed raises."""
    cal_file = read_calibration_file(path)
    coverage = calibration_coverage(cal_file.calibration, cal_file.path, trajectory, vehicle)
    return cal_file, coverage


def calibration_for(
    controller: str | None, path: Path | None, trajectory: Trajectory, vehicle: Any = None
) -> tuple[CalibrationFile | None, Coverage]:
    """The checked calibration ``controller`` flies along ``trajectory`` (None: it flies no
    thrust maps, and naming a file for it is refused)."""
    if not uses_calibration(controller):
        if path is not None:
            raise ConfigError(
                f"--calibration {path}: controller {controller!r} flies no thrust maps"
            )
        return None, Coverage((), ())
    if vehicle is None:
        from flight.model.params import load_vehicle

        vehicle = load_vehicle()
    return load_checked_calibration(path, trajectory, vehicle)


def prepare_flight(request: FlightRequest, vehicle_model: Any = None) -> PreparedFlight:
    """Resolve, load and check everything of ``request`` (raises QrbpError; nothing is armed)."""
    from flight.model.params import load_vehicle

    vehicle = vehicle_model if vehicle_model is not None else load_vehicle()
    label = _trajectory_label(request.trajectory_source)
    area_summary = check_trajectory(
        request.trajectory, label, request.flight_area, VehicleLimits.of(vehicle)
    )
    selection = check_selection(request.controller, request.gain_set, request.rate_hz)
    name = selection.controller
    cal_file, coverage = calibration_for(name, request.calibration, request.trajectory, vehicle)
    controller = resolve_controller(
        name,
        request.rate_hz,
        vehicle,
        gain_set=selection.gain_set,  # the one parsed from the bytes hashed into the log
        adaptation=request.adaptation,
        calibration=cal_file.calibration if cal_file else None,
    )
    metadata = flight_metadata(request, selection, cal_file)
    attachments = dict(request.trajectory_files)
    if selection.gain_set_bytes is not None:
        attachments[GAIN_SET_ATTACHMENT] = selection.gain_set_bytes
    if cal_file is not None:
        attachments[ATTACHMENT_NAME] = cal_file.data
    attachments[CONFIG_ATTACHMENT] = json.dumps(metadata["config"]).encode()
    return PreparedFlight(
        request, controller, cal_file, coverage, area_summary, metadata, attachments
    )


def flight_metadata(
    request: FlightRequest, selection: Selection, cal: CalibrationFile | None
) -> dict[str, Any]:
    """The log's metadata records: ``config``, ``calibration`` and ``safety``."""
    trajectory = dict(request.trajectory_source)
    trajectory["files"] = {
        n: hashlib.sha256(data).hexdigest() for n, data in request.trajectory_files.items()
    }
    trajectory["duration_s"] = float(request.trajectory.duration_s)
    config = {
        "vehicle": request.vehicle_url,
        "backend": request.backend,
        "controller": selection.controller,
        "gain_set": selection.gain_set_label,  # a name, or the TOML file's path as given
        "gain_set_sha256": selection.gain_set_sha256,  # of the exact bytes flown
        "adaptation": bool(request.adaptation),
        "trajectory": trajectory,
        "rate_hz": float(request.rate_hz),
        "lockstep": bool(request.lockstep),
        "realtime_priority": request.realtime_priority,
        "calibration_file": str(cal.path) if cal else None,
    }
    safety = {
        "watchdog": dataclasses.asdict(request.watchdog),
        "landing": dataclasses.asdict(request.landing),
        "start": dataclasses.asdict(request.start),
        "flight_area": dataclasses.asdict(request.flight_area),
    }
    out: dict[str, Any] = {"config": config, "safety": safety}
    if cal is not None:
        out["calibration"] = cal.log_metadata()
    return out


def _trajectory_label(source: Mapping[str, Any]) -> str:
    return str(source.get("file") or source.get("profile") or "trajectory")
