"""Random and mutated MAVLink bytes sent to the simulated vehicle for a bounded time.

The vehicle must not crash or hang, and must still answer afterwards. Three kinds of input: pure
random datagrams; every message type of the dialect with random field values, correctly framed
(so the handlers see nonsense values); and those frames with random bytes flipped, cut or glued.
"""

from __future__ import annotations

import random
import struct
import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from flight.link.link import open_link
from flight.px4sim.vehicle import SimVehicleServer

from .conftest import RawClient
from .standin import StandInSimulator

FUZZ_S = 2.0
INTERESTING_FLOATS = (0.0, -0.0, 1.0, -1.0, 1e30, -1e30, float("nan"), float("inf"), float("-inf"))
TARGETED = (
    "COMMAND_LONG", "COMMAND_INT", "SET_ACTUATOR_CONTROL_TARGET", "SET_ATTITUDE_TARGET",
    "SET_POSITION_TARGET_LOCAL_NED", "PARAM_SET", "PARAM_REQUEST_READ", "PARAM_REQUEST_LIST",
    "MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_REQUEST_INT", "MISSION_REQUEST",
    "MISSION_REQUEST_LIST", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "MISSION_ACK", "PING",
    "TIMESYNC", "FILE_TRANSFER_PROTOCOL", "REQUEST_DATA_STREAM", "HEARTBEAT",
)  # fmt: skip


def _random_value(rng: random.Random, ftype: str, length: int) -> Any:
    def one() -> Any:
        if ftype in ("float", "double"):
            return rng.choice(INTERESTING_FLOATS) if rng.random() < 0.5 else rng.uniform(-1e4, 1e4)
        if ftype == "char":
            return bytes(rng.randrange(256) for _ in range(max(length, 1)))
        bits = int("".join(c for c in ftype if c.isdigit()) or 8)
        if ftype.startswith("u"):
            return rng.randrange(2**bits)
        return rng.randrange(-(2 ** (bits - 1)), 2 ** (bits - 1))

    if ftype == "char":
        return one()
    if length:
        return [one() for _ in range(length)]
    return one()


def _random_message(rng: random.Random, cls: Any) -> Any:
    values = []
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths, strict=True))
    for name, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
        length = lengths[name]
        value = _random_value(rng, ftype.replace("_t", "").replace("[", ""), length)
        if name in ("target_system",) and rng.random() < 0.7:
            value = 1  # aim most of them at the vehicle so the handlers run
        if name in ("target_component",) and rng.random() < 0.7:
            value = rng.choice((0, 1))
        if name == "param_id" and rng.random() < 0.5:
            value = rng.choice((b"COM_OBL_RC_ACT", b"COM_OF_LOSS_T", b"MPC_THR_HOVER"))
        if name == "command" and rng.random() < 0.7:
            value = rng.choice((176, 400, 511, 512, 21, 22, 20, 300, 193, 410, 520, 179))
        values.append(value)
    return cls(*values)


def _frames(rng: random.Random, mav: Any) -> list[bytes]:
    by_name = {cls.msgname: cls for cls in mavlink2.mavlink_map.values()}
    # every message the vehicle handles, several times, plus a sample of all the others
    kinds = [by_name[n] for n in TARGETED for _ in range(4)]
    kinds += rng.sample(list(mavlink2.mavlink_map.values()), 64)
    frames = []
    for cls in kinds:
        try:
            frames.append(bytes(_random_message(rng, cls).pack(mav)))
        except (struct.error, ValueError, TypeError, OverflowError):
            continue  # a value this field cannot carry: not a frame anyone could send
    return frames


def _mutate(rng: random.Random, frame: bytes) -> bytes:
    data = bytearray(frame)
    action = rng.randrange(4)
    if action == 0 and data:
        for _ in range(rng.randrange(1, 4)):
            data[rng.randrange(len(data))] = rng.randrange(256)
    elif action == 1:
        data = data[: rng.randrange(len(data) + 1)]
    elif action == 2:
        data += bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
    else:
        data = data[: len(data) // 2] + frame
    return bytes(data)


def _still_answers(port: int) -> None:
    probe = RawClient(port)
    probe.send(probe.mav.ping_encode(42, 99, 0, 0))
    assert probe.wait_type("PING", 3.0, seq=99) is not None
    ack = probe.command(mavlink2.MAV_CMD_REQUEST_MESSAGE, 148, timeout_s=3.0)
    assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
    assert probe.wait_type("HEARTBEAT", 3.0) is not None
    probe.close()


@pytest.mark.slow
@pytest.mark.parametrize("seed", [1, 2])
def test_random_and_mutated_bytes_do_not_crash_or_hang(seed: int) -> None:
    rng = random.Random(seed)
    sim = StandInSimulator()
    with SimVehicleServer(sim, ["udpin:127.0.0.1:0"], speed=4.0) as server:
        port = server.ports[0]
        fuzzer = open_link(f"udpout:127.0.0.1:{port}", source_system=rng.randrange(1, 255))
        frames = _frames(rng, fuzzer.mav)
        sent = 0
        deadline = time.monotonic() + FUZZ_S
        while time.monotonic() < deadline:
            choice = rng.random()
            if choice < 0.2:
                data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300)))
            elif choice < 0.6:
                data = rng.choice(frames)
            else:
                data = _mutate(rng, rng.choice(frames))
            fuzzer.transport.send(data)
            sent += 1
            if sent % 50 == 0:
                fuzzer.recv(0.0)  # drain what the vehicle answers
                time.sleep(0.001)
        fuzzer.close()
        assert sent > 500
        assert all(t.is_alive() for t in server._threads), "a server thread died"
        _still_answers(port)
        assert sim.t_s > 0.5  # the physics kept running during the flood


def test_a_flood_from_one_client_does_not_break_another() -> None:
    with SimVehicleServer(StandInSimulator(), ["udpin:127.0.0.1:0"]) as server:
        port = server.ports[0]
        good = RawClient(port)
        noisy = open_link(f"udpout:127.0.0.1:{port}")
        rng = random.Random(3)
        for _ in range(300):
            noisy.transport.send(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200))))
        # UDP may drop the command when the flood overflows the socket's receive buffer; a real
        # client retransmits an unanswered command (MAVSDK: 3 tries), so this one does too
        ack = None
        for _ in range(3):
            ack = good.command(mavlink2.MAV_CMD_REQUEST_MESSAGE, 148, timeout_s=1.5)
            if ack is not None:
                break
        assert ack is not None and ack.result == mavlink2.MAV_RESULT_ACCEPTED
        good.close()
        noisy.close()
