"""The runner against the real simulated PX4-like vehicle over loopback MAVLink.

Faults are made by a real UDP proxy on 127.0.0.1 (``proxy.py``) between the runner's vehicle link
and the simulated vehicle. Every failsafe test checks the *vehicle side* at the end: the simulated
autopilot is disarmed and its motors are at zero.
"""

from __future__ import annotations

import json
import math
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from flight.connect import open_vehicle
from flight.px4sim.url import SimOptions, start_sim_server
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
from qrbp.commands.fly import build_controller

from .proxy import UdpProxy, fuzz_bytes, random_datagram, rewrite_fields, valid_garbage

pytestmark = pytest.mark.slow

# Overruns are not the subject here (the watchdog's own tests are); a loaded CI machine must not
# turn these into overrun aborts. Stale / invalid / jump limits stay at their defaults.
# The baseline (no adaptation): the subject is the runner's path, not a controller's tuning.
CONTROLLER = "baseline"
TOLERANT = WatchdogConfig(overrun_periods=10.0, overrun_abort_count=50, hang_abort_s=1.0)


@pytest.fixture
def server():
    srv = start_sim_server(SimOptions(), urls=("udpin:127.0.0.1:0",))
    yield srv
    srv.stop()


@pytest.fixture
def proxy(server):
    with UdpProxy(("127.0.0.1", server.ports[0])) as p:
        yield p


@pytest.fixture
def vehicle(proxy):
    v = open_vehicle(proxy.url)
    v.connect(timeout_s=30.0)
    yield v
    v.close()


def make_runner(vehicle, hold_s=6.0, **kw):
    traj = hover_profile(altitude_m=0.5, climb_rate_m_s=0.5, hold_s=hold_s)
    kw.setdefault("watchdog", TOLERANT)
    return ControllerRunner(
        vehicle,
        build_controller(CONTROLLER, "hover", 100.0),
        traj,
        landing=LandingConfig(ramp_s=0.5),
        start=StartConfig(preroll_s=0.3),
        **kw,
    )


def start_flying(runner):
    runner.check()
    runner.arm()
    runner.start()
    deadline = time.monotonic() + 15.0
    while runner.state is not RunnerState.RUNNING:
        assert not runner.state.final, runner.status().reason
        assert time.monotonic() < deadline, "never reached RUNNING"
        time.sleep(0.01)
    time.sleep(1.0)  # airborne, climbing


def wait_vehicle_safe(server, proxy=None, timeout_s=15.0):
    """The vehicle side is safe: the simulated autopilot is disarmed and (when given a proxy) the
    last actuator controls that reached it were zero.

    (The simulator's mixer maps U = 0 to small non-zero motor commands, so its motor outputs are
    not the criterion; a disarmed PX4 outputs its disarmed values whatever the mixer says.)
    """
    deadline = time.monotonic() + timeout_s
    while server.armed:
        assert time.monotonic() < deadline, f"vehicle still armed, mode {server.mode}"
        time.sleep(0.02)
    if proxy is not None:
        last = proxy.to_vehicle.last_forwarded["SET_ACTUATOR_CONTROL_TARGET"]
        assert list(last.controls[:4]) == [0.0, 0.0, 0.0, 0.0]


def finish(runner, timeout_s=20.0):
    result = runner.wait(timeout_s)
    assert result is not None, f"runner hung in {runner.state}"
    assert result.state is RunnerState.ABORTED or result.success
    assert result.outputs_zeroed or result.termination is Termination.LINK_LOST
    return result


# ------------------------------------------------------------------------------ hover vs simulate
def test_hover_lockstep_matches_simulate(capsys, tmp_path):
    """`qrbp fly --lockstep` over MAVLink flies the hover profile like `qrbp simulate`.

    Stated tolerance: each RMS position error within 0.02 m of the numerical simulation's and
    below 0.05 m; final position within 0.05 m of the start; max |pitch from hover| within 2 deg;
    flight time = the trajectory (14 s) plus at most the 1 s landing ramp. The differences come
    from the MAVLink path: the estimate instead of truth in the RMS, and one step of telemetry
    delay.
    """
    from flight.simulate import run_simulation

    log = tmp_path / "hover.mcap"
    argv = ["fly", "--arm", "--lockstep", "--json", "--controller", CONTROLLER, "--out", str(log)]
    code = qrbp_main(argv)
    captured = capsys.readouterr()
    assert code == 0, captured.err[-2000:]
    fly = json.loads(captured.out)
    sim = run_simulation("hover", controller=CONTROLLER).summary()
    assert fly["status"] == "completed" and sim["status"] == "completed"
    assert fly["disarmed"] and fly["outputs_zeroed"]
    for axis in "xyz":
        assert fly["rms_m"][axis] < 0.05
        assert abs(fly["rms_m"][axis] - sim["rms_m"][axis]) < 0.02, axis
    assert math.dist(list(fly["final_pos_m"].values()), [0, 0, 0]) < 0.05
    assert abs(fly["max_abs_pitch_deg"] - sim["max_abs_pitch_deg"]) < 2.0
    assert sim["sim_s"] <= fly["sim_s"] <= sim["sim_s"] + 1.05
    keys = {"sim_s", "wall_s", "status", "rms_m", "max_abs_pitch_deg", "final_pos_m",
            "controller_tick_us"}  # fmt: skip
    assert keys <= set(sim) and keys <= set(fly)
    assert set(fly["rms_m"]) == set(sim["rms_m"]) and set(fly["final_pos_m"]) == set(
        sim["final_pos_m"]
    )


