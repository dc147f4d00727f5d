"""The host's Soccer module (Fig. 6): strategy, roles and one command per robot each frame.

Every frame :meth:`Soccer.step` takes the tracker's world and the referee's
:class:`~host.referee.Strategy` (no referee: :attr:`SoccerConfig.default_strategy`,
NORMAL_PLAY unless configured), assigns a role to each of our robots and returns one
:class:`~firmware_model.packet.RobotCommand` per robot of ours in the world (ascending id).

**Roles** (:func:`assign_roles`, deterministic; ties go to the lower id):

* ``goalie``: the robot whose id is the goalkeeper's (:attr:`SoccerConfig.goalie_id` when
  set, else the referee's ``goalkeeper`` of our team; none when that robot is absent);
* ``kicker``: for our restarts (FREE_KICK_OURS, KICKOFF_OURS, PENALTY_OURS,
  BALL_PLACEMENT_OURS: the placer) and normal play, the other robot nearest to the ball;
* ``receiver``: for FREE_KICK_OURS and KICKOFF_OURS, the next nearest to the ball;
* ``defender``: of the rest, the :attr:`SoccerConfig.n_defenders` nearest to our goal;
* ``supporter``: everyone else.

Roles are latched when the strategy changes (a set piece keeps its kicker and receiver);
in normal play the kicker is re-chosen every frame with a hysteresis of
:attr:`SoccerConfig.kicker_hysteresis_m` (the current kicker keeps the ball unless another
robot is that much nearer).

**Behaviour per strategy** (what is not listed stands still):

* HALT: every robot a zero command (zero velocity, no kick, no dribbler), still sent every
  frame so the firmware's watchdog never trips.
* STOP, and the restarts of the other team (FREE_KICK_THEIRS, KICKOFF_THEIRS,
  PENALTY_THEIRS): every robot goes to its role's position moved out of a
  :attr:`SoccerConfig.stop_radius_m` (0.6 m) circle about the ball, at most
  :attr:`SoccerConfig.stop_speed_m_s` (1.2 m/s, under the rules' 1.5 m/s), facing the ball,
  the ball an obstacle of that radius. Under KICKOFF_THEIRS the positions are the kick-off
  formation's (our half, outside the centre circle); under PENALTY_THEIRS the goalie stands
  on our goal line between the ball and the goal's centre and everyone else
  :data:`PENALTY_BEHIND_M` + 0.1 m behind the ball.
* BALL_PLACEMENT_OURS (with the referee's designated position): the placer
  (:class:`BallPlacer`) takes the ball on its dribbler and carries it to the position, at
  most :attr:`SoccerConfig.placement_speed_m_s`, until it lies within a third of
  :attr:`SoccerConfig.placement_tolerance_m` (the rules' 0.15 m), then releases it and backs
  off 0.25 m; the others as under BALL_PLACEMENT_THEIRS.
* BALL_PLACEMENT_THEIRS: as STOP, and every robot keeps
  :attr:`SoccerConfig.placement_line_m` (0.6 m) off the segment from the ball to the
  designated position (a robot inside leaves it by the nearest way; the others plan around
  it). A placement without a designated position is played as STOP.
* FREE_KICK_OURS (throw-ins, corners, free kicks): the kicker runs the skill of
  ``skills["free_kick"]`` (``circle_pass``) towards the receiver's point, the receiver's
  position when the set piece began (with a residual policy, :class:`ResidualSkill`, the
  prior plus the policy's residual); the receiver stands at that point turning its front to
  the ball with the dribbler at 8 (what CirclePass-v0's receiver does); the others as in
  STOP. Once the ball has moved :attr:`SoccerConfig.in_play_m` from where it lay, the kick is
  taken: the kicker stops and the receiver keeps receiving for
  :attr:`SoccerConfig.after_kick_s`, or until the ball is nearly still, and then the team
  plays NORMAL_PLAY (the referee never says when a free kick was taken).
* KICKOFF_OURS: formation positions in our half outside the centre circle; the kicker
  behind the ball, the receiver at its point; after the referee's NORMAL_START the kicker
  passes to the receiver as in our free kick (the classical ``skills["free_kick"]``; a
  residual policy was trained on throw-ins only), and after the kick as there.
* After our restart's kick (free kick, kick-off, penalty) its kicker is not given the
  kicker role again until another robot has come :data:`DOUBLE_TOUCH_M` near the ball (the
  rules' double touch).
* PENALTY_OURS: the kicker waits behind the ball, the others :data:`PENALTY_BEHIND_M` + 0.1 m
  behind it (the goalie in our goal); after NORMAL_START the kicker plays
  ``skills["attack"]`` at a point inside the post away from the other team's robot nearest
  the goal's centre (their goalie).
* The referee's command stays after a restart is taken: once the ball has moved
  :attr:`SoccerConfig.in_play_m` from where it lay (at NORMAL_START for kick-offs and
  penalties; for FREE_KICK_THEIRS from where it lay when the command came) the team plays
  NORMAL_PLAY.
* NORMAL_PLAY: the kicker plays ``skills["attack"]`` (``dynamic_kick``) at the centre of the
  opponent goal; the goalie holds the goal line between the ball and the goal centre; the
  defenders stand between the ball and our goal outside the defense area; the supporters
  hold formation points.
* TIMEOUT: every robot commanded to zero velocity.

**Paths**: a straight line to the target when it is clear of the other robots (and of the
ball's circle where it must be avoided), else the farthest waypoint it sees clear of an
ERRT plan (:class:`classical.rrt.ERRT`), a plan kept while its goal stays put for up to
half a second and at most :data:`PLANS_PER_FRAME` new plans a frame over the team (ERRT in
Python is ~15 ms a plan); the speed follows :func:`classical.path_follow.go_to`'s
trapezoid under the robot's limits and the strategy's speed cap.

Which attack direction: blue attacks +x, yellow -x (the observation's convention); a referee
message with ``blue_team_on_positive_half`` set to True flips it, for the goals, the role
positions (turned with the field) and a residual policy's observation: the policy observes
the field turned by pi (:func:`rotated_world`), as its team attacked in training, and its
robot-frame commands need no turning back (``tests/host/test_soccer_sides.py``: a turned field
with the sides swapped gives the same commands).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from classical.field import BallConfig, FieldConfig
from classical.path_follow import go_to
from classical.registry import SKILLS
from classical.rrt import ERRT, field_bounds, segment_is_clear, world_obstacles
from classical.set_piece import to_robot_frame
from firmware_model.config import RobotConfig
from firmware_model.packet import RobotCommand
from host.action import ActionConfig, action_to_command, command_to_action
from host.observation import ObservationSpec, build_observations
from host.referee import Command, RefereeState, Strategy, Team
from host.world_state import BLUE, YELLOW, WorldArrays

__all__ = [
    "ResidualSkill",
    "Role",
    "Soccer",
    "SoccerConfig",
    "assign_roles",
    "rotated_world",
]


def _outside_all(goal: np.ndarray, obstacles: np.ndarray, margin: float = 0.01) -> np.ndarray:
    """``goal`` pushed radially out of each obstacle circle ``(x, y, r)`` that holds it (in
    order; one pass): a goal inside an obstacle has no plan, and ERRT spends its whole
    budget (~13 ms in Python) proving it."""
    g = np.asarray(goal, dtype=np.float64).copy()
    for x, y, r in obstacles:
        d = g - (x, y)
        n = float(np.hypot(*d))
        if n < r + margin:
            u = d / n if n > 1e-9 else np.array([1.0, 0.0])
            g = np.array([x, y]) + u * (r + margin)
    return g


REPLAN_GOAL_M = 0.1
"""A robot's path plan is kept while its goal moves less than this (m)."""
REPLAN_FRAMES = 30
"""... and for at most this many frames (0.5 s), then drawn anew."""
PLANS_PER_FRAME = 1
"""ERRT plans drawn per frame over the whole team (one is ~15 ms in Python on this machine:
``dragons bench --only host``); the others follow their kept plans."""


