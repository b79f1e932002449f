"""Read the laboratory's flight logs (ACSL flight stack, 2024) into a LogTable.

Layout of one flight (``tests/data/acsl_flight_logs/README.md``)::

    flight_run_HH_MM_SS/
        mocap_log.log                  motion capture pose and velocity
        <CONTROLLER>/controller_log.log   one row per 10 ms control tick
        <CONTROLLER>/params/*.json      gains ({"scaling_coef": s, "matrix": M} = s * M) and run
                                       parameters

Each line is ``[wall time] [thread] [tag] [pid] [row] , v1, v2, ...``; the first line of each file is
the header of ``Name [unit]`` columns. The path given may be the flight folder, the controller
folder, ``controller_log.log`` or ``mocap_log.log``; the sibling files are found from it.

Topics: ``controller`` (indexed by ``Controller Time [s]``), ``mocap`` (indexed by ``Controller
time [s]``), each with every recorded column under its header name plus ``wall_time`` and
``row``. The params JSON files go into ``metadata["params"]`` (file stem -> content) with each gain
also evaluated as s * M under ``metadata["gains"]``.

Normalized mapping: position/velocity = ``Position x [m]``.. / ``Velocity x [m/s]``..; their
setpoints = ``User Position``/``User Velocity`` (the user-defined trajectory, which the
laboratory's RMS figures are computed against); attitude = ``Phi in Use``.. (MRAC_PID) or
``Phi [rad]``.. (PID_OMEGA); attitude setpoint = ``Desired Phi``..; rates = ``omega x``..;
actuators = the normalized thrusts; mode = ``Mode [-]``. The lab's frame is NED-like (z up is
negative), as the data shows (hover at z = -1 m). The aerodynamic coefficient columns are kept as
recorded; they are known to be wrong (README: per-degree fits evaluated at radians).
"""

from __future__ import annotations

import io
import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from flight.errors import LogFormatError
from flight.log.table import LogTable, first_present

#: ``[2024-07-23 13:58:09.542888] [0x...] [Tag] [0x...] [1] , ...``
LINE_RE = re.compile(rb"^\[(\d{4}-\d\d-\d\d [\d:.]+)\] \[[^\]]*\] \[(\w+)\] \[[^\]]*\] \[(\d+)\] ,")


def looks_like_acsl(head: bytes) -> bool:
    """True if the first bytes are a laboratory log line."""
    return LINE_RE.match(head) is not None


def _locate(path: Path) -> tuple[Path | None, Path | None, Path]:
    """(controller_log, mocap_log, run folder) from any of the accepted paths."""
    is_mocap = False
    if path.is_dir():
        ctrl = next(iter(sorted(path.glob("controller_log.log"))), None) or next(
            iter(sorted(path.glob("*/controller_log.log"))), None
        )
    else:
        is_mocap = _tag(path) == b"MocapTag"
        ctrl = (
            next(iter(sorted(path.parent.glob("*/controller_log.log"))), None) if is_mocap else path
        )
    base = ctrl.parent if ctrl is not None else (path if path.is_dir() else path.parent)
    mocap = None
    for folder in (base, base.parent):
        if (folder / "mocap_log.log").is_file():
            mocap = folder / "mocap_log.log"
            break
    if is_mocap:
        mocap = path
    return ctrl, mocap, base


def _tag(path: Path) -> bytes:
    """The tag of the first line (``LogDataTag`` for the controller log, ``MocapTag`` for mocap)."""
    try:
        with path.open("rb") as fh:
            m = LINE_RE.match(fh.readline())
    except OSError as err:
        raise LogFormatError(f"{path}: cannot read ({err.strerror})") from err
    return m.group(2) if m else b""


def _parse(path: Path) -> pd.DataFrame:
    """One log file -> DataFrame of all columns (header names), plus wall_time and row."""
    try:
        raw = path.read_bytes()
    except OSError as err:
        raise LogFormatError(f"{path}: cannot read ({err.strerror})") from err
    lines = raw.splitlines()
    if not lines or not LINE_RE.match(lines[0]):
        raise LogFormatError(
            f"{path}: not a laboratory log (first line is not a '[time] ... ,' header)"
        )
    header = lines[0][LINE_RE.match(lines[0]).end() :].decode(errors="replace")  # type: ignore[union-attr]
    names = [c.strip() for c in header.split(",")]
    while names and names[-1] == "":
        names.pop()
    stamps, rows, bodies = [], [], []
    for line in lines[1:]:
        m = LINE_RE.match(line)
        if m is None:
            continue  # a line cut off by the logger (e.g. the last one)
        stamps.append(m.group(1).decode())
        rows.append(int(m.group(3)))
        bodies.append(line[m.end() :].rstrip().rstrip(b","))
    if not bodies:
        raise LogFormatError(f"{path}: laboratory log has a header but no data rows")
    table = pd.read_csv(
        io.BytesIO(b"\n".join(bodies)),
        header=None,
        names=names,
        skipinitialspace=True,
        on_bad_lines="skip",
        engine="c",
    )
    if len(table) != len(bodies):
        keep = len(table)
        stamps, rows = stamps[:keep], rows[:keep]
    extra = pd.DataFrame(
        {
            "wall_time": pd.to_datetime(pd.Series(stamps[: len(table)]), errors="coerce"),
            "row": np.asarray(rows[: len(table)]),
        }
    )
    return pd.concat([table, extra], axis=1)


