"""Following a point or a path: :func:`go_to` and :class:`PathFollower` turn a goal point
or a waypoint list (from :class:`classical.rrt.ERRT`) into a field-frame velocity under the
trapezoidal limits of :class:`~firmware_model.config.LimitsConfig`; :func:`limit_change`
is the per-frame ramp both (and the throw-in skills) use.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from classical.world_state import WorldArrays
from firmware_model.config import FRAME_PERIOD_S, LimitsConfig

__all__ = ["PathFollower", "go_to", "limit_change"]


def limit_change(
    desired: NDArray[np.float64], current: NDArray[np.float64], limits: LimitsConfig, fp: float
) -> NDArray[np.float64]:
    """Move the velocity ``current`` towards ``desired`` by at most ``fp`` seconds of the
    limits' acceleration (when the speed grows) or deceleration (when it shrinks)."""
    dv = desired - current
    n = float(np.hypot(*dv))
    speeding_up = float(np.hypot(*desired)) > float(np.hypot(*current))
    a = limits.max_acceleration_m_s2 if speeding_up else limits.max_deceleration_m_s2
    if n > a * fp:
        dv = dv * (a * fp / n)
    return current + dv


def go_to(
    world: WorldArrays,
    row: int,
    point: ArrayLike,
    *,
    limits: LimitsConfig | None = None,
    previous: ArrayLike | None = None,
    final_speed: float = 0.0,
    max_speed: float | None = None,
    position_gain: float = 5.0,
    profile_fraction: float = 0.8,
    fp: float = FRAME_PERIOD_S,
) -> NDArray[np.float64]:
    """Field-frame velocity that drives robot ``row`` straight to ``point``.

    The speed is a trapezoid: at most ``max_speed`` (default the limits' V_max), at most the
    speed from which ``profile_fraction`` of the maximum deceleration reaches
    ``final_speed`` at the point (``sqrt(v_f^2 + 2 * f * D_R * dist)``), and, when
    ``final_speed`` is 0, at most ``position_gain * dist`` so that the robot settles without
    chattering. The change from the present velocity is limited to one frame of A_R when
    speeding up, D_R when slowing down.

    Args:
        world: the tracker's world.
        row: the robot's row.
        point: (2,) target of the robot centre, m.
        limits: motion limits (default :class:`LimitsConfig`).
        previous: the velocity commanded last frame (field frame); when None the tracker's
            velocity of the robot is the present velocity.
        final_speed: speed to pass the point at, m/s.
        max_speed: cruise speed cap, m/s.
        position_gain: proportional gain near a stop, 1/s.
        profile_fraction: share of D_R the braking profile plans with (a margin for lag).
        fp: frame period, s.

    Returns:
        (2,) field-frame velocity, m/s.
    """
    lim = limits or LimitsConfig()
    pos = world.robots[row, :2]
    now = np.asarray(world.robots[row, 3:5] if previous is None else previous, dtype=np.float64)
    delta = np.asarray(point, dtype=np.float64) - pos
    dist = float(np.hypot(*delta))
    vmax = lim.max_speed_m_s if max_speed is None else min(max_speed, lim.max_speed_m_s)
    if dist < 1e-9:
        return limit_change(np.zeros(2), now, lim, fp)
    speed = min(
        vmax,
        math.sqrt(final_speed**2 + 2.0 * profile_fraction * lim.max_deceleration_m_s2 * dist),
    )
    if final_speed <= 0.0:
        speed = min(speed, position_gain * dist)
    return limit_change(delta / dist * speed, now, lim, fp)


