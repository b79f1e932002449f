"""One table model for every log format: per-topic DataFrames plus a normalized view.

Every reader (qrbp MCAP, foreign MCAP, PX4 ULog, the laboratory's text logs) returns a
:class:`LogTable`. Topics are pandas DataFrames indexed by ``t_s`` (seconds from the start of the
log) whose columns are the recorded fields: arrays become ``name[i]``, nested objects
``a.b.c``. Nothing is dropped: unknown topics and columns stay as recorded.

The normalized view maps the states that review needs onto common names, whatever the source:

=================  ====================================================================
group              columns (SI, radians; NED position/velocity, FRD body rates)
=================  ====================================================================
``attitude``       ``roll_rad``, ``pitch_rad``, ``yaw_rad``
``attitude_sp``    same, commanded
``rates``          ``p_rad_s``, ``q_rad_s``, ``r_rad_s``
``rates_sp``       same, commanded
``position``       ``x_m``, ``y_m``, ``z_m``
``position_sp``    same, commanded
``velocity``       ``vx_m_s``, ``vy_m_s``, ``vz_m_s``
``velocity_sp``    same, commanded
``actuators``      ``out_0`` .. ``out_n`` (as recorded: 0..1 for qrbp/lab/actuator_motors,
                   PWM microseconds for PX4 ``actuator_outputs``)
``battery``        ``voltage_v``, ``current_a``, ``remaining`` (0..1)
``mode``           ``mode`` (flight mode name)
``vtol``           ``vtol_state`` (``MC``, ``FW``, ``TRANSITION_TO_FW``, ``TRANSITION_TO_MC``)
=================  ====================================================================

Groups that the log does not hold are absent (no made-up data).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

NORMALIZED_COLUMNS: dict[str, tuple[str, ...]] = {
    "attitude": ("roll_rad", "pitch_rad", "yaw_rad"),
    "attitude_sp": ("roll_rad", "pitch_rad", "yaw_rad"),
    "rates": ("p_rad_s", "q_rad_s", "r_rad_s"),
    "rates_sp": ("p_rad_s", "q_rad_s", "r_rad_s"),
    "position": ("x_m", "y_m", "z_m"),
    "position_sp": ("x_m", "y_m", "z_m"),
    "velocity": ("vx_m_s", "vy_m_s", "vz_m_s"),
    "velocity_sp": ("vx_m_s", "vy_m_s", "vz_m_s"),
    "actuators": (),
    "battery": ("voltage_v", "current_a", "remaining"),
    "mode": ("mode",),
    "vtol": ("vtol_state",),
}


class LazyTopics(Mapping[str, pd.DataFrame]):
    """Mapping topic -> DataFrame that builds each DataFrame on first access (then caches it).

    Opening a long log is then cheap; only the topics a plot or summary uses are decoded.
    """

    def __init__(self, loaders: Mapping[str, Callable[[], pd.DataFrame]]) -> None:
        self._loaders = dict(loaders)
        self._cache: dict[str, pd.DataFrame] = {}

    def __getitem__(self, key: str) -> pd.DataFrame:
        if key not in self._cache:
            self._cache[key] = self._loaders[key]()
        return self._cache[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._loaders)

    def loaded(self, key: str) -> bool:
        """True once ``key`` has been decoded."""
        return key in self._cache

    def __len__(self) -> int:
        return len(self._loaders)


@dataclass(frozen=True)
class Recovery:
    """How much of a damaged (cut-off) file was read back."""

    complete: bool
    messages: int
    bytes_used: int
    bytes_total: int
    detail: str = ""

    def describe(self) -> str:
        """One line for the CLI."""
        if self.complete:
            return f"complete ({self.detail})" if self.detail else "complete"
        pct = 100.0 * self.bytes_used / max(self.bytes_total, 1)
        return (
            f"truncated: recovered {self.messages} messages from the first {self.bytes_used} of "
            f"{self.bytes_total} bytes ({pct:.1f} %){'; ' + self.detail if self.detail else ''}"
        )


@dataclass(frozen=True)
class LogTable:
    """A log of any supported format, as tables.

    Attributes
    ----------
    path : Path
        File (or folder, for the laboratory's logs) it was read from.
    format : str
        ``"qrbp-mcap"``, ``"mcap"``, ``"ulog"`` or ``"acsl"``.
    topics : Mapping[str, DataFrame]
        Per-topic tables indexed by ``t_s`` (lazily decoded for MCAP and ULog).
    metadata : dict
        Format-specific metadata (qrbp: recorder metadata; ULog: info, parameters; lab: params).
    normalized_map : dict
        group -> {common column: (topic, source column)} used by :meth:`normalized`.
    recovery : Recovery
        Complete or how much of a cut-off file was read.
    duration_override_s : float or None
        Duration as defined by the format (ULog: last minus start timestamp) when it differs
        from the span of the recorded samples.
    derived : dict
        group -> function(LogTable) -> DataFrame for normalized groups that need computation
        (e.g. Euler angles from quaternions, mode names from enums).
    """

    path: Path
    format: str
    topics: Mapping[str, pd.DataFrame]
    metadata: dict[str, Any] = field(default_factory=dict)
    normalized_map: dict[str, dict[str, tuple[str, str]]] = field(default_factory=dict)
    recovery: Recovery = Recovery(True, 0, 0, 0)
    duration_override_s: float | None = None
    derived: dict[str, Callable[[LogTable], pd.DataFrame | None]] = field(default_factory=dict)
    time_loaders: Mapping[str, Callable[[], np.ndarray]] = field(default_factory=dict)
    _norm_cache: dict[str, pd.DataFrame] = field(default_factory=dict, repr=False, compare=False)

    @property
    def channels(self) -> list[str]:
        """Topic names in recording order."""
        return list(self.topics)

    def times_s(self, topic: str) -> np.ndarray:
        """Sample times of ``topic`` without decoding its payloads when the format allows."""
        loader = self.time_loaders.get(topic)
        if loader is not None and (
            not isinstance(self.topics, LazyTopics) or not self.topics.loaded(topic)
        ):
            return loader()
        return self.topics[topic].index.to_numpy(dtype=float)

    def time_span_s(self) -> tuple[float, float]:
        """(first, last) sample time over all non-empty topics.

        With ``duration_override_s`` (ULog) the span is (0, duration): ULog's own start and last
        timestamps, not stray samples (a topic stamped 0 lies long before the log's start).
        """
        if self.duration_override_s is not None:
            return (0.0, self.duration_override_s)
        starts, ends = [], []
        for name in self.topics:
            idx = self.times_s(name)
            if len(idx):
                starts.append(float(idx[0]))
                ends.append(float(idx[-1]))
        if not starts:
            return (0.0, 0.0)
        return (min(starts), max(ends))

    @property
    def duration_s(self) -> float:
        """Length of the log in seconds."""
        if self.duration_override_s is not None:
            return self.duration_override_s
        t0, t1 = self.time_span_s()
        return t1 - t0

    def normalized(self, group: str) -> pd.DataFrame | None:
        """The normalized table of ``group`` (see module docstring), or None if not in the log."""
        if group in self._norm_cache:
            return self._norm_cache[group]
        frame: pd.DataFrame | None = None
        if group in self.derived:
            frame = self.derived[group](self)
        elif group in self.normalized_map:
            frame = _select(self.topics, self.normalized_map[group])
        if frame is not None:
            self._norm_cache[group] = frame
        return frame

    def normalized_groups(self) -> list[str]:
        """Groups this log provides (decodes the topics they come from)."""
        return [g for g in NORMALIZED_COLUMNS if self.normalized(g) is not None]


def _select(
    topics: Mapping[str, pd.DataFrame], mapping: Mapping[str, tuple[str, str]]
) -> pd.DataFrame | None:
    """Columns from (topic, column) sources renamed to common names; all from one topic."""
    cols: dict[str, pd.Series] = {}
    for common, (topic, source) in mapping.items():
        if topic in topics and source in topics[topic].columns:
            cols[common] = topics[topic][source]
    if not cols:
        return None
    return pd.DataFrame(cols)


def first_present(
    topics: Mapping[str, Any], candidates: list[tuple[str, dict[str, str]]]
) -> dict[str, tuple[str, str]] | None:
    """First candidate (topic, {common: source}) whose topic holds all its source columns."""
    for topic, columns in candidates:
        if topic in topics and all(c in topics[topic].columns for c in columns.values()):
            return {common: (topic, src) for common, src in columns.items()}
    return None


def quat_to_euler_rad(q_wxyz: np.ndarray) -> np.ndarray:
    """ZYX (yaw-pitch-roll) Euler angles of unit quaternions (n, 4) w,x,y,z -> (n, 3) roll,pitch,yaw."""
    w, x, y, z = (q_wxyz[:, i] for i in range(4))
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.column_stack([roll, pitch, yaw])


def euler_frame(
    index: pd.Index, q_wxyz: np.ndarray, c_frame_from_body: np.ndarray | None = None
) -> pd.DataFrame:
    """DataFrame of ZYX roll/pitch/yaw (rad) from body->NED quaternions, on ``index``.

    With ``c_frame_from_body`` (v_frame = C v_body) the angles are those of that frame instead
    (R_frame = R_body C^T), e.g. the Pixhawk frame P of a tail-sitter.
    """
    q = np.asarray(q_wxyz, dtype=float)
    if c_frame_from_body is None:
        eul = quat_to_euler_rad(q)
    else:
        eul = _frame_euler_rad(q, np.asarray(c_frame_from_body, dtype=float))
    return pd.DataFrame(eul, index=index, columns=list(NORMALIZED_COLUMNS["attitude"]))


def _frame_euler_rad(q_wxyz: np.ndarray, c: np.ndarray) -> np.ndarray:
    """ZYX angles of R_frame = R_body C^T, computing only the five elements the angles need."""
    q = q_wxyz / np.linalg.norm(q_wxyz, axis=1, keepdims=True)
    w, x, y, z = (q[:, i] for i in range(4))
    rows = (  # R_body element (i, k) as a function, built only when C needs it
        (lambda: 1 - 2 * (y * y + z * z), lambda: 2 * (x * y - w * z), lambda: 2 * (x * z + w * y)),
        (lambda: 2 * (x * y + w * z), lambda: 1 - 2 * (x * x + z * z), lambda: 2 * (y * z - w * x)),
        (lambda: 2 * (x * z - w * y), lambda: 2 * (y * z + w * x), lambda: 1 - 2 * (x * x + y * y)),
    )

    def elem(i: int, j: int) -> np.ndarray:  # R_frame[i, j] = sum_k R_body[i, k] C[j, k]
        return sum((c[j, k] * rows[i][k]() for k in range(3) if c[j, k] != 0.0), np.zeros(len(q)))

    r20, r21, r22, r10, r00 = elem(2, 0), elem(2, 1), elem(2, 2), elem(1, 0), elem(0, 0)
    return np.column_stack(
        [np.arctan2(r21, r22), np.arcsin(np.clip(-r20, -1.0, 1.0)), np.arctan2(r10, r00)]
    )


def mode_segments(modes: pd.Series, end_s: float) -> list[tuple[float, float, str]]:
    """(start_s, end_s, mode) runs of a mode series (changes only)."""
    if modes is None or modes.empty:
        return []
    values = modes.astype(str).to_numpy()
    times = modes.index.to_numpy(dtype=float)
    change = np.flatnonzero(np.r_[True, values[1:] != values[:-1]])
    out = []
    for i, start in enumerate(change):
        stop = times[change[i + 1]] if i + 1 < len(change) else end_s
        out.append((float(times[start]), float(stop), str(values[start])))
    return out
