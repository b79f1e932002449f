"""Load cells over CAN: DBC frames, the python-can driver and its fault detection, socketcand."""

from __future__ import annotations

import itertools
import time

import can
import numpy as np
import pytest

from bench.clock import SimClock
from bench.devices import frames
from bench.devices.base import SensorFault, SensorStale
from bench.devices.bus import open_bus, parse_channel
from bench.devices.can_loadcell import CanLoadCells, tared
from bench.devices.cell_calibration import (
    apply_cell_calibrations,
    fit_known_weights,
    save_cell_calibration,
)
from bench.devices.sim_stand import CellBehaviour, SimStand
from bench.devices.socketcand_server import SocketcandServer
from bench.rig import load_rig
from flight.errors import ConfigError, LinkError

_names = itertools.count()


@pytest.fixture
def rig():
    return load_rig("sim-4cell")


@pytest.fixture
def buses():
    name = f"test-can-{next(_names)}"
    tx = can.Bus(interface="virtual", channel=name)
    rx = can.Bus(interface="virtual", channel=name)
    yield tx, rx
    tx.shutdown()
    rx.shutdown()


def constant_truth(thrust=5.0, torque=0.06):
    return lambda: (np.full(4, thrust), np.array([torque, torque, -torque, -torque]))


def test_frame_roundtrip_and_checksum() -> None:
    f = frames.CellFrame(0x111, -123456, 0, 255, -5)
    data = frames.encode(f)
    assert len(data) == 8 and frames.decode(0x111, data) == f
    with pytest.raises(frames.GarbledFrame, match="checksum"):
        frames.decode(0x112, data)  # same bytes, other cell
    bad = bytearray(data)
    bad[0] ^= 1
    with pytest.raises(frames.GarbledFrame):
        frames.decode(0x111, bytes(bad))
    with pytest.raises(frames.GarbledFrame, match="7 data bytes"):
        frames.decode(0x111, data[:7])


def test_channel_strings() -> None:
    assert parse_channel("virtual:x") == ("virtual", {"channel": "x"})
    assert parse_channel("socketcand:127.0.0.1:2950/can0") == (
        "socketcand",
        {"host": "127.0.0.1", "port": 2950, "channel": "can0"},
    )
    assert parse_channel("slcan:/dev/pts/3@115200") == (
        "slcan",
        {"channel": "/dev/pts/3", "ttyBaudrate": 115200},
    )
    with pytest.raises(ConfigError, match="interface:channel"):
        parse_channel("can0")
    with pytest.raises(LinkError, match="nosuchiface"):
        open_bus("nosuchiface:x")


def run(stand, clock, cells, seconds):
    clock.sleep(seconds)
    return cells.poll()


def make(rig, buses, behaviour=None):
    tx, rx = buses
    clock = SimClock()
    stand = SimStand(
        rig, constant_truth(), tx, behaviour or CellBehaviour(noise_n=0.0, drift_n_per_sqrt_s=0.0)
    )
    clock.add_hook(lambda t, dt: stand.advance(t, dt, lambda h: None))
    return stand, clock, CanLoadCells(rig, rx, clock)


def test_readings_quantities_and_resolution(rig, buses) -> None:
    stand, clock, cells = make(rig, buses)
    readings = run(stand, clock, cells, 0.1)
    assert len(readings) == 8 * 10  # 100 Hz, 8 cells
    by = {r.cell: r for r in readings}
    assert by["r1-thrust"].quantity == pytest.approx(5.0, abs=1e-3)  # 0.1 g resolution
    assert by["r3-torque"].quantity == pytest.approx(-0.06, abs=1e-4)
    cells.check()
    assert all(h.garbled == h.missing == h.out_of_sequence == 0 for h in cells.health())


def test_stale_cell_detected_after_250ms(rig, buses) -> None:
    stand, clock, cells = make(rig, buses)
    run(stand, clock, cells, 0.1)
    stand.cells.fault("r2-thrust", silent=True)
    run(stand, clock, cells, 0.2)
    cells.check()  # 0.2 s silent: still fine
    run(stand, clock, cells, 0.06)
    with pytest.raises(SensorStale, match="r2-thrust"):
        cells.check()
    cells.check(["r1-thrust"])  # other cells are fine


