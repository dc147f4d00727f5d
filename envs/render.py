"""The fast top-down drawing of the simulator (a MuJoCo camera: :mod:`envs.camera`).

:func:`render_topdown` draws one field of a :class:`~envs.core.Core` from above with
numpy alone (no matplotlib, no OpenGL): the field with its lines, goals and boundary walls,
the robots as team-coloured discs with their flat front, a heading mark and their id, the
ball (a larger dot while it is in the air) and, optionally, the host tracker's estimate as
hollow rings so that tracking error is visible. The static field is drawn once per field,
robot geometry and image size and cached; a frame costs a copy of it plus a few small
stencils, vectorised over the robots (about 0.25 ms at 640 px with twelve robots).

:class:`envs.camera.CameraRenderer` is the perspective view of the MuJoCo scene;
:func:`envs.video.write_video` writes frames to ``.mp4`` or ``.gif``.

Image convention (top-down): ``+x`` (the yellow-side goal at ``+x``) points right, ``+y``
up; row 0 is the top of the image. :class:`FieldProjection` converts world metres to
pixels.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from envs.field_config import FieldConfig
from envs.scene import TEAM_RGBA
from host.world_state import BLUE, BatchWorldArrays, WorldArrays

if TYPE_CHECKING:
    from envs.core import Core
    from envs.scene import World

__all__ = [
    "COLORS",
    "FieldProjection",
    "field_extent",
    "field_of",
    "render_topdown",
    "topdown_projection",
]

RGB = tuple[int, int, int]


def _rgb(rgba: tuple[float, ...]) -> RGB:
    r, g, b = (round(255 * c) for c in rgba[:3])
    return (r, g, b)


def _lighten(rgb: RGB, amount: float) -> RGB:
    r, g, b = (round(c + (255 - c) * amount) for c in rgb)
    return (r, g, b)


COLORS: dict[str, RGB] = {
    "background": (24, 24, 24),
    "wall": (60, 60, 60),
    "field": (26, 115, 38),
    "line": (255, 255, 255),
    "goal": (190, 190, 190),
    "blue": _rgb(TEAM_RGBA["blue"]),
    "yellow": _rgb(TEAM_RGBA["yellow"]),
    "heading": (20, 20, 20),
    "label": (255, 255, 255),
    "ball": (255, 115, 0),
    "ball_outline": (90, 40, 0),
    "estimate_blue": _lighten(_rgb(TEAM_RGBA["blue"]), 0.6),
    "estimate_yellow": _lighten(_rgb(TEAM_RGBA["yellow"]), 0.6),
    "estimate_ball": (255, 0, 255),
}
"""The top-down palette (uint8 RGB). Team colours are the MJCF's (:data:`~envs.scene.TEAM_RGBA`)."""

_TEAM_KEYS = ("blue", "yellow")  # indexed by the host's team codes BLUE = 0, YELLOW = 1

# 3 x 5 bitmap digits, rows top to bottom
_DIGITS = (
    ("111", "101", "101", "101", "111"),
    ("010", "110", "010", "010", "111"),
    ("111", "001", "111", "100", "111"),
    ("111", "001", "111", "001", "111"),
    ("101", "101", "111", "001", "001"),
    ("111", "100", "111", "001", "111"),
    ("111", "100", "111", "101", "111"),
    ("111", "001", "001", "001", "001"),
    ("111", "101", "111", "101", "111"),
    ("111", "101", "111", "001", "111"),
)
_GLYPH_W, _GLYPH_H = 3, 5

_AIRBORNE_M = 0.005
"""The ball counts as in the air while its bottom is this far above the floor."""
_AIR_GROWTH_M = 0.25
"""In the air the ball is drawn ``1 + height / _AIR_GROWTH_M`` times larger (at most x4)."""
_MIN_BALL_PX = 1.6
_MIN_HALF_LINE_PX = math.sqrt(0.5)
"""Lines are at least this half-width (px), so the pixel holding any point of a line's centre
is painted, whatever the line's direction."""


# ----------------------------------------------------------------------------------------
# projection and the cached static layer
# ----------------------------------------------------------------------------------------


