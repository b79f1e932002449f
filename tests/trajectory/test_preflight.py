"""The one pre-flight check refuses every kind of impossible trajectory in every file format, before
anything arms, naming the first violation (time, axis, value, limit): through the flight session
(``qrbp fly`` and the ground station), ``qrbp fly`` itself as a subprocess, the ground station's arm
check, ``qrbp simulate``'s simulation and the fixtures; possible trajectories pass."""

from __future__ import annotations

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from impossible import FORMATS, KINDS, expected, plan_with_takeoff_altitude, write  # noqa: E402

from flight.errors import ConfigError  # noqa: E402
from flight.runner.session import FlightRequest, prepare_flight  # noqa: E402
from flight.trajectory.files import load_trajectory  # noqa: E402
from flight.trajectory.flight_area import FlightArea  # noqa: E402
from flight.trajectory.preflight import PreflightError, VehicleLimits, check_trajectory  # noqa: E402
from flight.trajectory.profiles import get_profile, profile_names  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CASES = [(k, f) for k in KINDS for f in FORMATS]


def _request(path: Path) -> FlightRequest:
    traj = load_trajectory(path)
    return FlightRequest(traj, {"file": path.name}, "sim:", trajectory_files={})


@pytest.mark.parametrize(("kind", "fmt"), CASES)
def test_the_flight_session_refuses(kind: str, fmt: str, tmp_path: Path) -> None:
    path = write(kind, fmt, tmp_path)
    with pytest.raises(ConfigError) as err:
        prepare_flight(_request(path))  # what qrbp fly and the ground station's arm go through
    text = str(err.value)
    assert "\n" not in text and path.name in text
    assert re.search(expected(kind, fmt), text), text


@pytest.mark.parametrize(("kind", "fmt"), CASES)
def test_simulate_refuses(kind: str, fmt: str, tmp_path: Path) -> None:
    from flight.simulate import run_simulation

    path = write(kind, fmt, tmp_path)
    with pytest.raises(ConfigError) as err:
        run_simulation(load_trajectory(path), "mrac")
    assert re.search(expected(kind, fmt), str(err.value)), str(err.value)


FLY_CASES = [
    ("far", "csv"),
    ("below", "plan"),
    ("17000km", "json"),
    ("fast", "plan"),
    ("long", "csv"),
    ("nan", "json"),
    ("below", "json"),
    ("fast", "csv"),
]


@pytest.mark.parametrize(("kind", "fmt"), FLY_CASES)
def test_qrbp_fly_refuses_without_arming(kind: str, fmt: str, tmp_path: Path) -> None:
    path = write(kind, fmt, tmp_path)
    log = tmp_path / "flight.mcap"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    cmd = [
        sys.executable,
        "-m",
        "qrbp",
        "fly",
        "--arm",
        "--trajectory",
        str(path),
        "--out",
        str(log),
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path, env=env)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and re.match(r"qrbp( fly)?: error: ", lines[0]), proc.stderr
    assert "Traceback" not in proc.stderr and path.name in lines[0]
    assert re.search(expected(kind, fmt), lines[0]), lines[0]
    assert not log.exists()  # no flight log: nothing armed, nothing flown
    assert "armed" not in proc.stdout.lower() and proc.stdout == ""


def test_a_plan_take_off_altitude_that_is_no_number_is_refused(tmp_path: Path) -> None:
    path = plan_with_takeoff_altitude("two", tmp_path)
    with pytest.raises(ConfigError) as err:
        load_trajectory(path)
    assert str(err.value) == (
        f"{path}: field 'mission.items[0].params[6]' = 'two'; expected a number (altitude in m) "
        "or null"
    )
    null = load_trajectory(plan_with_takeoff_altitude(None, tmp_path))  # null: the previous
    assert float(np.max(null.positions(np.linspace(0, null.duration_s, 50))[:, 2])) <= 0.0


def test_a_plan_hold_that_is_no_number_is_refused(tmp_path: Path) -> None:
    from impossible import TAKEOFF, _item, _plan

    path = tmp_path / "hold.plan"
    path.write_text(_plan([TAKEOFF, _item(16, 0, 0, 1.0, hold="ten")]))
    with pytest.raises(ConfigError, match=r"params\[0\]' = 'ten'; expected a hold time"):
        load_trajectory(path)


