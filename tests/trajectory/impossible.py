"""Impossible trajectories in each file format (CSV, laboratory JSON, QGroundControl .plan).

Each kind is written in each format as its format allows; ``KINDS`` maps a kind to a pattern the
refusal must match (the first violation: time, axis, value, limit; or the reader's field error).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

KINDS = {
    # x = 1e9 m at t = 2 s (.plan: latitude/longitude cannot say it; its far kind is "17000km")
    "far": r"t = \d+\.\d\d s: x-y: (horizontal speed|distance from home) [\d.e+]+ m",
    "below": r"t = \d+\.\d\d s: z: below the ground: z \(NED, down\) 0\.05\d* m exceeds the limit "
    r"0\.05 m",
    # a .plan's clamped spline to a point 17,000 km away overshoots upward first: the ceiling
    "17000km": r"t = \d+(\.\d\d)? s: (x-y: distance from home [\d.e+]+ m exceeds the limit 50 m|"
    r"z: above the ceiling: altitude 30\.\d+ m exceeds the ceiling 30 m|"
    r"duration [\d.e+]+ s exceeds the limit 1800 s)",
    "fast": r"t = \d+\.\d\d s: x-y: horizontal speed [\d.e+]+ m/s exceeds the limit (10|20) m/s",
    "long": r"t = 1800 s: duration 400\d s exceeds the limit 1800 s",
    "nan": r"field .*nan.*; expected a (finite number|number)",
}
FORMATS = ("csv", "json", "plan")


def expected(kind: str, fmt: str) -> str:
    """The refusal's pattern (a .plan cannot place a point 1e9 m away: its far point is 17,000 km)."""
    return KINDS["17000km" if (kind, fmt) == ("far", "plan") else kind]


FAR_KM = 17_000.0
FAST_M = 60.0  # in 2 s: 30 m/s, above the vehicle's 20 m/s and the flight area's 10 m/s


def _csv(rows: list[tuple[float, float, float, float]]) -> str:
    body = "\n".join(",".join(f"{v:g}" if math.isfinite(v) else "nan" for v in r) for r in rows)
    return "# frame: NED\nt_s,x_m,y_m,z_m\n" + body + "\n"


def _lab_json(times: list[float], points: list[tuple[float, float, float]]) -> str:
    """Straight segments as 7th-order rows (only the linear and constant terms)."""
    rows = []
    for k in range(len(times) - 1):
        dt = times[k + 1] - times[k]
        for a in range(3):
            p0, p1 = points[k][a], points[k + 1][a]
            slope = (p1 - p0) / dt if math.isfinite(p1 - p0) else p1
            rows.append([0.0] * 6 + [slope, p0])
    doc = {
        "waypoints": [[p[a] for p in points] for a in range(3)],
        "waypoint_times": times,
        "piecewise_polynomial_coefficients": rows,
    }
    return json.dumps(doc)  # NaN is written as the NaN literal Python's reader accepts


def _plan(items: list[dict], speed: float = 1.0) -> str:
    return json.dumps(
        {
            "fileType": "Plan",
            "version": 1,
            "mission": {
                "plannedHomePosition": [0.0, 0.0, 100.0],
                "hoverSpeed": speed,
                "items": items,
            },
        }
    )


def _item(cmd: int, lat: object, lon: object, alt: object, hold: object = 0.0) -> dict:
    return {
        "type": "SimpleItem",
        "command": cmd,
        "frame": 3,
        "params": [hold, 0, 0, None, lat, lon, alt],
    }


def _north_deg(metres: float) -> float:
    return math.degrees(metres / 6_378_137.0)


TAKEOFF = _item(22, 0, 0, 1.0)


def write(kind: str, fmt: str, folder: Path) -> Path:
    """The file of ``kind`` in ``fmt`` (see ``KINDS``)."""
    path = folder / f"{kind}.{fmt}"
    if fmt == "csv":
        rows = {
            "far": [(0, 0, 0, 0), (2, 1e9, 0, -1), (4, 0, 0, -1)],
            "below": [(0, 0, 0, 0), (20, 0, 0, 1)],
            "17000km": [(0, 0, 0, 0), (10, 0, 0, -1), (FAR_KM * 1000, FAR_KM * 1000, 0, -1)],
            "fast": [(0, 0, 0, -1), (2, FAST_M, 0, -1)],
            "long": [(0, 0, 0, 0), (10, 0, 0, -1), (4000, 0, 0, -1)],
            "nan": [(0, 0, 0, 0), (2, math.nan, 0, -1)],
        }[kind]
        path.write_text(_csv(rows))
    elif fmt == "json":
        times, pts = {
            "far": ([0, 2, 4], [(0, 0, 0), (1e9, 0, -1), (0, 0, -1)]),
            "below": ([0, 20], [(0, 0, 0), (0, 0, 1)]),
            "17000km": ([0, 10, FAR_KM * 1000], [(0, 0, 0), (0, 0, -1), (FAR_KM * 1000, 0, -1)]),
            "fast": ([0, 2], [(0, 0, -1), (FAST_M, 0, -1)]),
            "long": ([0, 10, 4000], [(0, 0, 0), (0, 0, -1), (0, 0, -1)]),
            "nan": ([0, 2], [(0, 0, 0), (math.nan, 0, -1)]),
        }[kind]
        path.write_text(_lab_json([float(t) for t in times], pts))
    else:
        items, speed = {
            "far": ([TAKEOFF, _item(16, 0, 150.0, 1.0)], 1.0),
            "below": ([TAKEOFF, _item(16, 0, 0, -5.0)], 0.5),
            "17000km": (
                [TAKEOFF, _item(16, 0, math.degrees(FAR_KM * 1e3 / 6_378_137.0), 1.0)],
                1.0,
            ),
            "fast": ([_item(16, _north_deg(200.0), 0, 1.0)], 25.0),
            "long": ([TAKEOFF, _item(19, 0, 0, 1.0, hold=4000.0)], 0.5),
            "nan": ([TAKEOFF, _item(16, 0, 0, math.nan)], 1.0),
        }[kind]
        path.write_text(_plan(items, speed))
    return path


def plan_with_takeoff_altitude(value: object, folder: Path) -> Path:
    path = folder / "takeoff.plan"
    path.write_text(_plan([_item(22, 0, 0, value), _item(16, 0, 0, 1.0, hold=1.0)]))
    return path
