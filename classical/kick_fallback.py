"""Where the dynamic kick goes when the paper's plan fails: the geometry of the intercept
and fallback modes of :class:`~classical.dynamic_kick.DynamicKick`, on the plan's
parameters."""

from __future__ import annotations

import math

from classical.kick_ball import BallPieces, ball_at, kick_heading
from classical.kick_params import PlanParams
from classical.motion import reach_time
from classical.world_state import wrap_angle

__all__ = ["behind_ball_velocity", "first_intercept", "hold_velocity"]


def first_intercept(
    P: PlanParams,
    pieces: BallPieces,
    robot: tuple[float, float, float, float, float],
    ball: tuple[float, float, float, float],
    target: tuple[float, float],
    contact: float,
    step_s: float,
    incoming_speed: float,
    turn_rate: float,
    margin: float,
) -> tuple[float, float, float, float, float] | None:
    """The earliest spot on the ball's predicted path, searched every ``step_s`` up to 3 s,
    where the ball runs into the front of a robot facing the kick heading (it moves against
    that heading faster than ``incoming_speed``) and the robot can be ``margin`` before it.

    Args:
        P: the plan's parameters (limits, field, kick speed).
        pieces: the ball's prediction (:func:`~classical.kick_ball.ball_pieces`).
        robot: ``(x, y, vx, vy, yaw)``.
        ball: ``(x, y, ux, uy)``, its position and unit direction of motion.
        target: G.
        contact: the robot's centre to the ball's centre at the front, m.
        step_s: the search step, s.
        incoming_speed: m/s, see above.
        turn_rate: the yaw rate assumed for turning to the heading, rad/s.
        margin: s, see above.

    Returns:
        ``(px, py, heading, fx, fy)``: the robot's pose there and the ball's point, or None.
    """
    x, y, vx, vy, yaw = robot
    bx, by, ux, uy = ball
    gx, gy = target
    hl, hw = P.half_length, P.half_width
    t = step_s
    while t <= 3.0:
        s, vf, _ = ball_at(pieces, t)
        if vf < P.min_ball_speed:
            return None
        fx, fy = bx + s * ux, by + s * uy
        if abs(fx) > hl or abs(fy) > hw:
            return None
        aim = kick_heading(fx, fy, gx, gy, 0.0, 0.0, P.kick_speed)
        hx, hy = math.cos(aim), math.sin(aim)
        if vf * (ux * hx + uy * hy) < -incoming_speed:
            # the ball's centre at the front's centre when it arrives
            px, py = fx - contact * hx, fy - contact * hy
            turn = abs(wrap_angle(aim - yaw)) / turn_rate
            reach = max(
                reach_time(px - x, py - y, vx, vy, P.max_accel, P.max_decel, P.max_speed), turn
            )
            if reach + margin <= t:
                return px, py, aim, fx, fy
        t += step_s
    return None


def hold_velocity(
    P: PlanParams, x: float, y: float, px: float, py: float, position_gain: float
) -> tuple[float, float]:
    """Field velocity from ``(x, y)`` to the spot ``(px, py)``, braking-distance limited
    (``sqrt(D_R |e|)``, at most ``position_gain |e|`` and V_max), so that it stops there."""
    ex, ey = px - x, py - y
    e = math.hypot(ex, ey)
    speed = min(math.sqrt(P.max_decel * e), position_gain * e, P.max_speed)
    cvx = speed * ex / e if e > 1e-9 else 0.0
    cvy = speed * ey / e if e > 1e-9 else 0.0
    return cvx, cvy


def behind_ball_velocity(
    P: PlanParams,
    x: float,
    y: float,
    bx: float,
    by: float,
    bvx: float,
    bvy: float,
    hx: float,
    hy: float,
    standoff: float,
    clearance: float,
    position_gain: float,
) -> tuple[float, float]:
    """The fallback's field velocity from ``(x, y)`` towards the point ``standoff`` behind
    the offset point on the ball-to-G line (kick heading ``(hx, hy)``), by way of a point
    ``clearance`` to the side while the robot is not yet behind the ball; it moves with the
    ball (``(bvx, bvy)``) except towards the front of a robot already behind it."""
    back = P.offset + standoff
    # the robot in the kick frame of the ball (a < 0: behind the ball)
    rx, ry = x - bx, y - by
    a = rx * hx + ry * hy
    c = -rx * hy + ry * hx
    if a > -P.offset and abs(c) < clearance:
        side = 1.0 if c >= 0.0 else -1.0
        tx = bx - back * hx - side * clearance * hy
        ty = by - back * hy + side * clearance * hx
    else:
        tx = bx - back * hx
        ty = by - back * hy
    ex, ey = tx - x, ty - y
    e = math.hypot(ex, ey)
    corr = min(math.sqrt(P.max_decel * e), position_gain * e, P.max_speed)
    # follow the ball's motion, except towards the robot's front: a robot already behind
    # the ball lets an incoming ball run into its front rather than back away from it
    toward = bvx * hx + bvy * hy
    cvx, cvy = bvx, bvy
    if toward < 0.0 and a < -P.offset:
        cvx -= toward * hx
        cvy -= toward * hy
    if e > 1e-9:
        cvx += corr * ex / e
        cvy += corr * ey / e
    return cvx, cvy
