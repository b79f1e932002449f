"""The simulated stand: the flight model clamped on the stand, behind the same CAN frames.

:class:`SimulatedCells` turns true per-rotor thrust and torque into the frames real cells send, with
realistic behaviour: amplifier noise, 0.1 g resolution (the counts), slow zero drift (random walk),
and optionally the thesis lever's bearing friction (stick-slip: the reading only moves once the
true force differs from it by more than the friction force, which shows as hysteresis between up
and down sweeps). Faults can be injected per cell: silence, garbage, sequence jumps, overload.

:class:`SimStand` reads the truth from a ``flight.sim.Simulator`` (``stand="thrust"``:
``load_cells()``) under the simulator's lock and publishes frames on a python-can bus, either from
a thread at the rig's frame rate (real time; ``qrbp sim --stand thrust --can ...``) or driven by a
:class:`~bench.clock.SimClock` under ``--fast``.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

import can
import numpy as np
from numpy.typing import NDArray

from bench.devices import frames
from bench.rig import MOVED_ROTOR, LoadCell, Rig

TruthFn = Callable[[], tuple[NDArray[np.float64], NDArray[np.float64]]]
"""Returns (thrust_n per rotor, torque_nm per rotor), rotor 1 first."""


@dataclass(frozen=True, slots=True)
class CellBehaviour:
    """How the simulated cells misbehave. Forces on the cell, N."""

    noise_n: float = 0.01
    drift_n_per_sqrt_s: float = 0.0005
    friction_n: float = 0.0
    temperature_c: float = 25.0

    @staticmethod
    def lever() -> CellBehaviour:
        """The thesis's lever: worn 3-D printed bushings (thesis 6.2) give stick-slip friction."""
        return CellBehaviour(noise_n=0.02, drift_n_per_sqrt_s=0.001, friction_n=0.05)


@dataclass
class _Fault:
    silent: bool = False
    garbage: bool = False
    overload: bool = False
    skip_sequence: int = 0


@dataclass
class _CellSim:
    cell: LoadCell
    seq: int = 0
    drift_n: float = 0.0
    held_n: float | None = None
    fault: _Fault = field(default_factory=_Fault)


class SimulatedCells:
    """Frames of every cell of ``rig`` from true quantities (see module doc)."""

    def __init__(self, rig: Rig, behaviour: CellBehaviour | None = None, seed: int = 0) -> None:
        self.rig = rig
        self.behaviour = behaviour or CellBehaviour()
        self._rng = np.random.default_rng(seed)
        self._cells = {c.name: _CellSim(c) for c in rig.cells}
        self.mounted_rotor = 1
        """For moved cells: the rotor the operator put the cells on."""

    def fault(self, cell: str, **kinds: bool | int) -> None:
        """Inject faults into ``cell``: silent=True, garbage=True, overload=True, skip_sequence=n."""
        f = self._cells[cell].fault
        for k, v in kinds.items():
            if not hasattr(f, k):
                raise KeyError(k)
            setattr(f, k, v)

    def clear_faults(self) -> None:
        for c in self._cells.values():
            c.fault = _Fault()

    def _true_force(self, c: LoadCell, thrust_n, torque_nm) -> float:
        rotor = self.mounted_rotor if c.rotor == MOVED_ROTOR else c.rotor
        q = thrust_n[rotor - 1] if c.axis == "thrust" else torque_nm[rotor - 1]
        return c.force_from_quantity(float(q))

    def frames(self, thrust_n, torque_nm, dt_s: float) -> list[can.Message]:
        """One frame per cell for the truth now; ``dt_s`` since the previous call (drift)."""
        out = []
        b = self.behaviour
        states = list(self._cells.values())
        n = len(states)
        walk = b.drift_n_per_sqrt_s * np.sqrt(max(dt_s, 0.0)) * self._rng.normal(size=n)
        noise = b.noise_n * self._rng.normal(size=n)
        for st, dw, nz in zip(states, walk.tolist(), noise.tolist()):
            c = st.cell
            st.drift_n += dw
            true_n = self._true_force(c, thrust_n, torque_nm)
            if b.friction_n > 0:
                held = true_n if st.held_n is None else st.held_n
                if abs(true_n - held) > b.friction_n:
                    held = true_n - np.sign(true_n - held) * b.friction_n
                st.held_n = held
                true_n = held
            force = true_n + st.drift_n + nz
            counts = int(round(force / c.newton_per_count)) + c.zero_counts
            st.seq = (st.seq + 1 + st.fault.skip_sequence) & 0xFF
            st.fault.skip_sequence = 0
            if st.fault.silent:
                continue
            status = frames.STATUS_OVERLOAD if st.fault.overload else 0
            if abs(force) > c.capacity_n:
                status |= frames.STATUS_OVERLOAD
            data = frames.encode(
                frames.CellFrame(c.can_id, counts, status, st.seq, int(b.temperature_c))
            )
            if st.fault.garbage:
                data = bytes(self._rng.integers(0, 256, size=8, dtype=np.uint8))
            out.append(can.Message(arbitration_id=c.can_id, data=data, is_extended_id=False))
        return out


