"""The stands and fixtures the vehicle sits on, to scale, as plain primitives (no viser).

- ``thrust``: the thrust/torque stand of Ch. 4.2 (Alg. 4.2.1-4.2.4, Fig. 4.3/4.4) in the form the
  simulator and ``bench/rigs/sim-4cell.toml`` model (the thesis's future work, Sec. 6.2): the
  vehicle clamped at its four motors on a plate carried by a post, a thrust cell on each rotor's
  axis and a torque cell ``lever_arm_m`` (0.085 m) beside it.
- ``gimbal-long``: the isolated controller stand, longitudinal configuration (Ch. 4.3.2, Fig. 4.6):
  a fork holding a pitch axle along body y through the centre of mass.
- ``gimbal-rollyaw``: the roll-yaw configuration (Fig. 4.7): a horizontal turntable ring (rotation
  about body x, vertical in hover) carrying a roll axle and inner ring along body z.
- ``pendulum`` / ``pendulum-wood``: the inverted-pendulum stands (Ch. 4.3.3, Fig. 4.9 welded steel
  tube, Fig. 4.8 framing lumber): a post from the floor up to the pivot, which sits
  ``STAND_JOINTS[...].pivot_frd_m`` (0.2 m below the centre of mass in hover) from the vehicle.

Positions: fixed parts (names under ``/stand``) in the world (NED, m), laid out about the mount
point (the stand's fixed joint: the centre of mass on the thrust stand and the gimbals, the pivot
on the pendulums) and turned by the vehicle's heading; parts that turn with the vehicle (names
under ``/vehicle/stand``) in body FRD about the centre of mass. Cylinders have their axis along
their local z; line primitives hold segments in their own frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from bench.rig import load_rig
from flight.model.frames import hover_quat, quat_multiply, quat_to_rotation
from flight.model.params import VehicleParams, load_vehicle
from flight.sim import STANDS
from flight.sim.packing import tail_height_m
from flight.sim.stands import STAND_JOINTS

Vec3 = tuple[float, float, float]
Point = Sequence[float] | NDArray[np.float64]
"""A point or quaternion: a tuple, or a row of the estimate's arrays."""
Quat = tuple[float, float, float, float]
Rgb = tuple[int, int, int]
Kind = Literal["box", "cylinder", "line"]

FIXED_ROOT = "/stand"
MOVING_ROOT = "/vehicle/stand"
STAND_NAMES = tuple(name for name in STANDS if name != "free")

# Dimensions the thesis and the model do not give (chosen, plausible for a bench rig):
MOUNT_HEIGHT_M = 1.0  # mount point above the floor: a bench-top rig / Fig. 4.9's stand
BASE_THICKNESS_M = 0.02  # steel base plate
FRAME_BAR_M = 0.03  # square section of a stand's frame members
THRUST_PLATE_BELOW_TAIL_M = 0.05  # load-cell plate under the trailing edges
THRUST_PLATE_MARGIN_M = 0.08  # plate edge beyond the outermost rotor axis
THRUST_PLATE_THICKNESS_M = 0.012
LOAD_CELL_SIZE_M = (0.08, 0.0127, 0.0127)  # 5 kg bar cell (the rig's capacity_n = 49 N)
STRUT_RADIUS_M = 0.006  # rod from a thrust cell up to its motor clamp
CLAMP_SIZE_M = (0.04, 0.04, 0.02)  # motor clamp
GIMBAL_CLEARANCE_M = 0.05  # between the wing tips / blades and the gimbal frame
AXLE_RADIUS_M = 0.006
BEARING_RADIUS_M = 0.02
BEARING_LENGTH_M = 0.04
RING_THICKNESS_M = 0.012
RING_SEGMENTS = 48
STEEL_TUBE_RADIUS_M = 0.0127  # 1 in tube (Fig. 4.9 welded steel tubing)
LUMBER_SECTION_M = (0.089, 0.038)  # a 2x4 (Fig. 4.8 framing lumber)
FOOT_LENGTH_M = 0.6  # the pendulum stands' cross-shaped feet
PIVOT_RADIUS_M = 0.02  # tie-rod end (steel) / 3-D printed bushing (wood)
PIVOT_LENGTH_M = 0.035
LINK_RADIUS_M = 0.008  # vehicle-side stud from the centre of mass to the pivot
GENERIC_POST_SIZE_M = 0.05

