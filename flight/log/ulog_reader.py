"""Read PX4 ULog files (via pyulog) into a :class:`~flight.log.table.LogTable`.

Topics are named like Flight Review: ``name`` for instance 0 and ``name_N`` for instance N
(``actuator_outputs``, ``actuator_outputs_1``). Times are ``(timestamp - start_timestamp) / 1e6``
seconds; the log's duration is pyulog's ``last_timestamp - start_timestamp``. DataFrames are built
on first access, so opening costs about what pyulog's parse costs.

Mapped states (first topic present wins): attitude from ``vehicle_attitude.q``; attitude setpoint
from ``vehicle_attitude_setpoint`` (``roll_body``.. or ``q_d``); rates from
``vehicle_angular_velocity.xyz`` (or ``vehicle_attitude`` ``rollspeed``.. of older PX4); rate
setpoint from ``vehicle_rates_setpoint``; position/velocity from ``vehicle_local_position``;
their setpoints from ``vehicle_local_position_setpoint`` (or ``trajectory_setpoint``); actuators
from ``actuator_motors.control`` (0..1) or ``actuator_outputs.output`` (PWM); battery from
``battery_status``; mode from ``vehicle_status.nav_state``; VTOL state from
``vtol_vehicle_status`` (``vehicle_vtol_state``, or the ``vtol_in_rw_mode`` flags of v1.11).
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from pyulog import ULog

from flight.errors import LogFormatError
from flight.log.table import LazyTopics, LogTable, Recovery, euler_frame, first_present

ULOG_MAGIC = b"ULog\x01\x12\x35"

#: PX4 vehicle_status.nav_state values (msg/VehicleStatus.msg).
NAV_STATES = {
    0: "MANUAL",
    1: "ALTCTL",
    2: "POSCTL",
    3: "AUTO_MISSION",
    4: "AUTO_LOITER",
    5: "AUTO_RTL",
    6: "POSITION_SLOW",
    7: "FREE5",
    8: "FREE4",
    9: "FREE3",
    10: "ACRO",
    11: "FREE2",
    12: "DESCEND",
    13: "TERMINATION",
    14: "OFFBOARD",
    15: "STAB",
    16: "FREE1",
    17: "AUTO_TAKEOFF",
    18: "AUTO_LAND",
    19: "AUTO_FOLLOW_TARGET",
    20: "AUTO_PRECLAND",
    21: "ORBIT",
    22: "AUTO_VTOL_TAKEOFF",
}
#: vtol_vehicle_status.vehicle_vtol_state values.
VTOL_STATES = {0: "UNDEFINED", 1: "TRANSITION_TO_FW", 2: "TRANSITION_TO_MC", 3: "MC", 4: "FW"}


def _topic_names(ulog: ULog) -> dict[str, Any]:
    names: dict[str, Any] = {}
    for data in ulog.data_list:
        key = data.name if data.multi_id == 0 else f"{data.name}_{data.multi_id}"
        while key in names:  # same name and instance twice (should not happen); keep both
            key += "_dup"
        names[key] = data
    return names


def _frame(data: Any, start_us: int) -> Callable[[], pd.DataFrame]:
    def build() -> pd.DataFrame:
        cols = dict(data.data)
        stamp = np.asarray(cols.pop("timestamp"), dtype=np.int64)
        index = pd.Index((stamp - start_us) / 1e6, name="t_s")
        return pd.DataFrame(cols, index=index)

    return build


def _times(data: Any, start_us: int) -> Callable[[], np.ndarray]:
    return lambda: (np.asarray(data.data["timestamp"], dtype=np.int64) - start_us) / 1e6


def _columns(prefix: str, names: tuple[str, ...], fmt: str = "{p}[{i}]") -> dict[str, str]:
    return {n: fmt.format(p=prefix, i=i) for i, n in enumerate(names)}


_XYZ = ("x_m", "y_m", "z_m")
_VXYZ = ("vx_m_s", "vy_m_s", "vz_m_s")
_RPY = ("roll_rad", "pitch_rad", "yaw_rad")
_PQR = ("p_rad_s", "q_rad_s", "r_rad_s")

_CANDIDATES: dict[str, list[tuple[str, dict[str, str]]]] = {
    "rates": [
        ("vehicle_angular_velocity", _columns("xyz", _PQR)),
        ("vehicle_attitude", dict(zip(_PQR, ("rollspeed", "pitchspeed", "yawspeed")))),
    ],
    "rates_sp": [("vehicle_rates_setpoint", dict(zip(_PQR, ("roll", "pitch", "yaw"))))],
    "position": [("vehicle_local_position", dict(zip(_XYZ, ("x", "y", "z"))))],
    "velocity": [("vehicle_local_position", dict(zip(_VXYZ, ("vx", "vy", "vz"))))],
    "position_sp": [
        ("vehicle_local_position_setpoint", dict(zip(_XYZ, ("x", "y", "z")))),
        ("trajectory_setpoint", _columns("position", _XYZ)),
    ],
    "velocity_sp": [
        ("vehicle_local_position_setpoint", dict(zip(_VXYZ, ("vx", "vy", "vz")))),
        ("trajectory_setpoint", _columns("velocity", _VXYZ)),
    ],
    "battery": [
        (
            "battery_status",
            {"voltage_v": "voltage_v", "current_a": "current_a", "remaining": "remaining"},
        )
    ],
}


def _attitude(log: LogTable) -> pd.DataFrame | None:
    if "vehicle_attitude" not in log.topics:
        return None
    att = log.topics["vehicle_attitude"]
    return euler_frame(att.index, att[[f"q[{i}]" for i in range(4)]].to_numpy())


def _attitude_sp(log: LogTable) -> pd.DataFrame | None:
    if "vehicle_attitude_setpoint" not in log.topics:
        return None
    sp = log.topics["vehicle_attitude_setpoint"]
    if {"roll_body", "pitch_body", "yaw_body"} <= set(sp.columns):
        return sp[["roll_body", "pitch_body", "yaw_body"]].set_axis(list(_RPY), axis=1)
    return euler_frame(sp.index, sp[[f"q_d[{i}]" for i in range(4)]].to_numpy())


def _actuators(log: LogTable) -> pd.DataFrame | None:
    for topic, prefix in (("actuator_motors", "control["), ("actuator_outputs", "output[")):
        if topic in log.topics:
            frame = log.topics[topic]
            cols = [c for c in frame.columns if c.startswith(prefix)]
            if topic == "actuator_outputs" and "noutputs" in frame.columns and len(frame):
                cols = cols[: int(frame["noutputs"].max())]
            return frame[cols].set_axis([f"out_{i}" for i in range(len(cols))], axis=1)
    return None


def _mode(log: LogTable) -> pd.DataFrame | None:
    if "vehicle_status" not in log.topics:
        return None
    nav = log.topics["vehicle_status"]["nav_state"]
    return pd.DataFrame({"mode": nav.map(lambda v: NAV_STATES.get(int(v), f"NAV_{int(v)}"))})


def _vtol(log: LogTable) -> pd.DataFrame | None:
    if "vtol_vehicle_status" not in log.topics:
        return None
    vs = log.topics["vtol_vehicle_status"]
    if "vehicle_vtol_state" in vs.columns:
        state = vs["vehicle_vtol_state"].map(lambda v: VTOL_STATES.get(int(v), str(v)))
    else:  # PX4 <= v1.12: flags
        trans = vs["vtol_in_trans_mode"].astype(bool)
        to_fw = vs.get("in_transition_to_fw", pd.Series(False, index=vs.index)).astype(bool)
        rw = vs["vtol_in_rw_mode"].astype(bool)
        state = pd.Series(
            np.where(
                trans,
                np.where(to_fw, "TRANSITION_TO_FW", "TRANSITION_TO_MC"),
                np.where(rw, "MC", "FW"),
            ),
            index=vs.index,
        )
    return pd.DataFrame({"vtol_state": state})


def read_ulog(path: str | Path) -> LogTable:
    """Read a PX4 ULog file.

    Raises
    ------
    LogFormatError
        Not a ULog file, or pyulog cannot parse it.
    """
    path = Path(path)
    captured = io.StringIO()
    try:
        with contextlib.redirect_stdout(captured):  # pyulog prints warnings on damaged files
            ulog = ULog(str(path))
    except (OSError, ValueError, IndexError, KeyError, TypeError, UnicodeDecodeError) as err:
        raise LogFormatError(f"{path}: corrupted ULog ({type(err).__name__}: {err})") from err
    except Exception as err:  # pyulog raises bare Exception for bad headers
        raise LogFormatError(f"{path}: not a readable ULog ({err})") from err
    if not ulog.data_list:
        raise LogFormatError(f"{path}: ULog holds no data messages (empty or truncated)")
    start = int(ulog.start_timestamp)
    datasets = _topic_names(ulog)
    topics = LazyTopics({name: _frame(d, start) for name, d in datasets.items()})
    normalized_map = {}
    for group, candidates in _CANDIDATES.items():
        found = first_present(_ColumnsView(datasets), candidates)
        if found is not None:
            normalized_map[group] = found
    metadata: dict[str, Any] = {
        "info": dict(ulog.msg_info_dict),
        "parameters": dict(ulog.initial_parameters),
        "changed_parameters": [list(p) for p in ulog.changed_parameters],
        "log_messages": [
            {"t_s": (m.timestamp - start) / 1e6, "level": m.log_level_str(), "text": m.message}
            for m in ulog.logged_messages
        ],
        "dropouts": [
            {"t_s": (d.timestamp - start) / 1e6, "duration_s": d.duration / 1e3}
            for d in ulog.dropouts
        ],
        "file_corruption": bool(getattr(ulog, "file_corruption", False)),
        "parser_output": captured.getvalue().strip(),
        "start_timestamp_us": start,
    }
    corrupted = bool(getattr(ulog, "file_corruption", False))
    size = path.stat().st_size
    n_messages = sum(len(d.data["timestamp"]) for d in ulog.data_list)
    recovery = Recovery(
        not corrupted,
        n_messages,
        size,
        size,
        "pyulog skipped corrupted bytes"
        if corrupted
        else "ULog has no end marker: a cut at a message boundary is not detectable",
    )
    return LogTable(
        path=path,
        format="ulog",
        recovery=recovery,
        topics=topics,
        metadata=metadata,
        normalized_map=normalized_map,
        duration_override_s=(int(ulog.last_timestamp) - start) / 1e6,
        time_loaders={name: _times(d, start) for name, d in datasets.items()},
        derived={
            "attitude": _attitude,
            "attitude_sp": _attitude_sp,
            "actuators": _actuators,
            "mode": _mode,
            "vtol": _vtol,
        },
    )


class _ColumnsView(dict):  # type: ignore[type-arg]
    """topic -> object with ``.columns`` from pyulog datasets, without building DataFrames."""

    def __init__(self, datasets: dict[str, Any]) -> None:
        super().__init__({k: _Cols(list(v.data)) for k, v in datasets.items()})


class _Cols:
    def __init__(self, columns: list[str]) -> None:
        self.columns = columns