class Role(enum.Enum):
    GOALIE = "goalie"
    KICKER = "kicker"
    RECEIVER = "receiver"
    DEFENDER = "defender"
    SUPPORTER = "supporter"


_OUR_RESTARTS = (Strategy.FREE_KICK_OURS, Strategy.KICKOFF_OURS, Strategy.PENALTY_OURS,
                 Strategy.BALL_PLACEMENT_OURS)  # fmt: skip
_WITH_RECEIVER = (Strategy.FREE_KICK_OURS, Strategy.KICKOFF_OURS)
_KEEP_OUT = (
    Strategy.STOP,
    Strategy.FREE_KICK_THEIRS,
    Strategy.KICKOFF_THEIRS,
    Strategy.PENALTY_THEIRS,
)
_PLACEMENT = (Strategy.BALL_PLACEMENT_OURS, Strategy.BALL_PLACEMENT_THEIRS)
_AFTER_START = (Strategy.KICKOFF_OURS, Strategy.KICKOFF_THEIRS, Strategy.PENALTY_OURS,
                Strategy.PENALTY_THEIRS)  # fmt: skip
_IN_PLAY_AFTER_MOVE = (Strategy.KICKOFF_THEIRS, Strategy.PENALTY_OURS, Strategy.PENALTY_THEIRS,
                       Strategy.FREE_KICK_THEIRS)  # fmt: skip
DOUBLE_TOUCH_M = 0.14
"""After our restart's kick its kicker may not play the ball again until another robot has
come this close to the ball (centre to centre: a touch, about the robot's and ball's radii
and 3 cm)."""
PENALTY_BEHIND_M = 0.4
"""Under a penalty every robot but the kicker and the defending goalie stays this far behind
the ball (rules 2015: 0.4 m; ours keep 0.1 m more)."""


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """The distance from point ``p`` to the segment ``a``-``b``."""
    return float(np.hypot(*(p - closest_on_segment(p, a, b))))


def closest_on_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = b - a
    n2 = float(d @ d)
    s = 0.0 if n2 < 1e-12 else min(1.0, max(0.0, float((p - a) @ d) / n2))
    return a + s * d


