"""Trajectory files: CSV setpoints, QGroundControl ``.plan`` missions, the laboratory's JSON.

Every reader returns a :class:`PiecewisePolynomialTrajectory` (position as a piecewise polynomial in
each segment's local time, yaw piecewise linear) that satisfies :class:`flight.types.Trajectory`:
``duration_s`` and ``sample(t_s)`` in NED metres relative to the start point, with velocity and
acceleration from the exact derivatives. Bad input raises :class:`flight.errors.ConfigError` with one
line naming the file, the row or field, and what was expected.

Formats
-------
CSV (``.csv``)
    A frame header line ``# frame: NED`` or ``# frame: ENU`` (before the column row), then a column
    row with ``t_s, x_m, y_m, z_m`` and optionally ``yaw_rad`` and ``vx_m_s, vy_m_s, vz_m_s``.
    In ENU x is east, y north, z up and yaw is counter-clockwise from east; they are converted to NED
    (north = y, east = x, down = -z, yaw_ned = pi/2 - yaw_enu). Times must increase strictly; a
    first time other than 0 is shifted to 0 (absolute time stamps are accepted). Positions are
    interpolated with PCHIP (shape preserving: a step in the setpoints does not overshoot) or, when
    the velocity columns are given, with cubic Hermite segments through them.
QGroundControl plan (``.plan``)
    ``mission.items`` of SimpleItem waypoints (NAV_WAYPOINT 16, NAV_TAKEOFF 22, NAV_LAND 21,
    NAV_LOITER_TIME 19, DO_CHANGE_SPEED 178), latitude/longitude converted to local north/east
    metres about ``plannedHomePosition`` (local tangent plane; the plans span metres to kilometres,
    where its error is far below GPS noise). Altitude frames 3 (relative) and 10 (terrain, taken as
    relative) give down = -alt; frame 0 (AMSL) gives down = -(alt - home alt). A missing latitude or
    longitude (null or 0, as QGC writes for take-off) keeps the previous horizontal position, a null
    altitude the previous altitude; any other value that is not a finite number (``"two"``, NaN)
    is refused naming the field, never read as 0.
    Decision: the mission is flown as rest-to-rest pieces split at each hold (param 1 of a waypoint,
    or a loiter time) and at the end; each piece is a clamped cubic spline (zero velocity at both
    ends, C2 inside) through its waypoints, with segment times = distance / speed and the first and
    last segment of a piece given 1.5 x that time to accelerate. Speed is ``hoverSpeed`` (default
    1 m/s) until a DO_CHANGE_SPEED item changes it. Yaw is held at 0 (the start heading): the
    tail-sitter's controllers command yaw themselves. Complex items (surveys) are refused.
Laboratory JSON (``.json``)
    The format of ``tests/data/acsl_trajectories/README.md``: ``waypoints`` (3 x N, NED),
    ``waypoint_times`` (N, from 0, increasing), ``piecewise_polynomial_coefficients`` (3 (N - 1) rows
    of 8, segment-major x, y, z; highest power first in local time). Each row must reach its
    waypoints at both ends of its segment (within 1 mm), which catches a transposed or reordered file.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PchipInterpolator

from flight.errors import ConfigError
from flight.types import Setpoint

FloatArray = NDArray[np.float64]

EARTH_RADIUS_M = 6_378_137.0
"""WGS-84 equatorial radius, used for the local tangent plane of ``.plan`` waypoints."""
WAYPOINT_TOLERANCE_M = 1e-3
"""How closely a laboratory polynomial must reach its waypoints at the segment ends."""
DEFAULT_SPEED_M_S = 1.0
MIN_SEGMENT_S = 0.5
"""Shortest segment of a ``.plan`` piece (keeps tiny moves from demanding huge accelerations)."""

MAV_CMD_NAV_WAYPOINT = 16
MAV_CMD_NAV_LOITER_TIME = 19
MAV_CMD_NAV_LAND = 21
MAV_CMD_NAV_TAKEOFF = 22
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_FRAME_GLOBAL = 0
RELATIVE_FRAMES = (3, 6, 10, 11)  # relative alt (and its _INT / terrain variants)


@dataclass(frozen=True)
class PiecewisePolynomialTrajectory:
    """Position as a piecewise polynomial, yaw piecewise linear; satisfies ``Trajectory``.

    Parameters
    ----------
    breaks_s : (n_seg + 1,) array
        Segment boundaries, strictly increasing, ``breaks_s[0] == 0``.
    coeffs : (n_seg, 3, order + 1) array
        Per segment and NED axis, polynomial coefficients highest power first in local time
        ``t - breaks_s[k]``.
    yaw_times_s, yaw_rad : (m,) arrays
        Yaw samples, linearly interpolated (held outside their range).
    source : str
        Where it came from (file name or profile), for display and logs.
    """

    breaks_s: FloatArray
    coeffs: FloatArray
    yaw_times_s: FloatArray
    yaw_rad: FloatArray
    source: str = ""

    @property
    def duration_s(self) -> float:
        return float(self.breaks_s[-1])

    def _segment(self, t_s: float) -> tuple[int, float]:
        t = min(max(t_s, 0.0), self.duration_s)
        k = int(np.searchsorted(self.breaks_s, t, side="right") - 1)
        k = min(max(k, 0), len(self.breaks_s) - 2)
        return k, t - float(self.breaks_s[k])

    def sample(self, t_s: float) -> Setpoint:
        """The setpoint at ``t_s``; before 0 and after the end it holds the end point at rest."""
        k, tau = self._segment(t_s)
        c = self.coeffs[k]
        pos = _polyval_rows(c, tau)
        inside = 0.0 <= t_s <= self.duration_s
        vel = _polyval_rows(_polyder_rows(c), tau) if inside else np.zeros(3)
        acc = _polyval_rows(_polyder_rows(_polyder_rows(c)), tau) if inside else np.zeros(3)
        yaw = float(np.interp(t_s, self.yaw_times_s, self.yaw_rad))
        return Setpoint(t_s=t_s, pos_ned_m=pos, vel_ned_m_s=vel, acc_ned_m_s2=acc, yaw_rad=yaw)

    def positions(self, times_s: FloatArray) -> FloatArray:
        """Positions (len(times), 3) in NED metres at many times (vectorized, for previews)."""
        t = np.clip(np.asarray(times_s, dtype=float), 0.0, self.duration_s)
        k = np.clip(np.searchsorted(self.breaks_s, t, side="right") - 1, 0, len(self.breaks_s) - 2)
        tau = t - self.breaks_s[k]
        c = self.coeffs[k]  # (n, 3, order + 1)
        out = np.zeros((len(t), 3))
        for j in range(c.shape[2]):
            out = out * tau[:, None] + c[:, :, j]
        return out

    def preview(self, n_points: int = 200) -> FloatArray:
        """``n_points`` positions evenly spaced in time over the whole trajectory (NED metres)."""
        return self.positions(np.linspace(0.0, self.duration_s, max(n_points, 2)))


def _polyval_rows(c: FloatArray, tau: float) -> FloatArray:
    out = np.zeros(c.shape[0])
    for j in range(c.shape[1]):
        out = out * tau + c[:, j]
    return out


def _polyder_rows(c: FloatArray) -> FloatArray:
    order = c.shape[1] - 1
    if order == 0:
        return np.zeros_like(c)
    powers = np.arange(order, 0, -1, dtype=float)
    return c[:, :-1] * powers


def from_ppoly(
    pp_x: Any, yaw_times_s: FloatArray, yaw_rad: FloatArray, source: str, t0_s: float = 0.0
) -> PiecewisePolynomialTrajectory:
    """Wrap a scipy ``PPoly``-like interpolant of 3-vectors (``.x``, ``.c`` of shape (k, n, 3))."""
    breaks = np.asarray(pp_x.x, dtype=float) - t0_s
    coeffs = np.transpose(np.asarray(pp_x.c, dtype=float), (1, 2, 0))  # -> (n_seg, 3, k)
    return PiecewisePolynomialTrajectory(breaks, coeffs, yaw_times_s, yaw_rad, source)


# ----------------------------------------------------------------------------------------------
# entry points


def load_trajectory(path: str | Path) -> PiecewisePolynomialTrajectory:
    """Read a trajectory file; the format follows the suffix (``.csv``, ``.plan``, ``.json``).

    Raises
    ------
    ConfigError
        The file is missing, of an unknown kind, or invalid (one line naming file and field).
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as err:
        raise ConfigError(f"{p}: cannot read trajectory file ({err.strerror or err})") from err
    return parse_trajectory(data, str(p))


