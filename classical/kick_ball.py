"""The ball of the dynamic kick (paper, section 4, Eq. (1)): where it is at a time ``T``.

With a constant deceleration ``D_B`` the ball's speed and travel at ``T`` are::

    V'_B = V_B - D_B T p,        B' = B + (V_B + V'_B) T / 2,        p = V_B / |V_B|

and with a switch speed the ball first slides (the two-phase model of
:class:`~classical.field.BallConfig`). The prediction is a tuple of *pieces*
``(t_start, s_start, v_start, decel)``, one per phase, the last one (decel 0) the ball at
rest; the functions here read it. Pure scalar maths, used by the planner
(:mod:`classical.kick_plan`) and the skill's intercept (:mod:`classical.dynamic_kick`).
"""

from __future__ import annotations

import math

__all__ = [
    "BallPieces",
    "ball_at",
    "ball_pieces",
    "first_time",
    "kick_heading",
    "ray_exit",
    "time_to_travel",
]

BallPieces = tuple[tuple[float, float, float, float], ...]
"""The ball's speed as pieces ``(t_start, s_start, v_start, decel)`` (see the module
docstring)."""


def ball_pieces(
    speed: float, decel: float, switch_speed: float | None, slide_decel: float
) -> BallPieces:
    """The ball's speed as pieces ``(t_start, s_start, v_start, decel)``; the last piece
    (decel 0) is the ball at rest."""
    pieces = []
    t = 0.0
    s = 0.0
    v = speed
    if switch_speed is not None and v > switch_speed:
        t_sw = (v - switch_speed) / slide_decel
        pieces.append((t, s, v, slide_decel))
        s += 0.5 * (v + switch_speed) * t_sw
        t += t_sw
        v = switch_speed
    pieces.append((t, s, v, decel))
    t_stop = v / decel
    pieces.append((t + t_stop, s + 0.5 * v * t_stop, 0.0, 0.0))
    return tuple(pieces)


def ball_at(pieces: BallPieces, T: float) -> tuple[float, float, float]:
    """``(travel, speed, dspeed/dT)`` of the ball at T (Eq. (1) piece by piece)."""
    for i in range(len(pieces) - 1, -1, -1):
        t0, s0, v0, dec = pieces[i]
        if T >= t0 or i == 0:
            tau = T - t0
            return s0 + v0 * tau - 0.5 * dec * tau * tau, v0 - dec * tau, -dec
    raise AssertionError("unreachable")


def first_time(pieces: BallPieces, alpha: float, k: float, c: float) -> float:
    """Smallest ``T >= 0`` with ``alpha * vf(T) + k * T >= c`` (vf piecewise linear)."""
    n = len(pieces)
    for i in range(n):
        t0, _, v0, dec = pieces[i]
        t1 = pieces[i + 1][0] if i + 1 < n else math.inf
        # g(T) = alpha * (v0 - dec (T - t0)) + k T, linear on [t0, t1]
        g0 = alpha * v0 + k * t0
        if g0 >= c:
            return t0
        slope = k - alpha * dec
        if slope > 0.0:
            t = t0 + (c - g0) / slope
            if t <= t1:
                return t
    return math.inf


def time_to_travel(pieces: BallPieces, s: float) -> float:
    """When the ball has travelled ``s`` (inf if it stops before)."""
    if s <= 0.0:
        return 0.0
    for i in range(len(pieces) - 1):
        t0, s0, v0, dec = pieces[i]
        if s <= pieces[i + 1][1]:
            ds = s - s0
            if dec == 0.0:
                return t0 + ds / v0
            disc = max(0.0, v0 * v0 - 2.0 * dec * ds)
            return t0 + (v0 - math.sqrt(disc)) / dec
    return math.inf


def ray_exit(x: float, y: float, px: float, py: float, hl: float, hw: float) -> float:
    """Distance along (px, py) from (x, y) to the field's border (0 if outside)."""
    s = math.inf
    if px > 0.0:
        s = min(s, (hl - x) / px)
    elif px < 0.0:
        s = min(s, (-hl - x) / px)
    if py > 0.0:
        s = min(s, (hw - y) / py)
    elif py < 0.0:
        s = min(s, (-hw - y) / py)
    return max(s, 0.0)


def kick_heading(
    bx: float,
    by: float,
    gx: float,
    gy: float,
    vx: float,
    vy: float,
    kick_speed: float,
) -> float:
    """Heading whose kick, plus the robot velocity (vx, vy), leaves from (bx, by) towards G:
    ``θ = γ - asin(V_R . n / s)`` (``γ`` the bearing of G, ``n`` its normal, ``s`` the kick
    speed; ``γ`` itself when ``kick_speed <= 0``)."""
    gam = math.atan2(gy - by, gx - bx)
    if kick_speed <= 0.0:
        return gam
    c = (-math.sin(gam) * vx + math.cos(gam) * vy) / kick_speed
    c = min(max(c, -0.99), 0.99)
    return gam - math.asin(c)
