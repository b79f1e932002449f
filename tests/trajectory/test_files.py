"""Trajectory file readers: the laboratory's JSON, CSV setpoints (NED/ENU), QGroundControl plans."""

from __future__ import annotations

import copy
import json
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flight.errors import ConfigError
from flight.trajectory.files import load_trajectory, parse_trajectory


@pytest.fixture(scope="module")
def lab_dir(data_dir: Path) -> Path:
    return data_dir / "acsl_trajectories"


def _derivative_matches(traj, t_s: float) -> None:
    h = 1e-5
    fd_vel = (traj.sample(t_s + h).pos_ned_m - traj.sample(t_s - h).pos_ned_m) / (2 * h)
    np.testing.assert_allclose(traj.sample(t_s).vel_ned_m_s, fd_vel, atol=1e-4)
    fd_acc = (traj.sample(t_s + h).vel_ned_m_s - traj.sample(t_s - h).vel_ned_m_s) / (2 * h)
    np.testing.assert_allclose(traj.sample(t_s).acc_ned_m_s2, fd_acc, atol=1e-3)


# ---------------------------------------------------------------------------------------- lab JSON


@pytest.mark.parametrize(
    "name",
    [
        "takeoff_1meter",
        "landing_1meter",
        "forward_trajectory_0p5",
        "transition_trajectory_0p5",
        "bean_trajectory",
    ],
)
def test_lab_files_reach_their_waypoints(lab_dir: Path, name: str) -> None:
    path = lab_dir / f"{name}.json"
    doc = json.loads(path.read_text())
    traj = load_trajectory(path)
    times = doc["waypoint_times"]
    wps = np.array(doc["waypoints"])
    assert traj.duration_s == pytest.approx(times[-1])
    for k, t in enumerate(times):
        np.testing.assert_allclose(traj.sample(t).pos_ned_m, wps[:, k], atol=1e-3)
    _derivative_matches(traj, 0.37 * traj.duration_s)


def test_takeoff_is_rest_to_rest_climb(lab_dir: Path) -> None:
    traj = load_trajectory(lab_dir / "takeoff_1meter.json")
    np.testing.assert_allclose(traj.sample(0.0).vel_ned_m_s, 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.sample(4.0).vel_ned_m_s, 0.0, atol=1e-9)
    # minimum-snap rest-to-rest: peak speed 35/16 * distance / time at mid-time, upwards (NED: -z)
    assert traj.sample(2.0).vel_ned_m_s[2] == pytest.approx(-35 / 16 / 4, rel=1e-9)
    # beyond the end the vehicle holds the last point at rest
    late = traj.sample(10.0)
    np.testing.assert_allclose(late.pos_ned_m, [0, 0, -1], atol=1e-9)
    np.testing.assert_allclose(late.vel_ned_m_s, 0.0)


def test_lab_preview_is_vectorized_sample(lab_dir: Path) -> None:
    traj = load_trajectory(lab_dir / "bean_trajectory.json")
    pts = traj.preview(57)
    assert pts.shape == (57, 3)
    times = np.linspace(0, traj.duration_s, 57)
    for i in (0, 13, 40, 56):
        np.testing.assert_allclose(pts[i], traj.sample(times[i]).pos_ned_m, atol=1e-12)


def _lab_doc(lab_dir: Path) -> dict:
    return json.loads((lab_dir / "forward_trajectory_0p5.json").read_text())


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d.pop("waypoint_times"), "field 'waypoint_times' missing"),
        (lambda d: d["waypoints"].pop(), "field 'waypoints' has 2 rows; expected 3"),
        (lambda d: d["waypoint_times"].pop(), "has 4 times; expected 5"),
        (
            lambda d: d["waypoint_times"].__setitem__(0, 0.1),
            "'waypoint_times[0]' = 0.1; expected 0",
        ),
        (
            lambda d: d["waypoint_times"].__setitem__(2, 0.5),
            "'waypoint_times[2]' = 0.5; expected increasing",
        ),
        (lambda d: d["piecewise_polynomial_coefficients"].pop(), "has 11 rows; expected 12"),
        (lambda d: d["piecewise_polynomial_coefficients"][4].__setitem__(3, "x"), "[4][3]' = 'x'"),
        (
            lambda d: d["piecewise_polynomial_coefficients"][7].pop(),
            "[7]' has 7 values; expected 8",
        ),
        # axis-major instead of segment-major: segment 0's y row is segment 1's x row
        (
            lambda d: d.__setitem__(
                "piecewise_polynomial_coefficients",
                [
                    d["piecewise_polynomial_coefficients"][3 * k + a]
                    for a in range(3)
                    for k in range(4)
                ],
            ),
            "(segment 0, y)",
        ),
    ],
)
def test_lab_json_errors_name_the_field(lab_dir: Path, mutate, message: str) -> None:
    doc = copy.deepcopy(_lab_doc(lab_dir))
    mutate(doc)
    with pytest.raises(ConfigError, match=None) as err:
        parse_trajectory(json.dumps(doc), "fwd.json")
    text = str(err.value)
    assert text.startswith("fwd.json: ")
    assert message in text
    assert "\n" not in text