def parse_trajectory(data: bytes | str, name: str) -> PiecewisePolynomialTrajectory:
    """Parse trajectory file contents (an upload); ``name`` gives the format and the error prefix."""
    text = _decode(data, name)
    suffix = Path(name).suffix.lower()
    if suffix == ".csv":
        return parse_csv(text, name)
    if suffix == ".plan":
        return parse_plan(text, name)
    if suffix == ".json":
        doc = _load_json(text, name)
        if isinstance(doc, dict) and doc.get("fileType") == "Plan":
            return plan_from_doc(doc, name)
        return lab_json_from_doc(doc, name)
    raise ConfigError(
        f"{name}: unknown trajectory file type {suffix or '(none)'!r}; expected .csv, .plan or .json"
    )


def _decode(data: bytes | str, name: str) -> str:
    if isinstance(data, str):
        return data
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise ConfigError(
            f"{name}: not UTF-8 text (byte {err.start}); expected a text file"
        ) from err


def _load_json(text: str, name: str) -> Any:
    if not text.strip():
        raise ConfigError(f"{name}: file is empty; expected JSON")
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise ConfigError(f"{name}: line {err.lineno}: invalid JSON ({err.msg})") from err


# ----------------------------------------------------------------------------------------------
# CSV

CSV_REQUIRED = ("t_s", "x_m", "y_m", "z_m")
CSV_VELOCITY = ("vx_m_s", "vy_m_s", "vz_m_s")
CSV_KNOWN = (*CSV_REQUIRED, "yaw_rad", *CSV_VELOCITY)


