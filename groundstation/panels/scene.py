"""3D scene: the vehicle to scale, oriented by its attitude, its trail, the trajectory preview, the stand.

The scene uses NED directly (x north, y east, z down) with the viewer's up direction set to -z, so
positions and the FRD -> NED attitude quaternion go to viser unchanged.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import viser
from numpy.typing import NDArray

from flight.errors import QrbpError
from groundstation.panels.common import ClientContext
from groundstation.panels.stand_geometry import (
    FIXED_ROOT,
    MOVING_ROOT,
    Primitive,
    stand_floor_z_ned_m,
    stand_from_pose,
)

FloatArray = NDArray[np.float64]

# Pose dead band: estimator noise at rest (a few mm, a few tenths of a degree) would otherwise
# redraw the scene at the full pose rate, and each redraw costs a software-rendered browser most
# of a core; 1 cm and 0.5 deg are a pixel or two at the default camera distance.
POSE_DEADBAND_M = 0.01
POSE_DEADBAND_Q = 1e-5  # 1 - |q . q_last|: about 0.5 deg
GRID_HALF_WIDTH_M = 10.0
GRID_CELL_M = 1.0
GRID_COLOR = (170, 170, 175)


@dataclass(frozen=True)
class Airframe:
    """Dimensions for drawing (metres, body FRD): biplane wings and four rotors.

    The defaults are flight/model/qrbp.toml's (test_scene_geometry checks they agree); they are
    used only when the vehicle file cannot be read."""

    span_m: float = 0.75
    chord_m: float = 0.29
    gap_m: float = 0.5
    rotor_radius_m: float = 0.0889
    #: NED z of the ground below the start point: the centre of mass stands this high on the
    #: trailing edges (the NED origin is the start, as for PX4's local position)
    ground_z_ned_m: float = 0.2375
    rotor_positions_frd_m: tuple[tuple[float, float, float], ...] = (
        (0.12, 0.2, 0.25),
        (0.12, -0.2, -0.25),
        (0.12, -0.2, 0.25),
        (0.12, 0.2, -0.25),
    )


def load_airframe() -> Airframe:
    """Dimensions from the flight model's vehicle parameters when available (else the thesis's numbers)."""
    try:
        from flight.model.params import load_vehicle
        from flight.sim.packing import tail_height_m
    except ImportError:
        return Airframe()
    try:
        p = load_vehicle()
        positions = tuple(_xyz(r.position_frd_m) for r in p.rotors)
        return Airframe(
            span_m=p.wings.span_m,
            chord_m=p.wings.chord_m,
            gap_m=p.wings.gap_m,
            rotor_radius_m=p.rotor_model.prop_diameter_m / 2,
            ground_z_ned_m=tail_height_m(p),
            rotor_positions_frd_m=positions or Airframe().rotor_positions_frd_m,
        )
    except (QrbpError, OSError):
        return Airframe()


def ground_grid_segments(
    half_width_m: float = GRID_HALF_WIDTH_M, cell_m: float = GRID_CELL_M
) -> FloatArray:
    """The ground grid (in its own plane z = 0) as line segments (n, 2, 3).

    Lines, not viser's shader grid: the shader grid shades every ground pixel on each redraw,
    which in a software-rendered browser (no GPU) cost most of the frame (6.6 against 26 frames
    per second with a moving vehicle, headless Chromium, 1280 x 800).
    """
    ticks = np.arange(-half_width_m, half_width_m + cell_m / 2, cell_m)
    far = np.full_like(ticks, half_width_m)
    zero = np.zeros_like(ticks)
    north = np.stack([np.stack([ticks, -far, zero], 1), np.stack([ticks, far, zero], 1)], 1)
    east = np.stack([np.stack([-far, ticks, zero], 1), np.stack([far, ticks, zero], 1)], 1)
    return np.concatenate([north, east]).astype(np.float32)


def _xyz(v: Sequence[float]) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _segments(points_ned_m: FloatArray) -> NDArray[np.float32]:
    """Consecutive points as line segments (n - 1, 2, 3)."""
    p = np.asarray(points_ned_m, dtype=np.float32)
    if p.shape[0] < 2:
        p = np.zeros((2, 3), dtype=np.float32)
    return np.stack([p[:-1], p[1:]], axis=1)


class ScenePanel:
    """The per-browser 3D scene."""

    def __init__(self, ctx: ClientContext, airframe: Airframe) -> None:
        self.ctx = ctx
        scene = ctx.client.scene
        scene.set_up_direction("-z")
        # Cheap lighting for browsers without a GPU (headless Chromium: 17 -> 23 frames per
        # second): no shadow maps (a second render pass; nothing here needs them) and no image
        # environment map (per-pixel reflections); the default lights shade the plain shapes.
        scene.configure_default_lights(cast_shadow=False)
        scene.configure_environment_map(None)
        scene.add_light_ambient("/light/ambient", intensity=1.2)
        self.airframe = airframe
        self.ground = scene.add_line_segments(
            "/ground",
            ground_grid_segments(),
            GRID_COLOR,
            thickness=1.5,
            thickness_units="screen",
            position=(0.0, 0.0, airframe.ground_z_ned_m),
        )
        scene.add_frame("/ned", axes_length=0.4, axes_radius=0.01)
        self.vehicle = scene.add_frame(
            "/vehicle", show_axes=True, axes_length=0.25, axes_radius=0.008
        )
        t = 0.02
        for i, z in enumerate((-airframe.gap_m / 2, airframe.gap_m / 2)):
            scene.add_box(
                f"/vehicle/wing{i}",
                color=(230, 230, 235),
                dimensions=(airframe.chord_m, airframe.span_m, t),
                position=(0.0, 0.0, z),
                cast_shadow=False,  # shadows cost a second pass per frame in software WebGL
                receive_shadow=False,
            )
        for i, pos in enumerate(airframe.rotor_positions_frd_m):
            color = (220, 60, 60) if i % 2 == 0 else (60, 110, 220)
            scene.add_cylinder(
                f"/vehicle/rotor{i}",
                radius=airframe.rotor_radius_m,
                height=0.01,
                color=color,
                cast_shadow=False,
                receive_shadow=False,
                position=(pos[0] + 0.03, pos[1], pos[2]),
                wxyz=(np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0),  # disc normal along body x
            )
        self.trail = scene.add_line_segments(
            "/trail", _segments(np.zeros((2, 3))), (30, 30, 30), thickness=0.01
        )
        self.preview = scene.add_line_segments(
            "/preview", _segments(np.zeros((2, 3))), (220, 40, 40), thickness=0.015, visible=False
        )
        self.stand: list[viser.SceneNodeHandle] = []  # root frames of the stand's parts
        self._stand_name = ""
        self._preview_origin = np.zeros(3)
        self._last_pos = np.full(3, np.inf)
        self._last_q = np.zeros(4)
        self._trail_end = np.full(3, np.inf)

    def show_preview(self, preview_ned_m: FloatArray) -> None:
        """Draw a trajectory preview from where the vehicle is now (it is relative to the start)."""
        tel = self.ctx.station.connection.latest()
        origin = np.asarray(tel.est.pos_ned_m, dtype=float) if tel is not None else np.zeros(3)
        self._preview_origin = origin
        self.preview.points = _segments(preview_ned_m + origin)
        self.preview.visible = True

    def _update_stand(self) -> None:
        conn = self.ctx.station.connection
        name = conn.stand if conn.connected else "free"
        if name == self._stand_name:
            return
        tel = conn.latest()
        if name != "free" and tel is None:
            return  # the stand is placed from the vehicle's pose: wait for one
        self._stand_name = name
        for root in self.stand:
            root.remove()
        self.stand = []
        floor_z = self.airframe.ground_z_ned_m
        if tel is not None and name != "free":
            parts = stand_from_pose(name, tel.est.pos_ned_m, tel.est.q_wxyz)
            self.stand = draw_stand(self.ctx.client.scene, parts)
            floor_z = stand_floor_z_ned_m(name, tel.est.pos_ned_m, tel.est.q_wxyz)
        self.ground.position = (0.0, 0.0, floor_z)  # the grid is the floor the vehicle is on

    def update_pose(self) -> None:
        tel = self.ctx.station.connection.latest()
        if tel is None:
            return
        q = np.asarray(tel.est.q_wxyz, dtype=float)
        if not np.all(np.isfinite(q)) or np.linalg.norm(q) < 0.5:
            return
        q = q / np.linalg.norm(q)
        pos = np.asarray(tel.est.pos_ned_m, dtype=float)
        # dead band: estimator noise at rest would otherwise redraw the scene 20 times a second
        moved = np.max(np.abs(pos - self._last_pos)) > POSE_DEADBAND_M
        turned = 1.0 - abs(float(np.dot(q, self._last_q))) > POSE_DEADBAND_Q
        if not (moved or turned):
            return
        self._last_pos, self._last_q = pos, q
        with self.ctx.client.atomic():
            self.vehicle.position = pos
            self.vehicle.wxyz = q

    def update_slow(self) -> None:
        trail = self.ctx.station.history.trail(300)
        if len(trail) and np.max(np.abs(trail[-1] - self._trail_end)) > POSE_DEADBAND_M:
            self._trail_end = trail[-1]
            self.trail.points = _segments(trail)
        self._update_stand()


def draw_stand(scene: viser.SceneApi, parts: list[Primitive]) -> list[viser.SceneNodeHandle]:
    """Add a stand's parts; returns its two root frames (removing them removes every part)."""
    roots: list[viser.SceneNodeHandle] = [
        scene.add_frame(FIXED_ROOT, show_axes=False),
        scene.add_frame(MOVING_ROOT, show_axes=False),
    ]
    for part in parts:
        _add_part(scene, part)
        if part.label:
            scene.add_label(f"{part.name}/label", part.label)
    return roots


def _add_part(scene: viser.SceneApi, p: Primitive) -> None:
    if p.kind == "line":
        segments = np.asarray(p.segments_m, dtype=np.float32)
        scene.add_line_segments(
            p.name, segments, p.color, thickness=p.thickness_m, position=p.position, wxyz=p.wxyz
        )
        return
    if p.kind == "box":  # no shadows: see ScenePanel (no shadow passes)
        scene.add_box(
            p.name,
            color=p.color,
            dimensions=p.dimensions_m,
            cast_shadow=False,
            receive_shadow=False,
            position=p.position,
            wxyz=p.wxyz,
        )
    else:
        scene.add_cylinder(
            p.name,
            radius=p.radius_m,
            height=p.height_m,
            color=p.color,
            cast_shadow=False,
            receive_shadow=False,
            position=p.position,
            wxyz=p.wxyz,
        )