STEEL_RGB: Rgb = (150, 152, 158)
DARK_STEEL_RGB: Rgb = (90, 90, 95)
WOOD_RGB: Rgb = (150, 100, 55)
PRINTED_RGB: Rgb = (235, 235, 225)  # 3-D printed parts
ALUMINIUM_RGB: Rgb = (190, 195, 205)
LOAD_CELL_RGB: Rgb = (70, 130, 200)
TORQUE_CELL_RGB: Rgb = (230, 150, 40)

IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)
_S45 = math.sqrt(0.5)
Z_TO_X: Quat = (_S45, 0.0, _S45, 0.0)  # a cylinder's axis along x
Z_TO_Y: Quat = (_S45, -_S45, 0.0, 0.0)  # a cylinder's axis along y


@dataclass(frozen=True)
class Primitive:
    """One drawable part. ``dimensions_m``: box extents; ``radius_m``/``height_m``: cylinder;
    ``segments_m``/``thickness_m``: line segments (start, end) in the primitive's frame."""

    kind: Kind
    name: str
    position: Vec3
    color: Rgb
    wxyz: Quat = IDENTITY
    dimensions_m: Vec3 = (0.0, 0.0, 0.0)
    radius_m: float = 0.0
    height_m: float = 0.0
    segments_m: tuple[tuple[Vec3, Vec3], ...] = ()
    thickness_m: float = 0.0
    label: str | None = None

    @property
    def moves_with_vehicle(self) -> bool:
        return self.name.startswith(MOVING_ROOT + "/")


def _box(name: str, position: Point, size_m: Point, color: Rgb) -> Primitive:
    return Primitive("box", name, _vec(position), color, dimensions_m=_vec(size_m))


def _rod(name: str, start: Point, end: Point, radius_m: float, color: Rgb):
    """A cylinder from ``start`` to ``end`` along one axis (x, y or z) of its frame."""
    a, b = np.asarray(start, float), np.asarray(end, float)
    axis = int(np.argmax(np.abs(b - a)))
    wxyz = (Z_TO_X, Z_TO_Y, IDENTITY)[axis]
    length = float(np.linalg.norm(b - a))
    return Primitive(
        "cylinder", name, _vec((a + b) / 2), color, wxyz, radius_m=radius_m, height_m=length
    )


def _ring(name: str, center: Point, radius_m: float, normal_axis: int, color: Rgb):
    """A circle of line segments about ``center`` in the plane normal to axis 0, 1 or 2."""
    t = np.linspace(0.0, 2 * math.pi, RING_SEGMENTS + 1)
    u, v = [i for i in range(3) if i != normal_axis]
    pts = np.zeros((t.size, 3))
    pts[:, u], pts[:, v] = radius_m * np.cos(t), radius_m * np.sin(t)
    segments = tuple((_vec(p), _vec(q)) for p, q in zip(pts[:-1], pts[1:], strict=True))
    return Primitive(
        "line", name, _vec(center), color, segments_m=segments, thickness_m=RING_THICKNESS_M
    )


def _vec(v: Point) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


@lru_cache(maxsize=1)
def _vehicle() -> VehicleParams:
    return load_vehicle()


def _hover_frd_to_local(p_frd_m: Point) -> np.ndarray:
    """A body point in the stand's frame (NED at zero heading) with the vehicle in hover."""
    return quat_to_rotation(hover_quat(0.0)) @ np.asarray(p_frd_m, float)