def parse_csv(text: str, name: str) -> PiecewisePolynomialTrajectory:
    """Time-stamped setpoints with a ``# frame: NED|ENU`` header (see the module docstring)."""
    lines = text.splitlines()
    frame, first_data_line = _csv_frame(lines, name)
    reader = csv.reader(io.StringIO("\n".join(lines[first_data_line:])))
    rows = [
        (i, r) for i, r in enumerate(reader, start=first_data_line + 1) if any(c.strip() for c in r)
    ]
    if not rows:
        raise ConfigError(f"{name}: no column row; expected columns {', '.join(CSV_REQUIRED)}")
    header_line, header = rows[0]
    columns = [c.strip() for c in header]
    missing = [c for c in CSV_REQUIRED if c not in columns]
    if missing:
        raise ConfigError(
            f"{name}: line {header_line}: missing column(s) {', '.join(missing)}; "
            f"expected {', '.join(CSV_REQUIRED)} (optional yaw_rad, {', '.join(CSV_VELOCITY)})"
        )
    given_vel = [c for c in CSV_VELOCITY if c in columns]
    if given_vel and len(given_vel) != 3:
        raise ConfigError(
            f"{name}: line {header_line}: give all of {', '.join(CSV_VELOCITY)} or none"
        )
    table = _csv_numbers(rows[1:], columns, name)
    if len(table["t_s"]) < 2:
        raise ConfigError(f"{name}: {len(table['t_s'])} setpoint row(s); expected at least 2")
    t = table["t_s"]
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        line = rows[1 + int(bad[0]) + 1][0]
        raise ConfigError(
            f"{name}: line {line}: field 't_s' = {t[bad[0] + 1]:g} does not increase "
            f"(previous {t[bad[0]]:g}); expected strictly increasing times"
        )
    pos = _to_ned(np.column_stack([table["x_m"], table["y_m"], table["z_m"]]), frame)
    t0 = float(t[0])
    if given_vel:
        vel = _to_ned(np.column_stack([table[c] for c in CSV_VELOCITY]), frame)
        interp: Any = CubicHermiteSpline(t, pos, vel, axis=0)
    else:
        interp = PchipInterpolator(t, pos, axis=0)
    if "yaw_rad" in table:
        yaw = np.unwrap(table["yaw_rad"] if frame == "NED" else math.pi / 2 - table["yaw_rad"])
    else:
        yaw = np.zeros(len(t))
    return from_ppoly(interp, t - t0, yaw, Path(name).name, t0_s=t0)