def outside_segment(p: np.ndarray, a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
    """``p`` moved out of the stadium of ``radius`` about the segment ``a``-``b``: away from
    its nearest point on the segment (sideways, or beyond an end)."""
    c = closest_on_segment(p, a, b)
    d = p - c
    n = float(np.hypot(*d))
    if n >= radius:
        return p
    if n > 1e-6:
        u = d / n
    else:  # on the segment: step to its left
        t = b - a
        t = t / max(1e-9, float(np.hypot(*t)))
        u = np.array([-t[1], t[0]])
    return c + u * radius


def segment_obstacles(a: np.ndarray, b: np.ndarray, radius: float) -> np.ndarray:
    """Circles ``(x, y, r)`` that cover the stadium of ``radius`` about ``a``-``b`` (for
    the planner, whose obstacles are circles)."""
    length = float(np.hypot(*(b - a)))
    n = max(1, math.ceil(length / (0.5 * radius)))
    pts = a + np.linspace(0.0, 1.0, n + 1)[:, None] * (b - a)
    return np.column_stack([pts, np.full(len(pts), radius)])


@dataclass(frozen=True)
class SoccerConfig:
    """What the Soccer module plays with.

    Attributes:
        team: our colour.
        default_strategy: the strategy without a referee.
        goalie_id: our goalkeeper's id; None: the referee's (no goalie without a referee).
        n_defenders: robots given the defender role after goalie, kicker and receiver.
        skills: role -> classical skill name (:data:`classical.registry.SKILLS`):
            ``"free_kick"`` (our free kick's kicker) and ``"attack"`` (normal play,
            kick-off and penalty kicker).
        stop_radius_m: robots keep their targets this far from the ball under STOP (the
            rules ask 0.5 m).
        stop_speed_m_s: the speed cap under STOP (the rules ask below 1.5 m/s).
        max_speed_m_s: the speed cap of positioning moves otherwise.
        in_play_m: the ball this far from its place ends our free kick's approach.
        after_kick_s: how long the receiver keeps receiving after the kick.
        kicker_hysteresis_m: see the module docstring (normal play).
        heading_gain: proportional gain turning the front to the ball, 1/s.
        max_omega_rad_s: angular speed cap of positioning moves.
        receiver_dribble: the receiver's dribbler level (0-15).
        plan_paths: avoid obstacles with ERRT (False: straight lines only).
        seed: the ERRT planner's seed.
        placement_tolerance_m: our ball placement is done when the ball lies this close
            to the designated position (the rules' 0.15 m); the placer aims at a third of it.
        placement_speed_m_s: the placer's speed cap while it carries the ball.
        placement_line_m: under ball placement our other robots (all of them under the
            other team's) keep this far from the segment ball -> designated position (the
            rules ask 0.5 m).
    """

    team: Team = Team.BLUE
    default_strategy: Strategy = Strategy.NORMAL_PLAY
    goalie_id: int | None = None
    n_defenders: int = 2
    skills: dict[str, str] = field(
        default_factory=lambda: {"free_kick": "circle_pass", "attack": "dynamic_kick"}
    )
    stop_radius_m: float = 0.6
    stop_speed_m_s: float = 1.2
    max_speed_m_s: float = 2.0
    in_play_m: float = 0.05
    after_kick_s: float = 3.0
    kicker_hysteresis_m: float = 0.3
    heading_gain: float = 4.0
    max_omega_rad_s: float = 4.0
    receiver_dribble: int = 8
    plan_paths: bool = True
    seed: int = 0
    placement_tolerance_m: float = 0.15
    placement_speed_m_s: float = 0.6
    placement_line_m: float = 0.6

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "team", Team(self.team) if isinstance(self.team, str) else self.team
        )
        for key in ("free_kick", "attack"):
            name = self.skills.get(key)
            if name not in SKILLS:
                raise ValueError(f"skills[{key!r}] must be one of {sorted(SKILLS)}, got {name!r}")
        if not self.stop_speed_m_s < 1.5:
            raise ValueError(f"stop_speed_m_s must be below 1.5 m/s, got {self.stop_speed_m_s}")
        if not self.stop_radius_m >= 0.5:
            raise ValueError(f"stop_radius_m must be at least 0.5 m, got {self.stop_radius_m}")
        if not self.placement_line_m >= 0.5:
            raise ValueError(
                f"placement_line_m must be at least 0.5 m, got {self.placement_line_m}"
            )
        if not 0.0 < self.placement_tolerance_m <= 0.15:
            raise ValueError(
                f"placement_tolerance_m must lie in (0, 0.15] m, got {self.placement_tolerance_m}"
            )
        if not 0.0 < self.placement_speed_m_s < 1.5:
            raise ValueError(
                f"placement_speed_m_s must lie in (0, 1.5) m/s, got {self.placement_speed_m_s}"
            )


def assign_roles(
    world: WorldArrays,
    rows: list[int],
    strategy: Strategy,
    goalie_id: int | None,
    own_goal: np.ndarray,
    n_defenders: int,
    kicker: int | None = None,
    hysteresis_m: float = 0.0,
    barred: int | None = None,
) -> dict[int, Role]:
    """Row -> role for our robots' ``rows`` (module docstring: Roles).

    Args:
        kicker: the current kicker's row, kept unless another robot is ``hysteresis_m``
            nearer to the ball.
        barred: a row that may not be the kicker while another robot can (the kicker of
            our restart before another robot touched the ball: the double touch).
    """
    ids = world.robot_ids
    ball = world.ball[:2]
    out: dict[int, Role] = {}
    free = sorted(rows, key=lambda r: int(ids[r]))
    for r in free:
        if goalie_id is not None and int(ids[r]) == goalie_id:
            out[r] = Role.GOALIE
    free = [r for r in free if r not in out]

    def to_ball(r: int) -> tuple[float, int]:
        return (float(np.hypot(*(world.robots[r, :2] - ball))), int(ids[r]))

    if free and (strategy in _OUR_RESTARTS or strategy is Strategy.NORMAL_PLAY):
        allowed = [r for r in free if r != barred] or free
        best = min(allowed, key=to_ball)
        if kicker in allowed and to_ball(kicker)[0] <= to_ball(best)[0] + hysteresis_m:
            best = kicker
        out[best] = Role.KICKER
        free.remove(best)
        if free and strategy in _WITH_RECEIVER:
            rec = min(free, key=to_ball)
            out[rec] = Role.RECEIVER
            free.remove(rec)
    free.sort(key=lambda r: (float(np.hypot(*(world.robots[r, :2] - own_goal))), int(ids[r])))
    for k, r in enumerate(free):
        out[r] = Role.DEFENDER if k < n_defenders else Role.SUPPORTER
    return out


def rotated_world(world: WorldArrays) -> WorldArrays:
    """``world`` turned by pi about the field's centre: positions and ground velocities
    negated, yaws turned by pi (wrapped to [-pi, pi)), heights and rates kept. What a team
    that plays towards -x sees in the frame of one playing towards +x; anything in a robot's
    own frame (its commands, the ego-frame observation entries) is unchanged by it."""
    robots = world.robots.copy()
    robots[:, [0, 1, 3, 4]] *= -1.0
    robots[:, 2] = np.mod(robots[:, 2] + 2.0 * math.pi, 2.0 * math.pi) - math.pi
    ball = np.asarray(world.ball, dtype=np.float64).copy()
    ball[[0, 1, 3, 4]] *= -1.0
    return WorldArrays(world.t, ball, world.ball_visible, world.robot_ids, world.robot_team,
                       robots, world.robot_visible)  # fmt: skip


