"""One stand run end to end (Algorithms 4.2.1-4.2.4): plan, run on the stand, fit, write the maps.

``qrbp bench characterize|thrust|mx|my|mz`` and ``qrbp bench fit`` call these functions; the
ground station and scripts can call them the same way. A run folder holds ``journal.jsonl`` (every
sample, resumable), ``run.mcap``, ``samples.csv``, the plots and, by default, ``calib_data/``.
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from bench.files import write_fit_calibration
from bench.fitting.geometry import arms_from_vehicle
from bench.fitting.maps import deviation_from_thesis, fit_stand
from bench.journal import Journal
from bench.plans.stand import (
    PlanTiming,
    StandConfig,
    StandGrids,
    characterization_plan,
    experiment_plan,
)
from bench.rig import load_rig
from bench.runlog import read_results
from flight.errors import CalibrationError, ConfigError
from flight.outputs import check_folder, check_not_existing

FAST_TICK_S = 0.05
"""Runner tick of the simulated stand in simulated time: each tick is one lockstep setpoint
(20 Hz of simulated time, well above PX4's 2 Hz offboard minimum; 2.5 rotor time constants)."""
TICK_S = 0.01
"""Runner tick on the wall clock (hardware, or the simulated stand in real time)."""
SIM_OFFBOARD_LOSS_S = 3.0
"""COM_OF_LOSS_T on the simulated vehicle: the offboard-loss failsafe runs on the wall clock, and
a starved CI machine can pause this process for more than PX4's 1 s (hardware keeps 1 s)."""
FAST_HOLD_TICK_S = 0.2
"""In simulated time, holds advance the lockstep model 0.2 s per setpoint (checks every 0.2 s of
simulated time, below the 0.25 s stale limit)."""
PROPS_DIR = Path(__file__).resolve().parents[1] / "tests" / "data" / "props"
"""The manufacturer's propeller tables (``docs/data-sources.md``): the maps are plotted against
them when the folder is there (a source checkout)."""

EXPERIMENTS = ("thrust", "mx", "my", "mz")
RUN_FILES = ("journal.jsonl", "run.mcap", "samples.csv", "maps.png", "manufacturer.png")
"""What a stand run writes into its folder (besides ``run.N.mcap`` of resumed attempts and the
calibration files, which are never replaced)."""
PLOTS = ("maps.png", "manufacturer.png")
"""One experiment of the characterization; None means all four in order."""


@dataclass(frozen=True)
class Grids:
    """Overrides of the thesis's grids (None: the thesis's), sweep directions, and timing."""

    thrust_u1: tuple[float, ...] | None = None
    moment_u1: tuple[float, ...] | None = None
    u2: tuple[float, ...] | None = None
    u3: tuple[float, ...] | None = None
    u4: tuple[float, ...] | None = None
    directions: tuple[str, ...] = ("up", "down")
    settle_s: float | None = None
    average_s: float | None = None


def stand_config(rig_name: str, grids: Grids, cells: list[Path] | None = None) -> StandConfig:
    """The rig (with its cell calibrations and timing overrides) and the grids of a plan."""
    rig = load_rig(rig_name)
    if cells:
        from bench.devices.cell_calibration import apply_cell_calibrations

        rig = apply_cell_calibrations(rig, list(cells))
    if not grids.directions or any(d not in ("up", "down") for d in grids.directions):
        raise ConfigError(
            f"--directions {','.join(grids.directions)!r}: expected up,down or up or down"
        )
    changes: dict[str, Any] = {"directions": grids.directions}
    for name in ("thrust_u1", "moment_u1", "u2", "u3", "u4"):
        value = getattr(grids, name)
        if value is not None:
            changes[name] = value
    timing = None
    if grids.settle_s is not None or grids.average_s is not None:
        timing = PlanTiming(
            grids.settle_s if grids.settle_s is not None else rig.timing.settle_s,
            grids.average_s if grids.average_s is not None else rig.timing.average_s,
        )
        rig = rig.with_timing(
            replace(rig.timing, settle_s=timing.settle_s, average_s=timing.average_s)
        )
    return StandConfig(rig, replace(StandGrids(), **changes), timing)


def plan_for(cfg: StandConfig, experiment: str | None) -> Any:
    """Algorithms 4.2.1-4.2.4 in order (``None``) or one of them (:data:`EXPERIMENTS`)."""
    if experiment is None:
        return characterization_plan(cfg)
    if experiment not in EXPERIMENTS:
        raise ConfigError(f"experiment {experiment!r}: expected one of {', '.join(EXPERIMENTS)}")
    return experiment_plan(cfg, experiment)  # type: ignore[arg-type]


@dataclass(frozen=True)
class StandRun:
    """Where and how a stand run happens."""

    experiment: str | None
    out: Path
    calib_root: Path
    sim: bool = False
    """In-process simulated stand and vehicle (nothing spins; no consent needed)."""
    fast: bool = False
    """With ``sim``: simulated time, lockstep (no waiting)."""
    connect: str | None = None
    can: str | None = None
    arm: bool = False
    resume: bool = False
    seed: int = 0
    tick_s: float | None = None
    lever: bool = False
    vehicle: Path | None = None
    plots: bool = True
    overwrite: bool = False
    """Replace what an existing run folder holds (a run folder with anything in it is otherwise
    refused, unless ``resume``)."""


def check_run(run: StandRun) -> None:
    if run.fast and not run.sim:
        raise ConfigError(
            "--fast needs --connect sim: (simulated time only exists on the simulated stand)"
        )
    if not run.sim and not run.connect:
        raise ConfigError("give --connect URL (vehicle) or --connect sim: (simulated stand)")
    check_folder(run.out, option="--out", what="run folder", overwrite=run.overwrite,
                 resume=run.resume, writes=(*RUN_FILES, "run.*.mcap"))  # fmt: skip


def _clear_run_folder(out: Path) -> None:
    """With ``overwrite``: remove the files an earlier run left in ``out`` (calibrations stay)."""
    for name in RUN_FILES:
        (out / name).unlink(missing_ok=True)
    for old in out.glob("run.*.mcap"):
        old.unlink()


def _forget_failed_start(out: Path, created: bool) -> None:
    """A run that ended before its first step: nothing to resume, so it leaves nothing that would
    refuse the same command again (its journal and empty log are removed; the folder too, when
    this run created it and it is empty now)."""
    for name in ("journal.jsonl", "run.mcap", "samples.csv"):
        (out / name).unlink(missing_ok=True)
    if created and out.is_dir() and not any(out.iterdir()):
        out.rmdir()


def tick_for(run: StandRun) -> float:
    if run.tick_s is not None:
        return run.tick_s
    return FAST_TICK_S if run.fast else TICK_S


def run_stand(
    cfg: StandConfig,
    run: StandRun,
    operator: Any,
    *,
    stop: threading.Event,
    on_runner: Callable[[Any], None] = lambda runner: None,
    on_progress: Callable[[Any], None] | None = None,
) -> tuple[Any, dict[str, Any]]:
    """Run the plan on the stand (the runner always ends zeroed and disarmed), then fit.

    ``operator`` answers the plan's prompts on hardware (the simulated stand mounts the rotors
    itself); ``on_runner`` receives the runner once it exists (to stop it from a signal handler).
    Returns (the runner's result, the JSON summary with the calibration file and the maps).
    """
    from bench.runner import AutoOperator, RunnerConfig, StandRunner, journal_header

    check_run(run)
    rig = cfg.rig
    plan = plan_for(cfg, run.experiment)
    created = not run.out.exists()
    if run.overwrite and not run.resume:
        _clear_run_folder(run.out)
    run.out.mkdir(parents=True, exist_ok=True)
    try:
        journal = _journal(run, journal_header(rig, plan))
    except BaseException:
        if created:
            _forget_failed_start(run.out, created)
        raise
    tick_s = tick_for(run)
    session = sensor = vehicle = recorder = None
    result = None
    try:
        if run.sim:
            from bench.devices.sim_stand import CellBehaviour
            from bench.sim_env import open_sim_session

            behaviour = CellBehaviour.lever() if run.lever else None
            session = open_sim_session(rig, fast=run.fast, tick_s=tick_s, seed=run.seed,
                                       behaviour=behaviour)  # fmt: skip
            vehicle, sensor, clock = session.vehicle, session.sensor, session.clock
            stand = session.stand
            operator = AutoOperator(lambda r: setattr(stand.cells, "mounted_rotor", r))
            arm = True  # the simulated stand: nothing spins
        else:
            from bench.clock import WallClock
            from bench.devices.can_loadcell import CanLoadCells
            from flight.connect import open_vehicle

            assert run.connect is not None  # check_run refused a run without one
            vehicle = open_vehicle(run.connect)
            vehicle.connect()
            clock = WallClock()
            sensor = CanLoadCells(rig, None, clock, channel=run.can)
            arm = run.arm
        recorder = _open_recorder(run, rig, plan)
        runner = StandRunner(
            rig, plan, vehicle, sensor, clock, journal,
            operator=operator, recorder=recorder, csv_path=run.out / "samples.csv",
            config=RunnerConfig(tick_s=tick_s, arm=arm,
                                hold_tick_s=FAST_HOLD_TICK_S if run.fast else None,
                                offboard_loss_s=SIM_OFFBOARD_LOSS_S if run.sim else None),
            stop=stop, on_progress=on_progress,
        )  # fmt: skip
        on_runner(runner)
        if stop.is_set():
            runner.request_stop()
        try:
            result = runner.run()
        except KeyboardInterrupt:
            result = runner.last_result
    finally:
        if recorder is not None:
            recorder.close()
        journal.close()
        if session is not None:
            session.close()
        else:
            if sensor is not None:
                sensor.close()
            if vehicle is not None:
                vehicle.close()
        if (
            not run.resume
            and not journal.state.completed
            and (result is None or result.status != "completed")
        ):
            _forget_failed_start(run.out, created)
    summary = summarize(result, run.out, plan)
    if result.status == "completed":
        summary.update(fit_run(run.out, rig.name, run.calib_root, run))
    return result, summary


def _journal(run: StandRun, header: dict[str, Any]) -> Journal:
    path = run.out / "journal.jsonl"
    if not run.resume:
        return Journal.create(path, header)
    if not path.exists():
        raise ConfigError(f"--resume: no journal at {path}")
    return Journal.resume(path, {k: header[k] for k in ("rig", "plan", "fingerprint")})


def _open_recorder(run: StandRun, rig: Any, plan: Any) -> Any:
    from flight.log.recorder import Recorder

    path = run.out / "run.mcap"
    if path.exists():  # resumed run: keep the old log next to the new one
        n = 1
        while (run.out / f"run.{n}.mcap").exists():
            n += 1
        path.rename(run.out / f"run.{n}.mcap")
    from bench.plans.stand import expected_samples

    attachments = {Path(rig.source).name: Path(rig.source).read_bytes()}
    meta = {"config": {"rig": rig.name, "plan": plan.name, "fingerprint": plan.fingerprint(),
                       "sim": run.sim, "fast": run.fast,
                       "expected_samples": expected_samples(plan)}}  # fmt: skip
    return Recorder(path, "bench", meta, attachments)


def summarize(result: Any, out: Path, plan: Any) -> dict[str, Any]:
    """The run's JSON summary (``qrbp bench ... --json``)."""
    return {
        "status": result.status,
        "reason": result.reason,
        "plan": plan.name,
        "steps": result.steps_total,
        "steps_done": result.steps_done,
        "points": len(result.results),
        "out": str(out),
        "journal": str(out / "journal.jsonl"),
        "log": str(out / "run.mcap"),
        "csv": str(out / "samples.csv"),
        "wall_s": round(result.wall_s, 3),
        "run_s": round(result.run_s, 3),
        "overhead_per_step_ms": round(1e3 * result.overhead_per_step_s, 3)
        if result.executed_steps
        else None,
        "zero_latency_s": result.zero_latency_s,
        "suspensions": result.suspensions,
    }


def _fit(results: Any, vehicle: Path | None, experiments: Any = EXPERIMENTS) -> Any:
    params = None
    if vehicle is not None:
        from flight.model.params import load_vehicle

        params = load_vehicle(vehicle)
    return fit_stand(results, arms_from_vehicle(params), experiments)


class PartialFit(ConfigError):
    """A fit from part of a run (a map missing or fitted from fewer samples than the plan took);
    refused unless asked for (``--allow-partial``), and then marked in the calibration file."""


def fit_completeness(results: Any, meta: dict[str, str], source: Path) -> dict[str, Any] | None:
    """What is missing from ``results`` against what the run's plan took (None: nothing).

    The plan's samples per experiment are in the journal header and the run log's ``config``
    (``expected_samples``); a log without them (older runs) is checked for the experiments its
    plan names. Returns the calibration file's ``partial`` record: ``reason`` and, per map,
    ``{"samples": n, "expected": m}``.
    """
    from bench.fitting.reduce import MAP_OF

    expected = _expected_samples(meta)
    got: dict[str, int] = {}
    for r in results:
        got[r.point.experiment] = got.get(r.point.experiment, 0) + 1
    maps: dict[str, dict[str, int]] = {}
    problems = []
    for exp, n_expected in expected.items():
        n = got.get(exp, 0)
        name = MAP_OF[exp][0]  # type: ignore[index]
        if n < n_expected:
            maps[name] = {"samples": n, "expected": n_expected}
            problems.append(
                f"{name} not fitted (0 of {n_expected} samples)"
                if n == 0
                else f"{name} from {n} of {n_expected} samples"
            )
    if not problems:
        return None
    hint = ""
    if source.suffix == ".mcap" and (source.parent / "journal.jsonl").is_file():
        hint = (
            f"; the journal {source.parent / 'journal.jsonl'} holds every sample of a resumed run"
        )
    return {"reason": f"{source}: failed: partial: {'; '.join(problems)}{hint}", "maps": maps}


def _expected_samples(meta: dict[str, str]) -> dict[str, int]:
    raw = meta.get("config.expected_samples") or meta.get("expected_samples")
    if raw:
        value = json.loads(raw)
        if isinstance(value, dict):
            return {str(k): int(v) for k, v in value.items()}
    plan = meta.get("config.plan") or meta.get("plan") or ""
    plan = json.loads(plan) if plan.startswith('"') else plan
    if plan in EXPERIMENTS:
        return {plan: 1}
    if plan == "characterize":
        return {e: 1 for e in EXPERIMENTS if e != "mz"}  # mz only on a rig with a torque cell
    return {}


def _fit_checked(
    results: Any, meta: dict[str, str], source: Path, vehicle: Path | None, allow_partial: bool
) -> tuple[Any, dict[str, Any] | None]:
    partial = fit_completeness(results, meta, source)
    if partial is not None and not allow_partial:
        raise PartialFit(
            f"{partial['reason']}; refusing to write it (--allow-partial writes it, marked partial)"
        )
    if partial is None:
        return _fit(results, vehicle), None
    fittable = []  # a partial map with too few samples to fit is left out, and said so
    for exp in EXPERIMENTS:
        try:
            _fit(results, vehicle, (exp,))
            fittable.append(exp)
        except (ConfigError, CalibrationError) as err:
            partial["reason"] += (
                f"; {err}" if any(r.point.experiment == exp for r in results) else ""
            )
    return _fit(results, vehicle, tuple(fittable)), partial


def fit_run(out: Path, rig_name: str, calib_root: Path, run: StandRun) -> dict[str, Any]:
    """Fit the maps from a finished run's journal and write the calibration file (and plots)."""
    from flight.log.recorder import software_version

    journal = out / "journal.jsonl"
    results, meta = read_results(journal)  # the journal holds every sample, resumed ones included
    fit, partial = _fit_checked(results, meta, journal, run.vehicle, allow_partial=False)
    log = out / "run.mcap"
    # a resumed run's MCAP holds only the last part; its journal holds every sample
    source = log if log.exists() and not run.resume else journal
    path = write_fit_calibration(
        fit, rig_name, calib_root, source, software_version(), partial=partial
    )
    summary: dict[str, Any] = {"calib_file": str(path), "maps": maps_summary(fit)}
    if run.plots:
        summary["plots"] = plots(fit, out)
    return summary


def refit(
    log: Path,
    *,
    rig: str | None = None,
    out: Path | None = None,
    calib_root: Path = Path("calib_data"),
    vehicle: Path | None = None,
    overwrite: bool = False,
    allow_partial: bool = False,
) -> dict[str, Any]:
    """Refit the maps from a run log (.mcap) or journal (.jsonl); write a new calibration file.

    The plots go to ``out`` (default: the log's folder); plots already there are refused unless
    ``overwrite``, before anything is read (the calibration file is always a new one). A log
    holding only part of its run (:func:`fit_completeness`) raises :class:`PartialFit` unless
    ``allow_partial``; then the file is written with its ``partial`` record and the summary's
    status is ``partial``."""
    from flight.log.recorder import software_version

    plot_folder = out or log.parent
    check_folder(plot_folder, option="--out", what="plot folder", resume=True)
    check_not_existing((plot_folder / p for p in plot_names()), what="plot", overwrite=overwrite,
                       elsewhere="--out DIR for another folder")  # fmt: skip
    results, meta = read_results(log)
    rig_name = rig or meta.get("config.rig") or meta.get("rig") or "unknown-rig"
    rig_name = json.loads(rig_name) if rig_name.startswith('"') else rig_name
    out = out or log.parent
    fit, partial = _fit_checked(results, meta, log, vehicle, allow_partial)
    path = write_fit_calibration(
        fit, rig_name, calib_root, log, software_version(), partial=partial
    )
    expected = sum(_expected_samples(meta).values())
    return {
        "calib_file": str(path),
        "points": len(results),
        "maps": maps_summary(fit),
        "plots": plots(fit, out),
        "status": "partial" if partial else "completed",
        "reason": partial["reason"] if partial else "",
        "steps_done": len(results),
        "steps": max(expected, len(results)),
        "wall_s": 0.0,
        "out": str(out),
    }


def maps_summary(fit: Any) -> dict[str, Any]:
    """Each fitted inverse map: coefficients, ranges, fit quality, deviation from the thesis."""
    out = {}
    for k, m in fit.inverse.items():
        dev = deviation_from_thesis(m, k)
        out[k] = {
            "input": m.input,
            "coefficients": list(m.coefficients),
            "valid_range": list(m.valid_range),
            "monotonic_range": list(m.monotonic_range),
            "residual_rms": m.residual_rms,
            "r2": m.r2,
            "max_dev_from_thesis_u": dev["raw"],
            "max_dev_from_thesis_anchored_u": dev["anchored"],
            "hysteresis": fit.data[k].hysteresis,
        }
    return out


def plot_names() -> tuple[str, ...]:
    """The plots :func:`plots` writes."""
    return PLOTS if PROPS_DIR.is_dir() else PLOTS[:1]


def plots(fit: Any, out: Path) -> list[str]:
    """Fig. 4.5 a-d of the fitted maps, and against the manufacturer's tables when present."""
    from bench.fitting.plots import plot_manufacturer, plot_maps

    paths = [str(plot_maps(fit, out / "maps.png", "Fig. 4.5 a-d: fitted maps"))]
    if PROPS_DIR.is_dir():
        paths.append(str(plot_manufacturer(fit, PROPS_DIR, out / "manufacturer.png")))
    return paths


def default_out(rig_name: str) -> Path:
    return Path("runs") / f"bench-{rig_name}-{time.strftime('%Y%m%dT%H%M%S')}"