def _csv_frame(lines: Sequence[str], name: str) -> tuple[str, int]:
    """Find ``# frame: NED|ENU`` before the column row; returns (frame, index after the header)."""
    for i, raw in enumerate(lines):
        line = raw.strip()
        if not line:
            continue
        if not line.startswith("#"):
            break
        body = line.lstrip("#").strip()
        key, sep, value = body.replace("=", ":").partition(":")
        if sep and key.strip().lower() == "frame":
            frame = value.strip().strip(",").strip().upper()
            if frame not in ("NED", "ENU"):
                raise ConfigError(
                    f"{name}: line {i + 1}: frame {value.strip()!r}; expected NED or ENU"
                )
            return frame, i + 1
    raise ConfigError(
        f"{name}: line 1: missing frame header; expected '# frame: NED' or '# frame: ENU' "
        "before the column row"
    )


def _csv_numbers(
    rows: Sequence[tuple[int, Sequence[str]]], columns: Sequence[str], name: str
) -> dict[str, FloatArray]:
    wanted = {c: columns.index(c) for c in CSV_KNOWN if c in columns}
    values: dict[str, list[float]] = {c: [] for c in wanted}
    for line, row in rows:
        if row and row[0].lstrip().startswith("#"):
            continue
        if len(row) < len(columns):
            raise ConfigError(
                f"{name}: line {line}: {len(row)} field(s); expected {len(columns)} ({', '.join(columns)})"
            )
        for col, j in wanted.items():
            cell = row[j].strip()
            try:
                v = float(cell)
            except ValueError:
                v = math.nan
            if not math.isfinite(v):
                raise ConfigError(
                    f"{name}: line {line}: field {col!r} = {cell!r}; expected a finite number"
                )
            values[col].append(v)
    return {c: np.asarray(v, dtype=float) for c, v in values.items()}


def _to_ned(xyz: FloatArray, frame: str) -> FloatArray:
    if frame == "NED":
        return xyz
    return np.column_stack([xyz[:, 1], xyz[:, 0], -xyz[:, 2]])  # ENU -> NED


# ----------------------------------------------------------------------------------------------
# QGroundControl .plan


def parse_plan(text: str, name: str) -> PiecewisePolynomialTrajectory:
    """A QGroundControl mission plan as a smooth, time-parameterized trajectory."""
    doc = _load_json(text, name)
    return plan_from_doc(doc, name)


@dataclass(frozen=True)
class _Waypoint:
    pos_ned_m: FloatArray
    hold_s: float
    speed_m_s: float