def pivot_frd_m(name: str) -> Vec3:
    """The stand's fixed joint in body FRD (the centre of mass where the model has no pivot)."""
    joint = STAND_JOINTS.get(name)
    return _vec(joint.pivot_frd_m) if joint is not None else (0.0, 0.0, 0.0)


def mount_point_ned_m(name: str, pos_ned_m: Point, q_wxyz: Point) -> Vec3:
    """Where the stand holds the vehicle, in the world, from the vehicle's pose."""
    rot = quat_to_rotation(np.asarray(q_wxyz, float))
    return _vec(np.asarray(pos_ned_m, float) + rot @ np.asarray(pivot_frd_m(name)))


def heading_rad(q_wxyz: Point) -> float:
    """Heading of the body y axis (the wing) less 90 deg: the yaw, in hover as in level flight."""
    rot = quat_to_rotation(np.asarray(q_wxyz, float))
    return math.atan2(rot[1, 1], rot[0, 1]) - math.pi / 2


def _base_plate(size_m: tuple[float, float], name: str) -> Primitive:
    centre = (0.0, 0.0, MOUNT_HEIGHT_M - BASE_THICKNESS_M / 2)
    plate = _box(f"{FIXED_ROOT}/base", centre, (*size_m, BASE_THICKNESS_M), DARK_STEEL_RGB)
    return replace(plate, label=f"stand: {name}")


def _thrust_stand() -> list[Primitive]:
    """Post, load-cell plate, a thrust cell on each rotor's axis, a torque cell beside it."""
    rotors = [_hover_frd_to_local(r) for r in _vehicle().rotor_positions_frd_m()]
    plate_z = tail_height_m(_vehicle()) + THRUST_PLATE_BELOW_TAIL_M
    half = np.max(np.abs(rotors), axis=0)[:2] + THRUST_PLATE_MARGIN_M
    top = plate_z - THRUST_PLATE_THICKNESS_M / 2
    parts = [
        _base_plate((0.4, 0.4), "thrust"),
        _box(
            f"{FIXED_ROOT}/post",
            (0, 0, (plate_z + MOUNT_HEIGHT_M) / 2),
            (FRAME_BAR_M * 2, FRAME_BAR_M * 2, MOUNT_HEIGHT_M - plate_z),
            ALUMINIUM_RGB,
        ),
        _box(
            f"{FIXED_ROOT}/plate",
            (0, 0, plate_z),
            (*(2 * half), THRUST_PLATE_THICKNESS_M),
            ALUMINIUM_RGB,
        ),
    ]
    for i, r in enumerate(rotors, start=1):
        parts += _rotor_cells(i, r, top)
    return parts


def _rotor_cells(rotor: int, motor: np.ndarray, plate_top_z: float) -> list[Primitive]:
    """One rotor's thrust cell (under the motor), torque cell, strut and motor clamp."""
    cell_z = plate_top_z - LOAD_CELL_SIZE_M[2] / 2
    torque = load_rig("sim-4cell").cell(rotor, "torque")
    arm_m = torque.lever_arm_m if torque is not None else 0.0
    toward_centre = -np.sign(motor[0])  # torque cell inboard, along north (body z)
    root = f"{FIXED_ROOT}/rotor{rotor}"
    return [
        _box(f"{root}/thrust_cell", (motor[0], motor[1], cell_z), LOAD_CELL_SIZE_M, LOAD_CELL_RGB),
        _box(
            f"{root}/torque_cell",
            (motor[0] + toward_centre * arm_m, motor[1], cell_z),
            LOAD_CELL_SIZE_M,
            TORQUE_CELL_RGB,
        ),
        _rod(
            f"{root}/strut",
            (motor[0], motor[1], cell_z - LOAD_CELL_SIZE_M[2] / 2),
            motor + (0, 0, CLAMP_SIZE_M[2] / 2),
            STRUT_RADIUS_M,
            STEEL_RGB,
        ),
        _box(f"{root}/clamp", motor, CLAMP_SIZE_M, DARK_STEEL_RGB),
    ]


