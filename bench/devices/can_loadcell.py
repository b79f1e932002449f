"""Load cells over CAN (python-can + the shipped DBC through cantools).

Detects, per cell: stale (no valid frame for ``timing.stale_after_s``), missing frames (sequence
gaps), out-of-sequence frames (counter going back; dropped), garbled frames (wrong length or
checksum; dropped) and status errors (overload and ADC error abort; not-ready is dropped). A run
of ``GARBLED_RUN`` consecutive garbled frames of one cell is a fault.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace

import can

from bench.clock import Clock, WallClock
from bench.devices import frames
from bench.devices.base import CellHealth, CellReading, SensorFault, SensorStale
from bench.devices.bus import open_bus
from bench.rig import LoadCell, Rig

GARBLED_RUN = 5


@dataclass
class _CellState:
    cell: LoadCell
    last_seq: int | None = None
    last_valid_s: float | None = None
    frames: int = 0
    garbled: int = 0
    garbled_run: int = 0
    missing: int = 0
    out_of_sequence: int = 0
    status_errors: int = 0
    fault: str = ""


class CanLoadCells:
    """A :class:`~bench.devices.base.ForceSensor` on a CAN bus.

    Parameters
    ----------
    rig
        Which cells exist (ids, lever arms, calibration) and the stale timeout.
    bus
        An open python-can bus; if None, ``rig.can.channel`` is opened.
    clock
        Time base for staleness (simulated time under ``--fast``).
    """

    def __init__(
        self,
        rig: Rig,
        bus: can.BusABC | None = None,
        clock: Clock | None = None,
        channel: str | None = None,
    ):
        self._rig = rig
        self._owns_bus = bus is None
        self._channel = channel or rig.can.channel
        self._bus = bus if bus is not None else open_bus(self._channel, rig.can.bitrate)
        self._clock = clock or WallClock()
        self._opened_s = self._clock.now()
        self._by_id = {c.can_id: _CellState(c) for c in rig.cells}
        self.unknown_frames = 0

    @property
    def cells(self) -> tuple[LoadCell, ...]:
        return tuple(s.cell for s in self._by_id.values())

    def set_calibration(self, cell: LoadCell) -> None:
        for st in self._by_id.values():
            if st.cell.name == cell.name:
                st.cell = cell
                return
        raise KeyError(cell.name)

    def poll(self) -> list[CellReading]:
        out: list[CellReading] = []
        now = self._clock.now()
        while True:
            try:
                msg = self._bus.recv(timeout=0.0)
            except can.CanError as err:
                raise SensorFault(f"CAN bus {self._channel}: {err}") from err
            if msg is None:
                return out
            reading = self._accept(msg, now)
            if reading is not None:
                out.append(reading)

    def _accept(self, msg: can.Message, now: float) -> CellReading | None:
        if msg.is_error_frame or msg.is_remote_frame:
            return None
        st = self._by_id.get(msg.arbitration_id)
        if st is None:
            self.unknown_frames += 1
            return None
        try:
            f = frames.decode(msg.arbitration_id, bytes(msg.data))
        except frames.GarbledFrame as err:
            st.garbled += 1
            st.garbled_run += 1
            if st.garbled_run >= GARBLED_RUN:
                st.fault = f"{GARBLED_RUN} garbled frames in a row ({err})"
            return None
        st.garbled_run = 0
        if st.last_seq is not None:
            gap = (f.sequence - st.last_seq) & 0xFF
            if gap == 0 or gap > 127:
                st.out_of_sequence += 1
                return None
            st.missing += gap - 1
        st.last_seq = f.sequence
        if f.status & (frames.STATUS_OVERLOAD | frames.STATUS_ADC_ERROR):
            st.status_errors += 1
            st.fault = f"status 0x{f.status:02X} (overload/ADC error)"
            return None
        if f.status & frames.STATUS_NOT_READY:
            return None
        st.frames += 1
        st.last_valid_s = now
        force = st.cell.force_n(f.value_counts)
        return CellReading(
            st.cell.name,
            st.cell.rotor,
            st.cell.axis,
            now,
            f.value_counts,
            force,
            st.cell.quantity_from_force(force),
            float(f.temperature_c),
        )

    def check(self, cells: Iterable[str] | None = None) -> None:
        wanted = set(cells) if cells is not None else None
        now = self._clock.now()
        limit = self._rig.timing.stale_after_s
        for st in self._by_id.values():
            if wanted is not None and st.cell.name not in wanted:
                continue
            if st.fault:
                raise SensorFault(f"load cell {st.cell.name}: {st.fault}")
            since = st.last_valid_s if st.last_valid_s is not None else self._opened_s
            if now - since > limit:
                raise SensorStale(
                    f"load cell {st.cell.name} (id 0x{st.cell.can_id:03X}) silent for "
                    f"{now - since:.3f} s (> {limit} s)"
                )

    def health(self) -> list[CellHealth]:
        now = self._clock.now()
        return [
            CellHealth(
                s.cell.name,
                s.frames,
                s.garbled,
                s.missing,
                s.out_of_sequence,
                s.status_errors,
                now - s.last_valid_s if s.last_valid_s is not None else float("inf"),
            )
            for s in self._by_id.values()
        ]

    def clear_faults(self) -> None:
        for st in self._by_id.values():
            st.fault, st.garbled_run = "", 0

    def close(self) -> None:
        if self._owns_bus:
            self._bus.shutdown()


def tared(cell: LoadCell, mean_counts: float) -> LoadCell:
    """The cell with its zero at ``mean_counts`` (nothing on it)."""
    return replace(cell, zero_counts=int(round(mean_counts)))
