"""The stands drawn in the 3D scene: to scale from the flight model, at the mount, told apart."""

from __future__ import annotations

import math
from collections.abc import Iterator
from types import SimpleNamespace

import numpy as np
import pytest

from bench.rig import load_rig
from flight.model.frames import hover_quat, quat_to_rotation
from flight.model.params import load_vehicle
from flight.sim.packing import tail_height_m
from flight.sim.stands import STAND_JOINTS, STANDS
from groundstation.panels import stand_geometry as sg
from groundstation.panels.scene import ScenePanel, load_airframe

KNOWN = [name for name in STANDS if name != "free"]
POS_NED_M = np.array([1.5, -0.7, -0.3])
YAW_RAD = 0.4


def parts_of(name: str, q_wxyz: np.ndarray | None = None) -> dict[str, sg.Primitive]:
    q = hover_quat(YAW_RAD) if q_wxyz is None else q_wxyz
    parts = sg.stand_from_pose(name, POS_NED_M, q)
    names = [p.name for p in parts]
    assert len(set(names)) == len(names), names
    return {p.name: p for p in parts}


def axis_of(p: sg.Primitive) -> np.ndarray:
    """Unit axis of a cylinder (its local z) in its parent's frame."""
    return quat_to_rotation(np.asarray(p.wxyz)) @ np.array([0.0, 0.0, 1.0])


def ends_of(p: sg.Primitive) -> tuple[np.ndarray, np.ndarray]:
    """The two ends of a cylinder, or of a box along its local z."""
    half = (p.height_m if p.kind == "cylinder" else p.dimensions_m[2]) / 2
    c = np.asarray(p.position)
    return c - half * axis_of(p), c + half * axis_of(p)


def test_the_drawing_knows_every_stand_of_the_model() -> None:
    assert sorted(sg.STAND_NAMES) == sorted(KNOWN)


@pytest.mark.parametrize("name", KNOWN)
def test_every_part_is_finite_and_has_a_size(name: str) -> None:
    parts = parts_of(name).values()
    assert len(parts) >= 4
    for p in parts:
        assert np.all(np.isfinite(p.position)), p
        assert math.isclose(float(np.linalg.norm(p.wxyz)), 1.0, rel_tol=1e-9), p
        if p.kind == "box":
            assert min(p.dimensions_m) > 0.0, p
        elif p.kind == "cylinder":
            assert p.radius_m > 0.0 and p.height_m > 0.0, p
        else:
            seg = np.asarray(p.segments_m)
            assert p.thickness_m > 0.0 and seg.shape[1:] == (2, 3), p
            assert np.all(np.isfinite(seg)) and np.all(
                np.linalg.norm(seg[:, 1] - seg[:, 0], axis=1) > 0
            )
    assert sum(p.label == f"stand: {name}" for p in parts) == 1


@pytest.mark.parametrize("name", ["pendulum", "pendulum-wood"])
def test_pendulum_rod_ends_at_the_models_pivot(name: str) -> None:
    q = hover_quat(YAW_RAD)
    pivot_frd = np.asarray(STAND_JOINTS[name].pivot_frd_m)
    pivot_ned = POS_NED_M + quat_to_rotation(q) @ pivot_frd
    # the model's pivot: 0.2 m below the centre of mass in hover
    assert pivot_ned[2] - POS_NED_M[2] == pytest.approx(-pivot_frd[0]) == pytest.approx(0.2)
    parts = parts_of(name, q)
    top, bottom = sorted(ends_of(parts["/stand/rod"]), key=lambda e: e[2])
    np.testing.assert_allclose(top, pivot_ned, atol=1e-12)
    assert bottom[2] - top[2] == pytest.approx(sg.MOUNT_HEIGHT_M)  # down to the floor
    np.testing.assert_allclose(parts["/stand/pivot"].position, pivot_ned, atol=1e-12)
    # the stud on the vehicle runs from the centre of mass to the pivot, in body FRD
    stud = sorted(ends_of(parts["/vehicle/stand/stud"]), key=lambda e: e[0])
    np.testing.assert_allclose(stud, [pivot_frd, np.zeros(3)], atol=1e-12)


def test_wooden_and_steel_pendulums_differ() -> None:
    steel, wood = parts_of("pendulum")["/stand/rod"], parts_of("pendulum-wood")["/stand/rod"]
    assert (steel.kind, wood.kind) == ("cylinder", "box")
    assert steel.color == sg.STEEL_RGB and wood.color == sg.WOOD_RGB
    r, g, b = wood.color
    assert r > g > b  # brown