class ResidualSkill:
    """A classical prior plus an exported residual policy, as the skill env ran it.

    The observation is :func:`host.observation.build_observations` of the kicker in a world
    of the kicker and its receiver (CirclePass-v0's: ``n_team=1``, ``n_opp=0``, the prior
    block), the target the receiver's point, the prior's block its command as an action
    (:func:`host.action.command_to_action`); the command sent is
    ``action_to_command(prior_action + residual_scale * action)`` (``envs.priors``' rule,
    written here again since the host may not import ``envs``), and the prior hears the
    command sent where it differs from its own (its ``sent`` hook).

    Raises:
        host.policy_runtime.PolicyMismatch: the policy's metadata does not fit.
    """

    def __init__(
        self, policy: Any, prior_name: str, field_config: FieldConfig, action: ActionConfig
    ) -> None:
        self.policy = policy
        self.prior_name = prior_name
        self.prior = SKILLS[prior_name]()
        self.action = action
        self.spec = ObservationSpec(
            n_team=1,
            n_opp=0,
            prior=True,
            half_length_m=field_config.half_length_m,
            half_width_m=field_config.half_width_m,
        )
        self.scale = np.asarray(policy.residual_scale, dtype=np.float64)
        policy.check(self.spec.blocks, prior_name, self.scale)
        self.calls = 0

    def reset(self, target: np.ndarray | None) -> None:
        self.prior.reset(target)
        self._target = None if target is None else np.asarray(target, dtype=np.float64)

    def command(
        self, world: WorldArrays, row: int, partner: int | None, rotate: bool = False
    ) -> RobotCommand:
        """The kicker's command; ``rotate``: our team attacks the other way than the
        observation's convention (the referee's ``blue_team_on_positive_half``), so the
        policy observes the field turned by pi (:func:`rotated_world`): the field it was
        trained on. Commands are in the robot's own frame, which the turn leaves as it is."""
        cmd = self.prior(world, row)
        if partner is None or self._target is None:
            return cmd
        prior_action = command_to_action(cmd, self.action)
        sub = [row, partner]
        w = WorldArrays(
            world.t,
            world.ball,
            world.ball_visible,
            world.robot_ids[sub],
            world.robot_team[sub],
            world.robots[sub],
            world.robot_visible[sub],
        )
        target = self._target
        if rotate:
            w, target = rotated_world(w), -target
        obs = build_observations(w, np.array([0]), self.spec, target[None], prior_action[None])
        residual = np.asarray(self.policy.act(obs[0]), dtype=np.float64)
        self.calls += 1
        out = action_to_command(
            prior_action + self.scale * residual, int(world.robot_ids[row]), self.action
        )
        if out != cmd:
            sent = getattr(self.prior, "sent", None)
            if sent is not None:
                sent(out)
        return out


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class BallPlacer:
    """Our ball placement's placer: carries the ball on its dribbler to the designated
    position (module docstring: BALL_PLACEMENT_OURS).

    Phases (:attr:`phase`): ``approach`` (to a point behind the ball on the line from the
    designated position, the ball an obstacle, facing it), ``grab`` (forward onto the ball,
    dribbler at full speed), ``carry`` (the robot's centre to the point one held-ball
    distance short of the designated position, facing it, at the placement speed cap; back
    to ``approach`` when the ball is lost), ``release`` (dribbler off, standing, while the
    roller runs down) and ``clear`` (straight back from the ball, then holding 0.25 m from
    it). A ball already within a third of the tolerance is left where it is (``clear``)."""

    GRAB_M = 0.12  # approach point: this much behind the held-ball distance
    RELEASE_S = 0.4
    CLEAR_M = 0.25

    def __init__(self, soccer: Soccer) -> None:
        self.soccer = soccer
        self.robot = soccer.robot
        self.held_m = self.robot.geometry.front_distance_m + BallConfig().radius_m
        self.reset(None)

    def reset(self, destination: np.ndarray | None) -> None:
        self.destination = None if destination is None else np.asarray(destination, float)
        self.phase = "approach"
        self._since = 0.0

    def _to(self, phase: str, t: float) -> None:
        self.phase, self._since = phase, t

    def command(self, world: WorldArrays, row: int) -> RobotCommand:
        sc, cfg = self.soccer, self.soccer.config
        pos, yaw = world.robots[row, :2], float(world.robots[row, 2])
        ball, dest, t = world.ball[:2], self.destination, float(world.t)
        to_ball = ball - pos
        d_ball = float(np.hypot(*to_ball))
        if self.phase not in ("release", "clear") and float(np.hypot(*(ball - dest))) < (
            cfg.placement_tolerance_m / 3
        ):
            self._to("release" if d_ball < self.held_m + 0.05 else "clear", t)
        line = dest - ball
        n_line = float(np.hypot(*line))
        u = line / n_line if n_line > 1e-3 else to_ball / max(1e-6, d_ball)
        if self.phase == "approach":
            behind = ball - u * (self.held_m + self.GRAB_M)
            facing = abs(_wrap(math.atan2(u[1], u[0]) - yaw)) < 0.15
            if float(np.hypot(*(pos - behind))) < 0.04 and facing:
                self._to("grab", t)
            else:
                return sc._move(world, row, behind, cfg.stop_speed_m_s, self.held_m + 0.06,
                                face=ball)  # fmt: skip
        if self.phase == "grab":
            if d_ball > self.held_m + self.GRAB_M + 0.15:
                self._to("approach", t)
                return sc._move(world, row, ball - u * (self.held_m + self.GRAB_M),
                                cfg.stop_speed_m_s, self.held_m + 0.06, face=ball)  # fmt: skip
            if d_ball < self.held_m + 0.015:
                self._to("carry", t)
            else:
                return self._drive(world, row, to_ball / max(1e-6, d_ball) * 0.3, ball, 15)
        if self.phase == "carry":
            if d_ball > self.held_m + 0.08:
                self._to("approach", t)
                return self._drive(world, row, np.zeros(2), ball, 0)
            aim = dest - (dest - pos) / max(1e-6, float(np.hypot(*(dest - pos)))) * self.held_m
            if float(np.hypot(*(ball - dest))) < cfg.placement_tolerance_m / 3:
                self._to("release", t)
            else:
                return sc._move(world, row, aim, cfg.placement_speed_m_s, None, dribble=15,
                                face=dest, avoid=False)  # fmt: skip
        if self.phase == "release":
            if t - self._since >= self.RELEASE_S:
                self._to("clear", t)
            else:
                return self._drive(world, row, np.zeros(2), ball, 0)
        # clear: back off from the ball along the line from it to us, then hold there
        away = -to_ball / max(1e-6, d_ball)
        return sc._move(world, row, ball + away * self.CLEAR_M, 0.5, None, face=ball,
                        avoid=False)  # fmt: skip

    def _drive(self, world: WorldArrays, row: int, v: np.ndarray, face: np.ndarray,
               dribble: int) -> RobotCommand:  # fmt: skip
        sc = self.soccer
        omega = sc._face(world, row, face)
        vx, vy = to_robot_frame(v, float(world.robots[row, 2]) + 0.5 * omega * sc.dt)
        sc._previous[int(world.robot_ids[row])] = np.asarray(v, dtype=np.float64)
        return RobotCommand.from_si(int(world.robot_ids[row]), vx, vy, omega, dribble=dribble)