class PathFollower:
    """Follows a waypoint path with trapezoidal speed limits (see :func:`go_to`).

    It steers for a look-ahead point on the current segment and moves on to the next
    waypoint once within ``waypoint_radius_m`` of it and no faster than that corner allows
    (plus 0.1 m/s), or once past it. The speed respects the braking distance to the final
    waypoint and to every corner ahead, where it may be at most ``corner_speed_m_s *
    cos(turn)`` (0 for turns of 90 degrees or more). It remembers its last command, which is
    the present velocity for the acceleration limit.

    Args:
        limits: motion limits (default :class:`LimitsConfig`).
        waypoint_radius_m: switching radius at intermediate waypoints.
        corner_speed_m_s: speed allowed through a straight-on waypoint.
        max_speed: cruise speed cap (None: the limits' V_max).
        position_gain: proportional gain near the final stop, 1/s.
        profile_fraction: share of D_R the braking profile plans with.
        lookahead_m: the follower steers for the point this far ahead of its foot on the
            current segment (pure pursuit), so that it returns to the segment after a
            corner instead of cutting across.
        lookahead_s: the look-ahead grows by this many seconds of the present speed.
    """

    def __init__(
        self,
        limits: LimitsConfig | None = None,
        *,
        waypoint_radius_m: float = 0.03,
        corner_speed_m_s: float = 1.0,
        max_speed: float | None = None,
        position_gain: float = 5.0,
        profile_fraction: float = 0.8,
        lookahead_m: float = 0.05,
        lookahead_s: float = 0.15,
    ) -> None:
        self.limits = limits or LimitsConfig()
        self.lookahead_m = float(lookahead_m)
        self.lookahead_s = float(lookahead_s)
        self.waypoint_radius_m = float(waypoint_radius_m)
        self.corner_speed_m_s = float(corner_speed_m_s)
        self.max_speed = max_speed
        self.position_gain = float(position_gain)
        self.profile_fraction = float(profile_fraction)
        self.waypoints = np.zeros((0, 2))
        self.index = 0
        self.previous: NDArray[np.float64] | None = None

    def reset(self) -> None:
        """Drop the path and the remembered command."""
        self.waypoints = np.zeros((0, 2))
        self.index = 0
        self.previous = None

    def set_path(self, waypoints: ArrayLike) -> None:
        """Follow ``waypoints`` (its first row is normally the robot's position)."""
        self.waypoints = np.asarray(waypoints, dtype=np.float64).reshape(-1, 2).copy()
        self.index = 1 if len(self.waypoints) > 1 else 0

    def remaining(self, position: ArrayLike) -> NDArray[np.float64]:
        """The path still ahead: ``position`` then the waypoints not yet reached."""
        p = np.asarray(position, dtype=np.float64).reshape(1, 2)
        return np.vstack([p, self.waypoints[self.index :]])

    def _corner_speed(self, j: int) -> float:
        """Speed allowed through waypoint ``j``: ``corner_speed * cos(turn)``, at least 0."""
        wp = self.waypoints
        if j <= 0 or j >= len(wp) - 1:
            return 0.0
        a_in, a_out = wp[j] - wp[j - 1], wp[j + 1] - wp[j]
        n = float(np.hypot(*a_in)) * float(np.hypot(*a_out))
        cos_turn = float(np.dot(a_in, a_out)) / n if n > 0.0 else 1.0
        return self.corner_speed_m_s * max(0.0, cos_turn)

    def __call__(self, world: WorldArrays, row: int) -> NDArray[np.float64]:
        """Field-frame velocity for this frame (zero, decelerating, without a path)."""
        lim = self.limits
        pos = world.robots[row, :2]
        now = self.previous if self.previous is not None else world.robots[row, 3:5].copy()
        if len(self.waypoints) == 0:
            out = limit_change(np.zeros(2), now, lim, FRAME_PERIOD_S)
            self.previous = out
            return out
        wp = self.waypoints
        last = len(wp) - 1
        speed_now = float(np.hypot(*now))
        while self.index < last:
            w = wp[self.index]
            to_w = w - pos
            seg = w - wp[self.index - 1] if self.index > 0 else to_w
            passed = float(np.dot(to_w, seg)) < 0.0
            near = float(np.hypot(*to_w)) < self.waypoint_radius_m
            slow = speed_now <= self._corner_speed(self.index) + 0.1
            if (near and slow) or passed:
                self.index += 1
            else:
                break
        target = wp[self.index]
        delta = target - pos
        dist = float(np.hypot(*delta))
        vmax = lim.max_speed_m_s
        if self.max_speed is not None:
            vmax = min(self.max_speed, vmax)
        brake = 2.0 * self.profile_fraction * lim.max_deceleration_m_s2
        cap = vmax
        run = dist
        for j in range(self.index, last + 1):
            if j == last:
                cap = min(cap, math.sqrt(brake * run), self.position_gain * run)
                break
            cap = min(cap, math.sqrt(self._corner_speed(j) ** 2 + brake * run))
            run += float(np.hypot(*(wp[j + 1] - wp[j])))
        aim = target
        if self.index > 0:  # pure pursuit: aim a look-ahead ahead of the foot on the segment
            a = wp[self.index - 1]
            ab = target - a
            len2 = float(np.dot(ab, ab))
            if len2 > 1e-12:
                look = max(self.lookahead_m, self.lookahead_s * speed_now)
                t = float(np.dot(pos - a, ab)) / len2 + look / math.sqrt(len2)
                aim = a + min(1.0, max(0.0, t)) * ab
        to_aim = aim - pos
        n_aim = float(np.hypot(*to_aim))
        desired = to_aim / n_aim * cap if n_aim > 1e-9 else np.zeros(2)
        out = limit_change(desired, np.asarray(now, dtype=np.float64), lim, FRAME_PERIOD_S)
        self.previous = out
        return out