def test_thrust_stand_has_a_thrust_cell_under_each_rotor_and_a_torque_cell_beside() -> None:
    params = load_vehicle()
    q = hover_quat(YAW_RAD)
    rot = quat_to_rotation(q)
    parts = parts_of("thrust", q)
    floor_z = POS_NED_M[2] + sg.MOUNT_HEIGHT_M
    rig = load_rig("sim-4cell")
    for i, rotor_frd in enumerate(params.rotor_positions_frd_m(), start=1):
        motor = POS_NED_M + rot @ rotor_frd
        cell = np.asarray(parts[f"/stand/rotor{i}/thrust_cell"].position)
        np.testing.assert_allclose(cell[:2], motor[:2], atol=1e-12)  # on the rotor's axis
        assert POS_NED_M[2] + tail_height_m(params) < cell[2] < floor_z  # under the vehicle
        torque = np.asarray(parts[f"/stand/rotor{i}/torque_cell"].position)
        arm = rig.cell(i, "torque").lever_arm_m
        assert np.linalg.norm(torque - cell) == pytest.approx(arm) == pytest.approx(0.085)
        np.testing.assert_allclose(parts[f"/stand/rotor{i}/clamp"].position, motor, atol=1e-12)
        strut = sorted(ends_of(parts[f"/stand/rotor{i}/strut"]), key=lambda e: e[2])
        assert strut[0][2] > motor[2] and strut[1][2] < cell[2]  # from the clamp to the cell
    assert parts["/stand/base"].position[2] == pytest.approx(floor_z - sg.BASE_THICKNESS_M / 2)


def test_longitudinal_gimbal_axle_is_body_y_through_the_centre_of_mass() -> None:
    q = hover_quat(YAW_RAD)
    axle = parts_of("gimbal-long", q)["/stand/pitch_axle"]
    np.testing.assert_allclose(axle.position, POS_NED_M, atol=1e-12)
    body_y = quat_to_rotation(q)[:, 1]
    assert abs(float(axis_of(axle) @ body_y)) == pytest.approx(1.0)
    assert axle.height_m > load_vehicle().wings.span_m  # past the wing tips, into the fork


def test_roll_yaw_gimbal_turntable_is_level_and_the_roll_axle_turns_with_the_vehicle() -> None:
    parts = parts_of("gimbal-rollyaw")
    ring = parts["/stand/yaw_ring"]
    np.testing.assert_allclose(ring.position, POS_NED_M, atol=1e-12)
    seg = np.asarray(ring.segments_m)
    assert np.ptp(seg[..., 2]) == 0.0  # horizontal: the axis is body x, vertical in hover
    radius = float(np.linalg.norm(seg[0, 0]))
    axle = parts["/vehicle/stand/roll_axle"]
    np.testing.assert_allclose(axis_of(axle), [0.0, 0.0, 1.0], atol=1e-12)  # body z
    assert axle.height_m / 2 == pytest.approx(radius)  # reaches the turntable
    wings = load_vehicle().wings
    assert radius > math.hypot(wings.gap_m / 2, wings.span_m / 2)  # clears the wing tips


MOVING = {
    "thrust": set(),
    "gimbal-long": set(),
    "gimbal-rollyaw": {"roll_axle", "roll_ring", "upper_bearing", "lower_bearing"},
    "pendulum": {"stud"},
    "pendulum-wood": {"stud"},
}


@pytest.mark.parametrize("name", KNOWN)
def test_fixed_parts_are_in_the_world_at_the_mount(name: str) -> None:
    parts = parts_of(name)
    moving = {
        n.removeprefix(sg.MOVING_ROOT + "/") for n, p in parts.items() if p.moves_with_vehicle
    }
    assert moving == MOVING[name]
    fixed = [p for p in parts.values() if not p.moves_with_vehicle]
    assert fixed and all(p.name.startswith(sg.FIXED_ROOT + "/") for p in fixed)
    assert not any(p.name.startswith("/vehicle") for p in fixed)
    # moving the vehicle moves the fixed parts with it and leaves the body-frame ones alone
    shift = np.array([0.3, 0.2, -0.1])
    moved = {p.name: p for p in sg.stand_from_pose(name, POS_NED_M + shift, hover_quat(YAW_RAD))}
    for n, p in parts.items():
        expected = np.asarray(p.position) + (0.0 if p.moves_with_vehicle else shift)
        np.testing.assert_allclose(moved[n].position, expected, atol=1e-12)