def test_invalid_json_names_the_line() -> None:
    with pytest.raises(ConfigError, match=r"bad\.json: line 2: invalid JSON"):
        parse_trajectory('{"waypoints":\n [1, }', "bad.json")
    with pytest.raises(ConfigError, match="empty"):
        parse_trajectory(b"", "empty.json")
    with pytest.raises(ConfigError, match="not UTF-8"):
        parse_trajectory(b"\xff\xfe\x00", "bin.json")


# --------------------------------------------------------------------------------------------- CSV

CSV_NED = """# frame: NED
t_s,x_m,y_m,z_m,yaw_rad
0,0,0,0,0
1,1,0,-1,0.1
2,3,2,-1,0.2
4,3,2,0,0.2
"""


def test_csv_ned_passes_through_setpoints() -> None:
    traj = parse_trajectory(CSV_NED, "a.csv")
    assert traj.duration_s == 4.0
    np.testing.assert_allclose(traj.sample(1.0).pos_ned_m, [1, 0, -1], atol=1e-12)
    np.testing.assert_allclose(traj.sample(2.0).pos_ned_m, [3, 2, -1], atol=1e-12)
    assert traj.sample(1.5).yaw_rad == pytest.approx(0.15)
    # PCHIP does not overshoot a plateau (z holds -1 between 1 and 2 s)
    zs = [traj.sample(t).pos_ned_m[2] for t in np.linspace(1, 2, 21)]
    assert max(zs) <= -1 + 1e-12 and min(zs) >= -1 - 1e-12
    _derivative_matches(traj, 2.7)


def test_csv_enu_is_converted_to_ned() -> None:
    enu = "# frame=ENU\nt_s,x_m,y_m,z_m,yaw_rad\n10,0,0,0,0\n12,2,1,3,1.5707963267948966\n"
    traj = parse_trajectory(enu, "enu.csv")
    assert traj.duration_s == pytest.approx(2.0)  # absolute times are shifted to start at 0
    end = traj.sample(2.0)
    np.testing.assert_allclose(
        end.pos_ned_m, [1.0, 2.0, -3.0], atol=1e-12
    )  # north=y, east=x, down=-z
    assert traj.sample(0.0).yaw_rad == pytest.approx(
        math.pi / 2
    )  # facing east in ENU = yaw 90 deg NED
    assert end.yaw_rad == pytest.approx(0.0, abs=1e-12)  # facing north


