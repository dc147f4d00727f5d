"""The soccer referee over K fields: ball status, touches, restarts (placement, clearance).

Everything here is array arithmetic over the fields of one core, except the restarts,
which are rare and run per restarted field:

* :func:`ball_status` (one ball) and :func:`ball_status_codes` (K balls, as small ints
  indexing :data:`STATUS`): in play, goal (+x / -x), over a touch line, over a goal line;
* :func:`frame_touches`: which robots touched the ball during the last frame (the core's
  per-physics-step record);
* :func:`restart_placement`, :func:`touch_line_crossing`, :func:`restart_clearance`: where
  the ball goes after it left the field, to whom, and which robots must make room.
"""

from __future__ import annotations

import math

import numpy as np

from envs.field_config import FieldConfig
from host.world_state import BLUE, YELLOW

__all__ = [
    "BALL_IN_PLAY",
    "GOAL_NEG_X",
    "GOAL_POS_X",
    "IN_PLAY",
    "OVER_GOAL_LINE",
    "OVER_TOUCH_LINE",
    "RESTART_BALL_GAP_M",
    "STATUS",
    "ball_status",
    "ball_status_codes",
    "frame_touches",
    "restart_clearance",
    "restart_placement",
    "touch_line_crossing",
]

BALL_IN_PLAY = "in_play"
GOAL_POS_X = "goal_pos_x"
"""The ball is wholly over the +x goal line between the posts (blue scores)."""
GOAL_NEG_X = "goal_neg_x"
"""The ball is wholly over the -x goal line between the posts (yellow scores)."""
OVER_TOUCH_LINE = "touch_line"
OVER_GOAL_LINE = "goal_line"

IN_PLAY, GOAL_POS, GOAL_NEG, TOUCH, GOAL_LINE = range(5)
STATUS = np.array(
    [BALL_IN_PLAY, GOAL_POS_X, GOAL_NEG_X, OVER_TOUCH_LINE, OVER_GOAL_LINE], dtype=object
)
"""Status code -> :func:`ball_status` string."""

RESTART_BALL_GAP_M = 0.01
"""At a restart, the awarded team's robots keep at least this gap between hull and ball."""

# ---------------------------------------------------------------------------------- status


def ball_status(ball_xyz: np.ndarray, field: FieldConfig, ball_radius_m: float) -> str:
    """Where one ball is, for the referee.

    A ball is out of play once it is wholly over a line's outer edge (the lines lie inside
    the playing area): ``|x| > half_length + r`` or ``|y| > half_width + r``. Over a goal line
    between the posts (``|y| < goal_width / 2``) and below the goal's height it is a goal
    (:data:`GOAL_POS_X`: scored on the +x goal, :data:`GOAL_NEG_X`: on the -x goal).

    Returns:
        One of :data:`BALL_IN_PLAY`, :data:`GOAL_POS_X`, :data:`GOAL_NEG_X`,
        :data:`OVER_TOUCH_LINE`, :data:`OVER_GOAL_LINE`.
    """
    code = ball_status_codes(np.asarray(ball_xyz, dtype=np.float64)[None, :3], field, ball_radius_m)
    return str(STATUS[int(code[0])])


def ball_status_codes(ball: np.ndarray, field: FieldConfig, ball_radius_m: float) -> np.ndarray:
    """:func:`ball_status` of K balls ``(K, >=3)``, as (K,) codes into :data:`STATUS`."""
    r = ball_radius_m
    x, y, z = ball[:, 0], ball[:, 1], ball[:, 2]
    over_x = np.abs(x) > field.half_length_m + r
    in_goal = (np.abs(y) < 0.5 * field.goal_width_m) & (z < field.goal_height_m)
    goal = np.where(x > 0, GOAL_POS, GOAL_NEG)
    touch = np.where(np.abs(y) > field.half_width_m + r, TOUCH, IN_PLAY)
    return np.where(over_x, np.where(in_goal, goal, GOAL_LINE), touch)


# ---------------------------------------------------------------------------------- touches


def frame_touches(core) -> tuple[np.ndarray, np.ndarray]:
    """Which robots touched the ball during the frame just stepped, on every field.

    The frame loop records them itself at every physics step (C and Python alike:
    :attr:`envs.core.Core.touches`, :attr:`~envs.core.Core.last_touch`): every ball-robot
    contact after ``mj_step1``, then the robots whose kick hit the ball.

    Returns:
        ``(touched, last)``: (K, n) bool, and (K,) the last robot to touch it this frame,
        -1 where none did.
    """
    return core.touches, core.last_touch