def plan_from_doc(doc: Any, name: str) -> PiecewisePolynomialTrajectory:
    if not isinstance(doc, dict) or doc.get("fileType") != "Plan":
        raise ConfigError(
            f"{name}: field 'fileType' missing or not 'Plan'; expected a QGroundControl plan"
        )
    mission = doc.get("mission")
    if not isinstance(mission, dict):
        raise ConfigError(f"{name}: field 'mission' missing; expected an object with 'items'")
    home = mission.get("plannedHomePosition")
    if not (isinstance(home, list) and len(home) >= 3 and all(_is_number(v) for v in home[:3])):
        raise ConfigError(
            f"{name}: field 'mission.plannedHomePosition' = {home!r}; expected [lat_deg, lon_deg, alt_m]"
        )
    items = mission.get("items")
    if not isinstance(items, list) or not items:
        raise ConfigError(f"{name}: field 'mission.items' is empty or missing; expected waypoints")
    speed = mission.get("hoverSpeed", DEFAULT_SPEED_M_S)
    if not _is_number(speed) or speed <= 0:
        raise ConfigError(
            f"{name}: field 'mission.hoverSpeed' = {speed!r}; expected a positive speed"
        )
    waypoints = _plan_waypoints(items, [float(v) for v in home[:3]], float(speed), name)
    if len(waypoints) < 1:
        raise ConfigError(f"{name}: field 'mission.items' holds no waypoint; expected at least one")
    return _plan_trajectory(waypoints, Path(name).name)


def _plan_waypoints(
    items: Sequence[Any], home: Sequence[float], speed_m_s: float, name: str
) -> list[_Waypoint]:
    lat0, lon0, alt0 = home
    current = np.zeros(3)
    out = [_Waypoint(current, 0.0, speed_m_s)]  # start at home, on the ground
    for i, item in enumerate(items):
        where = f"mission.items[{i}]"
        if not isinstance(item, dict):
            raise ConfigError(f"{name}: field '{where}' is not an object; expected a SimpleItem")
        if item.get("type") != "SimpleItem":
            raise ConfigError(
                f"{name}: field '{where}.type' = {item.get('type')!r}; only SimpleItem waypoints are "
                "supported (convert surveys/structure scans to waypoints in QGroundControl)"
            )
        cmd = item.get("command")
        params = item.get("params")
        if not isinstance(params, list) or len(params) != 7:
            raise ConfigError(f"{name}: field '{where}.params' = {params!r}; expected 7 values")
        if cmd == MAV_CMD_DO_CHANGE_SPEED:
            new_speed = params[1]
            if not _is_number(new_speed) or new_speed <= 0:
                raise ConfigError(
                    f"{name}: field '{where}.params[1]' = {new_speed!r}; expected a speed > 0"
                )
            speed_m_s = float(new_speed)
            continue
        if cmd not in (
            MAV_CMD_NAV_WAYPOINT,
            MAV_CMD_NAV_TAKEOFF,
            MAV_CMD_NAV_LAND,
            MAV_CMD_NAV_LOITER_TIME,
        ):
            raise ConfigError(
                f"{name}: field '{where}.command' = {cmd!r}; supported: waypoint 16, loiter time 19, "
                "land 21, take-off 22, change speed 178"
            )
        current = _plan_position(
            item, params, current, (lat0, lon0, alt0), f"{name}: field '{where}"
        )
        hold = params[0] if cmd in (MAV_CMD_NAV_WAYPOINT, MAV_CMD_NAV_LOITER_TIME) else 0.0
        if hold is not None and not _is_number(hold):
            raise ConfigError(
                f"{name}: field '{where}.params[0]' = {hold!r}; expected a hold time in s or null"
            )
        hold_s = float(hold) if hold is not None else 0.0
        if hold_s < 0:
            raise ConfigError(
                f"{name}: field '{where}.params[0]' = {hold!r}; expected a hold time >= 0 s"
            )
        out.append(_Waypoint(current, hold_s, speed_m_s))
    return out