def test_missing_and_out_of_sequence(rig, buses) -> None:
    stand, clock, cells = make(rig, buses)
    run(stand, clock, cells, 0.05)
    stand.cells.fault("r1-thrust", skip_sequence=3)
    run(stand, clock, cells, 0.02)
    h = {x.cell: x for x in cells.health()}
    assert h["r1-thrust"].missing == 3 and h["r2-thrust"].missing == 0
    tx, _ = buses
    # replay an old frame: out of sequence, dropped
    old = frames.encode(frames.CellFrame(0x111, 0, 0, 1, 25))
    tx.send(can.Message(arbitration_id=0x111, data=old, is_extended_id=False))
    assert cells.poll() == []
    assert {x.cell: x for x in cells.health()}["r1-thrust"].out_of_sequence == 1


def test_garbage_frames_dropped_then_fault(rig, buses) -> None:
    stand, clock, cells = make(rig, buses)
    run(stand, clock, cells, 0.05)
    stand.cells.fault("r4-torque", garbage=True)
    readings = run(stand, clock, cells, 0.03)
    assert not [r for r in readings if r.cell == "r4-torque"]
    cells.check()  # 3 garbled: dropped, not yet a fault
    run(stand, clock, cells, 0.03)
    with pytest.raises(SensorFault, match="garbled"):
        cells.check()
    tx, _ = buses
    tx.send(can.Message(arbitration_id=0x555, data=b"\x01", is_extended_id=False))
    cells.poll()
    assert cells.unknown_frames == 1


def test_overload_is_a_fault(rig, buses) -> None:
    stand, clock, cells = make(rig, buses)
    stand.cells.fault("r1-thrust", overload=True)
    run(stand, clock, cells, 0.02)
    with pytest.raises(SensorFault, match="overload"):
        cells.check()


def test_tare_and_known_weight_calibration(rig, buses, tmp_path) -> None:
    stand, clock, cells = make(rig, buses, CellBehaviour(noise_n=0.005, drift_n_per_sqrt_s=0.0))
    stand._truth = constant_truth(thrust=0.0, torque=0.0)
    zero = np.mean([r.counts for r in run(stand, clock, cells, 0.5) if r.cell == "r1-thrust"])
    cell = tared(rig.cells[0], zero)
    assert abs(cell.zero_counts) <= 1
    masses = [0.0, 0.2, 0.5, 1.0]
    counts = []
    for m in masses:
        stand._truth = constant_truth(thrust=m * 9.80665, torque=0.0)
        rs = [r.counts for r in run(stand, clock, cells, 0.5) if r.cell == "r1-thrust"]
        counts.append(float(np.mean(rs)))
    cal = fit_known_weights("r1-thrust", masses, counts)
    assert cal.newton_per_count == pytest.approx(rig.cells[0].newton_per_count, rel=1e-3)
    assert cal.residual_rms_n < 0.002
    path = save_cell_calibration(cal, tmp_path / "cells" / "r1-thrust.json")
    rig2 = apply_cell_calibrations(rig, [path])
    assert rig2.cells[0].newton_per_count == cal.newton_per_count
    assert rig2.cells[1] == rig.cells[1]


def test_socketcand_server_with_python_can_client(rig) -> None:
    server = SocketcandServer()
    try:
        client = open_bus(server.url)
        deadline = time.monotonic() + 3
        while server.n_clients == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        stand = SimStand(rig, constant_truth(thrust=3.0), server)
        time.sleep(0.15)
        cells = CanLoadCells(rig, client)
        stand.start()
        got = []
        deadline = time.monotonic() + 3
        while len(got) < 40 and time.monotonic() < deadline:
            got += cells.poll()
            time.sleep(0.01)
        stand.stop()
        assert len(got) >= 40
        assert np.mean([r.quantity for r in got if r.axis == "thrust"]) == pytest.approx(
            3.0, abs=0.01
        )
        cells.check()
        client.shutdown()
    finally:
        server.close()


def test_lever_friction_gives_hysteresis(rig) -> None:
    """The thesis's worn bushings: stick-slip friction, so up and down sweeps read differently."""
    from bench.devices.sim_stand import SimulatedCells

    cells = SimulatedCells(rig, CellBehaviour(noise_n=0.0, drift_n_per_sqrt_s=0.0, friction_n=0.05))
    cell = rig.cells[0]

    def read(thrust: float) -> float:
        msgs = cells.frames(np.full(4, thrust), np.zeros(4), 0.01)
        f = frames.decode(cell.can_id, bytes(msgs[0].data))
        return cell.quantity_from_force(cell.force_n(f.value_counts))

    up = [read(t) for t in np.linspace(0.0, 5.0, 11)]
    down = [read(t) for t in np.linspace(5.0, 0.0, 11)][::-1]
    gap = np.array(up[1:-1]) - np.array(down[1:-1])
    # thrust cell arm ratio 1: reading lags the truth by the friction force in each direction
    assert np.allclose(gap, -0.1, atol=2e-3)