def _gimbal_long() -> list[Primitive]:
    """A fork either side of the wing tips holding the pitch axle (body y) at the centre of mass."""
    w = _vehicle().wings.span_m / 2 + GIMBAL_CLEARANCE_M
    parts = [
        _base_plate((0.3, 2 * w + 0.1), "gimbal-long"),
        _rod(f"{FIXED_ROOT}/pitch_axle", (0, -w, 0), (0, w, 0), AXLE_RADIUS_M, STEEL_RGB),
    ]
    for side, y in (("left", -w), ("right", w)):
        parts += [
            _box(
                f"{FIXED_ROOT}/{side}_upright",
                (0, y, MOUNT_HEIGHT_M / 2),
                (FRAME_BAR_M, FRAME_BAR_M, MOUNT_HEIGHT_M),
                ALUMINIUM_RGB,
            ),
            _rod(
                f"{FIXED_ROOT}/{side}_bearing",
                (0, y - BEARING_LENGTH_M / 2, 0),
                (0, y + BEARING_LENGTH_M / 2, 0),
                BEARING_RADIUS_M,
                DARK_STEEL_RGB,
            ),
        ]
    return parts


def _gimbal_rollyaw() -> list[Primitive]:
    """Turntable ring about the vertical (body x) on two posts; roll axle and ring along body z."""
    wings = _vehicle().wings
    outer = math.hypot(wings.gap_m / 2, wings.span_m / 2) + 2 * GIMBAL_CLEARANCE_M
    inner = math.hypot(wings.gap_m / 2, tail_height_m(_vehicle())) + GIMBAL_CLEARANCE_M
    parts = [
        _base_plate((0.3, 2 * outer + 0.1), "gimbal-rollyaw"),
        _ring(f"{FIXED_ROOT}/yaw_ring", (0, 0, 0), outer, 2, ALUMINIUM_RGB),
        _rod(f"{MOVING_ROOT}/roll_axle", (0, 0, -outer), (0, 0, outer), AXLE_RADIUS_M, STEEL_RGB),
        _ring(f"{MOVING_ROOT}/roll_ring", (0, 0, 0), inner, 1, STEEL_RGB),
    ]
    for side, y in (("left", -outer), ("right", outer)):
        parts.append(
            _box(
                f"{FIXED_ROOT}/{side}_post",
                (0, y, MOUNT_HEIGHT_M / 2),
                (FRAME_BAR_M, FRAME_BAR_M, MOUNT_HEIGHT_M),
                ALUMINIUM_RGB,
            )
        )
    for end, z in (("upper", -outer), ("lower", outer)):
        parts.append(
            _rod(
                f"{MOVING_ROOT}/{end}_bearing",
                (0, 0, z - BEARING_LENGTH_M / 2),
                (0, 0, z + BEARING_LENGTH_M / 2),
                BEARING_RADIUS_M,
                DARK_STEEL_RGB,
            )
        )
    return parts


def _pendulum(name: str, wood: bool) -> list[Primitive]:
    """Post from the floor up to the pivot (the mount point), feet, and the vehicle's stud."""
    color = WOOD_RGB if wood else STEEL_RGB
    pivot = pivot_frd_m(name)
    if wood:
        post = _box(
            f"{FIXED_ROOT}/rod",
            (0, 0, MOUNT_HEIGHT_M / 2),
            (*LUMBER_SECTION_M, MOUNT_HEIGHT_M),
            color,
        )
        feet = (FOOT_LENGTH_M, LUMBER_SECTION_M[0], LUMBER_SECTION_M[1])
    else:
        post = _rod(
            f"{FIXED_ROOT}/rod", (0, 0, 0), (0, 0, MOUNT_HEIGHT_M), STEEL_TUBE_RADIUS_M, color
        )
        feet = (FOOT_LENGTH_M, 2 * STEEL_TUBE_RADIUS_M, 2 * STEEL_TUBE_RADIUS_M)
    foot_z = MOUNT_HEIGHT_M - feet[2] / 2
    return [
        replace(_box(f"{FIXED_ROOT}/foot_ns", (0, 0, foot_z), feet, color), label=f"stand: {name}"),
        _box(f"{FIXED_ROOT}/foot_ew", (0, 0, foot_z), (feet[1], feet[0], feet[2]), color),
        post,
        _rod(
            f"{FIXED_ROOT}/pivot",
            (0, -PIVOT_LENGTH_M / 2, 0),
            (0, PIVOT_LENGTH_M / 2, 0),
            PIVOT_RADIUS_M,
            PRINTED_RGB if wood else DARK_STEEL_RGB,
        ),
        _rod(f"{MOVING_ROOT}/stud", (0, 0, 0), pivot, LINK_RADIUS_M, DARK_STEEL_RGB),
    ]