def _indexed(table: pd.DataFrame, time_col: str, path: Path) -> pd.DataFrame:
    if time_col not in table.columns:
        raise LogFormatError(
            f"{path}: column {time_col!r} missing; expected a controller time column"
        )
    frame = table.set_index(pd.Index(table[time_col].to_numpy(dtype=float), name="t_s"))
    return frame.drop(columns=[time_col])


def _params(folder: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    params: dict[str, Any] = {}
    gains: dict[str, Any] = {}
    for file in sorted((folder / "params").glob("*.json")):
        try:
            content = json.loads(file.read_text())
        except (OSError, ValueError) as err:
            raise LogFormatError(f"{file}: not valid JSON ({err})") from err
        params[file.stem] = content
        _collect_gains(content, gains)
    return params, gains


def _collect_gains(node: Any, out: dict[str, Any]) -> None:
    """Every ``{"scaling_coef": s, "matrix": M}`` under ``node`` -> name: s * M (as lists)."""
    if not isinstance(node, dict):
        return
    for key, value in node.items():
        if isinstance(value, dict) and {"scaling_coef", "matrix"} <= set(value):
            out[key] = (float(value["scaling_coef"]) * np.asarray(value["matrix"], float)).tolist()
        else:
            _collect_gains(value, out)


def _xyz(prefix: str, unit: str, names: tuple[str, ...], sep: str = " ") -> dict[str, str]:
    return {n: f"{prefix}{sep}{a} [{unit}]" for n, a in zip(names, "xyz")}


_RPY = ("roll_rad", "pitch_rad", "yaw_rad")
_PQR = ("p_rad_s", "q_rad_s", "r_rad_s")


def _angles(fmt: str) -> dict[str, str]:
    return {n: fmt.format(a) for n, a in zip(_RPY, ("Phi", "Theta", "Psi"))}


_CANDIDATES: dict[str, list[tuple[str, dict[str, str]]]] = {
    "position": [("controller", _xyz("Position", "m", ("x_m", "y_m", "z_m")))],
    "position_sp": [("controller", _xyz("User Position", "m", ("x_m", "y_m", "z_m")))],
    "velocity": [("controller", _xyz("Velocity", "m/s", ("vx_m_s", "vy_m_s", "vz_m_s")))],
    "velocity_sp": [
        ("controller", _xyz("User Velocity", "m/s", ("vx_m_s", "vy_m_s", "vz_m_s"))),
        (
            "controller",
            _xyz("User Velocity", "m", ("vx_m_s", "vy_m_s", "vz_m_s")),
        ),  # 2024-07-25 unit typo
    ],
    "attitude": [
        ("controller", _angles("{} in Use [rad]")),
        ("controller", _angles("{} [rad]")),
    ],
    "attitude_sp": [("controller", _angles("Desired {} [rad]"))],
    "rates": [
        ("controller", _xyz("omega", "rad/s", _PQR)),
        ("controller", _xyz("omega", "rad/s", _PQR, sep="_")),
    ],
    "rates_sp": [
        ("controller", _xyz("Desired Omega", "rad/s", _PQR, sep="_")),
        ("controller", _xyz("Reference omega", "rad/s", _PQR)),
    ],
    "mode": [("controller", {"mode": "Mode [-]"})],
}


def _actuators(log: LogTable) -> pd.DataFrame | None:
    ctrl = log.topics.get("controller")
    if ctrl is None:
        return None
    cols = [c for c in ctrl.columns if c.startswith("Normalized Thrust")]
    if not cols:
        return None
    return ctrl[cols].set_axis([f"out_{i}" for i in range(len(cols))], axis=1)


def read_acsl(path: str | Path) -> LogTable:
    """Read one laboratory flight (folder, controller_log.log or mocap_log.log)."""
    path = Path(path)
    ctrl_path, mocap_path, folder = _locate(path)
    topics: dict[str, pd.DataFrame] = {}
    if ctrl_path is not None:
        topics["controller"] = _indexed(_parse(ctrl_path), "Controller Time [s]", ctrl_path)
    if mocap_path is not None:
        topics["mocap"] = _indexed(_parse(mocap_path), "Controller time [s]", mocap_path)
    if not topics:
        raise LogFormatError(f"{path}: no controller_log.log or mocap_log.log found")
    params, gains = _params(folder)
    normalized_map = {}
    for group, candidates in _CANDIDATES.items():
        found = first_present(topics, candidates)
        if found is not None:
            normalized_map[group] = found
    metadata = {
        "controller": folder.name if ctrl_path is not None else "",
        "files": {k: str(v) for k, v in (("controller", ctrl_path), ("mocap", mocap_path)) if v},
        "params": params,
        "gains": gains,
    }
    return LogTable(
        path=path,
        format="acsl",
        topics=topics,
        metadata=metadata,
        normalized_map=normalized_map,
        derived={"actuators": _actuators},
    )
