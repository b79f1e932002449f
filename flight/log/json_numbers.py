"""Compiled parser for qrbp's numeric JSON channels (numba), straight from MCAP chunk records.

qrbp's recorder writes every record of a channel with the same keys in the same order (see
``Recorder.write``), so a numeric channel's message is a fixed sequence of numbers between keys.
:func:`parse_messages` walks the message records of a decompressed chunk (no per-message Python),
skips keys and punctuation, and writes the numbers of message ``i`` into ``out[row0 + i, :]``.
``null`` -> NaN, ``true``/``false`` -> 1/0.

Decimal -> double conversion is exact (correctly rounded, as ``float()``): up to 15 significant
digits with Clinger's fast path (one IEEE operation on exact operands); 16 to 19 digits with an
exact double-double remainder (Dekker's product) and one correction. A number the parser cannot
convert exactly (more than 19 digits, or a power of ten beyond 1e22), or a message whose number
count differs from ``ncols``, makes it return the failing row; the caller then reads the channel
with the general (pyarrow) JSON path. ``tests/log/test_json_numbers.py`` checks it bit for bit
against ``float()`` on random and edge-case values.
"""

from __future__ import annotations

import numpy as np
from numba import njit

_POW10 = np.array([10.0**k for k in range(23)])
_SPLIT = 134217729.0  # 2**27 + 1, Veltkamp split constant


@njit(cache=True, nogil=True, inline="always")
def _two_prod(a: float, b: float) -> tuple[float, float]:
    """a * b = p + e exactly (Dekker, no FMA needed)."""
    p = a * b
    t = _SPLIT * a
    ah = t - (t - a)
    al = a - ah
    t = _SPLIT * b
    bh = t - (t - b)
    bl = b - bh
    e = ((ah * bh - p) + ah * bl + al * bh) + al * bl
    return p, e


@njit(cache=True, nogil=True)
def _to_double(mant: np.uint64, ndig: int, exp10: int, pow10: np.ndarray) -> tuple[float, bool]:
    """mant * 10**exp10 correctly rounded; (value, ok)."""
    if mant == 0:
        return 0.0, True
    if exp10 < -22 or exp10 > 22:
        return 0.0, False
    p = pow10[abs(exp10)]
    if ndig <= 15:  # Clinger: mant and p exact doubles, one rounding
        m = float(mant)
        return (m / p if exp10 < 0 else m * p), True
    hi = float(mant)
    # exact remainder of the conversion of mant (|lo| < 2**11 for 19 digits)
    lo = float(
        np.int64(mant - np.uint64(hi))
    )  # wraps in uint64; the int64 view is the signed error
    if exp10 < 0:
        q = hi / p
        prod, err = _two_prod(q, p)
        r = ((hi - prod) - err) + lo
        return q + r / p, True
    prod, err = _two_prod(hi, p)
    return prod + (err + lo * p), True


@njit(cache=True, nogil=True)
def parse_messages(
    records: np.ndarray,
    offsets: np.ndarray,
    ncols: int,
    out: np.ndarray,
    row0: int,
    fixups: np.ndarray,
    layout: np.uint64,
) -> tuple[int, int, np.uint64]:
    """Parse the JSON payload of each message record at ``offsets``.

    Returns (failing row or -1, number of fixups, layout hash). A number outside the exact fast
    paths is written as NaN and listed in ``fixups`` (rows: out row, column, token start, token
    end) for the caller to convert with ``float()``; too many of them fail the row.

    ``layout`` is an FNV-1a hash of every key and the column at which it starts: a message whose
    hash differs from ``layout`` (other keys, other order, other array lengths) fails. Pass 0 for
    the first chunk: the first message then defines it.
    """
    pow10 = _POW10
    nfix = 0
    n = offsets.size
    size = records.size
    for i in range(n):
        off = offsets[i]
        length = np.int64(0)
        for k in range(8):
            length |= np.int64(records[off + 1 + k]) << (8 * k)
        p = off + 31  # opcode 1 + length 8 + channel 2 + sequence 4 + log/publish time 16
        end = off + 9 + length
        if end > size:
            return i, nfix, layout
        col = 0
        h = np.uint64(14695981039346656037)
        while p < end:
            c = records[p]
            if c == 34:  # a key (numeric channels hold no string values)
                h = (h ^ np.uint64(col + 1)) * np.uint64(1099511628211)
                p += 1
                while p < end and records[p] != 34:
                    if records[p] == 92:
                        p += 1
                    h = (h ^ np.uint64(records[p])) * np.uint64(1099511628211)
                    p += 1
                p += 1
            elif c == 45 or (48 <= c <= 57):
                start = p
                neg = c == 45
                if neg:
                    p += 1
                mant = np.uint64(0)
                ndig = 0
                exp10 = 0
                seen_nonzero = False
                while p < end and 48 <= records[p] <= 57:
                    d = records[p] - 48
                    if d != 0 or seen_nonzero:
                        seen_nonzero = True
                        if ndig < 19:
                            mant = mant * np.uint64(10) + np.uint64(d)
                            ndig += 1
                        else:
                            ndig += 1  # too many digits: converted by the caller
                            exp10 += 1
                    p += 1
                if p < end and records[p] == 46:  # '.'
                    p += 1
                    while p < end and 48 <= records[p] <= 57:
                        d = records[p] - 48
                        if d != 0 or seen_nonzero:
                            seen_nonzero = True
                            if ndig < 19:
                                mant = mant * np.uint64(10) + np.uint64(d)
                                ndig += 1
                                exp10 -= 1
                            else:
                                ndig += 1
                        else:
                            exp10 -= 1
                        p += 1
                if p < end and (records[p] == 101 or records[p] == 69):  # e / E
                    p += 1
                    eneg = False
                    if records[p] == 45 or records[p] == 43:
                        eneg = records[p] == 45
                        p += 1
                    e = 0
                    while p < end and 48 <= records[p] <= 57:
                        e = e * 10 + (records[p] - 48)
                        p += 1
                    exp10 += -e if eneg else e
                if col >= ncols:
                    return i, nfix, layout
                value, ok = _to_double(mant, ndig, exp10, pow10)
                if ok and ndig <= 19:
                    out[row0 + i, col] = -value if neg else value
                else:
                    if nfix >= fixups.shape[0]:
                        return i, nfix, layout
                    out[row0 + i, col] = np.nan
                    fixups[nfix, 0] = row0 + i
                    fixups[nfix, 1] = col
                    fixups[nfix, 2] = start
                    fixups[nfix, 3] = p
                    nfix += 1
                col += 1
            elif c == 110 or c == 116 or c == 102:  # null, true, false
                if col >= ncols:
                    return i, nfix, layout
                out[row0 + i, col] = np.nan if c == 110 else (1.0 if c == 116 else 0.0)
                col += 1
                p += 5 if c == 102 else 4
            else:
                p += 1
        if layout == 0:
            layout = h
        if col != ncols or h != layout:
            return i, nfix, layout
    return -1, nfix, layout
