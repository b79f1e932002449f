"""Per-tick records of the runner and their writer to the flight log.

Writing (JSON encoding, chunk compression) happens on a background thread so a chunk flush never
delays a tick; the loop only appends to a queue. The channels follow the recorder's layout
(``flight/log/recorder.py``), log time = the runner's run time ``run_t_s`` (wall seconds since
``start()``, or vehicle seconds in lockstep):

- ``/state``: the estimate the controller saw (``pos_ned_m``, ``vel_ned_m_s``, ``q_wxyz``,
  ``omega_frd_rad_s``, ``est_t_s`` = vehicle time of validity);
- ``/reference``: the absolute NED setpoint and ``flight_t_s`` (trajectory time);
- ``/command``: ``u`` = U1..U4 as sent, ``saturated`` (comma-separated names);
- ``/controller``: ``ControllerOutput.diagnostics``;
- ``/timing``: ``dt_s`` (nominal period), ``lateness_s``, ``compute_s``, ``late`` (overrun);
- ``/runner``: runner state, watchdog verdict and reason, on every change;
- ``/events``: state changes and the termination (``level``, ``text``);
- ``/pose``: the estimate as foxglove.PoseInFrame.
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
    """Everything one tick saw and did (also what UI subscribers receive).

    ``run_t_s``: time since the run started (log time); ``t_s``: trajectory (flight) time since
    OFFBOARD started, 0 before; ``wall_s``: the monotonic clock at the tick.
    """

    run_t_s: float
    t_s: float
    wall_s: float
    period_s: float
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
    late: bool = False

    def rows(self) -> dict[str, dict[str, Any]]:
        """Channel -> record of this tick (``/controller`` only when there are diagnostics)."""
        est = self.est
        nan3 = [float("nan")] * 3
        out: dict[str, dict[str, Any]] = {
            "/state": {
                "est_t_s": float(est.t_s) if est is not None else float("nan"),
                "pos_ned_m": _list(est.pos_ned_m) if est is not None else nan3,
                "vel_ned_m_s": _list(est.vel_ned_m_s) if est is not None else nan3,
                "q_wxyz": _list(est.q_wxyz) if est is not None else [float("nan")] * 4,
                "omega_frd_rad_s": _list(est.omega_frd_rad_s) if est is not None else nan3,
            },
            "/reference": {
                "flight_t_s": self.t_s,
                "pos_ned_m": _list(self.setpoint.pos_ned_m),
                "vel_ned_m_s": _list(self.setpoint.vel_ned_m_s),
                "acc_ned_m_s2": _list(self.setpoint.acc_ned_m_s2),
                "yaw_rad": float(self.setpoint.yaw_rad),
            },
            "/command": {
                "u": _list(self.command.as_array()),
                "saturated": ",".join(self.saturated),
            },
            "/timing": {
                "dt_s": self.period_s,
                "lateness_s": self.lateness_s,
                "compute_s": self.compute_s,
                "late": self.late,
            },
        }
        if self.diagnostics:
            out["/controller"] = {k: float(v) for k, v in self.diagnostics.items()}
        return out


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
        self._last_status: tuple[str, str, str] | None = None
        self._thread: threading.Thread | None = None
        if recorder is not None:
            self._thread = threading.Thread(target=self._drain, name="runner-log", daemon=True)
            self._thread.start()

    def tick(self, rec: TickRecord) -> None:
        if self._thread is not None:
            self._queue.put(rec)

    def event(self, t_s: float, level: str, text: str) -> None:
        """A line on ``/events`` (state changes, termination)."""
        if self._thread is not None:
            self._queue.put(("/events", t_s, {"level": level, "text": text}))

    def _write_tick(self, rec_out: RecorderLike, item: TickRecord) -> None:
        for channel, row in item.rows().items():
            rec_out.write(channel, item.run_t_s, row)
        status = (item.state, item.verdict, item.reason)
        if status != self._last_status:
            self._last_status = status
            rec_out.write(
                "/runner",
                item.run_t_s,
                {"state": item.state, "verdict": item.verdict, "reason": item.reason},
            )
        est = item.est
        if (
            est is not None
            and np.all(np.isfinite(est.pos_ned_m))
            and np.all(np.isfinite(est.q_wxyz))
        ):
            rec_out.write_pose(item.run_t_s, est.pos_ned_m, est.q_wxyz)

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
                    self._write_tick(rec_out, item)
                else:
                    channel, t_s, record = item
                    rec_out.write(channel, t_s, record)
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
