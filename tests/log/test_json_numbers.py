"""The compiled numeric JSON parser converts exactly like float(), bit for bit."""

from __future__ import annotations

import json
import struct

import numpy as np

from flight.log.json_numbers import parse_messages


def _records(payloads: list[bytes]) -> tuple[np.ndarray, np.ndarray]:
    """MCAP message records (opcode, length, channel, sequence, times, data) back to back."""
    parts, offsets, pos = [], [], 0
    for seq, data in enumerate(payloads):
        body = struct.pack("<HIQQ", 1, seq, seq, seq) + data
        rec = struct.pack("<BQ", 5, len(body)) + body
        offsets.append(pos)
        parts.append(rec)
        pos += len(rec)
    return np.frombuffer(b"".join(parts), dtype=np.uint8), np.array(offsets, dtype=np.int64)


def _parse(values: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows = values.reshape(-1, width)
    payloads = [
        json.dumps({"t_s": 0.5, "v": r.tolist()}, separators=(",", ":")).encode() for r in rows
    ]
    records, offsets = _records(payloads)
    out = np.empty((len(rows), width + 1))
    fixups = np.zeros((len(rows) * width, 4), dtype=np.int64)
    bad, nfix, _layout = parse_messages(records, offsets, width + 1, out, 0, fixups, np.uint64(0))
    assert bad == -1
    for r, c, a, b in fixups[:nfix]:
        out[r, c] = float(records[a:b].tobytes())
    return rows, out[:, 1:], out[:, 0]


def test_bit_exact_against_float() -> None:
    rng = np.random.default_rng(7)
    samples = np.concatenate(
        [
            rng.uniform(-1, 1, 200_000),
            rng.normal(scale=0.01, size=100_000),
            rng.normal(scale=1e-7, size=50_000),
            10.0 ** rng.uniform(-30, 30, 100_000),
            np.round(rng.uniform(0, 3600, 50_000), 2),
            rng.integers(-(10**6), 10**6, 50_000).astype(float),
            np.array(
                [
                    0.0,
                    -0.0,
                    1.0,
                    -1.0,
                    0.1,
                    1e22,
                    1e23,
                    5e-324,
                    2.2250738585072014e-308,
                    1.7976931348623157e308,
                    9007199254740993.0,
                    123456789012345680.0,
                ]
                * 5
            ),
        ]
    )
    rows, out, t = _parse(samples, 4 if samples.size % 4 == 0 else 1)
    assert np.all(t == 0.5)
    assert np.array_equal(out.view(np.int64), rows.view(np.int64))  # same bits, sign of zero too


def test_null_true_false_and_count_mismatch() -> None:
    records, offsets = _records(
        [b'{"t_s":1,"a":null,"b":true,"c":[false,2.5e-3]}', b'{"t_s":2,"a":1}']
    )
    out = np.empty((2, 5))
    fixups = np.zeros((4, 4), dtype=np.int64)
    bad, _, _ = parse_messages(records, offsets, 5, out, 0, fixups, np.uint64(0))
    assert bad == 1  # second message has 2 numbers, not 5
    assert np.isnan(out[0, 1]) and out[0, 2] == 1.0 and out[0, 3] == 0.0 and out[0, 4] == 0.0025


def test_layout_hash_catches_same_count_other_keys() -> None:
    records, offsets = _records(
        [b'{"t_s":1,"a":[1,2],"b":3}', b'{"t_s":2,"a":[1],"b":[2,3]}', b'{"t_s":2,"x":[1,2],"b":3}']
    )
    out = np.empty((3, 4))
    fixups = np.zeros((4, 4), dtype=np.int64)
    bad, _, layout = parse_messages(records, offsets[:1], 4, out, 0, fixups, np.uint64(0))
    assert bad == -1 and layout != 0
    assert (
        parse_messages(records, offsets[1:2], 4, out, 1, fixups, np.uint64(layout))[0] == 0
    )  # lengths moved
    assert (
        parse_messages(records, offsets[2:], 4, out, 2, fixups, np.uint64(layout))[0] == 0
    )  # key renamed