def test_mavsdk_backend_flies_a_csv_trajectory_in_lockstep(tmp_path, capsys):
    """The real MAVSDK client as the link, a CSV trajectory in ENU (up is +z) as the reference."""
    csv = tmp_path / "up.csv"
    csv.write_text("# frame: ENU\nt_s,x_m,y_m,z_m\n0,0,0,0\n1.5,0,0,0.6\n3,0,0,0.6\n4.5,0,0,0\n")
    argv = ["fly", "--arm", "--lockstep", "--json", "--backend", "mavsdk"]
    code = qrbp_main([*argv, "--controller", CONTROLLER, "--trajectory", str(csv)])
    captured = capsys.readouterr()
    assert code == 0, captured.err[-2000:]
    fly = json.loads(captured.out)
    assert fly["status"] == "completed" and fly["disarmed"]
    # ENU -> NED handled: the reference went up 0.6 m and was tracked (underground it could not be)
    assert fly["rms_m"]["z"] < 0.1
    assert 4.5 <= fly["sim_s"] <= 4.5 + 1.05


def test_ctrl_c_mid_flight_zeroes_and_disarms(server, proxy):
    """SIGINT to a real `qrbp fly` process in flight: exit 130, the vehicle disarmed, zero last."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "qrbp",
            "fly",
            "--arm",
            "--connect",
            proxy.url,
            "--controller",
            CONTROLLER,
            "--json",
        ],  # fmt: skip
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 60.0
        while not (server.armed and server.mode.value == "OFFBOARD"):
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "qrbp fly never reached OFFBOARD"
            time.sleep(0.02)
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err[-2000:]
    summary = json.loads(out)
    assert summary["termination"] == "INTERRUPTED" and summary["disarmed"]
    wait_vehicle_safe(server, proxy, timeout_s=3.0)


def test_hold_and_land_buttons_over_mavlink_in_lockstep():
    """What the ground station's buttons do, on the real simulated vehicle (lockstep)."""
    vehicle = open_vehicle("sim:?lockstep=1&dt=0.01")
    try:
        vehicle.connect(timeout_s=30.0)
        runner = make_runner(vehicle, hold_s=30.0, lockstep=True)
        runner.check()
        runner.arm()
        runner.start()
        _wait_flight_time(runner, 2.5)  # climbed to 0.5 m at 0.5 m/s, holding
        runner.hold()
        _wait_flight_time(runner, 4.0)
        runner.land()
        result = finish(runner, timeout_s=60.0)
        assert result.termination is Termination.LANDED_ON_REQUEST, result.reason
        held = [t for t in result.ticks if t.state == "HOLDING"]
        assert held and len({tuple(t.setpoint.pos_ned_m) for t in held}) == 1
        hold_z = held[0].setpoint.pos_ned_m[2]
        assert -1.0 < hold_z < -0.2  # held in the air where the estimate was at hold()
        assert max(abs(t.est.pos_ned_m[2] - hold_z) for t in held[-50:]) < 0.1
        assert not vehicle.server.armed
    finally:
        vehicle.close()


def _wait_flight_time(runner, t_s: float, timeout_s: float = 60.0) -> None:
    deadline = time.monotonic() + timeout_s
    while runner.status().t_s < t_s or runner.state in (RunnerState.ARMED, RunnerState.STARTING):
        assert not runner.state.final, runner.status().reason
        assert time.monotonic() < deadline, f"flight time stuck at {runner.status().t_s}"
        time.sleep(0.005)


def test_fly_refuses_to_arm_without_arm(server, capsys, tmp_path):
    url = f"udpout:127.0.0.1:{server.ports[0]}"
    log = tmp_path / "refused.mcap"
    code = qrbp_main(["fly", "--connect", url, "--controller", CONTROLLER, "--out", str(log)])
    err = capsys.readouterr().err
    assert code == 2
    assert "refusing to arm without --arm" in err and "--arm" in err
    assert "Traceback" not in err
    assert not server.armed
    assert not log.exists()  # nothing flown, no empty log left behind


def test_fly_bad_trajectory_file_is_one_line_error(tmp_path, capsys):
    bad = tmp_path / "t.csv"
    bad.write_text("not,a,trajectory\n1,2\n")
    code = qrbp_main(["fly", "--arm", "--trajectory", str(bad)])
    err = capsys.readouterr().err
    assert code == 2 and "t.csv" in err and "Traceback" not in err