def test_every_stand_is_drawn_differently() -> None:
    def signature(name: str) -> frozenset:
        return frozenset(
            (n.split("/")[-1], p.kind, p.color, p.dimensions_m, round(p.height_m, 6))
            for n, p in parts_of(name).items()
        )

    drawings = {name: signature(name) for name in KNOWN}
    for a in KNOWN:
        for b in KNOWN:
            if a < b:
                assert drawings[a] != drawings[b], (a, b)


def test_unknown_stand_falls_back_to_a_labelled_post_and_free_draws_nothing() -> None:
    parts = parts_of("bench-vise")
    assert set(parts) == {"/stand/base", "/stand/post"}
    assert parts["/stand/base"].label == "stand: bench-vise"
    top, _ = sorted(ends_of(parts["/stand/post"]), key=lambda e: e[2])
    np.testing.assert_allclose(top, POS_NED_M, atol=1e-12)
    assert sg.stand_from_pose("free", POS_NED_M, hover_quat()) == []


def test_a_bad_attitude_falls_back_to_hover() -> None:
    good = parts_of("pendulum", hover_quat(0.0))
    bad = parts_of("pendulum", np.array([np.nan, 0.0, 0.0, 0.0]))
    assert good == bad


# ------------------------------------------------------------ the viser side (no browser)
class FakeConnection:
    def __init__(self) -> None:
        self.stand, self.connected = "free", False
        self.telemetry = SimpleNamespace(
            est=SimpleNamespace(pos_ned_m=POS_NED_M, q_wxyz=hover_quat())
        )

    def latest(self) -> SimpleNamespace:
        return self.telemetry


@pytest.fixture
def panel() -> Iterator[ScenePanel]:
    import viser

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    station = SimpleNamespace(
        connection=FakeConnection(), history=SimpleNamespace(trail=lambda n: np.zeros((0, 3)))
    )
    try:
        yield ScenePanel(SimpleNamespace(client=server, station=station), load_airframe())
    finally:
        server.stop()


def stand_nodes(panel: ScenePanel) -> set[str]:
    nodes = panel.ctx.client.scene._handle_from_node_name
    return {n for n in nodes if n.startswith((sg.FIXED_ROOT, sg.MOVING_ROOT))}


def test_scene_draws_the_stand_and_replaces_it_when_it_changes(panel: ScenePanel) -> None:
    conn = panel.ctx.station.connection
    conn.stand, conn.connected = "pendulum", True
    panel.update_slow()
    want = {p.name for p in sg.stand_from_pose("pendulum", POS_NED_M, hover_quat())}
    assert want | {"/stand/foot_ns/label"} <= stand_nodes(panel)
    assert "/stand/pitch_axle" not in stand_nodes(panel)
    conn.stand = "gimbal-long"
    panel.update_slow()
    assert "/stand/pitch_axle" in stand_nodes(panel)
    assert "/stand/rod" not in stand_nodes(panel) and "/vehicle/stand/stud" not in stand_nodes(
        panel
    )
    conn.connected = False
    panel.update_slow()
    assert stand_nodes(panel) == set()


def test_the_ground_grid_is_the_floor_the_vehicle_stands_on(panel: ScenePanel) -> None:
    from flight.model.params import load_vehicle
    from flight.sim.packing import tail_height_m

    # free: resting on the trailing edges, the centre of mass (the NED origin) is above the floor
    assert panel.ground.position[2] == pytest.approx(tail_height_m(load_vehicle()))
    assert 0.1 < panel.ground.position[2] < 0.5
    conn = panel.ctx.station.connection
    conn.stand, conn.connected = "pendulum", True
    panel.update_slow()
    floor = sg.stand_floor_z_ned_m("pendulum", POS_NED_M, hover_quat())
    assert panel.ground.position[2] == pytest.approx(floor)
    mount = sg.mount_point_ned_m("pendulum", POS_NED_M, hover_quat())
    assert floor - mount[2] == pytest.approx(sg.MOUNT_HEIGHT_M)
    conn.stand = "free"
    panel.update_slow()
    assert panel.ground.position[2] == pytest.approx(tail_height_m(load_vehicle()))
