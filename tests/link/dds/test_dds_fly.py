"""Flying over DDS: the runner and ``qrbp fly --connect dds:N`` against the simulated PX4's
bridge, in lockstep and in real time, and ``qrbp sim --dds-domain N`` as a separate process."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import pytest

from flight.connect import open_vehicle
from flight.control.resolver import resolve_controller
from flight.link.vehicle import FlightMode
from flight.runner import (
    ControllerRunner,
    LandingConfig,
    RunnerState,
    StartConfig,
    Termination,
    WatchdogConfig,
)
from flight.trajectory.profiles import hover_profile
from qrbp.cli import main as qrbp_main

from .conftest import DdsSim

pytestmark = pytest.mark.slow
CONTROLLER = "baseline"
TOLERANT = WatchdogConfig(overrun_periods=10.0, overrun_abort_count=50, hang_abort_s=1.0)


def _env() -> dict[str, str]:
    here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    return {**os.environ, "PYTHONPATH": here + os.pathsep + os.environ.get("PYTHONPATH", "")}


def warm_up(sim: DdsSim) -> None:
    """Wait for the first odometry: the model's first steps compile it (seconds on a busy
    machine), which a flight starting meanwhile would see as overruns."""
    probe = open_vehicle(sim.url())
    try:
        probe.connect(timeout_s=10.0)
        deadline = time.monotonic() + 60.0
        while probe.latest() is None:
            assert time.monotonic() < deadline, "no odometry from the simulated vehicle"
            time.sleep(0.05)
    finally:
        probe.close()


@pytest.mark.parametrize("path", ["thrust-torque", "motors"])
def test_hover_lockstep_over_dds_matches_simulate(domain: int, path: str, capsys) -> None:
    """`qrbp fly --lockstep --connect dds:N` flies the hover like `qrbp simulate` on both paths.

    Stated tolerance (as over MAVLink): each RMS position error within 0.02 m of the numerical
    simulation's and below 0.05 m, final position within 0.05 m of the start, max |pitch| within
    2 deg, flight time = the trajectory plus at most the 1 s landing ramp (and one tick). On the
    thrust-torque path PX4's allocation and THR_MDL_FAC 0.3 sit where the thesis's maps sat; the
    motors path sends qrbp's mixer output with THR_MDL_FAC 0, as the hardware notes say.
    """
    from flight.simulate import run_simulation

    sim = DdsSim(domain, lockstep=True)
    try:
        if path == "motors":
            sim.server.params.set("THR_MDL_FAC", 0.0)
        argv = ["fly", "--arm", "--lockstep", "--json", "--controller", CONTROLLER,
                "--connect", sim.url(), "--setpoints", path]  # fmt: skip
        code = qrbp_main(argv)
        captured = capsys.readouterr()
        assert code == 0, captured.err[-2000:]
        assert not sim.server.armed
        assert sim.bridge.setpoints_received > 1000
    finally:
        sim.stop()
    fly = json.loads(captured.out)
    ref = run_simulation("hover", controller=CONTROLLER).summary()
    assert fly["status"] == "completed" and fly["disarmed"] and fly["outputs_zeroed"]
    for axis in "xyz":
        assert fly["rms_m"][axis] < 0.05
        assert abs(fly["rms_m"][axis] - ref["rms_m"][axis]) < 0.02, axis
    assert math.dist(list(fly["final_pos_m"].values()), [0, 0, 0]) < 0.05
    assert abs(fly["max_abs_pitch_deg"] - ref["max_abs_pitch_deg"]) < 2.0
    assert ref["sim_s"] <= fly["sim_s"] <= ref["sim_s"] + 1.05 + 0.01


def test_telemetry_stopping_makes_the_runner_hold_then_stop_and_disarm(domain: int) -> None:
    sim = DdsSim(domain)
    vehicle = open_vehicle(sim.url())
    try:
        vehicle.connect(timeout_s=10.0)
        runner = ControllerRunner(
            vehicle,
            resolve_controller(CONTROLLER, 100.0, gain_set="hover"),
            hover_profile(altitude_m=0.5, climb_rate_m_s=0.5, hold_s=6.0),
            landing=LandingConfig(ramp_s=0.5),
            start=StartConfig(preroll_s=0.3),
            watchdog=TOLERANT,
        )
        runner.check(settle_s=60.0)  # the first model steps compile it
        runner.arm()
        runner.start()
        deadline = time.monotonic() + 20.0
        while runner.state is not RunnerState.RUNNING:
            assert not runner.state.final and time.monotonic() < deadline, runner.status().reason
            time.sleep(0.01)
        time.sleep(1.0)
        assert sim.server.mode is FlightMode.OFFBOARD
        sim.bridge.set_topic_enabled("vehicle_odometry", False)
        result = runner.wait(15.0)
        assert result is not None, "runner hung"
        assert result.termination is Termination.WATCHDOG and "telemetry lost" in result.reason
        verdicts = [t.verdict for t in result.ticks[-80:]]
        assert "HOLD" in verdicts and verdicts.index("HOLD") < len(verdicts) - 1
        assert result.outputs_zeroed and result.disarmed
        assert not sim.server.armed
    finally:
        vehicle.close()
        sim.stop()


def test_ctrl_c_in_qrbp_fly_over_dds_stops_and_disarms(domain: int) -> None:
    """A separate `qrbp fly --connect dds:N` process (DDS between processes): SIGINT in flight ends
    with zero (NaN on the motors path), exit 130 and the vehicle disarmed. Lockstep, so that a
    loaded machine cannot turn the flight into an overrun abort before the signal."""
    sim = DdsSim(domain, lockstep=True)
    sim.server.params.set("THR_MDL_FAC", 0.0)
    cmd = [sys.executable, "-m", "qrbp", "fly", "--arm", "--lockstep", "--connect", sim.url(),
           "--setpoints", "motors", "--controller", CONTROLLER, "--json",
           "--connect-timeout", "20"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=_env())  # fmt: skip
    try:
        deadline = time.monotonic() + 90.0
        while not (sim.server.armed and sim.server.mode is FlightMode.OFFBOARD):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "qrbp fly never reached OFFBOARD"
            time.sleep(0.02)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        # the last thing the vehicle got on the motors path: NaN (stopped) on every motor
        assert sim.bridge.motor_commands() is None or not any(sim.bridge.motor_commands())
        assert sim.bridge._controls is not None and all(math.isnan(c) for c in sim.bridge._controls)
    finally:
        if proc.poll() is None:
            proc.kill()
        sim.stop()
    assert proc.returncode == 130, err[-2000:]
    summary = json.loads(out)
    assert summary["termination"] == "INTERRUPTED" and summary["disarmed"]
    assert not sim.server.armed


def test_qrbp_sim_dds_domain_serves_a_separate_process(domain: int) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "qrbp", "sim", "--connect", "udpin:127.0.0.1:0", "--dds-domain",
         str(domain), "--dds-ns", "/px4_1", "--duration", "60", "--json"],  # fmt: skip
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=_env(),
    )  # fmt: skip
    vehicle = open_vehicle(f"dds:{domain}?ns=/px4_1")
    try:
        described = json.loads(proc.stdout.readline())  # type: ignore[union-attr]
        assert described["dds_domain"] == domain
        vehicle.connect(timeout_s=30.0)
        deadline = time.monotonic() + 60.0
        while vehicle.latest() is None:
            assert time.monotonic() < deadline, "no odometry from qrbp sim"
            time.sleep(0.05)
        vehicle.arm(timeout_s=10.0)
        assert vehicle.health().armed
        vehicle.disarm(timeout_s=5.0)
        assert not vehicle.health().armed
    finally:
        vehicle.close()
        proc.send_signal(signal.SIGINT)
        try:
            proc.communicate(timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == 0