# ------------------------------------------------------------------------------ failsafes
def test_offboard_stream_lost(server, proxy, vehicle):
    """Setpoints stop reaching the vehicle: PX4's failsafe leaves OFFBOARD, the runner ends."""
    runner = make_runner(vehicle)
    start_flying(runner)
    proxy.to_vehicle.mutate = _drop_types({"SET_ACTUATOR_CONTROL_TARGET"})
    result = finish(runner)
    assert result.termination is Termination.VEHICLE_LEFT_OFFBOARD, result.reason
    proxy.to_vehicle.mutate = None
    wait_vehicle_safe(server)  # disarmed by the runner (force) or by PX4's failsafe


def test_telemetry_lost(server, proxy, vehicle):
    """ODOMETRY stops (everything else flows): the runner's watchdog aborts and disarms."""
    runner = make_runner(vehicle)
    start_flying(runner)
    proxy.to_client.mutate = _drop_types({"ODOMETRY"})
    result = finish(runner)
    assert result.termination is Termination.WATCHDOG and "telemetry lost" in result.reason
    assert result.disarmed
    wait_vehicle_safe(server, proxy, timeout_s=3.0)


def test_link_dropped(server, proxy, vehicle):
    """Nothing passes either way: the runner aborts on stale telemetry; the vehicle's own
    offboard-loss failsafe (COM_OBL_RC_ACT = land) lands and disarms it."""
    runner = make_runner(vehicle)
    start_flying(runner)
    proxy.to_vehicle.drop = proxy.to_client.drop = True
    result = finish(runner)
    assert result.termination in (Termination.WATCHDOG, Termination.LINK_LOST)
    assert "telemetry lost" in result.reason or result.termination is Termination.LINK_LOST
    assert server.mode.value != "OFFBOARD" or not server.armed
    wait_vehicle_safe(server, timeout_s=20.0)


def test_nan_in_telemetry(server, proxy, vehicle):
    runner = make_runner(vehicle)
    start_flying(runner)

    def nan_x(msg):
        msg.x = float("nan")

    proxy.to_client.mutate = rewrite_fields({"ODOMETRY"}, nan_x)
    result = finish(runner)
    assert result.termination is Termination.WATCHDOG and "not finite" in result.reason
    assert result.disarmed
    wait_vehicle_safe(server, proxy, timeout_s=3.0)


def test_position_jump_in_telemetry(server, proxy, vehicle):
    runner = make_runner(vehicle)
    start_flying(runner)

    def jump(msg):
        msg.x += 8.0

    proxy.to_client.mutate = rewrite_fields({"ODOMETRY"}, jump)
    result = finish(runner)
    assert result.termination is Termination.WATCHDOG and "jumps" in result.reason
    assert any(t.verdict == "HOLD" for t in result.ticks)  # rejected before giving up
    wait_vehicle_safe(server, proxy, timeout_s=3.0)


def test_random_and_mutated_bytes_cause_no_crash_or_hang(server, proxy, vehicle):
    """Towards the runner's link, for a bounded time: (1) 1.5 s of random datagrams plus 20 % of
    the real ones corrupted (bit flips, cuts, splices: bad CRCs) -- the flight goes on; (2) 1.5 s
    of well-formed messages with random field values (valid CRC: NaN, huge numbers, random
    modes) -- the runner aborts safely. No crash, no hang, and the link still works after."""
    rng = random.Random(1)
    runner = make_runner(vehicle, hold_s=10.0)
    start_flying(runner)

    def corrupt(data: bytes) -> bytes:
        return fuzz_bytes(rng, data) if rng.random() < 0.2 else data

    sent = _inject_for(proxy, rng, corrupt, 1.5)
    assert runner.state is RunnerState.RUNNING, runner.status().reason  # garbage was dropped
    sent += _inject_for(proxy, rng, valid_garbage(rng), 1.5)
    proxy.to_client.mutate = None
    result = finish(runner, timeout_s=30.0)
    assert sent > 200
    assert result.termination is not Termination.ERROR, result.reason
    assert result.state is RunnerState.ABORTED and result.outputs_zeroed
    wait_vehicle_safe(server)
    # the link survived: fresh telemetry still arrives and is valid
    time.sleep(0.3)
    tel = vehicle.latest()
    assert tel is not None and time.monotonic() - tel.received_monotonic_s < 0.2
    assert np.all(np.isfinite(tel.est.pos_ned_m))


def _inject_for(proxy, rng, mutate, seconds: float) -> int:
    proxy.to_client.mutate = mutate
    t_end = time.monotonic() + seconds
    sent = 0
    while time.monotonic() < t_end:
        proxy.inject_to_client(random_datagram(rng))
        sent += 1
        time.sleep(0.002)
    return sent


def _drop_types(types: set[str]):
    from .proxy import decode_all

    def mutate(data: bytes) -> bytes | None:
        msgs = decode_all(data)
        return None if msgs and all(m.get_type() in types for m in msgs) else data

    return mutate