def test_the_ground_station_arm_check_refuses(tmp_path: Path) -> None:
    from groundstation.services.station import Station, StationConfig

    station = Station(StationConfig(record_dir=tmp_path / "flights"))
    try:
        store = station.store
        store.area = FlightArea(max_below_start_m=10.0)  # a lenient area lets the file in ...
        entry = store.upload("below.csv", write("below", "csv", tmp_path).read_bytes())
        store.select(entry.entry_id)
        store.area = FlightArea()  # ... the field's area holds again when arming
        check = station.host.arm_check()
        assert not check.ok
        mine = [p for p in check.problems if "below.csv" in p]
        assert len(mine) == 1 and re.search(KINDS["below"], mine[0]), check.problems
        from groundstation.services.errors import ActionRefused

        with pytest.raises(ActionRefused, match="below the ground"):
            station.host.arm(confirmed=True)
    finally:
        station.close()


def test_the_ground_station_refuses_the_upload_itself(tmp_path: Path) -> None:
    from groundstation.services.trajectories import TrajectoryStore

    store = TrajectoryStore()
    for kind, fmt in CASES:
        path = write(kind, fmt, tmp_path)
        with pytest.raises(ConfigError) as err:
            store.upload(path.name, path.read_bytes())
        assert re.search(expected(kind, fmt), str(err.value)), (kind, fmt, str(err.value))
    assert store.entries() == []


def test_a_fixture_protocol_longer_than_the_limit_is_refused() -> None:
    from bench.fixtures.session import FixtureRequest, check_runnable, make_job

    job = make_job(FixtureRequest("pendulum-balance", connect="sim:", sim=True, duration_s=4000.0))
    with pytest.raises(PreflightError, match=r"protocol pendulum-balance: .*duration .* 1800 s"):
        check_runnable(job)


# -------------------------------------------------------------------- what is possible passes
def test_every_shipped_trajectory_and_profile_passes(data_dir: Path) -> None:
    from flight.model.params import load_vehicle

    limits = VehicleLimits.of(load_vehicle())
    files = sorted((data_dir / "acsl_trajectories").glob("*.json"))
    assert files
    for path in files:
        check_trajectory(load_trajectory(path), path.name, FlightArea(), limits)
    for name in profile_names():
        area = FlightArea.simulation() if name == "transition" else FlightArea()
        check_trajectory(get_profile(name), name, area, limits)
    # the transition flies 416 m at 16 m/s: a simulation profile, not one for the field
    with pytest.raises(PreflightError, match="horizontal speed 10.0\\d* m/s exceeds the limit 10"):
        check_trajectory(get_profile("transition"), "transition", FlightArea(), limits)


def test_the_thesis_forward_step_passes_and_a_larger_step_is_refused(tmp_path: Path) -> None:
    summary = check_trajectory(get_profile("forward"), "forward", FlightArea())
    assert "6.00 m away" in summary  # a 6 m step of x_cmd in 1 ms (Fig. 5.3)
    path = tmp_path / "step.csv"
    path.write_text(
        "# frame: NED\nt_s,x_m,y_m,z_m\n0,0,0,-1\n5,0,0,-1\n5.001,10,0,-1\n10,10,0,-1\n"
    )
    with pytest.raises(PreflightError, match=r"t = 5\.00 s: xyz: setpoint step of 10 m exceeds "
                       r"the limit 6 m"):  # fmt: skip
        check_trajectory(load_trajectory(path), path.name, FlightArea())


def test_an_acceleration_beyond_the_rotors_is_refused(tmp_path: Path) -> None:
    from flight.model.params import load_vehicle

    limits = VehicleLimits.of(load_vehicle())
    v = load_vehicle()
    assert limits.max_specific_force_m_s2 == pytest.approx(
        v.rotor_model.total_thrust_max_n / v.mass_kg / 1.3
    )
    t = np.arange(0.0, 3.0, 0.01)  # x = sin(6 t): 6 m/s, 36 m/s^2
    rows = "\n".join(f"{ti:.2f},{math.sin(6 * ti):.6f},0,-1" for ti in t)
    path = tmp_path / "shake.csv"
    path.write_text("# frame: NED\nt_s,x_m,y_m,z_m\n" + rows + "\n")
    with pytest.raises(PreflightError, match=r"xyz: thrust per mass \|a - g\| [\d.]+ m/s\^2 "
                       r"exceeds the limit 22\.8 m/s\^2"):  # fmt: skip
        check_trajectory(load_trajectory(path), path.name, FlightArea(), limits)


def test_a_non_finite_setpoint_is_named() -> None:
    from flight.types import Setpoint

    class Broken:
        duration_s = 4.0

        def sample(self, t_s: float) -> Setpoint:
            z = math.nan if t_s > 2.0 else -1.0
            return Setpoint(t_s=t_s, pos_ned_m=np.array([0.0, 0.0, z]))

    with pytest.raises(PreflightError, match=r"broken: t = 2\.0\d s: position z = nan; expected"):
        check_trajectory(Broken(), "broken", FlightArea())