def _generic(name: str) -> list[Primitive]:
    """Unknown stand: a post from the mount point down to a base plate, with the name."""
    size = (GENERIC_POST_SIZE_M, GENERIC_POST_SIZE_M, MOUNT_HEIGHT_M)
    return [
        _base_plate((0.4, 0.4), name),
        _box(f"{FIXED_ROOT}/post", (0, 0, MOUNT_HEIGHT_M / 2), size, (120, 120, 120)),
    ]


def _local_primitives(name: str) -> list[Primitive]:
    if name == "thrust":
        return _thrust_stand()
    if name == "gimbal-long":
        return _gimbal_long()
    if name == "gimbal-rollyaw":
        return _gimbal_rollyaw()
    if name in ("pendulum", "pendulum-wood"):
        return _pendulum(name, wood=name == "pendulum-wood")
    return _generic(name)


def _placed(p: Primitive, mount_ned_m: Point, yaw_rad: float) -> Primitive:
    """A fixed part from the stand's frame (about the mount, zero heading) to the world."""
    if p.moves_with_vehicle:
        return p
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    x, y, z = p.position
    pos = np.asarray(mount_ned_m, float) + (c * x - s * y, s * x + c * y, z)
    turn = np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])
    wxyz = quat_multiply(turn, np.asarray(p.wxyz, float))
    w, qx, qy, qz = (float(v) for v in wxyz)
    return replace(p, position=_vec(pos), wxyz=(w, qx, qy, qz))


def stand_primitives(name: str, mount_ned_m: Point, yaw_rad: float = 0.0) -> list[Primitive]:
    """The parts of stand ``name`` held at ``mount_ned_m`` (world NED, m), facing ``yaw_rad``.

    ``"free"`` has none; an unknown name gets a generic post with its name.
    """
    if name == "free":
        return []
    return [_placed(p, mount_ned_m, yaw_rad) for p in _local_primitives(name)]


def stand_from_pose(name: str, pos_ned_m: Point, q_wxyz: Point) -> list[Primitive]:
    """The parts of stand ``name`` for a vehicle seen at this pose (hover if the attitude is bad)."""
    pos, q = _sane_pose(pos_ned_m, q_wxyz)
    return stand_primitives(name, mount_point_ned_m(name, pos, q), heading_rad(q))


def stand_floor_z_ned_m(name: str, pos_ned_m: Point, q_wxyz: Point) -> float:
    """NED z of the floor the stand ``name`` stands on, for a vehicle seen at this pose."""
    pos, q = _sane_pose(pos_ned_m, q_wxyz)
    return mount_point_ned_m(name, pos, q)[2] + MOUNT_HEIGHT_M


def _sane_pose(pos_ned_m: Point, q_wxyz: Point) -> tuple[np.ndarray, np.ndarray]:
    """Position without NaN; a unit attitude quaternion (hover when the given one is bad)."""
    q = np.asarray(q_wxyz, float)
    norm = float(np.linalg.norm(q)) if np.all(np.isfinite(q)) else 0.0
    q = q / norm if norm > 0.5 else hover_quat(0.0)
    return np.nan_to_num(np.asarray(pos_ned_m, float)), q
