"""Per-tick records of the runner and their writer to the flight log.

Writing (JSON encoding, chunk compression) happens on a background thread so a chunk flush never
delays a tick; the loop only appends to a queue. Channels written to a recorder with LOGS'
interface (``write(channel, t_s, record)``, ``write_pose``):

- ``/runner/tick``: flight time, tick timing, state, watchdog verdict, estimate, reference and the
  command sent (U1..U4) with saturation flags;
- ``/controller/diagnostics``: the controller's named internals (``ControllerOutput.diagnostics``);
- ``/runner/event``: state changes and the termination reason;
- the estimate as a pose (foxglove.PoseInFrame) for 3-D viewers.
"""

from __future__ import annotations

import queue
import threading
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from flight.types import ActuatorInputs, Setpoint, StateEstimate


class RecorderLike(Protocol):
    """The part of ``flight.log.recorder.Recorder`` the runner uses."""

    def write(self, channel: str, t_s: float, record: Any) -> None: ...

    def write_pose(self, t_s: float, pos_ned_m: Any, q_wxyz: Any) -> None: ...


@dataclass(frozen=True, slots=True)
class TickRecord:
    """Everything one tick saw and did (also what UI subscribers receive)."""

    t_s: float
    wall_s: float
    lateness_s: float
    compute_s: float
    state: str
    verdict: str
    reason: str
    est: StateEstimate | None
    setpoint: Setpoint
    command: ActuatorInputs
    saturated: tuple[str, ...] = ()
    diagnostics: dict[str, float] = field(default_factory=dict)

    def tick_row(self) -> dict[str, Any]:
        """The ``/runner/tick`` record (flat JSON with units in the names)."""
        row: dict[str, Any] = {
            "t_s": self.t_s,
            "wall_s": self.wall_s,
            "lateness_s": self.lateness_s,
            "compute_s": self.compute_s,
            "state": self.state,
            "verdict": self.verdict,
            "reason": self.reason,
        }
        est = self.est
        nan3 = [float("nan")] * 3
        row["est_t_s"] = float(est.t_s) if est is not None else float("nan")
        row["pos_ned_m"] = _list(est.pos_ned_m) if est is not None else nan3
        row["vel_ned_m_s"] = _list(est.vel_ned_m_s) if est is not None else nan3
        row["q_wxyz"] = _list(est.q_wxyz) if est is not None else [float("nan")] * 4
        row["omega_frd_rad_s"] = _list(est.omega_frd_rad_s) if est is not None else nan3
        sp = self.setpoint
        row["ref_pos_ned_m"] = _list(sp.pos_ned_m)
        row["ref_vel_ned_m_s"] = _list(sp.vel_ned_m_s)
        row["ref_acc_ned_m_s2"] = _list(sp.acc_ned_m_s2)
        row["ref_yaw_rad"] = float(sp.yaw_rad)
        u = self.command
        row.update(u1=u.u1, u2=u.u2, u3=u.u3, u4=u.u4, saturated=list(self.saturated))
        return row


def _list(v: Any) -> list[float]:
    return [float(x) for x in np.asarray(v, dtype=float).ravel()]


_STOP = object()


class TickLogger:
    """Queues records and writes them to ``recorder`` on a background thread.

    ``close()`` drains the queue; it never closes the recorder (its owner does). A write error is
    kept and re-raised by ``close()`` so a broken log is reported, not silently lost, while the
    flight itself keeps its safe-exit path.
    """

    def __init__(self, recorder: RecorderLike | None):
        self._recorder = recorder
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        if recorder is not None:
            self._thread = threading.Thread(target=self._drain, name="runner-log", daemon=True)
            self._thread.start()

    def tick(self, rec: TickRecord) -> None:
        if self._thread is not None:
            self._queue.put(rec)

    def event(self, t_s: float, record: dict[str, Any]) -> None:
        if self._thread is not None:
            self._queue.put((t_s, dict(record)))

    def _drain(self) -> None:
        assert self._recorder is not None
        rec_out = self._recorder
        while True:
            item = self._queue.get()
            if item is _STOP:
                return
            if self._error is not None:
                continue
            try:
                if isinstance(item, TickRecord):
                    rec_out.write("/runner/tick", item.t_s, item.tick_row())
                    if item.diagnostics:
                        rec_out.write("/controller/diagnostics", item.t_s, dict(item.diagnostics))
                    if item.est is not None and np.all(np.isfinite(item.est.pos_ned_m)):
                        rec_out.write_pose(item.t_s, item.est.pos_ned_m, item.est.q_wxyz)
                else:
                    t_s, record = item
                    rec_out.write("/runner/event", t_s, record)
            except Exception as err:  # reported by close(); the flight must go on to a safe end
                self._error = err

    def close(self) -> None:
        if self._thread is None:
            return
        self._queue.put(_STOP)
        self._thread.join(timeout=30.0)
        self._thread = None
        if self._error is not None:
            raise self._error