def test_csv_with_velocities_uses_them() -> None:
    text = "# frame: NED\nt_s,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s\n0,0,0,0,0,0,0\n1,1,0,0,2,0,0\n2,2,0,0,0,0,0\n"
    traj = parse_trajectory(text, "v.csv")
    np.testing.assert_allclose(traj.sample(1.0).vel_ned_m_s, [2, 0, 0], atol=1e-12)
    np.testing.assert_allclose(traj.sample(2.0).vel_ned_m_s, [0, 0, 0], atol=1e-12)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t_s,x_m,y_m,z_m\n0,0,0,0\n1,0,0,0\n", "line 1: missing frame header"),
        ("# frame: XYZ\nt_s,x_m,y_m,z_m\n0,0,0,0\n", "line 1: frame 'XYZ'; expected NED or ENU"),
        ("# frame: NED\nt_s,x_m,z_m\n0,0,0\n1,0,0\n", "line 2: missing column(s) y_m"),
        (
            "# frame: NED\nt_s,x_m,y_m,z_m\n0,0,0,0\n1,0,abc,0\n",
            "line 4: field 'y_m' = 'abc'; expected a finite number",
        ),
        ("# frame: NED\nt_s,x_m,y_m,z_m\n0,0,0,0\n1,0,nan,0\n", "line 4: field 'y_m' = 'nan'"),
        ("# frame: NED\nt_s,x_m,y_m,z_m\n0,0,0,0\n1,0,0\n", "line 4: 3 field(s); expected 4"),
        (
            "# frame: NED\nt_s,x_m,y_m,z_m\n0,0,0,0\n2,0,0,0\n2,1,0,0\n",
            "line 5: field 't_s' = 2 does not increase",
        ),
        ("# frame: NED\nt_s,x_m,y_m,z_m\n0,0,0,0\n", "1 setpoint row(s); expected at least 2"),
        ("# frame: NED\nt_s,x_m,y_m,z_m,vx_m_s\n0,0,0,0,0\n1,0,0,0,0\n", "give all of vx_m_s"),
        ("# frame: NED\n", "no column row"),
    ],
)
def test_csv_errors_name_line_and_field(text: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_trajectory(text, "sp.csv")
    assert str(err.value).startswith("sp.csv: ")
    assert message in str(err.value)


@settings(max_examples=40, deadline=None)
@given(
    st.lists(
        st.tuples(st.floats(0.01, 5.0), st.floats(-50, 50), st.floats(-50, 50), st.floats(-50, 50)),
        min_size=2,
        max_size=12,
    )
)
def test_csv_interpolant_passes_through_every_row(rows) -> None:
    t = np.cumsum([r[0] for r in rows])
    lines = ["# frame: ENU", "t_s,x_m,y_m,z_m"] + [
        f"{float(ti)!r},{r[1]!r},{r[2]!r},{r[3]!r}" for ti, r in zip(t, rows)
    ]
    traj = parse_trajectory("\n".join(lines), "p.csv")
    for ti, r in zip(t, rows):
        np.testing.assert_allclose(traj.sample(ti - t[0]).pos_ned_m, [r[2], r[1], -r[3]], atol=1e-8)


def test_load_missing_file_and_unknown_suffix(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read trajectory file"):
        load_trajectory(tmp_path / "nope.csv")
    with pytest.raises(ConfigError, match=r"unknown trajectory file type '.txt'"):
        parse_trajectory("x", "a.txt")
    good = tmp_path / "ok.csv"
    good.write_text(CSV_NED)
    assert load_trajectory(good).source == "ok.csv"


# ------------------------------------------------------------------------------------ QGC .plan

LAT0, LON0, ALT0 = 47.397742, 8.545594, 488.0
DEG_M = math.radians(1.0) * 6_378_137.0


def _item(
    cmd: int,
    lat: float | None,
    lon: float | None,
    alt: float | None,
    p1: float = 0.0,
    frame: int = 3,
):
    return {
        "type": "SimpleItem",
        "command": cmd,
        "frame": frame,
        "autoContinue": True,
        "doJumpId": 1,
        "params": [p1, 0, 0, None, lat, lon, alt],
        "AltitudeMode": 1,
        "Altitude": alt,
        "AMSLAltAboveTerrain": None,
    }


def _plan(items: list, hover_speed: float = 2.0) -> dict:
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "QGroundControl",
        "geoFence": {"circles": [], "polygons": [], "version": 2},
        "rallyPoints": {"points": [], "version": 2},
        "mission": {
            "version": 2,
            "firmwareType": 12,
            "vehicleType": 20,
            "cruiseSpeed": 15,
            "hoverSpeed": hover_speed,
            "plannedHomePosition": [LAT0, LON0, ALT0],
            "items": items,
        },
    }


def _square_plan() -> dict:
    d = 10.0 / DEG_M  # 10 m in latitude degrees
    dlon = d / math.cos(math.radians(LAT0))
    return _plan(
        [
            _item(22, 0, 0, 5.0),  # take-off straight up to 5 m
            _item(16, LAT0 + d, LON0, 5.0, p1=3.0),  # 10 m north, hold 3 s
            _item(178, None, None, None) | {"params": [1, 4.0, -1, 0, 0, 0, 0]},  # speed 4 m/s
            _item(16, LAT0 + d, LON0 + dlon, 5.0),  # 10 m east
            _item(16, LAT0, LON0 + dlon, ALT0 + 8.0, frame=0),  # AMSL altitude: 8 m above home
            _item(21, LAT0, LON0, 0.0),  # land at home
        ]
    )


def test_plan_is_smooth_and_visits_waypoints() -> None:
    traj = parse_trajectory(json.dumps(_square_plan()), "square.plan")
    pts = traj.preview(4000)
    expected = np.array([[0, 0, -5], [10, 0, -5], [10, 10, -5], [0, 10, -8]])
    for wp in expected:
        assert np.min(np.linalg.norm(pts - wp, axis=1)) < 0.02, wp
    np.testing.assert_allclose(traj.sample(traj.duration_s).pos_ned_m, [0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(traj.sample(0.0).vel_ned_m_s, 0, atol=1e-12)
    np.testing.assert_allclose(traj.sample(traj.duration_s).vel_ned_m_s, 0, atol=1e-9)
    # the 3 s hold at the first waypoint: at rest there for 3 s
    at_wp = np.flatnonzero(np.linalg.norm(pts - expected[1], axis=1) < 1e-6)
    times = np.linspace(0, traj.duration_s, 4000)
    assert times[at_wp[-1]] - times[at_wp[0]] == pytest.approx(3.0, abs=2 * traj.duration_s / 4000)
    # velocity is continuous everywhere (C1 at every break)
    for b in traj.breaks_s[1:-1]:
        np.testing.assert_allclose(
            traj.sample(b - 1e-9).vel_ned_m_s, traj.sample(b + 1e-9).vel_ned_m_s, atol=1e-6
        )
    _derivative_matches(traj, 0.61 * traj.duration_s)


def test_plan_speed_sets_segment_time() -> None:
    slow = parse_trajectory(json.dumps(_plan([_item(22, 0, 0, 10.0)], hover_speed=1.0)), "a.plan")
    fast = parse_trajectory(json.dumps(_plan([_item(22, 0, 0, 10.0)], hover_speed=2.0)), "b.plan")
    assert slow.duration_s == pytest.approx(2 * fast.duration_s)
    # one rest-to-rest cubic segment peaks at 1.5 x mean speed: 1.5 x distance / speed keeps it at v
    assert fast.duration_s == pytest.approx(1.5 * 10.0 / 2.0)
    peak = max(abs(fast.sample(t).vel_ned_m_s[2]) for t in np.linspace(0, fast.duration_s, 101))
    assert peak == pytest.approx(2.0, rel=1e-3)


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda p: p.__setitem__("fileType", "Mission"), "field 'fileType'"),
        (lambda p: p["mission"].__setitem__("plannedHomePosition", [1, 2]), "plannedHomePosition"),
        (lambda p: p["mission"].__setitem__("items", []), "'mission.items' is empty"),
        (
            lambda p: p["mission"]["items"][1].__setitem__("type", "ComplexItem"),
            "'mission.items[1].type' = 'ComplexItem'",
        ),
        (
            lambda p: p["mission"]["items"][3].__setitem__("command", 200),
            "'mission.items[3].command' = 200",
        ),
        (lambda p: p["mission"]["items"][3]["params"].pop(), "'mission.items[3].params'"),
        (
            lambda p: p["mission"]["items"][1]["params"].__setitem__(4, 123.0),
            "'mission.items[1].params[4:6]'",
        ),
        (
            lambda p: p["mission"]["items"][3].__setitem__("frame", 7),
            "'mission.items[3].frame' = 7",
        ),
        (
            lambda p: p["mission"]["items"][2]["params"].__setitem__(1, -1),
            "'mission.items[2].params[1]' = -1",
        ),
        (lambda p: p["mission"].__setitem__("hoverSpeed", 0), "'mission.hoverSpeed' = 0"),
    ],
)
def test_plan_errors_name_the_field(mutate, message: str) -> None:
    plan = _square_plan()
    mutate(plan)
    with pytest.raises(ConfigError) as err:
        parse_trajectory(json.dumps(plan), "m.plan")
    assert str(err.value).startswith("m.plan: ")
    assert message in str(err.value)


def test_plan_saved_as_json_is_recognized() -> None:
    traj = parse_trajectory(json.dumps(_square_plan()), "square.json")
    assert traj.duration_s > 10