class FrameSink(Protocol):
    """Where :class:`SimStand` sends its frames: a python-can bus or the socketcand server."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None: ...


class SimStand:
    """Publishes the simulated cells of a simulator on a CAN bus.

    Parameters
    ----------
    rig
        The rig whose cells are simulated.
    truth
        Returns the true (thrust_n, torque_nm) per rotor; for a ``flight.sim.Simulator`` use
        :func:`simulator_truth`.
    bus
        Where the frames go (python-can virtual bus, or a socketcand server's bus).
    """

    def __init__(
        self,
        rig: Rig,
        truth: TruthFn,
        bus: FrameSink,
        behaviour: CellBehaviour | None = None,
        seed: int = 0,
    ) -> None:
        self.cells = SimulatedCells(rig, behaviour, seed)
        self._truth = truth
        self._bus = bus
        self._period_s = 1.0 / rig.can.frame_rate_hz
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._phase_s = 0.0

    def publish(self, dt_s: float) -> None:
        """Read the truth once and send one frame per cell."""
        thrust, torque = self._truth()
        for msg in self.cells.frames(thrust, torque, dt_s):
            with contextlib.suppress(can.CanError):
                self._bus.send(msg)

    def advance(self, t_s: float, dt_s: float, step: Callable[[float], None]) -> None:
        """Simulated-time hook: run ``step(h)`` (the physics) and publish at the frame rate."""
        remaining = dt_s
        while remaining > 1e-12:
            h = min(self._period_s - self._phase_s, remaining)
            step(h)
            remaining -= h
            self._phase_s += h
            if self._phase_s >= self._period_s - 1e-12:
                self._phase_s = 0.0
                self.publish(self._period_s)

    def start(self) -> None:
        """Publish from a background thread at the rig's frame rate (real time)."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._loop, name="sim-stand-can", daemon=True)
        self._thread.start()

    def _loop(self) -> None:
        import time

        next_t = time.monotonic()
        while not self._stop.is_set():
            self.publish(self._period_s)
            next_t += self._period_s
            delay = next_t - time.monotonic()
            if delay < -1.0:
                next_t = time.monotonic()
            self._stop.wait(max(delay, 0.0))

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None


def simulator_truth(simulator: object, lock: threading.Lock | None = None) -> TruthFn:
    """Truth from ``flight.sim.Simulator.load_cells()`` (stand "thrust"), read under ``lock``."""
    guard = lock or contextlib.nullcontext()

    def read() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        with guard:
            cells = simulator.load_cells()  # type: ignore[attr-defined]
        return _cells_arrays(cells)

    return read


def _cells_arrays(cells: object) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Accept the simulator's load-cell record (attributes thrust_n/torque_nm, or a sequence of
    per-rotor records with those attributes)."""
    if hasattr(cells, "thrust_n"):
        return (
            np.asarray(cells.thrust_n, dtype=np.float64),  # type: ignore[attr-defined]
            np.asarray(cells.torque_nm, dtype=np.float64),  # type: ignore[attr-defined]
        )
    seq = list(cells)  # type: ignore[call-overload]
    return (
        np.array([float(c.thrust_n) for c in seq]),
        np.array([float(c.torque_nm) for c in seq]),
    )
