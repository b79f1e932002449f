"""A closed-loop simulation's time history written as CSV or as an MCAP log (``qrbp simulate --out``)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from flight.atomic_write import atomic_path
from flight.control.calibration_file import ATTACHMENT_NAME
from flight.errors import ConfigError
from flight.log.recorder import Recorder
from flight.simulate import SimResult

CSV_COLUMNS = (
    ["t_s", "x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s", "qw", "qx", "qy", "qz"]
    + ["p_rad_s", "q_rad_s", "r_rad_s", "x_sp_m", "y_sp_m", "z_sp_m", "u1", "u2", "u3", "u4"]
    + [f"motor{i}" for i in range(1, 5)]
    + [f"thrust{i}_n" for i in range(1, 5)]
    + ["battery_v"]
)

SUFFIXES = (".csv", ".mcap")


def check_output_path(path: Path) -> None:
    """Refuse an output name whose format is unknown, before anything is simulated."""
    if path.suffix.lower() not in SUFFIXES:
        raise ConfigError(f"--out {path}: expected a .csv or .mcap file name")


def write_history(result: SimResult, path: Path, calibration: Any = None) -> None:
    """The time history in the format the file name says (.csv or .mcap); an MCAP also carries
    the calibration flown (a ``flight.control.calibration_file.CalibrationFile``, or None)."""
    check_output_path(path)
    if path.suffix.lower() == ".csv":
        write_csv(result, path)
    else:
        write_mcap(result, path, calibration)


def write_csv(result: SimResult, path: Path) -> None:
    """Time history as CSV (atomic: temp file + rename)."""
    table = np.column_stack(
        [
            result.t_s,
            result.pos_ned_m,
            result.vel_ned_m_s,
            result.q_wxyz,
            result.omega_frd_rad_s,
            result.pos_sp_ned_m,
            result.inputs_u,
            result.motor_outputs,
            result.rotor_thrust_n,
            result.battery_v,
        ]
    )
    with atomic_path(path.resolve()) as tmp, tmp.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for row in table:
            w.writerow([f"{v:.6g}" for v in row])


def write_mcap(result: SimResult, path: Path, calibration: Any = None) -> None:
    """Time history as an MCAP log with the recorder's channel layout (``flight.log.recorder``),
    with the calibration flown (``flight.control.calibration_file.CalibrationFile``: metadata and the file's
    bytes) when one is given."""
    meta: dict[str, Any] = {
        "summary": result.summary(),
        "config": {"vehicle": result.params.source},
    }
    attachments = {}
    src = Path(result.params.source)
    if src.is_file():
        attachments[src.name] = src.read_bytes()
    if calibration is not None:
        meta["calibration"] = calibration.log_metadata()
        attachments[ATTACHMENT_NAME] = calibration.data
    with Recorder(path, kind="simulation", metadata=meta, attachments=attachments) as rec:
        for i, t in enumerate(result.t_s):
            t = float(t)
            state = {
                "pos_ned_m": result.pos_ned_m[i].tolist(),
                "vel_ned_m_s": result.vel_ned_m_s[i].tolist(),
                "q_wxyz": result.q_wxyz[i].tolist(),
                "omega_frd_rad_s": result.omega_frd_rad_s[i].tolist(),
            }
            rec.write("/truth", t, state)
            rec.write("/reference", t, {"pos_ned_m": result.pos_sp_ned_m[i].tolist()})
            rec.write(
                "/command",
                t,
                {"u": result.inputs_u[i].tolist(), "motors": result.motor_outputs[i].tolist()},
            )
            rec.write("/battery", t, {"voltage_v": float(result.battery_v[i])})
            rec.write_pose(t, result.pos_ned_m[i], result.q_wxyz[i])