@dataclass(frozen=True)
class FieldProjection:
    """World metres to image pixels for a top-down image.

    Pixel ``(row, col)`` covers ``x in [x0 + col / scale, x0 + (col + 1) / scale)`` and
    ``y in (y1 - (row + 1) / scale, y1 - row / scale]``.

    Attributes:
        width, height: image size in pixels.
        scale: pixels per metre.
        x0: world x of the image's left edge.
        y1: world y of the image's top edge.
    """

    width: int
    height: int
    scale: float
    x0: float
    y1: float

    def to_pixel(self, x: ArrayLike, y: ArrayLike) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """``(row, col)`` of the pixels that hold world points ``(x, y)`` (may be outside)."""
        col = np.floor((np.asarray(x, dtype=np.float64) - self.x0) * self.scale)
        row = np.floor((self.y1 - np.asarray(y, dtype=np.float64)) * self.scale)
        return row.astype(np.int64), col.astype(np.int64)

    def to_continuous(self, x: ArrayLike, y: ArrayLike) -> tuple[NDArray, NDArray]:
        """Continuous ``(v, u)`` image coordinates (pixel ``(r, c)`` spans ``[r, r+1)``)."""
        u = (np.asarray(x, dtype=np.float64) - self.x0) * self.scale
        v = (self.y1 - np.asarray(y, dtype=np.float64)) * self.scale
        return v, u

    def pixel_centers(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """World ``x`` of every column's centre and world ``y`` of every row's centre."""
        xs = self.x0 + (np.arange(self.width) + 0.5) / self.scale
        ys = self.y1 - (np.arange(self.height) + 0.5) / self.scale
        return xs, ys


def field_extent(field: FieldConfig) -> tuple[float, float]:
    """Half extents (x, y) of everything drawn: the field out to the walls' outer faces."""
    return (
        field.wall_inner_x_m + field.wall_thickness_m,
        field.wall_inner_y_m + field.wall_thickness_m,
    )


def _projection(field: FieldConfig, width: int, height: int | None) -> FieldProjection:
    if int(width) != width or width < 16:
        raise ValueError(f"width must be an integer >= 16, got {width!r}")
    ex, ey = field_extent(field)
    if height is None:
        height = 2 * round(0.5 * width * ey / ex)  # even, for video encoders
    elif int(height) != height or height < 16:
        raise ValueError(f"height must be an integer >= 16 or None, got {height!r}")
    width, height = int(width), int(height)
    scale = min(width / (2.0 * ex), height / (2.0 * ey))
    return FieldProjection(width, height, scale, -0.5 * width / scale, 0.5 * height / scale)


def field_of(core: Core, field: int) -> tuple[World, mujoco.MjData]:
    """The world and ``MjData`` of one field of ``core``."""
    fields = core.fields
    if not 0 <= int(field) < len(fields):
        raise ValueError(f"field must be in 0..{len(fields) - 1}, got {field}")
    f = fields[int(field)]
    return f.world, f.data


def _estimate_of(core: Core, field: int) -> WorldArrays:
    return core.world_state().field(int(field))


def topdown_projection(
    core: Core, width: int = 640, height: int | None = None, *, field: int = 0
) -> FieldProjection:
    """The projection :func:`render_topdown` uses for ``core`` at this size.

    Args:
        core: the simulation core (its world's field).
        width: image width in pixels.
        height: image height; ``None`` fits the field's aspect ratio (rounded to even).
        field: which field of the core.
    """
    return _projection(field_of(core, field)[0].field_config, width, height)


def _band(values: NDArray, lo: float, hi: float, min_half: float) -> NDArray[np.bool_]:
    """Pixel centres in ``[lo, hi]``, the band widened to at least ``2 * min_half``.

    The band is half-open, ``(mid - half, mid + half]`` shifted by a hair against rounding,
    so that a one-pixel band whose centre falls on a pixel border paints one column, the
    one that holds the centre (see :meth:`FieldProjection.to_pixel`), not two.
    """
    mid, half = 0.5 * (lo + hi), max(0.5 * (hi - lo), min_half)
    d = values - mid
    eps = 1e-6 * max(half, 1e-9)
    return (d > -half + eps) & (d <= half + eps)


@dataclass(frozen=True)
class _Layout:
    """Everything a frame reuses: the static image, the projection, stencil geometry."""

    projection: FieldProjection
    static: NDArray[np.uint8]
    robot_px: float
    front_px: float
    ball_px: float
    tick_px: float  # length of the estimate's heading tick outside its ring
    box: NDArray[np.int64]  # stencil offsets for a robot (and its estimate), -R..R
    glyphs: tuple[tuple[NDArray[np.int64], NDArray[np.int64]], ...]  # (rows, cols) per digit
    glyph_scale: int


def _static_image(field: FieldConfig, p: FieldProjection) -> NDArray[np.uint8]:
    f = field
    xs, ys = p.pixel_centers()
    X, Y = xs[None, :], ys[:, None]
    img = np.empty((p.height, p.width, 3), dtype=np.uint8)
    img[:] = COLORS["background"]
    half_px = 0.5 / p.scale  # half a pixel, in metres
    min_half = _MIN_HALF_LINE_PX / p.scale

    def rect(x0: float, x1: float, y0: float, y1: float) -> NDArray[np.bool_]:
        return _band(X, x0, x1, half_px) & _band(Y, y0, y1, half_px)

    ex, ey = field_extent(f)
    ix, iy = f.wall_inner_x_m, f.wall_inner_y_m
    img[rect(-ex, ex, -ey, ey)] = COLORS["wall"]
    img[rect(-ix, ix, -iy, iy)] = COLORS["field"]

    # field lines (their outer edges on the playing area's border, as in envs.scene)
    w = f.line_width_m
    hl, hw = f.half_length_m, f.half_width_m
    line = np.zeros((p.height, p.width), dtype=bool)

    # straight lines along the pixel grid need half a pixel, circles sqrt(1/2) px
    def hline(x0: float, x1: float, y: float) -> NDArray[np.bool_]:
        return _band(X, x0, x1, half_px) & _band(Y, y - 0.5 * w, y + 0.5 * w, half_px)

    def vline(x: float, y0: float, y1: float) -> NDArray[np.bool_]:
        return _band(X, x - 0.5 * w, x + 0.5 * w, half_px) & _band(Y, y0, y1, half_px)

    def ring(cx: float, cy: float, r: float) -> NDArray[np.bool_]:
        return _band(np.hypot(X - cx, Y - cy), r - 0.5 * w, r + 0.5 * w, min_half)

    c = 0.5 * w  # line centres lie half a line width inside the border
    line |= hline(-hl, hl, hw - c) | hline(-hl, hl, -hw + c)  # touch lines
    line |= vline(hl - c, -hw, hw) | vline(-hl + c, -hw, hw)  # goal lines
    line |= vline(0.0, -hw, hw)  # halfway line
    line |= ring(0.0, 0.0, f.center_circle_radius_m - c)  # centre circle
    r, s = f.defense_radius_m - c, 0.5 * f.defense_stretch_m
    for side in (1.0, -1.0):
        gx = side * hl
        inside = side * (gx - X) >= 0.0  # the field side of the goal line
        line |= vline(gx - side * r, -s, s)
        line |= ring(gx, s, r) & inside & (Y >= s)
        line |= ring(gx, -s, r) & inside & (Y <= -s)
    img[line] = COLORS["line"]

    # goals: back wall and two side walls each (the inside open to the field)
    t, d, gw = f.goal_wall_thickness_m, f.goal_depth_m, 0.5 * f.goal_width_m
    goal = np.zeros_like(line)
    for side in (1.0, -1.0):
        bx0, bx1 = sorted((side * (hl + d), side * (hl + d + t)))
        sx0, sx1 = sorted((side * hl, side * (hl + d)))
        goal |= rect(bx0, bx1, -gw - t, gw + t)
        goal |= rect(sx0, sx1, gw, gw + t) | rect(sx0, sx1, -gw - t, -gw)
    img[goal] = COLORS["goal"]
    img.flags.writeable = False
    return img


def _glyphs(scale: int) -> tuple[tuple[NDArray[np.int64], NDArray[np.int64]], ...]:
    out = []
    for rows in _DIGITS:
        bitmap = np.array([[ch == "1" for ch in row] for row in rows], dtype=bool)
        big = np.kron(bitmap, np.ones((scale, scale), dtype=bool))
        r, c = np.nonzero(big)
        out.append((r.astype(np.int64), c.astype(np.int64)))
    return tuple(out)


@functools.lru_cache(maxsize=16)
def _layout(
    field: FieldConfig,
    robot_radius_m: float,
    front_distance_m: float,
    ball_radius_m: float,
    width: int,
    height: int | None,
) -> _Layout:
    p = _projection(field, width, height)
    robot_px = robot_radius_m * p.scale
    tick_px = max(3.0, 0.5 * robot_px)
    reach = math.ceil(max(robot_px, 2.0) + tick_px + 1.0)
    glyph_scale = max(1, int(robot_px // 5))
    return _Layout(
        projection=p,
        static=_static_image(field, p),
        robot_px=robot_px,
        front_px=front_distance_m * p.scale,
        ball_px=max(ball_radius_m * p.scale, _MIN_BALL_PX),
        tick_px=tick_px,
        box=np.arange(-reach, reach + 1, dtype=np.int64),
        glyphs=_glyphs(glyph_scale),
        glyph_scale=glyph_scale,
    )


def _core_layout(world: World, width: int, height: int | None) -> _Layout:
    g = world.robot_config.geometry
    # keyed by the figures the drawing depends on, not the World object: a core that
    # rebuilds its world for domain randomisation keeps hitting the same cache entry
    return _layout(
        world.field_config,
        float(g.radius_m),
        float(g.front_distance_m),
        float(world.ball_config.radius_m),
        int(width),
        None if height is None else int(height),
    )


# ----------------------------------------------------------------------------------------
# per-frame stencils
# ----------------------------------------------------------------------------------------


class _Stencil:
    """Square pixel windows around several centres, with each pixel's offset in pixels.

    ``dx`` points right (+x), ``dy`` up (+y), both from the centre to the pixel's centre;
    shapes ``(n, B, B)``.
    """

    def __init__(self, v: NDArray, u: NDArray, box: NDArray[np.int64], shape: tuple[int, int]):
        ri = np.floor(v).astype(np.int64)
        ci = np.floor(u).astype(np.int64)
        self.rows = ri[:, None] + box[None, :]  # (n, B)
        self.cols = ci[:, None] + box[None, :]
        self.dx = (self.cols + 0.5 - u[:, None])[:, None, :]  # (n, 1, B)
        self.dy = (v[:, None] - self.rows - 0.5)[:, :, None]  # (n, B, 1)
        h, w = shape
        row_ok = (self.rows >= 0) & (self.rows < h)
        col_ok = (self.cols >= 0) & (self.cols < w)
        self.valid = row_ok[:, :, None] & col_ok[:, None, :]
        self.d2 = self.dx * self.dx + self.dy * self.dy

    def paint(self, img: NDArray[np.uint8], mask: NDArray[np.bool_], colors: NDArray) -> None:
        """Paint ``mask`` (n, B, B) with ``colors`` (n, 3) or (3,)."""
        k, i, j = np.nonzero(mask & self.valid)
        colors = np.asarray(colors, dtype=np.uint8)
        img[self.rows[k, i], self.cols[k, j]] = colors[k] if colors.ndim == 2 else colors


def _team_colors(teams: NDArray, prefix: str = "") -> NDArray[np.uint8]:
    palette = np.array([COLORS[prefix + key] for key in _TEAM_KEYS], dtype=np.uint8)
    return palette[np.where(np.asarray(teams) == BLUE, 0, 1)]


def _draw_robots(
    img: NDArray[np.uint8],
    lay: _Layout,
    poses: NDArray,
    teams: NDArray,
    ids: NDArray,
) -> None:
    p = lay.projection
    v, u = p.to_continuous(poses[:, 0], poses[:, 1])
    st = _Stencil(v, u, lay.box, img.shape[:2])
    c = np.cos(poses[:, 2])[:, None, None]
    s = np.sin(poses[:, 2])[:, None, None]
    along = st.dx * c + st.dy * s
    across = st.dy * c - st.dx * s
    r = lay.robot_px
    body = (st.d2 <= r * r) & (along <= lay.front_px)
    st.paint(img, body, _team_colors(teams))
    half = max(0.6, 0.12 * r)
    mark = body & (along >= 0.3 * r) & (np.abs(across) <= half)
    st.paint(img, mark, np.array(COLORS["heading"], dtype=np.uint8))
    _draw_labels(img, lay, v, u, ids)


def _draw_labels(
    img: NDArray[np.uint8], lay: _Layout, v: NDArray, u: NDArray, ids: NDArray
) -> None:
    """Robot ids in the bitmap font, just above and right of each robot."""
    gs, r = lay.glyph_scale, lay.robot_px
    rows, cols = [], []
    for vk, uk, idk in zip(v, u, ids, strict=True):
        top = math.floor(vk - 0.75 * r) - _GLYPH_H * gs
        left = math.floor(uk + 0.75 * r) + 1
        for ch in str(int(idk)):
            gr, gc = lay.glyphs[int(ch)]
            rows.append(gr + top)
            cols.append(gc + left)
            left += (_GLYPH_W + 1) * gs
    if not rows:
        return
    rr, cc = np.concatenate(rows), np.concatenate(cols)
    ok = (rr >= 0) & (rr < img.shape[0]) & (cc >= 0) & (cc < img.shape[1])
    img[rr[ok], cc[ok]] = COLORS["label"]


def _draw_ball(img: NDArray[np.uint8], lay: _Layout, ball: NDArray, ball_radius_m: float) -> None:
    height = max(0.0, float(ball[2]) - ball_radius_m)
    airborne = height > _AIRBORNE_M
    r = lay.ball_px * (min(4.0, 1.0 + height / _AIR_GROWTH_M) if airborne else 1.0)
    p = lay.projection
    v, u = p.to_continuous(ball[:1], ball[1:2])
    reach = math.ceil(r + 1.0)
    st = _Stencil(v, u, np.arange(-reach, reach + 1, dtype=np.int64), img.shape[:2])
    disc = st.d2 <= r * r
    st.paint(img, disc, np.array(COLORS["ball"], dtype=np.uint8))
    if airborne:
        st.paint(img, disc & (st.d2 >= (r - 1.0) ** 2), np.array(COLORS["ball_outline"]))


def _draw_estimate(img: NDArray[np.uint8], lay: _Layout, world: WorldArrays) -> None:
    """The estimate: per robot a hollow ring with a heading tick outside it; a ball ring."""
    p = lay.projection
    rows = np.flatnonzero(np.asarray(world.robot_visible, dtype=bool))
    if rows.size:
        robots = np.asarray(world.robots, dtype=np.float64)[rows]
        v, u = p.to_continuous(robots[:, 0], robots[:, 1])
        st = _Stencil(v, u, lay.box, img.shape[:2])
        r, half = lay.robot_px, 0.6
        ring = (st.d2 <= (r + half) ** 2) & (st.d2 >= (r - half) ** 2)
        c = np.cos(robots[:, 2])[:, None, None]
        s = np.sin(robots[:, 2])[:, None, None]
        along = st.dx * c + st.dy * s
        across = st.dy * c - st.dx * s
        tick = (along >= r) & (along <= r + lay.tick_px) & (np.abs(across) <= half)
        colors = _team_colors(np.asarray(world.robot_team)[rows], prefix="estimate_")
        st.paint(img, ring | tick, colors)
    if world.ball_visible:
        ball = np.asarray(world.ball, dtype=np.float64)
        v, u = p.to_continuous(ball[:1], ball[1:2])
        r = lay.ball_px + 1.5
        reach = math.ceil(r + 1.0)
        st = _Stencil(v, u, np.arange(-reach, reach + 1, dtype=np.int64), img.shape[:2])
        ring = (st.d2 <= (r + 0.6) ** 2) & (st.d2 >= (r - 0.6) ** 2)
        st.paint(img, ring, np.array(COLORS["estimate_ball"], dtype=np.uint8))


def render_topdown(
    core: Core,
    width: int = 640,
    height: int | None = None,
    ground_truth: bool = True,
    world: WorldArrays | None = None,
    *,
    field: int = 0,
) -> NDArray[np.uint8]:
    """Draw one field of ``core`` from above.

    Robots are filled discs cut by their flat front, in team colour, with a dark heading
    mark from near the centre to the front and the robot id (white digits) above right;
    the ball is an orange dot, larger (with a dark rim) while in the air. The estimate
    ``world``, if given, is overlaid as hollow rings (lightened team colour, with a tick
    outside the ring along the estimated heading; magenta around the ball) so that the
    tracking error shows.

    Args:
        core: the simulation core; read, never stepped.
        width: image width in pixels.
        height: image height; ``None`` fits the field's aspect ratio (rounded to even).
            A height of another aspect letterboxes the field.
        ground_truth: draw the simulator's true state (``True``) or the host tracker's
            estimate (the field's row of ``core.world_state()``, robots and ball it does
            not see left out).
        world: an estimate to overlay as rings, typically the field's row of
            ``core.world_state()`` or the observation builder's input.
        field: which field of the core.

    Returns:
        ``(height, width, 3)`` uint8 RGB image, a new array.
    """
    w, data = field_of(core, field)
    lay = _core_layout(w, width, height)
    img = lay.static.copy()
    ball_radius = float(w.ball_config.radius_m)
    if ground_truth:
        poses = w.robot_qpos(data)
        teams, ids = core.robot_team, core.robot_ids
        ball: NDArray | None = w.ball_qpos(data)[:3]
    else:
        est = _estimate_of(core, field)
        seen = np.asarray(est.robot_visible, dtype=bool)
        poses = np.asarray(est.robots, dtype=np.float64)[seen, :3]
        teams, ids = np.asarray(est.robot_team)[seen], np.asarray(est.robot_ids)[seen]
        ball = np.asarray(est.ball, dtype=np.float64)[:3] if est.ball_visible else None
    if len(poses):
        _draw_robots(img, lay, np.asarray(poses, dtype=np.float64), teams, ids)
    if ball is not None:
        _draw_ball(img, lay, ball, ball_radius)
    if isinstance(world, BatchWorldArrays):
        world = world.field(int(field))
    if world is not None:
        _draw_estimate(img, lay, world)
    return img