class Soccer:
    """Strategy -> roles -> commands, once a frame (module docstring).

    Args:
        config: the configuration.
        field_config: the field (SSL 2015 9 m x 6 m by default).
        robot: the robot (limits, radius).
        policy: an exported residual policy for our free kick's kicker
            (:func:`host.policy_runtime.load_exported`), or None.
        frame_dt: the frame period, s.

    Attributes:
        strategy: this frame's strategy (after a free kick was taken: NORMAL_PLAY).
        roles: row -> role of the last frame.
        paths: our robot id -> its planned path of the last frame, ``[x0, y0, x1, y1,
            ...]`` from the robot to its goal (through the ERRT plan's waypoints when it
            follows one; robots that play a skill have none), for the View module.
        skill_names: the skill per role key (:meth:`set_skill`).
        timing: seconds spent in the last frame's policy inference.
    """

    def __init__(
        self,
        config: SoccerConfig | None = None,
        field_config: FieldConfig | None = None,
        robot: RobotConfig | None = None,
        policy: Any | None = None,
        frame_dt: float = 1.0 / 60.0,
        clock: Callable[[], float] | None = None,
    ) -> None:
        import time

        self.config = cfg = config or SoccerConfig()
        self.field = field_config or FieldConfig()
        self.robot = robot or RobotConfig()
        self.dt = frame_dt
        self._clock = clock or time.perf_counter
        self.team_code = BLUE if cfg.team is Team.BLUE else YELLOW
        self.action = ActionConfig()
        self.residual = (
            None
            if policy is None
            else ResidualSkill(policy, cfg.skills["free_kick"], self.field, self.action)
        )
        self._free_kick = self.residual or SKILLS[cfg.skills["free_kick"]]()
        self._kickoff_pass = SKILLS[cfg.skills["free_kick"]]()  # classical: the residual
        # was trained on throw-ins
        self._barred: int | None = None  # our restart's kicker, until another robot touches
        self._attack = SKILLS[cfg.skills["attack"]]()
        self._planner = ERRT(np.random.default_rng(cfg.seed))
        self._bounds = field_bounds(self.field, self.robot)
        self.strategy: Strategy | None = None
        self._raw: Strategy | None = None
        self.roles: dict[int, Role] = {}
        self._ids_roles: dict[int, Role] = {}
        self._previous: dict[int, np.ndarray] = {}
        self._plans: dict[int, tuple[np.ndarray, np.ndarray, int]] = {}  # goal, waypoints, frame
        self._plans_in_frame = [0, 0]  # frame, plans drawn in it
        self._receive_point: np.ndarray | None = None
        self._ball_start: np.ndarray | None = None
        self._kicked_at: float | None = None
        self._attack_target: tuple | None = None
        self._kicker_id: int | None = None
        self.placer = BallPlacer(self)
        self._start_ball: np.ndarray | None = None
        self.skill_names = {
            "free_kick": "policy" if self.residual is not None else cfg.skills["free_kick"],
            "attack": cfg.skills["attack"],
        }
        self.paths: dict[int, list[float]] = {}
        self.timing = 0.0
        self.frames = 0

    # ------------------------------------------------------------------ operator

    def skill_choices(self) -> dict[str, list[str]]:
        """Role key -> the skills :meth:`set_skill` may give it (``"policy"``: the exported
        residual, for ``free_kick`` when one was loaded)."""
        names = sorted(SKILLS)
        free = names + ["policy"] if self.residual is not None else names
        return {"free_kick": free, "attack": names}

    def set_skill(self, role: str, name: str) -> None:
        """Give role key ``role`` (``"free_kick"`` or ``"attack"``) the skill ``name``
        (:meth:`skill_choices`) from the next frame on; a set piece under way starts its
        skill anew (its target is drawn again).

        Raises:
            ValueError: an unknown role key or a skill it may not play.
        """
        choices = self.skill_choices()
        if role not in choices or name not in choices[role]:
            raise ValueError(f"role {role!r} cannot play {name!r} (choices: {choices})")
        if self.skill_names[role] == name:
            return
        self.skill_names[role] = name
        if role == "free_kick":
            self._free_kick = self.residual if name == "policy" else SKILLS[name]()
            self._receive_point = None
        else:
            self._attack = SKILLS[name]()
            self._attack_target = None

    # ------------------------------------------------------------------ geometry

    def attack_sign(self, referee: RefereeState | None) -> float:
        """+1 when we attack +x."""
        sign = 1.0 if self.team_code == BLUE else -1.0
        if referee is not None and referee.blue_team_on_positive_half:
            sign = -sign
        return sign

    def _goals(self, sign: float) -> tuple[np.ndarray, np.ndarray]:
        hl = self.field.half_length_m
        return np.array([-sign * hl, 0.0]), np.array([sign * hl, 0.0])

    # ------------------------------------------------------------------ motion

    def _face(self, world: WorldArrays, row: int, point: np.ndarray) -> float:
        x, y, yaw = world.robots[row, :3]
        want = math.atan2(point[1] - y, point[0] - x)
        w = self.config.heading_gain * _wrap(want - yaw)
        m = self.config.max_omega_rad_s
        return max(-m, min(m, w))

    def _move(
        self,
        world: WorldArrays,
        row: int,
        target: np.ndarray,
        max_speed: float,
        ball_radius: float | None,
        dribble: int = 0,
        face: np.ndarray | None = None,
        avoid: bool = True,
        extra: np.ndarray | None = None,
    ) -> RobotCommand:
        """A command moving robot ``row`` to ``target`` facing the ball (module docstring:
        Paths); ``ball_radius``: the ball is an obstacle of that radius (None: not);
        ``face``: the point to face instead of the ball; ``avoid``: False goes straight;
        ``extra``: more obstacle circles ``(x, y, r)``."""
        rid = int(world.robot_ids[row])
        pos = world.robots[row, :2]
        goal = np.asarray(target, dtype=np.float64)
        obstacles = world_obstacles(world, row, robot=self.robot)
        if ball_radius is not None:
            obstacles = np.vstack([obstacles, [[world.ball[0], world.ball[1], ball_radius]]])
        if extra is not None and len(extra):
            obstacles = np.vstack([obstacles.reshape(-1, 3), extra])
        aim = goal
        if (avoid and self.config.plan_paths and len(obstacles)
                and not segment_is_clear(pos, goal, obstacles)):  # fmt: skip
            aim = self._planned_aim(rid, pos, goal, obstacles)
        plan = self._plans.get(rid)
        self.paths[rid] = pos.tolist() + (
            goal.tolist() if aim is goal or plan is None else plan[1][1:].ravel().tolist()
        )
        final = 0.0 if aim is goal else min(0.5, max_speed)
        v = go_to(
            world,
            row,
            aim,
            limits=self.robot.limits,
            previous=self._previous.get(rid),
            final_speed=final,
            max_speed=max_speed,
        )
        speed = float(np.hypot(*v))
        if speed > max_speed:
            v = v * (max_speed / speed)
        self._previous[rid] = v
        omega = self._face(world, row, world.ball[:2] if face is None else face)
        vx, vy = to_robot_frame(v, float(world.robots[row, 2]) + 0.5 * omega * self.dt)
        return RobotCommand.from_si(rid, vx, vy, omega, dribble=dribble)

    def _planned_aim(
        self, rid: int, pos: np.ndarray, goal: np.ndarray, obstacles: np.ndarray
    ) -> np.ndarray:
        """Where robot ``rid`` heads when the straight line to ``goal`` is blocked: the
        farthest waypoint of its plan that it sees clear (module docstring: Paths). A plan
        is kept while its goal stays within :data:`REPLAN_GOAL_M` and for at most
        :data:`REPLAN_FRAMES` frames; a new one is drawn when it is stale or no waypoint of
        it is clear, at most :data:`PLANS_PER_FRAME` a frame over the team (a robot left
        without one this frame heads for its old plan's next waypoint, or straight)."""
        cached = self._plans.get(rid)
        fresh = (
            cached is not None
            and float(np.hypot(*(cached[0] - goal))) < REPLAN_GOAL_M
            and self.frames - cached[2] < REPLAN_FRAMES
        )
        if fresh:
            for w in cached[1][:0:-1]:  # farthest first
                if segment_is_clear(pos, w, obstacles):
                    return w
        if self._plans_in_frame[0] != self.frames:
            self._plans_in_frame = [self.frames, 0]
        if self._plans_in_frame[1] >= PLANS_PER_FRAME:
            return cached[1][1] if cached is not None and len(cached[1]) > 1 else goal
        self._plans_in_frame[1] += 1
        plan = self._planner.plan(pos, _outside_all(goal, obstacles), obstacles, self._bounds)
        waypoints = np.asarray(plan.waypoints, dtype=np.float64)
        if len(waypoints) < 2:
            self._plans.pop(rid, None)
            return goal
        self._plans[rid] = (goal.copy(), waypoints, self.frames)
        return waypoints[1]

    @staticmethod
    def _outside(point: np.ndarray, ball: np.ndarray, radius: float) -> np.ndarray:
        """``point`` moved radially out of the circle of ``radius`` about ``ball``."""
        d = point - ball
        n = float(np.hypot(*d))
        if n >= radius:
            return point
        u = d / n if n > 1e-6 else np.array([1.0, 0.0])
        return ball + u * radius

    def _clip_field(self, p: np.ndarray) -> np.ndarray:
        hl = self.field.half_length_m - 0.1
        hw = self.field.half_width_m - 0.1
        return np.array([min(hl, max(-hl, p[0])), min(hw, max(-hw, p[1]))])

    # ------------------------------------------------------------------ positions

    def _positions(
        self, world: WorldArrays, roles: dict[int, Role], sign: float, kickoff: bool
    ) -> dict[int, np.ndarray]:
        """The role positions of goalie, defenders and supporters (and, for a kick-off,
        kicker and receiver): see the module docstring."""
        f = self.field
        own, _ = self._goals(sign)
        ball = world.ball[:2]
        out: dict[int, np.ndarray] = {}
        by_role: dict[Role, list[int]] = {}
        for r in sorted(roles, key=lambda r: int(world.robot_ids[r])):
            by_role.setdefault(roles[r], []).append(r)
        for r in by_role.get(Role.GOALIE, []):
            y = min(f.goal_width_m / 2 - 0.1, max(-(f.goal_width_m / 2 - 0.1), ball[1]))
            out[r] = np.array([own[0] + sign * 0.15, y])
        d = ball - own
        u = d / max(1e-6, float(np.hypot(*d)))
        normal = np.array([-u[1], u[0]])
        ring = f.defense_radius_m + 0.3
        defenders = by_role.get(Role.DEFENDER, [])
        for k, r in enumerate(defenders):
            off = (k - (len(defenders) - 1) / 2) * 0.25
            out[r] = own + u * ring + normal * off
        supporters = by_role.get(Role.SUPPORTER, [])
        for k, r in enumerate(supporters):
            y = sign * (k - (len(supporters) - 1) / 2) * 1.5  # the field turned with the sides
            x = -sign * 1.0 if kickoff else sign * 0.5 * (1 if k % 2 else -1)
            out[r] = np.array([x, y])
        if kickoff:
            c = f.center_circle_radius_m + 0.2
            for r in by_role.get(Role.RECEIVER, []):
                out[r] = np.array([-sign * c, sign * 1.0])
            for r in by_role.get(Role.KICKER, []):
                out[r] = ball - np.array([sign * 0.25, 0.0])
            for r, p in out.items():  # our half, outside the centre circle
                if roles[r] is not Role.KICKER:
                    p = np.array([-sign * max(0.1, -sign * p[0]), p[1]])
                    out[r] = self._outside(p, np.zeros(2), c)
        return {r: self._clip_field(p) for r, p in out.items()}

    # ------------------------------------------------------------------ the frame

    def _set_strategy(self, raw: Strategy, world: WorldArrays, rows: list[int]) -> None:
        self._raw = raw
        self.strategy = raw
        self._receive_point = None
        self._kicked_at = None
        self._attack_target = None
        # where the ball lay when the command came (None until the tracker has seen it)
        self._ball_start = world.ball[:2].copy() if world.ball_visible else None
        self._kicker_id = None
        self._ids_roles = {}  # a restart's roles are its own, not latched from before it
        self.placer.reset(None)
        self._start_ball = None  # where the ball lay at NORMAL_START
        self._barred = None

    def step(
        self,
        world: WorldArrays,
        strategy: Strategy | None = None,
        referee: RefereeState | None = None,
    ) -> list[RobotCommand]:
        """This frame's commands for our robots in ``world`` (ascending id).

        Args:
            world: the tracker's world (both teams).
            strategy: the referee's strategy (None: the configured default).
            referee: the referee's latest state (goalkeeper id, NORMAL_START, sides), or
                None.
        """
        cfg = self.config
        self.frames += 1
        self.timing = 0.0
        self.paths = {}
        raw = cfg.default_strategy if strategy is None else strategy
        ours = [int(r) for r in np.flatnonzero(world.robot_team == self.team_code)]
        ours.sort(key=lambda r: int(world.robot_ids[r]))
        ids = world.robot_ids
        if raw is not self._raw:
            self._set_strategy(raw, world, ours)
        if raw in (Strategy.HALT, Strategy.TIMEOUT):
            self._previous.clear()
            self.roles = {}
            return [RobotCommand(robot_id=int(ids[r])) for r in ours]
        if self._ball_start is None:
            if not world.ball_visible:
                # no ball seen yet (a first camera frame without it): no roles or set piece
                # from a ball at the origin; hold still until it is seen
                self.roles = {}
                return [self._move(world, r, world.robots[r, :2], cfg.stop_speed_m_s, None)
                        for r in ours]  # fmt: skip
            self._ball_start = world.ball[:2].copy()
        sign = self.attack_sign(referee)
        own, opp = self._goals(sign)
        ball = world.ball[:2]
        goalie = cfg.goalie_id
        if goalie is None and referee is not None:
            goalie = referee.team(cfg.team).goalkeeper
        started = referee is not None and referee.command == Command.NORMAL_START
        if raw in _AFTER_START and started and self._start_ball is None:
            self._start_ball = ball.copy()
        # our free kick, and our kick-off after NORMAL_START, pass to the receiver; once the
        # ball has moved the kick is taken: receive, then play on
        passing = raw is Strategy.FREE_KICK_OURS or (raw is Strategy.KICKOFF_OURS and started)
        origin = self._start_ball if raw in _AFTER_START else self._ball_start
        if passing and origin is not None:
            moved = float(np.hypot(*(ball - origin)))
            if self._kicked_at is None and moved > cfg.in_play_m:
                self._kicked_at = world.t
                self._barred = self._kicker_id
            if self._kicked_at is not None:
                slow = float(np.hypot(*world.ball[3:5])) < 0.1
                if world.t - self._kicked_at > cfg.after_kick_s or (
                    slow and world.t - self._kicked_at > 0.5
                ):
                    self.strategy = Strategy.NORMAL_PLAY
        # a penalty after NORMAL_START, their kick-off or free kick, whose ball has moved is
        # in play (the referee's command stays until the next stoppage)
        if raw in _IN_PLAY_AFTER_MOVE and origin is not None and self.strategy is raw:
            if float(np.hypot(*(ball - origin))) > cfg.in_play_m:
                self.strategy = Strategy.NORMAL_PLAY
                if raw is Strategy.PENALTY_OURS:
                    self._barred = self._kicker_id
        self._lift_bar(world)
        play = self.strategy
        latched = play is raw and raw in _OUR_RESTARTS and self._ids_roles
        kicker_row = None
        if self._kicker_id is not None:
            found = [r for r in ours if int(ids[r]) == self._kicker_id]
            kicker_row = found[0] if found else None
        if latched and all(int(ids[r]) in self._ids_roles for r in ours):
            roles = {r: self._ids_roles[int(ids[r])] for r in ours}
        else:
            barred = [r for r in ours if int(ids[r]) == self._barred]
            roles = assign_roles(
                world, ours, play, goalie, own, cfg.n_defenders, kicker_row,
                cfg.kicker_hysteresis_m, barred[0] if barred else None,
            )  # fmt: skip
            self._ids_roles = {int(ids[r]): role for r, role in roles.items()}
        self.roles = roles
        kicker = next((r for r, role in roles.items() if role is Role.KICKER), None)
        receiver = next((r for r, role in roles.items() if role is Role.RECEIVER), None)
        if kicker is not None and int(ids[kicker]) != self._kicker_id:
            self._kicker_id = int(ids[kicker])
            self._attack_target = None
        kickoff = play in (Strategy.KICKOFF_OURS, Strategy.KICKOFF_THEIRS)
        targets = self._positions(world, roles, sign, kickoff)
        if play in (Strategy.PENALTY_OURS, Strategy.PENALTY_THEIRS):
            targets = self._penalty_positions(world, roles, targets, sign, play)
        out: dict[int, RobotCommand] = {}
        keep_out = cfg.stop_radius_m

        dest = None
        if play in _PLACEMENT and referee is not None and referee.designated_position:
            dest = np.asarray(referee.designated_position, dtype=np.float64)
        if play in _PLACEMENT and dest is not None:
            placer = kicker if play is Strategy.BALL_PLACEMENT_OURS else None
            if placer is not None and (
                self.placer.destination is None
                or float(np.hypot(*(self.placer.destination - dest))) > 0.05
            ):
                self.placer.reset(dest)
            for r in ours:
                if r == placer:
                    out[r] = self.placer.command(world, r)
                else:
                    p = targets.get(r, world.robots[r, :2].copy())
                    out[r] = self._keep_off_placement(world, r, p, dest)
        elif play in _KEEP_OUT or play in _PLACEMENT:
            for r in ours:
                p = targets.get(r, world.robots[r, :2].copy())
                if not (play is Strategy.PENALTY_THEIRS and roles.get(r) is Role.GOALIE):
                    p = self._clip_field(self._outside(p, ball, keep_out + 0.05))
                out[r] = self._move(world, r, p, cfg.stop_speed_m_s, keep_out)
        elif play is Strategy.FREE_KICK_OURS or (play is Strategy.KICKOFF_OURS and started):
            free_kick = play is Strategy.FREE_KICK_OURS
            if receiver is not None and self._receive_point is None:
                self._receive_point = world.robots[receiver, :2].copy()
                (self._free_kick if free_kick else self._kickoff_pass).reset(self._receive_point)
            for r in ours:
                if r == kicker:
                    if self._kicked_at is None and self._receive_point is not None:
                        if free_kick:
                            out[r] = self._kicker_command(world, r, receiver, sign)
                        else:
                            out[r] = self._kickoff_pass(world, r)
                    else:
                        out[r] = self._move(world, r, world.robots[r, :2], cfg.max_speed_m_s, None)
                elif r == receiver and self._receive_point is not None:
                    out[r] = self._move(
                        world, r, self._receive_point, cfg.max_speed_m_s, None,
                        dribble=cfg.receiver_dribble,
                    )  # fmt: skip
                else:
                    p = targets.get(r, world.robots[r, :2].copy())
                    p = self._clip_field(self._outside(p, ball, keep_out + 0.05))
                    out[r] = self._move(world, r, p, cfg.max_speed_m_s, keep_out)
        else:  # normal play, our kick-off, our penalty
            penalty = play is Strategy.PENALTY_OURS
            attack = kicker is not None and (not (kickoff or penalty) or started)
            for r in ours:
                if r == kicker and attack:
                    if self._attack_target is None:
                        aim = self._penalty_aim(world, opp) if penalty else opp
                        self._attack_target = tuple(aim)
                        self._attack.reset(aim)
                    out[r] = self._attack(world, r)
                else:
                    p = targets.get(r, world.robots[r, :2].copy())
                    radius = None if play is Strategy.NORMAL_PLAY else keep_out
                    if radius is not None and r != kicker:
                        p = self._clip_field(self._outside(p, ball, radius + 0.05))
                    out[r] = self._move(
                        world, r, p, cfg.max_speed_m_s, radius if r != kicker else 0.15
                    )
        return [out[r] for r in ours]

    def _penalty_positions(
        self, world: WorldArrays, roles: dict[int, Role], targets: dict[int, np.ndarray],
        sign: float, play: Strategy,
    ) -> dict[int, np.ndarray]:  # fmt: skip
        """Penalty positions: ours, the kicker behind the ball facing their goal; theirs, the
        goalie on our goal line between the ball and the goal's centre; everyone else
        :data:`PENALTY_BEHIND_M` + 0.1 m behind the ball (farther from the goal attacked)."""
        f, ball = self.field, world.ball[:2]
        toward = sign if play is Strategy.PENALTY_OURS else -sign  # the kick's direction
        line = ball[0] - toward * (PENALTY_BEHIND_M + 0.1)
        out = {}
        for r, role in roles.items():
            p = targets.get(r, world.robots[r, :2].copy())
            if play is Strategy.PENALTY_OURS and role is Role.KICKER:
                out[r] = ball - np.array([toward * 0.25, 0.0])
                continue
            if play is Strategy.PENALTY_THEIRS and role is Role.GOALIE:
                half = f.goal_width_m / 2 - self.robot.geometry.radius_m
                y = min(half, max(-half, float(ball[1]) * 0.5))
                x = f.half_length_m - 0.8 * self.robot.geometry.radius_m  # touching the line
                out[r] = np.array([-sign * x, y])
                continue
            if play is Strategy.PENALTY_OURS and role is Role.GOALIE:
                out[r] = p  # in our own goal, far behind the ball
                continue
            if toward * (p[0] - line) > 0.0:
                p = np.array([line, p[1]])
            out[r] = self._clip_field(p)
        return out

    def _penalty_aim(self, world: WorldArrays, opp: np.ndarray) -> np.ndarray:
        """Where our penalty is shot: inside the goal's post on the side away from the
        other team's robot nearest the goal's centre (their goalie; the +y post without)."""
        f = self.field
        theirs = np.flatnonzero(world.robot_team != self.team_code)
        side = 1.0
        if theirs.size:
            d = np.hypot(*(world.robots[theirs, :2] - opp).T)
            keeper = world.robots[theirs[int(np.argmin(d))], :2]
            side = -1.0 if keeper[1] > 0.0 else 1.0
        return np.array([opp[0], side * (f.goal_width_m / 2 - 0.12)])

    def _lift_bar(self, world: WorldArrays) -> None:
        """The double-touch bar ends when another robot comes :data:`DOUBLE_TOUCH_M` near
        the ball (or the ball is lost from view)."""
        if self._barred is None:
            return
        if not world.ball_visible:
            self._barred = None
            return
        d = np.hypot(*(world.robots[:, :2] - world.ball[:2]).T)
        others = (world.robot_ids != self._barred) | (world.robot_team != self.team_code)
        if bool((others & world.robot_visible & (d < DOUBLE_TOUCH_M)).any()):
            self._barred = None

    def _keep_off_placement(
        self, world: WorldArrays, row: int, target: np.ndarray, dest: np.ndarray
    ) -> RobotCommand:
        """Robot ``row`` towards ``target`` kept off the placement: outside the stadium of
        :attr:`SoccerConfig.placement_line_m` about the segment ball -> ``dest`` (which
        holds STOP's circle about the ball), at STOP's speed; a robot inside it leaves it
        straight by the nearest way, one outside plans around it."""
        cfg = self.config
        ball = world.ball[:2]
        line = max(cfg.placement_line_m, cfg.stop_radius_m)
        pos = world.robots[row, :2]
        if segment_distance(pos, ball, dest) < line:
            goal = self._clip_field(outside_segment(pos, ball, dest, line + 0.1))
            return self._move(world, row, goal, cfg.stop_speed_m_s, None, avoid=False)
        goal = self._clip_field(outside_segment(np.asarray(target, float), ball, dest, line + 0.05))
        corridor = segment_obstacles(ball, dest, line)
        return self._move(world, row, goal, cfg.stop_speed_m_s, None, extra=corridor)

    def _kicker_command(
        self, world: WorldArrays, row: int, receiver: int | None, sign: float = 1.0
    ) -> RobotCommand:
        if self._free_kick is not self.residual:
            return self._free_kick(world, row)
        t0 = self._clock()
        convention = 1.0 if self.team_code == BLUE else -1.0  # the observation's
        cmd = self.residual.command(world, row, receiver, rotate=sign != convention)
        self.timing = self._clock() - t0
        return cmd