def _plan_position(
    item: Mapping[str, Any],
    params: Sequence[Any],
    previous: FloatArray,
    home: Sequence[float],
    where: str,
) -> FloatArray:
    lat0, lon0, alt0 = home
    lat, lon, alt = params[4], params[5], params[6]
    frame = item.get("frame", 3)
    north, east = float(previous[0]), float(previous[1])
    for k, v in ((4, lat), (5, lon), (6, alt)):
        if v is not None and not _is_number(v):  # null is "not given", anything else a number
            what = ("latitude in degrees", "longitude in degrees", "altitude in m")[k - 4]
            raise ConfigError(f"{where}.params[{k}]' = {v!r}; expected a number ({what}) or null")
    if _is_number(lat) and _is_number(lon) and not (lat == 0 and lon == 0):
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise ConfigError(
                f"{where}.params[4:6]' = ({lat}, {lon}); expected latitude/longitude in degrees"
            )
        north = math.radians(lat - lat0) * EARTH_RADIUS_M
        east = math.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    if item.get("command") == MAV_CMD_NAV_LAND:
        down = 0.0
    elif not _is_number(alt):
        down = float(previous[2])
    elif frame == MAV_FRAME_GLOBAL:
        down = -(float(alt) - alt0)
    elif frame in RELATIVE_FRAMES:
        down = -float(alt)
    else:
        raise ConfigError(f"{where}.frame' = {frame!r}; expected 0 (AMSL) or 3 (relative altitude)")
    return np.array([north, east, down])


def _plan_trajectory(waypoints: Sequence[_Waypoint], source: str) -> PiecewisePolynomialTrajectory:
    """Rest-to-rest clamped cubic pieces split at holds; constant segments for the holds."""
    breaks: list[float] = [0.0]
    coeffs: list[FloatArray] = []
    piece: list[_Waypoint] = [waypoints[0]]

    def hold_segment(pos: FloatArray, hold_s: float) -> None:
        c = np.zeros((3, 4))
        c[:, 3] = pos
        coeffs.append(c)
        breaks.append(breaks[-1] + hold_s)

    def flush() -> None:
        pts = [w.pos_ned_m for w in piece]
        # drop repeated points: a clamped spline needs distinct knots in time, not in space
        keep = [0] + [i for i in range(1, len(pts)) if np.linalg.norm(pts[i] - pts[i - 1]) > 1e-6]
        if len(keep) >= 2:
            p = np.array([pts[i] for i in keep])
            seg_t = np.array(
                [
                    max(
                        np.linalg.norm(p[i + 1] - p[i]) / piece[keep[i + 1]].speed_m_s,
                        MIN_SEGMENT_S,
                    )
                    for i in range(len(p) - 1)
                ]
            )
            seg_t[0] *= 1.5
            seg_t[-1] *= 1.5 if len(seg_t) > 1 else 1.0
            t = np.concatenate([[0.0], np.cumsum(seg_t)])
            spline = CubicSpline(t, p, axis=0, bc_type="clamped")
            c = np.transpose(spline.c, (1, 2, 0))  # (n_seg, 3, 4)
            t0 = breaks[-1]
            for k in range(c.shape[0]):
                coeffs.append(c[k])
                breaks.append(t0 + float(t[k + 1]))
        piece[:] = [piece[-1]]

    for w in waypoints[1:]:
        piece.append(w)
        if w.hold_s > 0:
            flush()
            hold_segment(w.pos_ned_m, w.hold_s)
    flush()
    if not coeffs:  # a plan that never leaves home: hold there briefly
        hold_segment(waypoints[0].pos_ned_m, 1.0)
    arr = np.array(coeffs)
    return PiecewisePolynomialTrajectory(
        np.array(breaks), arr, np.array([0.0]), np.array([0.0]), source
    )


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


# ----------------------------------------------------------------------------------------------
# laboratory JSON


def parse_lab_json(text: str, name: str) -> PiecewisePolynomialTrajectory:
    """The laboratory's piecewise 7th-order polynomial trajectory (see the module docstring)."""
    return lab_json_from_doc(_load_json(text, name), name)