# ---------------------------------------------------------------------------------- restarts


def touch_line_crossing(
    prev_xy: np.ndarray, xy: np.ndarray, field: FieldConfig, ball_radius_m: float
) -> float:
    """The x at which the ball, moving from ``prev_xy`` to ``xy`` in one frame, went wholly
    over the touch line (linear interpolation; ``xy[0]`` if it was already over)."""
    line = field.half_width_m + ball_radius_m
    y0, y1 = abs(float(prev_xy[1])), abs(float(xy[1]))
    if y1 <= y0 or y0 >= line:
        return float(xy[0])
    f = (line - y0) / (y1 - y0)
    return float(prev_xy[0] + f * (xy[0] - prev_xy[0]))


def restart_placement(
    over_touch_line: bool,
    prev_ball_xy: np.ndarray,
    ball: np.ndarray,
    toucher_team: int,
    field: FieldConfig,
    ball_radius_m: float,
    corner_inset_m: float,
) -> tuple[str, tuple[float, float], int]:
    """Where and to whom the ball goes after it left the field without a goal.

    Over a touch line: a throw-in where it crossed (kept ``corner_inset_m`` from the corners)
    for the team that did not touch it last (the team defending that half when nobody did).
    Over a goal line: a corner kick for the attackers when the defenders touched it last,
    else a goal kick for the defenders, from the spot ``corner_inset_m`` inside that corner.

    Args:
        over_touch_line: the ball went over a touch line (else a goal line, not in goal).
        prev_ball_xy: (2,) the ball's position at the previous frame.
        ball: the ball now, ``(x, y, ...)``.
        toucher_team: team code of the last robot that touched it, -1 for none.
        field, ball_radius_m, corner_inset_m: the geometry.

    Returns:
        ``(kind, spot, award)``: ``"throw_in"``, ``"corner_kick"`` or ``"goal_kick"``, the
        ball's spot and the team awarded the ball.
    """
    hl, hw = field.half_length_m, field.half_width_m
    inset = corner_inset_m
    if over_touch_line:
        x = touch_line_crossing(prev_ball_xy, ball[:2], field, ball_radius_m)
        spot = (float(np.clip(x, -hl + inset, hl - inset)), math.copysign(hw, ball[1]))
        if toucher_team < 0:
            award = BLUE if spot[0] < 0 else YELLOW  # the team defending that half
        else:
            award = 1 - toucher_team
        return "throw_in", spot, award
    side = 1.0 if ball[0] > 0 else -1.0
    defending = YELLOW if side > 0 else BLUE
    spot = (side * (hl - inset), math.copysign(hw - inset, ball[1]))
    if toucher_team == defending:
        return "corner_kick", spot, 1 - defending
    return "goal_kick", spot, defending


def restart_clearance(
    spot: tuple[float, float],
    poses: np.ndarray,
    teams: np.ndarray,
    award: int,
    clearance_m: float,
    robot_radius_m: float,
    ball_radius_m: float,
    field: FieldConfig,
) -> dict[int, tuple[float, float, float]]:
    """The robots to move before a restart at ``spot``, and where: every robot of the other
    team closer than ``clearance_m`` to the spot, and of the awarded team closer than its
    hull plus the ball plus :data:`RESTART_BALL_GAP_M`, is pushed straight away from the
    spot to that distance (kept inside the walls), its heading kept.

    Args:
        poses: (n, 3) world ``(x, y, yaw)`` of the robots.
        teams: (n,) team codes.

    Returns:
        ``{row: (x, y, yaw)}`` of the robots that move.
    """
    bx, by = spot
    lim_x = field.wall_inner_x_m - robot_radius_m
    lim_y = field.wall_inner_y_m - robot_radius_m
    own_way = robot_radius_m + ball_radius_m + RESTART_BALL_GAP_M
    moved: dict[int, tuple[float, float, float]] = {}
    for k, ((px, py, yaw), team) in enumerate(zip(poses.tolist(), teams.tolist(), strict=True)):
        need = own_way if team == award else clearance_m
        dx, dy = px - bx, py - by
        d = math.hypot(dx, dy)
        if d >= need:
            continue
        if d < 1e-9:  # exactly on the spot: move towards the field centre
            dx, dy, d = -bx, -by, math.hypot(bx, by) or 1.0
        x = float(np.clip(bx + dx / d * need, -lim_x, lim_x))
        y = float(np.clip(by + dy / d * need, -lim_y, lim_y))
        moved[k] = (x, y, yaw)
    return moved
