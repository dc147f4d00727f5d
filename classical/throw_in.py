"""The traditional throw-in: the baseline of the paper's Table 4.

The paper compares circle-and-pass with "the traditional RoboDragons' throw-in algorithm"
but does not describe it; it says only that the team had been using RRT path planning
([4], Bruce & Veloso 2002) and that the traditional robot strays farther from the ball
(Table 4: 194 and 277 mm at most, against 126 and 129 mm). **This module is our
reconstruction** of such a throw-in, the usual SSL set-piece approach:

1. GO: drive to the kick position K behind the ball on the pass line, ``standoff_m`` from
   the ball centre (``K = B - standoff * u``, ``u`` the unit vector from the ball to the
   receiver), along an ERRT path (:class:`classical.rrt.ERRT`) that keeps the robot's hull
   ``ball_clearance_m`` clear of the ball (and other robots ``robot_clearance_m`` clear),
   while turning the front to the pass direction ``u`` (P-controller on the heading
   error). The path is replanned when the kick position moves, when the path ahead is
   blocked, or when there is none; the follower is :class:`classical.path_follow.PathFollower`
   (trapezoidal speed from the robot limits).
2. When the robot is within ``position_tolerance_m`` of K, its front within
   ``align_angle_rad`` of ``u`` and its speed below ``settle_speed_m_s`` for
   ``aligned_frames`` consecutive frames (the same test as circle-and-pass's step 1),
   APPROACH: drive along ``u`` into the ball and kick, straight, normal mode
   (:class:`classical.set_piece.ApproachKick`, shared with circle-and-pass so that the two
   skills differ only in how they get behind the ball).

Both skills read the same latency-compensated state
(:class:`classical.set_piece.LatencyCompensator`) so that the comparison is fair.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from classical import set_piece as sp
from classical.field import BallConfig, FieldConfig
from classical.path_follow import PathFollower
from classical.rrt import (
    ERRT,
    ERRTConfig,
    Plan,
    field_bounds,
    path_is_clear,
    shrink_at,
    world_obstacles,
)
from classical.set_piece import (
    APPROACH,
    ApproachKick,
    CompensatedSkill,
    LatencyCompensator,
    to_robot_frame,
    unit_vector,
)
from classical.world_state import WorldArrays, wrap_angle
from firmware_model.config import FRAME_PERIOD_S, RobotConfig
from firmware_model.packet import RobotCommand

__all__ = ["GO", "TraditionalThrowIn"]

GO = "go"
"""Phase: drive to the kick position behind the ball."""


class TraditionalThrowIn(CompensatedSkill):
    """Our reconstruction of the traditional RoboDragons throw-in (see the module docstring).

    Args:
        standoff_m: distance of the kick position K from the ball centre.
        ball_clearance_m: clearance of the robot's hull from the ball while going to K.
        robot_clearance_m: clearance from other robots.
        position_tolerance_m: "at K".
        align_angle_rad: front within this of the pass direction.
        aligned_frames: consecutive frames both (and the speed test) must hold.
        settle_speed_m_s: speed below which the robot counts as settled at K.
        replan_distance_m: replan when K moved farther than this since the last plan.
        heading_gain, max_omega_rad_s, approach_speed_m_s, approach_acceleration_m_s2,
            lateral_gain, arrival_speed_m_s, kick_power: the heading servo and the approach
            (:class:`~classical.set_piece.ApproachKick`), as for
            :class:`~classical.circle_pass.CirclePass`; the defaults are the shared ones of
            :mod:`classical.set_piece`.
        planner: ERRT parameters.
        seed: seed of the planner's generator, re-created at every :meth:`reset` so that an
            episode's plans do not depend on earlier episodes.
        compensator: latency compensation of the tracked state (:class:`LatencyCompensator`):
            True a fresh default one, False none (the tracker's estimate as it is), or an
            instance.
        robot: robot configuration (limits, geometry, kicker).
        ball: ball configuration.
        field: field configuration (the planner's bounds).
    """

    def __init__(
        self,
        *,
        standoff_m: float = 0.16,
        ball_clearance_m: float = 0.02,
        robot_clearance_m: float = 0.05,
        position_tolerance_m: float = sp.POSITION_TOLERANCE_M,
        align_angle_rad: float = sp.ALIGN_ANGLE_RAD,
        aligned_frames: int = sp.ALIGNED_FRAMES,
        settle_speed_m_s: float = sp.SETTLE_SPEED_M_S,
        replan_distance_m: float = 0.02,
        heading_gain: float = sp.HEADING_GAIN,
        max_omega_rad_s: float = sp.MAX_OMEGA_RAD_S,
        approach_speed_m_s: float = sp.APPROACH_SPEED_M_S,
        approach_acceleration_m_s2: float | None = None,
        lateral_gain: float = sp.LATERAL_GAIN,
        arrival_speed_m_s: float = sp.ARRIVAL_SPEED_M_S,
        kick_power: int | None = None,
        planner: ERRTConfig | None = None,
        seed: int = 0,
        compensator: LatencyCompensator | bool = True,
        robot: RobotConfig | None = None,
        ball: BallConfig | None = None,
        field: FieldConfig | None = None,
    ) -> None:
        self.robot = robot or RobotConfig()
        self.ball = ball or BallConfig()
        self.field = field or FieldConfig()
        self.limits = self.robot.limits
        g = self.robot.geometry
        hull = g.radius_m + self.ball.radius_m + ball_clearance_m
        if not standoff_m > hull:
            raise ValueError(
                f"standoff_m must exceed robot radius + ball radius + ball_clearance_m "
                f"({hull:.3f} m), got {standoff_m}"
            )
        if aligned_frames < 1:
            raise ValueError("aligned_frames must be >= 1")
        self.standoff_m = float(standoff_m)
        self.ball_clearance_m = float(ball_clearance_m)
        self.robot_clearance_m = float(robot_clearance_m)
        self.position_tolerance_m = float(position_tolerance_m)
        self.align_angle_rad = float(align_angle_rad)
        self.aligned_frames = int(aligned_frames)
        self.settle_speed_m_s = float(settle_speed_m_s)
        self.replan_distance_m = float(replan_distance_m)
        self.heading_gain = float(heading_gain)
        self.max_omega_rad_s = float(max_omega_rad_s)
        self.approach = ApproachKick(
            approach_speed_m_s, approach_acceleration_m_s2, lateral_gain, heading_gain,
            max_omega_rad_s, arrival_speed_m_s, kick_power,
        )  # fmt: skip
        self.planner_config = planner or ERRTConfig(step_m=0.08)
        self.seed = int(seed)
        self.bounds = field_bounds(self.field, self.robot)
        self.follower = PathFollower(self.limits)
        self._begin(compensator)

    def reset(self, target: ArrayLike | None) -> None:
        """Start a new throw-in towards the receiver at ``target`` ((2,) m; None keeps the
        previous receiver)."""
        self._start(target, GO)
        self.planner = ERRT(np.random.default_rng(self.seed), self.planner_config)
        self.follower.reset()
        self.plan: Plan | None = None
        self.planned_goal: NDArray[np.float64] | None = None
        self.plans = 0

    def kick_position(self, ball: ArrayLike) -> NDArray[np.float64]:
        """K: ``standoff_m`` behind the ball on the line from the receiver through it."""
        assert self.target is not None
        b = np.asarray(ball, dtype=np.float64)[:2]
        return b - self.standoff_m * unit_vector(self.target - b)

    def _frame(self, world: WorldArrays, row: int) -> RobotCommand:
        assert self.target is not None
        robot_id = int(world.robot_ids[row])
        ball = world.ball[:2].astype(np.float64)
        pos = world.robots[row, :2].astype(np.float64)
        yaw = float(world.robots[row, 2])
        done = self._finished(world, robot_id, yaw)
        if done is not None:
            return done
        if self.phase == APPROACH:
            return self._approach(world, row, ball)

        u = unit_vector(self.target - ball)
        goal = self.kick_position(ball)
        heading_err = wrap_angle(math.atan2(u[1], u[0]) - yaw)
        at_goal = float(np.hypot(*(pos - goal))) <= self.position_tolerance_m
        slow = float(np.hypot(*world.robots[row, 3:5])) <= self.settle_speed_m_s
        aligned = abs(heading_err) <= self.align_angle_rad
        self.aligned_count = self.aligned_count + 1 if (at_goal and aligned and slow) else 0
        if self.aligned_count >= self.aligned_frames:
            self.phase = APPROACH
            self._approach_ball = ball.copy()
            return self._approach(world, row, ball)

        obstacles = world_obstacles(
            world,
            row,
            robot=self.robot,
            ball=self.ball,
            avoid_ball=True,
            robot_clearance_m=self.robot_clearance_m,
            ball_clearance_m=self.ball_clearance_m,
        )
        if self._needs_plan(pos, goal, obstacles):
            self.plan = self.planner.plan(pos, goal, obstacles, self.bounds)
            self.planned_goal = goal.copy()
            self.plans += 1
            self.follower.set_path(self.plan.waypoints)
        self.follower.previous = self.previous
        v = self.follower(world, row)
        omega = float(
            np.clip(self.heading_gain * heading_err, -self.max_omega_rad_s, self.max_omega_rad_s)
        )
        self.previous = v
        self.omega = omega
        vx, vy = to_robot_frame(v, yaw + 0.5 * omega * FRAME_PERIOD_S)
        return RobotCommand.from_si(robot_id, vx, vy, omega)

    def _needs_plan(
        self, pos: NDArray[np.float64], goal: NDArray[np.float64], obstacles: NDArray[np.float64]
    ) -> bool:
        if self.plan is None or self.planned_goal is None:
            return True
        if float(np.hypot(*(goal - self.planned_goal))) > self.replan_distance_m:
            return True
        ahead = self.follower.remaining(pos)
        return not path_is_clear(ahead, shrink_at(pos, obstacles))
