"""Start layouts and scripted drivers of the multi-robot env (referee: envs.tasks.referee).

:mod:`envs.ssl_soccer_v0` is the facade; this module holds what it is built from, each piece
testable on its own:

* layouts: :func:`sample_throw_in` (the section 5 throw-in: kicker, receivers, defenders)
  and :func:`sample_kickoff` (kick-off formation with jitter), drawing only from the
  generator they are given;
* scripted drivers, callables ``driver(world, row) -> RobotCommand`` (the
  :data:`envs.priors.Prior` signature) for the robots not under learning:
  :class:`ThrowInKicker` (circle the ball, then pass, after section 5 of the paper),
  :class:`Receiver` (face the ball, step into its path, dribble), :class:`Interceptor` (a
  defender that moves onto the ball-receiver line, keeping the rules' distance until the
  ball moves) and :class:`OpenPlayPlayer` (goalie / attacker / supporter roles by position).

Drivers are stateless: their command depends on the world they are handed alone, so an
episode is a function of the env's seed and the agents' actions.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from envs.field_config import FieldConfig
from envs.priors import sample_range
from envs.scene import home_poses
from envs.tasks.base import ROBOT_BALL_CLEARANCE_M
from firmware_model.config import KICK_POWER_MAX
from firmware_model.packet import KICK_ARM, RobotCommand
from host.world_state import BLUE, WorldArrays

__all__ = [
    "DriveGains",
    "Interceptor",
    "Layout",
    "OpenPlayPlayer",
    "Receiver",
    "ThrowInKicker",
    "ThrowInParams",
    "check_in_range",
    "kick_power_for_speed",
    "sample_kickoff",
    "sample_throw_in",
]

Range = float | tuple[float, float]

LAYOUT_CLEARANCE_M = 0.1
"""Gap kept between robot hulls, and between a hull and the field lines, in sampled layouts."""
MAX_LAYOUT_TRIES = 200
"""Rejection-sampling attempts per robot before a layout is declared impossible."""


def _unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


# ---------------------------------------------------------------------------------- layouts


@dataclass(frozen=True)
class Layout:
    """A start (or restart) state.

    Attributes:
        robot_poses: (n, 3) world ``(x, y, yaw)``, blue first.
        ball_pos: ball centre ``(x, y)``.
        receiver_row: the throw-in's intended receiver (``blue_1``); -1 for other layouts.
    """

    robot_poses: np.ndarray
    ball_pos: tuple[float, float]
    receiver_row: int = -1


@dataclass(frozen=True)
class ThrowInParams:
    """Start conditions of the throw-in; each range is sampled uniformly per episode.

    Attributes:
        ball_x_m: where along the touch line the ball lies.
        ball_inset_m: how far inside the touch line the ball's centre lies (0: on the line;
            the ball is in play until it is wholly over the line's outer edge).
        kicker_distance_m: kicker centre to ball centre (paper, Table 4: 119-189 mm).
        rotation_deg: the angle at the ball between kicker and intended receiver, the
            paper's rotation angle θ (Table 4: 130° and 160°; 180°: already aimed).
        receiver_distance_m: receivers' distance from the ball.
        defender_distance_m: defenders' distance from the ball; the lower bound keeps their
            hull outside the rules' 0.5 m.
        spread_deg: receivers and defenders lie within this angle of the inward normal of
            the touch line, seen from the ball.
    """

    ball_x_m: Range = (-3.5, 3.5)
    ball_inset_m: float = 0.0
    kicker_distance_m: Range = (0.119, 0.189)
    rotation_deg: Range = (90.0, 180.0)
    receiver_distance_m: Range = (1.5, 3.0)
    defender_distance_m: Range = (0.6, 2.5)
    spread_deg: float = 75.0

    LIMITS: ClassVar[dict[str, tuple[float, float, str]]] = {
        "ball_x_m": (-6.0, 6.0, "along the touch line; the field's own ends are checked too"),
        "ball_inset_m": (0.0, 1.0, "inside the touch line"),
        "kicker_distance_m": (ROBOT_BALL_CLEARANCE_M, 1.0, "the hull plus the ball at least"),
        "rotation_deg": (0.0, 180.0, "an angle at the ball"),
        "receiver_distance_m": (0.3, 6.0, "off the ball, on the field"),
        "defender_distance_m": (0.5, 6.0, "the rules' 0.5 m from the ball at least"),
        "spread_deg": (0.0, 90.0, "within the inward half-plane"),
    }
    """Physical range of every start keyword: ``(low, high, why)``, ends included."""

    def validate(self) -> None:
        """Raise ``ValueError`` for a malformed range or a value outside :attr:`LIMITS`
        (naming the keyword, the value and the range; checked at env construction)."""
        rng = np.random.default_rng(0)
        for name in (
            "ball_x_m",
            "kicker_distance_m",
            "rotation_deg",
            "receiver_distance_m",
            "defender_distance_m",
        ):
            sample_range(rng, getattr(self, name), name)
        low = self.defender_distance_m
        low = low[0] if isinstance(low, (tuple, list)) else low
        if float(low) < 0.5:
            raise ValueError(f"defender_distance_m must keep >= 0.5 m from the ball, got {low}")
        if not 0.0 < self.spread_deg <= 90.0:
            raise ValueError(f"spread_deg must be in (0, 90], got {self.spread_deg}")
        for name, (lo, hi, why) in self.LIMITS.items():
            check_in_range(name, getattr(self, name), lo, hi, why)


def check_in_range(name: str, value: Range, low: float, high: float, why: str = "") -> None:
    """Raise ``ValueError`` unless ``value`` (a number or both ends of a ``(low, high)``
    pair) lies in ``[low, high]``; the message names the keyword, the value and the range."""
    ends = value if isinstance(value, (tuple, list)) else (value,)
    if not all(isinstance(v, numbers.Real) and low <= float(v) <= high for v in ends):
        note = f" ({why})" if why else ""
        raise ValueError(f"{name}={value!r} is outside its range [{low}, {high}]{note}")


def sample_throw_in(
    rng: np.random.Generator,
    n_blue: int,
    n_yellow: int,
    field: FieldConfig,
    robot_radius_m: float,
    params: ThrowInParams,
) -> Layout:
    """A throw-in start: ball at a touch line, ``blue_0`` the kicker, ``blue_1..`` receivers,
    yellow the defenders.

    The touch line (+y or -y) is drawn with equal odds. Receivers stand
    ``receiver_distance_m`` from the ball inside the field, facing it; the kicker stands
    ``kicker_distance_m`` from the ball at the rotation angle θ from ``blue_1`` (the
    intended receiver), facing the ball (it may stand outside the line); defenders stand
    ``defender_distance_m`` from the ball inside the field, facing it. Hulls keep
    :data:`LAYOUT_CLEARANCE_M` from each other and from the field lines.

    Raises:
        ValueError: fewer than two blue robots.
        RuntimeError: no layout found in :data:`MAX_LAYOUT_TRIES` attempts per robot.
    """
    if n_blue < 2:
        raise ValueError(f"a throw-in needs a kicker and a receiver (n_blue >= 2), got {n_blue}")
    hl, hw = field.half_length_m, field.half_width_m
    side = 1.0 if rng.random() < 0.5 else -1.0
    bx = sample_range(rng, params.ball_x_m, "ball_x_m")
    ball = np.array([bx, side * (hw - params.ball_inset_m)])
    inward = -side * math.pi / 2.0
    spread = math.radians(params.spread_deg)
    margin = robot_radius_m + LAYOUT_CLEARANCE_M
    separation = 2.0 * robot_radius_m + LAYOUT_CLEARANCE_M
    n = n_blue + n_yellow
    poses = np.zeros((n, 3))
    placed: list[np.ndarray] = []

    def place(distance: Range, name: str) -> np.ndarray:
        for _ in range(MAX_LAYOUT_TRIES):
            d = sample_range(rng, distance, name)
            p = ball + d * _unit(inward + rng.uniform(-spread, spread))
            if abs(p[0]) > hl - margin or abs(p[1]) > hw - margin:
                continue
            if all(np.hypot(*(p - q)) >= separation for q in placed):
                placed.append(p)
                return p
        raise RuntimeError(f"no room for a robot at {name}={distance!r} (try a shorter range)")

    def facing_ball(row: int, p: np.ndarray) -> None:
        poses[row] = (p[0], p[1], math.atan2(ball[1] - p[1], ball[0] - p[0]))

    for row in range(1, n_blue):
        facing_ball(row, place(params.receiver_distance_m, "receiver_distance_m"))
    to_receiver = math.atan2(poses[1, 1] - ball[1], poses[1, 0] - ball[0])
    theta = math.radians(sample_range(rng, params.rotation_deg, "rotation_deg"))
    turn = 1.0 if rng.random() < 0.5 else -1.0
    r = sample_range(rng, params.kicker_distance_m, "kicker_distance_m")
    kicker = ball + r * _unit(to_receiver + turn * theta)
    placed.append(kicker)
    facing_ball(0, kicker)
    for row in range(n_blue, n):
        facing_ball(row, place(params.defender_distance_m, "defender_distance_m"))
    return Layout(robot_poses=poses, ball_pos=(float(ball[0]), float(ball[1])), receiver_row=1)


def sample_kickoff(
    rng: np.random.Generator,
    n_blue: int,
    n_yellow: int,
    field: FieldConfig,
    robot_radius_m: float,
    jitter_m: float,
    yaw_jitter_rad: float,
) -> Layout:
    """The kick-off formation (:func:`envs.scene.home_poses`) with uniform jitter.

    Each robot moves by up to ``jitter_m`` in x and y and turns by up to ``yaw_jitter_rad``,
    then is pushed back into its own half (blue: x < 0) and out of the centre circle, so
    that the layout stays a legal kick-off. The ball lies still on the centre spot.
    """
    n = n_blue + n_yellow
    poses = home_poses(n_blue, n_yellow, field).copy()
    poses[:, :2] += rng.uniform(-jitter_m, jitter_m, size=(n, 2))
    poses[:, 2] += rng.uniform(-yaw_jitter_rad, yaw_jitter_rad, size=n)
    own = np.where(np.arange(n) < n_blue, -1.0, 1.0)  # sign of x of the own half
    poses[:, 0] = own * np.maximum(own * poses[:, 0], robot_radius_m)
    lim_y = field.half_width_m - robot_radius_m
    poses[:, 1] = np.clip(poses[:, 1], -lim_y, lim_y)
    r_min = field.center_circle_radius_m + robot_radius_m
    d = np.hypot(poses[:, 0], poses[:, 1])
    inside = d < r_min
    poses[inside, :2] *= (r_min / d[inside])[:, None]
    poses[:, 2] = np.mod(poses[:, 2] + math.pi, 2.0 * math.pi) - math.pi
    return Layout(robot_poses=poses, ball_pos=(0.0, 0.0))


# ---------------------------------------------------------------------------------- drivers


@dataclass(frozen=True)
class DriveGains:
    """Proportional position and heading control of the scripted drivers.

    Attributes:
        position_gain: commanded speed per metre of position error, 1/s.
        max_speed_m_s: speed limit.
        heading_gain: commanded yaw rate per radian of heading error, 1/s.
        max_angular_speed_rad_s: yaw-rate limit.
    """

    position_gain: float = 3.0
    max_speed_m_s: float = 2.0
    heading_gain: float = 5.0
    max_angular_speed_rad_s: float = 8.0


def kick_power_for_speed(speed_m_s: float, max_speed_m_s: float) -> int:
    """The Table 2 kick power (1-255) of a straight kick of ``speed_m_s``."""
    return int(min(KICK_POWER_MAX, max(1, round(speed_m_s / max_speed_m_s * KICK_POWER_MAX))))


def drive_to(
    world: WorldArrays,
    row: int,
    target_xy: np.ndarray,
    face_xy: np.ndarray,
    gains: DriveGains,
    *,
    dribble: int = 0,
    kick_power: int = 0,
) -> RobotCommand:
    """Drive robot ``row`` towards ``target_xy`` while turning its front to ``face_xy``."""
    x, y, yaw = world.robots[row, :3]
    dx, dy = target_xy[0] - x, target_xy[1] - y
    c, s = math.cos(yaw), math.sin(yaw)
    vx = gains.position_gain * (c * dx + s * dy)
    vy = gains.position_gain * (-s * dx + c * dy)
    speed = math.hypot(vx, vy)
    if speed > gains.max_speed_m_s:
        vx, vy = vx * gains.max_speed_m_s / speed, vy * gains.max_speed_m_s / speed
    error = _wrap(math.atan2(face_xy[1] - y, face_xy[0] - x) - yaw)
    lim = gains.max_angular_speed_rad_s
    omega = min(lim, max(-lim, gains.heading_gain * error))
    return RobotCommand.from_si(
        int(world.robot_ids[row]),
        vx,
        vy,
        omega,
        dribble=dribble,
        kick_power=kick_power,
        kick_mode=int(KICK_ARM) if kick_power > 0 else 0,
    )


@dataclass(frozen=True)
class _Approach:
    """Circle the ball at ``radius_m`` facing it until behind it for ``aim_xy``, then drive
    through it with the kicker armed (after the paper's circle-and-pass, section 5).

    Attributes:
        radius_m: radius of the circle around the ball.
        align_rad: position and heading tolerance for the final approach.
        max_step_rad: the farthest the circling target leads the robot around the ball.
        kick_window_m: the final approach starts within ``radius_m + kick_window_m``.
        kick_speed_m_s: speed of the final approach through the ball.
        gains: position and heading control.
    """

    radius_m: float = 0.15
    align_rad: float = 0.12
    max_step_rad: float = 0.6
    kick_window_m: float = 0.1
    kick_speed_m_s: float = 0.6
    gains: DriveGains = DriveGains()

    def command(
        self, world: WorldArrays, row: int, aim_xy: np.ndarray, kick_power: int
    ) -> RobotCommand:
        ball = world.ball[:2]
        me = world.robots[row, :2]
        aim = math.atan2(aim_xy[1] - ball[1], aim_xy[0] - ball[0])
        rel = me - ball
        dist = math.hypot(*rel)
        bearing = math.atan2(rel[1], rel[0])  # of the robot, seen from the ball
        behind = aim + math.pi
        off = _wrap(behind - bearing)
        heading_err = abs(_wrap(aim - world.robots[row, 2]))
        if abs(off) < self.align_rad and heading_err < self.align_rad:
            if dist < self.radius_m + self.kick_window_m:
                target = ball + self.kick_speed_m_s / self.gains.position_gain * _unit(aim)
                return drive_to(world, row, target, aim_xy, self.gains, kick_power=kick_power)
        step = max(-self.max_step_rad, min(self.max_step_rad, off))
        target = ball + self.radius_m * _unit(bearing + step)
        return drive_to(world, row, target, ball, self.gains)


@dataclass(frozen=True)
class ThrowInKicker:
    """Takes the throw-in: circles the ball to face the receiver and passes.

    Attributes:
        receiver_row: the intended receiver.
        kick_power: Table 2 power of the pass (see :func:`kick_power_for_speed`).
        approach: the circling and kicking motion.
    """

    receiver_row: int
    kick_power: int
    approach: _Approach = _Approach()

    def __call__(self, world: WorldArrays, row: int) -> RobotCommand:
        return self.approach.command(
            world, row, world.robots[self.receiver_row, :2], self.kick_power
        )


def _on_ball_path(ball: np.ndarray, u: np.ndarray, me: np.ndarray) -> np.ndarray:
    """The point of the ball's path (from ``ball`` along the unit vector ``u``) nearest to
    ``me``, the ball itself when ``me`` is behind it."""
    return ball + u * max(0.0, float(np.dot(me - ball, u)))


@dataclass(frozen=True)
class Receiver:
    """Waits for a pass: faces the ball, steps into the path of a ball rolling towards it
    (faster than ``moving_m_s``), and spins the dribbler to trap it."""

    moving_m_s: float = 0.3
    dribble: int = 15
    gains: DriveGains = DriveGains()

    def __call__(self, world: WorldArrays, row: int) -> RobotCommand:
        ball, v = world.ball[:2], world.ball[3:5]
        me = world.robots[row, :2]
        target = me
        speed = math.hypot(*v)
        if speed > self.moving_m_s and float(np.dot(me - ball, v)) > 0.0:
            target = _on_ball_path(ball, v / speed, me)
        return drive_to(world, row, target, ball, self.gains, dribble=self.dribble)


@dataclass(frozen=True)
class Interceptor:
    """A throw-in defender: stands on the segment from the ball to the intended receiver,
    at the point closest to itself, but at least ``clearance_m`` from a ball that has not
    been played yet (slower than ``moving_m_s``), going around the ball (``max_step_rad``
    of arc at a time, ``detour_margin_m`` outside that circle) when the straight way would
    cut the circle; once the ball moves it steps into its path.
    """

    receiver_row: int
    clearance_m: float = 0.6
    moving_m_s: float = 0.5
    max_step_rad: float = 0.4
    detour_margin_m: float = 0.05
    gains: DriveGains = DriveGains()

    def __call__(self, world: WorldArrays, row: int) -> RobotCommand:
        ball, v = world.ball[:2], world.ball[3:5]
        me = world.robots[row, :2]
        speed = math.hypot(*v)
        if speed > self.moving_m_s:
            target = _on_ball_path(ball, v / speed, me)
            return drive_to(world, row, target, ball, self.gains)
        seg = world.robots[self.receiver_row, :2] - ball
        length = math.hypot(*seg)
        if length < 1e-9:
            return drive_to(world, row, me, ball, self.gains)
        t = float(np.dot(me - ball, seg)) / (length * length)
        t = min(1.0, max(t, self.clearance_m / length))
        target = ball + t * seg
        path = target - me
        # keep out of the clearance circle: when the straight path cuts it, go around it
        f = float(np.dot(ball - me, path)) / max(float(np.dot(path, path)), 1e-12)
        closest = me + min(1.0, max(0.0, f)) * path
        if math.hypot(*(closest - ball)) < self.clearance_m:
            bearing = math.atan2(me[1] - ball[1], me[0] - ball[0])
            goal = math.atan2(target[1] - ball[1], target[0] - ball[0])
            step = max(-self.max_step_rad, min(self.max_step_rad, _wrap(goal - bearing)))
            target = ball + (self.clearance_m + self.detour_margin_m) * _unit(bearing + step)
        return drive_to(world, row, target, ball, self.gains)


@dataclass(frozen=True)
class OpenPlayPlayer:
    """A scripted open-play team member; its role follows from the world each frame.

    * goalie: the team's first robot (index 0), when the team has two or more: stays
      ``goalie_offset_m`` in front of its goal line, tracking the ball's y within the posts;
    * attacker: the team's other robot closest to the ball: circles the ball to face the
      opponent goal and shoots;
    * supporter: everyone else: keeps its kick-off y and stays ``support_distance_m``
      behind the ball (towards its own goal), facing the ball.

    Attributes:
        half_length_m: half the field length (locates the goals).
        goal_half_width_m: half the goal's width.
        shot_power: Table 2 power of a shot.
        home_y: kick-off y per team (blue, yellow) and team index (from
            :func:`envs.scene.home_poses`).
        goalie_offset_m: goalie's distance in front of its goal line.
        support_distance_m: supporters' distance behind the ball.
        support_margin_m: supporters keep this far inside the goal lines.
        approach: the attacker's circling and kicking motion.
    """

    half_length_m: float
    goal_half_width_m: float
    shot_power: int
    home_y: tuple[tuple[float, ...], tuple[float, ...]]
    goalie_offset_m: float = 0.15
    support_distance_m: float = 1.0
    support_margin_m: float = 0.5
    approach: _Approach = _Approach()

    def __call__(self, world: WorldArrays, row: int) -> RobotCommand:
        team = world.robot_team[row]
        attack = 1.0 if team == BLUE else -1.0
        mates = np.flatnonzero(world.robot_team == team)
        index = int(np.flatnonzero(mates == row)[0])
        ball = world.ball[:2]
        hl = self.half_length_m
        if index == 0 and mates.size >= 2:
            y = min(self.goal_half_width_m, max(-self.goal_half_width_m, float(ball[1])))
            target = np.array([-attack * (hl - self.goalie_offset_m), y])
            return drive_to(world, row, target, ball, self.approach.gains)
        field_players = mates[1:] if mates.size >= 2 else mates
        d = np.hypot(*(world.robots[field_players, :2] - ball).T)
        if int(field_players[int(np.argmin(d))]) == row:
            goal = np.array([attack * hl, 0.0])
            return self.approach.command(world, row, goal, self.shot_power)
        lim = hl - self.support_margin_m
        x = float(np.clip(ball[0] - attack * self.support_distance_m, -lim, lim))
        home = self.home_y[int(team)]
        y = home[index] if index < len(home) else 0.0
        return drive_to(world, row, np.array([x, y]), ball, self.approach.gains)
