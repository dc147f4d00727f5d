"""The static geometry of the simulated world, for :mod:`envs.scene`'s ``MjSpec`` builder:
the robot's hull (a cylinder cut by the flat front's chord), and the field (:func:`add_field`:
the floor, the markings as one mesh of flat prisms, the boxes of the outer walls and the
goals), all from the shared configs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import mujoco
import numpy as np

from envs import constants as C
from envs.field_config import FieldConfig, PhysicsConfig
from firmware_model.config import RobotConfig

__all__ = [
    "HIDDEN_RGBA",
    "Prisms",
    "add_box",
    "add_field",
    "field_markings",
    "goal_boxes",
    "hull_vertices",
    "wall_boxes",
]

FLOOR_RGBA = (0.1, 0.45, 0.15, 1.0)
LINE_RGBA = (1.0, 1.0, 1.0, 1.0)
WALL_RGBA = (0.2, 0.2, 0.2, 1.0)
HIDDEN_RGBA = (0.5, 0.5, 0.5, 0.0)
"""Colours of the floor, the field lines, the walls and goals, and the invisible
collision geoms."""

_HULL_ARC_SEGMENTS = 32
_MARKING_ARC_SEGMENTS = 48


class Prisms:
    """Collects convex quads (CCW, in the xy plane) extruded in z into one mesh."""

    def __init__(self) -> None:
        self.vertices: list[float] = []
        self.faces: list[int] = []

    def quad(self, corners: Sequence[tuple[float, float]], z0: float, z1: float) -> None:
        base = len(self.vertices) // 3
        for z in (z0, z1):
            for x, y in corners:
                self.vertices += [x, y, z]
        b, t = base, base + 4
        self.faces += [b, b + 2, b + 1, b, b + 3, b + 2]  # bottom, normal -z
        self.faces += [t, t + 1, t + 2, t, t + 2, t + 3]  # top, normal +z
        for i in range(4):
            j = (i + 1) % 4
            self.faces += [b + i, b + j, t + j, b + i, t + j, t + i]

    def box(self, x0: float, x1: float, y0: float, y1: float, z0: float, z1: float) -> None:
        self.quad([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], z0, z1)

    def line(self, p: tuple[float, float], q: tuple[float, float], width: float, z: float) -> None:
        """A straight line of ``width`` from ``p`` to ``q`` (centre line)."""
        dx, dy = q[0] - p[0], q[1] - p[1]
        n = math.hypot(dx, dy)
        ox, oy = -dy / n * 0.5 * width, dx / n * 0.5 * width
        corners = [(p[0] - ox, p[1] - oy), (q[0] - ox, q[1] - oy)]
        corners += [(q[0] + ox, q[1] + oy), (p[0] + ox, p[1] + oy)]
        self.quad(corners, 0.0, z)

    def arc(
        self,
        centre: tuple[float, float],
        radius: float,
        width: float,
        start: float,
        stop: float,
        z: float,
        segments: int,
    ) -> None:
        """A circular line of ``width`` centred on ``radius``, angles ``start`` to ``stop``."""
        ri, ro = radius - 0.5 * width, radius + 0.5 * width
        cx, cy = centre
        angles = np.linspace(start, stop, segments + 1)
        for a0, a1 in zip(angles[:-1], angles[1:], strict=True):
            c0, s0, c1, s1 = math.cos(a0), math.sin(a0), math.cos(a1), math.sin(a1)
            corners = [(cx + ri * c0, cy + ri * s0), (cx + ro * c0, cy + ro * s0)]
            corners += [(cx + ro * c1, cy + ro * s1), (cx + ri * c1, cy + ri * s1)]
            self.quad(corners, 0.0, z)


def hull_vertices(robot: RobotConfig) -> list[float]:
    """Vertices of the robot's hull: the cylinder cut by the flat front's chord."""
    g = robot.geometry
    half_angle = math.atan2(g.front_half_width_m, g.front_distance_m)
    angles = np.linspace(half_angle, 2.0 * math.pi - half_angle, _HULL_ARC_SEGMENTS + 1)
    vertices: list[float] = []
    for z in (0.0, g.height_m):
        for a in angles:
            vertices += [g.radius_m * math.cos(a), g.radius_m * math.sin(a), z]
    return vertices


def field_markings(field: FieldConfig) -> Prisms:
    """The field lines of the 2015 rules as one visual mesh."""
    f, mesh = field, Prisms()
    w, z = f.line_width_m, f.marking_thickness_m
    hl, hw = f.half_length_m - 0.5 * w, f.half_width_m - 0.5 * w  # line centres
    mesh.line((-hl - 0.5 * w, hw), (hl + 0.5 * w, hw), w, z)  # touch lines
    mesh.line((-hl - 0.5 * w, -hw), (hl + 0.5 * w, -hw), w, z)
    mesh.line((hl, -hw), (hl, hw), w, z)  # goal lines
    mesh.line((-hl, -hw), (-hl, hw), w, z)
    mesh.line((0.0, -hw), (0.0, hw), w, z)  # halfway line
    mesh.arc(
        (0.0, 0.0),
        f.center_circle_radius_m - 0.5 * w,
        w,
        0.0,
        2 * math.pi,
        z,
        _MARKING_ARC_SEGMENTS,
    )
    r, s = f.defense_radius_m - 0.5 * w, 0.5 * f.defense_stretch_m
    q = _MARKING_ARC_SEGMENTS // 4
    for side in (1.0, -1.0):
        gx = side * f.half_length_m
        mesh.line((gx - side * r, -s), (gx - side * r, s), w, z)
        if side > 0:
            mesh.arc((gx, s), r, w, 0.5 * math.pi, math.pi, z, q)
            mesh.arc((gx, -s), r, w, math.pi, 1.5 * math.pi, z, q)
        else:
            mesh.arc((gx, s), r, w, 0.0, 0.5 * math.pi, z, q)
            mesh.arc((gx, -s), r, w, -0.5 * math.pi, 0.0, z, q)
    return mesh


def wall_boxes(field: FieldConfig, height: float) -> dict[str, tuple[float, ...]]:
    """Outer walls as ``name -> (x0, x1, y0, y1, z0, z1)``; corners belong to the x walls."""
    f, t = field, field.wall_thickness_m
    ix, iy = f.wall_inner_x_m, f.wall_inner_y_m
    return {
        "wall_pos_x": (ix, ix + t, -iy - t, iy + t, 0.0, height),
        "wall_neg_x": (-ix - t, -ix, -iy - t, iy + t, 0.0, height),
        "wall_pos_y": (-ix, ix, iy, iy + t, 0.0, height),
        "wall_neg_y": (-ix, ix, -iy - t, -iy, 0.0, height),
    }


def goal_boxes(field: FieldConfig) -> dict[str, tuple[float, ...]]:
    """Goal walls as ``name -> (x0, x1, y0, y1, z0, z1)``; the inside is open to the field."""
    f = field
    t, d, h = f.goal_wall_thickness_m, f.goal_depth_m, f.goal_height_m
    hl, gw = f.half_length_m, 0.5 * f.goal_width_m
    boxes: dict[str, tuple[float, ...]] = {}
    for name, side in zip(C.GOAL_NAMES, (1.0, -1.0), strict=True):
        bx0, bx1 = sorted((side * (hl + d), side * (hl + d + t)))
        sx0, sx1 = sorted((side * hl, side * (hl + d)))
        boxes[f"{name}_back"] = (bx0, bx1, -gw - t, gw + t, 0.0, h)
        boxes[f"{name}_pos_y"] = (sx0, sx1, gw, gw + t, 0.0, h)
        boxes[f"{name}_neg_y"] = (sx0, sx1, -gw - t, -gw, 0.0, h)
    return boxes


def add_box(body: mujoco.MjsBody, name: str | None, box: tuple[float, ...], **kw) -> None:
    x0, x1, y0, y1, z0, z1 = box
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=[0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5 * (z0 + z1)],
        size=[0.5 * (x1 - x0), 0.5 * (y1 - y0), 0.5 * (z1 - z0)],
        **kw,
    )


def add_field(spec: mujoco.MjSpec, field: FieldConfig, physics: PhysicsConfig) -> None:
    """The floor, the field markings, the outer walls and the goals."""
    world = spec.worldbody
    # floor: collides with the ball only; critically damped, bounces are the ball model's
    floor_size = [field.wall_inner_x_m + field.wall_thickness_m]
    floor_size += [field.wall_inner_y_m + field.wall_thickness_m, 0.05]
    world.add_geom(
        name=C.FLOOR_GEOM,
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=floor_size,
        contype=C.BIT_FLOOR,
        conaffinity=0,
        condim=1,
        priority=3,
        solref=list(physics.floor_solref),
        rgba=FLOOR_RGBA,
    )
    visual = {"contype": 0, "conaffinity": 0, "group": C.GROUP_VISUAL}
    shell = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    markings = field_markings(field)
    spec.add_mesh(
        name=C.MARKINGS_GEOM, uservert=markings.vertices, userface=markings.faces, inertia=shell
    )
    world.add_geom(
        name=C.MARKINGS_GEOM,
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname=C.MARKINGS_GEOM,
        rgba=LINE_RGBA,
        **visual,
    )

    # walls: tall invisible collision boxes; one visual mesh for walls and goals
    walls = wall_boxes(field, field.wall_collision_height_m)
    goals = goal_boxes(field)
    wall_kw = {"contype": C.BIT_WALL, "conaffinity": 0, "condim": 1, "priority": 0}
    for name, box in walls.items():
        add_box(world, name, box, group=C.GROUP_COLLISION, rgba=HIDDEN_RGBA, **wall_kw)
    for name, box in goals.items():
        add_box(world, name, box, group=C.GROUP_COLLISION, rgba=WALL_RGBA, **wall_kw)
    wall_mesh = Prisms()
    for box in [*wall_boxes(field, field.wall_height_m).values(), *goals.values()]:
        wall_mesh.box(*box)
    spec.add_mesh(
        name=C.WALLS_VISUAL_GEOM,
        uservert=wall_mesh.vertices,
        userface=wall_mesh.faces,
        inertia=shell,
    )
    world.add_geom(
        name=C.WALLS_VISUAL_GEOM,
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname=C.WALLS_VISUAL_GEOM,
        rgba=WALL_RGBA,
        **visual,
    )