def lab_json_from_doc(doc: Any, name: str) -> PiecewisePolynomialTrajectory:
    if not isinstance(doc, dict):
        raise ConfigError(f"{name}: top level is {type(doc).__name__}; expected an object")
    for key in ("waypoints", "waypoint_times", "piecewise_polynomial_coefficients"):
        if key not in doc:
            raise ConfigError(
                f"{name}: field {key!r} missing; expected the laboratory trajectory format"
            )
    waypoints = _number_matrix(doc["waypoints"], name, "waypoints")
    times = _number_vector(doc["waypoint_times"], name, "waypoint_times")
    coeff_rows = _number_matrix(
        doc["piecewise_polynomial_coefficients"], name, "piecewise_polynomial_coefficients"
    )
    if waypoints.shape[0] != 3:
        raise ConfigError(
            f"{name}: field 'waypoints' has {waypoints.shape[0]} rows; expected 3 (x, y, z)"
        )
    n = waypoints.shape[1]
    if n < 2:
        raise ConfigError(f"{name}: field 'waypoints' has {n} waypoint(s); expected at least 2")
    if times.shape[0] != n:
        raise ConfigError(
            f"{name}: field 'waypoint_times' has {times.shape[0]} times; expected {n} (one per waypoint)"
        )
    if times[0] != 0:
        raise ConfigError(f"{name}: field 'waypoint_times[0]' = {times[0]:g}; expected 0")
    bad = np.flatnonzero(np.diff(times) <= 0)
    if bad.size:
        k = int(bad[0]) + 1
        raise ConfigError(
            f"{name}: field 'waypoint_times[{k}]' = {times[k]:g}; expected increasing times"
        )
    if coeff_rows.shape[0] != 3 * (n - 1):
        raise ConfigError(
            f"{name}: field 'piecewise_polynomial_coefficients' has {coeff_rows.shape[0]} rows; "
            f"expected {3 * (n - 1)} (3 per segment)"
        )
    coeffs = coeff_rows.reshape(n - 1, 3, coeff_rows.shape[1])
    axes = "xyz"
    for k in range(n - 1):
        dt = times[k + 1] - times[k]
        for a in range(3):
            for end, tau, target in (
                ("start", 0.0, waypoints[a, k]),
                ("end", dt, waypoints[a, k + 1]),
            ):
                got = float(np.polyval(coeffs[k, a], tau))
                if abs(got - target) > WAYPOINT_TOLERANCE_M:
                    raise ConfigError(
                        f"{name}: field 'piecewise_polynomial_coefficients[{3 * k + a}]' "
                        f"(segment {k}, {axes[a]}) gives {got:.4g} m at the segment {end}; "
                        f"expected waypoint {target:.4g} m"
                    )
    return PiecewisePolynomialTrajectory(
        times, coeffs, np.array([0.0]), np.array([0.0]), Path(name).name
    )


def _number_matrix(value: Any, name: str, field: str) -> FloatArray:
    if not isinstance(value, list) or not value or not all(isinstance(r, list) for r in value):
        raise ConfigError(
            f"{name}: field {field!r} is not a list of rows; expected numbers in rows"
        )
    width = len(value[0])
    for i, row in enumerate(value):
        if len(row) != width:
            raise ConfigError(
                f"{name}: field '{field}[{i}]' has {len(row)} values; expected {width}"
            )
        for j, v in enumerate(row):
            if not _is_number(v):
                raise ConfigError(
                    f"{name}: field '{field}[{i}][{j}]' = {v!r}; expected a finite number"
                )
    return np.asarray(value, dtype=float)


def _number_vector(value: Any, name: str, field: str) -> FloatArray:
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{name}: field {field!r} is not a list; expected a list of numbers")
    for j, v in enumerate(value):
        if not _is_number(v):
            raise ConfigError(f"{name}: field '{field}[{j}]' = {v!r}; expected a finite number")
    return np.asarray(value, dtype=float)
