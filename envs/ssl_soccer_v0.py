"""``ssl_soccer_v0``: the PettingZoo multi-robot env, a thin facade over :class:`SimCore`.

``parallel_env(...)`` builds the :class:`pettingzoo.ParallelEnv`; ``env(...)`` wraps it
with :func:`pettingzoo.utils.conversions.parallel_to_aec` (PettingZoo's convention). The
spec (agents, spaces, scenarios, rewards, termination, version history) is the docstring of
:class:`SSLSoccerEnv`. Layouts, the referee's geometry and the scripted drivers live in
:mod:`envs.scenarios`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import AECEnv, ParallelEnv
from pettingzoo.utils.conversions import parallel_to_aec

from envs import scenarios as S
from envs.common import Controller, Prior, resolve_prior
from envs.core import SimConfig, SimCore
from envs.world import home_poses
from firmware_model.config import FRAME_RATE_HZ
from firmware_model.packet import RobotCommand
from host.action import ACTION_SIZE, ActionConfig
from host.observation import ObservationSpec, build_observations
from host.world import BLUE, TEAMS, YELLOW, WorldArrays

__all__ = ["REWARD_TERMS", "SCENARIOS", "BallTouches", "SSLSoccerEnv", "env", "parallel_env"]

SCENARIOS = ("throw_in", "open_play")
GOAL_MODES = ("terminate", "kickoff")
REWARD_TERMS: dict[str, tuple[str, ...]] = {
    "throw_in": ("pass", "turnover", "pass_progress", "ball_distance", "time"),
    "open_play": ("goal", "ball_progress", "out_of_play", "ball_distance", "time"),
}
"""Reward term names per scenario; ``info["reward_<name>"]`` for each, summing to the reward."""

RESTART_BALL_GAP_M = S.RESTART_BALL_GAP_M

_SCENARIO_DEFAULTS: dict[str, dict[str, Any]] = {
    "throw_in": {"n_blue": 3, "n_yellow": 2, "controlled": ("blue",), "max_frames": 300},
    "open_play": {"n_blue": 6, "n_yellow": 6, "controlled": ("blue", "yellow"), "max_frames": 1800},
}

Range = float | tuple[float, float]


class BallTouches:
    """Which robots touched the ball during a frame, from MuJoCo's ball-robot contacts.

    :class:`~envs.core.SimCore` runs ten physics steps per frame and exposes only the
    end-of-frame state, while a ball-robot contact lasts a physics step or two. Two ways to
    see them, the first exact, the second for a core whose step loop is not in Python:

    1. *per physics step*: :meth:`attach` wraps the one per-step call the core's Python loop
       documents, the ball model's ``pre_step`` (made after ``mj_step1``, so
       ``data.contact`` holds that step's contacts), on the core's
       :class:`~envs.ball.BallPhysics` instance (an instance attribute; the core's code is
       untouched), and records every ball-robot contact;
    2. *per frame*, used when the wrapped ``pre_step`` was not called during the frame (a
       native frame loop): the contacts present at the end of the frame (a held or pushed
       ball), plus an impact inferred from the ball's velocity: a change the ball model
       cannot make on its own (a speed gain, a turn of more than ``turn_tol_rad``, or a loss
       beyond a frame of sliding deceleration) within ``reach_m`` + a frame's travel of a
       robot's hull is that robot's touch (the nearest one).

    Kicker events of the frame count as touches in both. Geom ids are resolved once per
    compiled world (``World.ball_geom_id``, ``World.robot_geom_id``).

    Args:
        speed_tol_m_s: speed changes below this are not impacts (per-frame path).
        turn_tol_rad: direction changes below this are not impacts (per-frame path).
        reach_m: hull-to-ball gap within which a robot can have caused an impact.
    """

    def __init__(
        self, speed_tol_m_s: float = 0.02, turn_tol_rad: float = 0.05, reach_m: float = 0.02
    ) -> None:
        self.speed_tol_m_s = speed_tol_m_s
        self.turn_tol_rad = turn_tol_rad
        self.reach_m = reach_m
        self._ball: object | None = None
        self._world: object | None = None
        self._ball_geom = -1
        self._geom_robot: list[int] = []
        self._rows: list[int] = []
        self._calls = 0

    def attach(self, core: SimCore) -> None:
        """Hook ``core``'s ball model (again after a core rebuild; idempotent otherwise) and
        forget what was recorded so far."""
        self._rows, self._calls = [], 0
        if core.ball is self._ball and core.world is self._world:
            return
        world = core.world
        geom_robot = np.full(world.model.ngeom, -1, dtype=np.int64)
        geom_robot[world.robot_geom_id] = np.arange(world.n_robots)
        self._geom_robot = geom_robot.tolist()
        self._ball_geom = int(world.ball_geom_id)
        ball = core.ball
        original = type(ball).pre_step.__get__(ball)

        def pre_step(data: mujoco.MjData) -> None:
            self._calls += 1
            if data.ncon:
                self._scan(data, self._rows)
            original(data)

        ball.pre_step = pre_step  # instance attribute: shadows the class method
        self._ball, self._world = ball, world

    def _scan(self, data: mujoco.MjData, rows: list[int]) -> None:
        bg, geom_robot = self._ball_geom, self._geom_robot
        for g1, g2 in data.contact.geom.tolist():
            if g1 == bg:
                r = geom_robot[g2]
            elif g2 == bg:
                r = geom_robot[g1]
            else:
                continue
            if r >= 0 and (not rows or rows[-1] != r):
                rows.append(r)

    def frame(self, core: SimCore, prev_ball: np.ndarray, truth: WorldArrays) -> list[int]:
        """Robot rows that touched the ball in the frame just stepped, in order of touch.

        Args:
            core: the core, just stepped.
            prev_ball: (6,) true ball state at the end of the previous frame.
            truth: ``core.true_state()`` now.
        """
        if self._calls:
            rows = self._rows
        else:
            rows = []
            if core.data.ncon:
                self._scan(core.data, rows)
            k = self.impact(core, prev_ball, truth)
            if k >= 0 and k not in rows:
                rows.append(k)
        for kick in core.kicks:
            if kick[0] not in rows:
                rows.append(kick[0])
        self._rows, self._calls = [], 0
        return rows

    def impact(self, core: SimCore, prev_ball: np.ndarray, truth: WorldArrays) -> int:
        """The robot that most likely deflected the ball this frame, or -1 (per-frame path)."""
        cfg = core.config
        v0, v1 = prev_ball[3:5], truth.ball[3:5]
        s0, s1 = math.hypot(*v0), math.hypot(*v1)
        tol = self.speed_tol_m_s
        ground = cfg.ball.radius_m + cfg.ball.ground_tolerance_m
        if prev_ball[2] > ground or truth.ball[2] > ground:
            return -1  # in flight: bounces change the velocity on their own
        slide = cfg.ball.slide_deceleration_m_s2 * core.frame_dt
        hit = s1 > s0 + tol or s0 - s1 > slide + tol
        if not hit and s0 > tol and s1 > tol:
            cos = float(np.dot(v0, v1)) / (s0 * s1)
            hit = cos < math.cos(self.turn_tol_rad)
        if not hit:
            return -1
        gap = np.hypot(*(truth.robots[:, :2] - truth.ball[:2]).T)
        gap -= cfg.robot.geometry.radius_m + cfg.ball.radius_m
        k = int(np.argmin(gap))
        return k if gap[k] <= self.reach_m + max(s0, s1) * core.frame_dt else -1


class SSLSoccerEnv(ParallelEnv):
    """RoboCup SSL multi-robot soccer on the full simulated loop (packet, radio, firmware,
    MuJoCo, vision, tracker), as a PettingZoo parallel env.

    **Agents.** ``possible_agents`` are the robots of the ``controlled`` teams, named
    ``blue_i`` / ``yellow_i`` as in the core (blue first). They never change during an
    episode: every agent terminates or truncates at the same frame and ``agents`` is then
    emptied. Robots of teams not under learning are driven by ``drivers`` (callables
    ``driver(world, row) -> RobotCommand``, the :data:`envs.common.Prior` signature, fed the
    tracker's world), by default the scenario's scripted players (:mod:`envs.scenarios`).

    **Action** (each agent), ``Box(-1, 1, (6,), float32)``, :mod:`host.action`:

    ===  =======  ==============================================================
    idx  name     meaning
    ===  =======  ==============================================================
    0    vx       robot-frame forward velocity, times ``max_speed_m_s``
    1    vy       robot-frame left velocity, times ``max_speed_m_s``
    2    omega    yaw rate, times ``max_angular_speed_rad_s``
    3    kick     > 0 arms the kicker with power ``round(kick * 255)``
    4    chip     > 0 selects the chip kicker
    5    dribble  dribbler level ``round((dribble + 1) / 2 * 15)``
    ===  =======  ==============================================================

    Out-of-range values follow the packet's documented clamp (not an error); NaN or inf
    raise ``ValueError`` naming the agent. With a ``prior`` the action is a residual: the
    command is ``prior_action + residual_scale * action`` (:class:`envs.common.Controller`).

    **Observation** (each agent), ``Box(-inf, inf, (n,), float32)``,
    :func:`host.observation.build_observations` on the tracker's world (never ground truth),
    in the agent's attack frame, with ``n_team`` = own team size - 1, ``n_opp`` = other
    team size:

    ==============  =========  =====================================================
    block           size       entries
    ==============  =========  =====================================================
    self            7          position, heading, velocity, yaw rate
    ball            7          ego offset, distance, velocity, height, visible
    target          3          ego offset and distance of the agent's target
    opponent_goal   2          ego offset of the attacked goal's centre
    own_goal        2          ego offset of the own goal's centre
    teammate_i      7 each     relative pose and velocity, visible
    opponent_i      7 each     as teammate_i
    prior           6          the prior's command as an action (only with a prior)
    ==============  =========  =====================================================

    Targets: ``throw_in``: the kicker's (``blue_0``) target is the intended receiver
    (``blue_1``); every other robot's target is the ball. ``open_play``: the centre of the
    goal the agent attacks.

    **Scenarios.**

    ``"throw_in"`` (section 5 of the paper; :func:`envs.scenarios.sample_throw_in`): the ball
    lies on a touch line (``ball_inset_m`` inside it, default 0), ``blue_0`` stands
    ``kicker_distance_m`` (119-189 mm) from it facing it at rotation angle ``rotation_deg``
    from the intended receiver ``blue_1``; receivers ``blue_1..`` stand
    ``receiver_distance_m`` (1.5-3 m) from the ball inside the field; yellow defenders stand
    ``defender_distance_m`` (>= 0.6 m, so their hull keeps the rules' 0.5 m). Default
    drivers: kicker :class:`~envs.scenarios.ThrowInKicker`, receivers
    :class:`~envs.scenarios.Receiver`, defenders :class:`~envs.scenarios.Interceptor`
    (onto the ball-receiver line, keeping 0.6 m from the ball until it moves). A robot
    *gets* the ball when it touches it (MuJoCo contact, or its kicker fires) or when the
    ball lies within ``receive_radius_m`` of its front's centre at no more than
    ``receive_speed_m_s``. The episode terminates with

    * ``"success"``: a blue receiver (not ``blue_0``) gets the ball after ``blue_0`` has
      touched it (the SSL rule: the kicker plays the ball first);
    * ``"foul"``: a blue receiver gets the ball before ``blue_0`` has touched it;
    * ``"interception"``: a yellow robot gets the ball (checked after success and foul);
    * ``"out_of_play"``: the ball is wholly over a touch or goal line (a goal included).

    Not enforced: the kicker's double touch, defenders' distance when yellow is controlled.

    ``"open_play"``: a kick-off layout (:func:`envs.scenarios.sample_kickoff`: formation of
    :func:`envs.world.home_poses` with ``kickoff_jitter_m`` / ``kickoff_yaw_jitter_rad``
    jitter, own halves, outside the centre circle), up to 6v6, blue attacking +x. Default
    drivers: :class:`~envs.scenarios.OpenPlayPlayer` (goalie on the goal line tracking the
    ball's y, attacker = closest field player, supporters). The referee (ground truth, end
    of every frame):

    * goal: the ball wholly over a goal line between the posts and below the goal's height.
      ``goal_mode="terminate"`` ends the episode (``"goal"``); ``"kickoff"`` restarts from
      a freshly sampled kick-off layout and plays on.
    * over a touch line: a throw-in: the ball is put still on the touch line where it
      left (x interpolated between frames, kept ``corner_inset_m`` from the goal lines),
      awarded to the opponents of the last toucher.
    * over a goal line outside the posts: a corner kick (defenders touched last) or goal
      kick (attackers touched last); both put the ball still ``corner_inset_m`` inside the
      corner on the side and end where it left.
    * at a restart, the robots of the team not awarded the ball that are closer than
      ``restart_clearance_m`` to it are moved radially out to that distance; the awarded
      team's robots only out of the ball's way (hull + ball radius + 1 cm). There is no
      stoppage: play goes on at the next frame. The last toucher is reset, and when
      unknown (nobody touched since the start or the last restart) the ball goes to the
      team defending the half (touch line) or goal line (goal kick) where it left.

    Touches (the last toucher, "gets the ball") come from MuJoCo's ball-robot contacts and
    the kicker events (:class:`BallTouches`): exact per physics step with the core's Python
    frame loop (``backend="python"``), per frame (end-of-frame contacts plus impacts
    inferred from the ball's velocity) with the C loop. :meth:`place_ball` puts the ball
    anywhere, as the restarts do (curricula, tests).

    **Reward** of each agent: the sum of the named terms of :data:`REWARD_TERMS`, each
    returned in ``info`` as ``reward_<name>``. Weights are keyword arguments; quantities use
    the simulator's ground truth. Zero-sum terms give the other team the negated value.

    throw_in:

    * ``pass``: ``reward_pass_weight`` to blue at success (zero-sum);
    * ``turnover``: ``-reward_turnover_weight`` to blue at interception, foul or ball out
      (zero-sum);
    * ``pass_progress``: ``reward_pass_progress_weight`` times the decrease this frame of
      the ball's distance to the intended receiver, per m, to blue (zero-sum);

    open_play:

    * ``goal``: ``reward_goal_weight`` to the scoring team, its negation to the other;
    * ``ball_progress``: ``reward_ball_progress_weight`` times the ball's advance this frame
      towards the goal the team attacks, per m (zero-sum);
    * ``out_of_play``: ``-reward_out_of_play_weight`` to the last toucher's team when the
      ball goes out (not a goal), its negation to the other; 0 when no toucher is known;

    both:

    * ``ball_distance``: to each team's robot closest to the ball only,
      ``reward_ball_distance_weight`` times the decrease of its distance to the ball this
      frame, per m;
    * ``time``: ``reward_time_weight`` (negative) to every agent every frame.

    **Termination / truncation.** ``terminations[a]`` is True for every agent at a
    scenario outcome above; ``truncations[a]`` is True for every agent after ``max_frames``
    frames without one (throw_in default 300 = 5 s, open_play 1800 = 30 s).

    **info** (each agent): the ``reward_<name>`` terms (not at reset), ``frame``,
    ``outcome`` (``""``, an outcome above, or ``"max_frames"``), ``success`` (throw_in
    success this frame), ``goal`` (+1 the agent's team scored this frame, -1 conceded, 0),
    ``score_blue`` / ``score_yellow``, ``restart`` (``""``, ``"throw_in"``,
    ``"corner_kick"``, ``"goal_kick"``, ``"kickoff"``) and ``restart_team`` (the team
    awarded the ball; for a kick-off the conceding team), ``last_touch`` (a robot name or
    ``""``; the toucher before any restart of this frame), ``ball_status``
    (:func:`envs.scenarios.ball_status` before any restart);
    throw_in also ``kicker_touched`` and ``pass_distance_m`` (ball travel from the spot at
    success, else 0).

    **Seeding.** ``reset(seed=...)`` seeds ``self.np_random``
    (:func:`gymnasium.utils.seeding.np_random`); layouts, kick-off restarts and the core's
    radio, vision and domain randomisation all draw from it, so one seed and one action
    sequence give one episode. ``options`` are accepted and unused.

    **Version history.** v0 (this version): first release.
    """

    metadata = {
        "name": "ssl_soccer_v0",
        "render_modes": ["rgb_array"],
        "render_fps": FRAME_RATE_HZ,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        scenario: str = "throw_in",
        *,
        n_blue: int | None = None,
        n_yellow: int | None = None,
        controlled: Sequence[str] | str | None = None,
        drivers: Mapping[str, Prior] | Prior | None = None,
        prior: str | Prior | None = None,
        residual_scale: float = 0.5,
        max_frames: int | None = None,
        goal_mode: str = "terminate",
        ball_x_m: Range = (-3.5, 3.5),
        ball_inset_m: float = 0.0,
        kicker_distance_m: Range = (0.119, 0.189),
        rotation_deg: Range = (90.0, 180.0),
        receiver_distance_m: Range = (1.5, 3.0),
        defender_distance_m: Range = (0.6, 2.5),
        spread_deg: float = 75.0,
        receive_radius_m: float = 0.15,
        receive_speed_m_s: float = 1.0,
        kickoff_jitter_m: float = 0.1,
        kickoff_yaw_jitter_rad: float = 0.3,
        corner_inset_m: float = 0.1,
        restart_clearance_m: float = 0.6,
        pass_speed_m_s: float = 3.0,
        shot_speed_m_s: float = 6.0,
        reward_goal_weight: float = 10.0,
        reward_ball_progress_weight: float = 1.0,
        reward_out_of_play_weight: float = 1.0,
        reward_pass_weight: float = 10.0,
        reward_turnover_weight: float = 5.0,
        reward_pass_progress_weight: float = 1.0,
        reward_ball_distance_weight: float = 0.5,
        reward_time_weight: float = -0.001,
        sim_config: SimConfig | None = None,
        backend: str = "auto",
        action_config: ActionConfig | None = None,
        render_mode: str | None = None,
        render_width: int = 640,
    ) -> None:
        """Build the env; see the class docstring for every keyword.

        Args:
            scenario: ``"throw_in"`` or ``"open_play"``.
            n_blue, n_yellow: robots per team (scenario default when None: throw_in 3v2,
                open_play 6v6).
            controlled: teams under learning (default: throw_in ``("blue",)``, open_play
                ``("blue", "yellow")``, less a team without robots).
            drivers: driver per non-agent robot name (missing ones get the scenario's), or
                one callable for all of them.
            prior: residual prior for the agents (a name of :data:`envs.common.PRIORS` or a
                callable); None: the action is the command.
            residual_scale: residual scale with a prior.
            max_frames: truncation horizon in 1/60 s frames (scenario default when None).
            goal_mode: ``"terminate"`` or ``"kickoff"`` (open_play).
            ball_x_m, ball_inset_m, kicker_distance_m, rotation_deg, receiver_distance_m,
                defender_distance_m, spread_deg: the throw-in's start conditions, each range
                a value or ``(low, high)`` (:class:`envs.scenarios.ThrowInParams`).
            receive_radius_m, receive_speed_m_s: when a robot "gets" the ball (throw_in).
            kickoff_jitter_m, kickoff_yaw_jitter_rad: kick-off layout jitter (open_play).
            corner_inset_m: corner / goal kick spot inside the corner; also keeps throw-ins
                this far from the goal lines.
            restart_clearance_m: distance the non-awarded team keeps at a restart.
            pass_speed_m_s, shot_speed_m_s: kick speeds of the scripted drivers' passes
                and shots.
            reward_*_weight: the reward terms' weights (class docstring, Reward).
            sim_config: the core's configuration; its ``n_blue`` / ``n_yellow`` are replaced
                by this env's.
            backend: the core's frame loop (:class:`~envs.core.SimCore`: ``"auto"``,
                ``"c"`` or ``"python"``); ball touches are exact per physics step with
                ``"python"``, inferred per frame otherwise (:class:`BallTouches`).
            action_config: action scales (:class:`host.action.ActionConfig`).
            render_mode: None or ``"rgb_array"``.
            render_width: image width of ``render()`` in pixels.

        Raises:
            TypeError: an unknown keyword (Python's own message names it).
            ValueError: a value out of its domain (the message names the keyword).
        """
        if scenario not in SCENARIOS:
            raise ValueError(f"scenario must be one of {SCENARIOS}, got {scenario!r}")
        if goal_mode not in GOAL_MODES:
            raise ValueError(f"goal_mode must be one of {GOAL_MODES}, got {goal_mode!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None or one of {self.metadata['render_modes']}, "
                f"got {render_mode!r}"
            )
        defaults = _SCENARIO_DEFAULTS[scenario]
        self.scenario = scenario
        self.goal_mode = goal_mode
        self.render_mode = render_mode
        self.render_width = int(render_width)
        n_blue = defaults["n_blue"] if n_blue is None else n_blue
        n_yellow = defaults["n_yellow"] if n_yellow is None else n_yellow
        if scenario == "throw_in" and n_blue < 2:
            raise ValueError(f"throw_in needs n_blue >= 2 (kicker and receiver), got {n_blue}")
        if controlled is None:  # the scenario's teams that have robots
            counts = {"blue": n_blue, "yellow": n_yellow}
            controlled = tuple(t for t in defaults["controlled"] if counts[t])
        controlled = (controlled,) if isinstance(controlled, str) else tuple(controlled)
        if not controlled or len(set(controlled)) != len(controlled):
            raise ValueError(f"controlled must name distinct teams, got {controlled!r}")
        for team in controlled:
            if team not in TEAMS:
                raise ValueError(f"controlled teams must be 'blue' or 'yellow', got {team!r}")
            if (n_blue if team == "blue" else n_yellow) == 0:
                raise ValueError(f"controlled team {team!r} has no robots")
        self.controlled = tuple(t for t in TEAMS if t in controlled)
        self.max_frames = int(defaults["max_frames"] if max_frames is None else max_frames)
        if self.max_frames < 1:
            raise ValueError(f"max_frames must be >= 1, got {max_frames!r}")
        self.throw_in_params = S.ThrowInParams(
            ball_x_m=ball_x_m,
            ball_inset_m=float(ball_inset_m),
            kicker_distance_m=kicker_distance_m,
            rotation_deg=rotation_deg,
            receiver_distance_m=receiver_distance_m,
            defender_distance_m=defender_distance_m,
            spread_deg=float(spread_deg),
        )
        self.throw_in_params.validate()
        scalars = {
            "residual_scale": residual_scale,
            "receive_radius_m": receive_radius_m,
            "receive_speed_m_s": receive_speed_m_s,
            "kickoff_jitter_m": kickoff_jitter_m,
            "kickoff_yaw_jitter_rad": kickoff_yaw_jitter_rad,
            "corner_inset_m": corner_inset_m,
            "restart_clearance_m": restart_clearance_m,
            "pass_speed_m_s": pass_speed_m_s,
            "shot_speed_m_s": shot_speed_m_s,
        }
        for name, value in scalars.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        self.receive_radius_m = float(receive_radius_m)
        self.receive_speed_m_s = float(receive_speed_m_s)
        self.kickoff_jitter_m = float(kickoff_jitter_m)
        self.kickoff_yaw_jitter_rad = float(kickoff_yaw_jitter_rad)
        self.corner_inset_m = float(corner_inset_m)
        self.restart_clearance_m = float(restart_clearance_m)
        self.weights = {
            "goal": reward_goal_weight,
            "ball_progress": reward_ball_progress_weight,
            "out_of_play": reward_out_of_play_weight,
            "pass": reward_pass_weight,
            "turnover": reward_turnover_weight,
            "pass_progress": reward_pass_progress_weight,
            "ball_distance": reward_ball_distance_weight,
            "time": reward_time_weight,
        }
        for name, value in self.weights.items():
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"reward_{name}_weight must be a finite number, got {value!r}")
        self.reward_terms = REWARD_TERMS[scenario]

        base = SimConfig() if sim_config is None else sim_config
        self.sim_config = dataclasses.replace(base, n_blue=n_blue, n_yellow=n_yellow)
        self.core = SimCore(self.sim_config, backend=backend)
        self.field = self.sim_config.field
        geometry = self.sim_config.robot.geometry
        self._robot_radius = geometry.radius_m
        self._front = geometry.front_distance_m
        self._ball_radius = self.sim_config.ball.radius_m
        self._n = self.core.n_robots
        self._team = self.core.robot_team.copy()
        self._ids = self.core.robot_ids.copy()
        self._row_of = {
            (int(t), int(i)): k for k, (t, i) in enumerate(zip(self._team, self._ids, strict=True))
        }
        self._attack = np.where(self._team == BLUE, 1.0, -1.0)
        self._is_blue = self._team == BLUE
        self._team_list = self._team.tolist()
        self._ids_list = self._ids.tolist()
        self._team_rows = [np.flatnonzero(self._team == team) for team in (BLUE, YELLOW)]
        self._dist_cache: tuple[WorldArrays, np.ndarray] | None = None

        names = self.core.robot_names
        team_codes = {TEAMS.index(t) for t in self.controlled}
        self._agent_rows = np.array(
            [k for k in range(self._n) if int(self._team[k]) in team_codes], dtype=np.int64
        )
        self.possible_agents: list[str] = [names[k] for k in self._agent_rows]
        self.agents: list[str] = []
        self.controller = Controller(
            rows=self._agent_rows,
            names=self.possible_agents,
            action=ActionConfig() if action_config is None else action_config,
            prior=resolve_prior(prior),
            residual_scale=float(residual_scale),
        )
        self._drivers = self._resolve_drivers(drivers, float(pass_speed_m_s), float(shot_speed_m_s))

        has_prior = self.controller.prior is not None
        counts = (int(n_blue), int(n_yellow))
        self._obs_specs = {
            team: ObservationSpec(
                n_team=counts[team] - 1,
                n_opp=counts[1 - team],
                prior=has_prior,
                half_length_m=self.field.half_length_m,
                half_width_m=self.field.half_width_m,
            )
            for team in (BLUE, YELLOW)
            if counts[team]
        }
        # agent indices (into possible_agents) per observation layout: one
        # build_observations call per distinct layout (one for both teams when equal sizes)
        agent_specs = [self._obs_specs[int(self._team[k])] for k in self._agent_rows]
        self._spec_groups = [
            (spec, np.array([i for i, s in enumerate(agent_specs) if s == spec]))
            for spec in dict.fromkeys(agent_specs)
        ]
        self._goal_targets = np.stack(
            [self._attack[self._agent_rows] * self.field.half_length_m, np.zeros(len(agent_specs))],
            axis=1,
        )
        self.action_spaces = {
            a: spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32) for a in self.possible_agents
        }
        self.observation_spaces = {
            a: spaces.Box(-np.inf, np.inf, (self._obs_specs[int(self._team[k])].size,), np.float32)
            for a, k in zip(self.possible_agents, self._agent_rows, strict=True)
        }
        self._touches = BallTouches()
        self._np_random: np.random.Generator | None = None
        self._np_random_seed: int | None = None
        self._world: WorldArrays | None = None
        self._receiver_row = 1 if scenario == "throw_in" else -1

    # ------------------------------------------------------------------ construction

    def _resolve_drivers(
        self, drivers: Mapping[str, Prior] | Prior | None, pass_speed: float, shot_speed: float
    ) -> dict[int, Prior]:
        names = self.core.robot_names
        agent_set = set(self.possible_agents)
        driven = [k for k in range(self._n) if names[k] not in agent_set]
        out = self._default_drivers(driven, pass_speed, shot_speed)
        if drivers is None:
            return out
        if callable(drivers):
            return {k: drivers for k in driven}
        if not isinstance(drivers, Mapping):
            raise ValueError(f"drivers must be None, a callable or a mapping, got {drivers!r}")
        for name, driver in drivers.items():
            if name in agent_set:
                raise ValueError(f"drivers[{name!r}]: {name} is an agent, not a driven robot")
            if name not in names:
                raise ValueError(f"drivers[{name!r}]: no robot {name!r} (robots: {list(names)})")
            if not callable(driver):
                raise ValueError(f"drivers[{name!r}] must be callable, got {driver!r}")
            out[names.index(name)] = driver
        return out

    def _default_drivers(
        self, rows: list[int], pass_speed: float, shot_speed: float
    ) -> dict[int, Prior]:
        kick_max = self.sim_config.robot.kicker.straight_max_speed_m_s
        if self.scenario == "throw_in":
            kicker = S.ThrowInKicker(1, S.kick_power_for_speed(pass_speed, kick_max))
            receiver = S.Receiver()
            defender = S.Interceptor(1, clearance_m=self._min_defender_distance())
            out: dict[int, Prior] = {}
            for k in rows:
                if self._team[k] == YELLOW:
                    out[k] = defender
                else:
                    out[k] = kicker if k == 0 else receiver
            return out
        cfg = self.sim_config
        homes = home_poses(cfg.n_blue, cfg.n_yellow, self.field)
        player = S.OpenPlayPlayer(
            half_length_m=self.field.half_length_m,
            goal_half_width_m=0.5 * self.field.goal_width_m,
            shot_power=S.kick_power_for_speed(shot_speed, kick_max),
            home_y=(
                tuple(float(y) for y in homes[: cfg.n_blue, 1]),
                tuple(float(y) for y in homes[cfg.n_blue :, 1]),
            ),
        )
        return dict.fromkeys(rows, player)

    def _min_defender_distance(self) -> float:
        d = self.throw_in_params.defender_distance_m
        return float(d[0] if isinstance(d, (tuple, list)) else d)

    # ------------------------------------------------------------------ PettingZoo API

    @property
    def np_random(self) -> np.random.Generator:
        """The env's generator (seeded by ``reset(seed=...)``; from entropy if never seeded)."""
        if self._np_random is None:
            self._np_random, self._np_random_seed = seeding.np_random()
        return self._np_random

    def observation_space(self, agent: str) -> spaces.Box:
        """The agent's observation space (the same object at every call)."""
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Box:
        """The agent's action space (the same object at every call)."""
        return self.action_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start an episode; see the class docstring (Seeding)."""
        if seed is not None:
            self._np_random, self._np_random_seed = seeding.np_random(seed)
        rng = self.np_random
        layout = self._sample_layout(rng)
        world = self.core.reset(rng, layout.robot_poses, layout.ball_pos)
        self._touches.attach(self.core)
        self._world = self._align(world)
        self.agents = list(self.possible_agents)
        self._frame = 0
        self._score = [0, 0]
        self._last_touch = -1
        self._kicker_touched = False
        self._ball_start = np.asarray(layout.ball_pos, dtype=np.float64)
        self._remember(self.core.true_state())
        obs = self._observe(self._world)
        base = self._metrics(
            outcome="",
            success=False,
            goal=0,
            restart="",
            restart_team="",
            status=S.BALL_IN_PLAY,
            last_touch="",
        )
        infos = {a: self._agent_info(base, k, {}) for a, k in self._agents_rows()}
        return obs, infos

    def step(
        self, actions: Mapping[str, Any]
    ) -> tuple[
        dict[str, np.ndarray],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Advance one 1/60 s frame with one action per live agent.

        Raises:
            ValueError: an action for an agent not in ``self.agents``, a live agent without
                an action, or a malformed / non-finite action (the message names the agent).
            RuntimeError: the episode has ended (call :meth:`reset`).
        """
        if not self.agents:
            raise RuntimeError("the episode has ended (agents is empty): call reset() first")
        live = self.agents
        unknown = [a for a in actions if a not in live]
        if unknown:
            raise ValueError(f"actions for agents not in self.agents: {unknown} (agents: {live})")
        missing = [a for a in live if a not in actions]
        if missing:
            raise ValueError(f"no action for agents {missing}")
        world = self._world
        agent_commands = self.controller.commands([actions[a] for a in live], self._ids)
        commands: list[RobotCommand] = [None] * self._n  # type: ignore[list-item]
        for row, cmd in zip(self._agent_rows, agent_commands, strict=True):
            commands[row] = cmd
        for row, driver in self._drivers.items():
            commands[row] = driver(world, row)
        world = self.core.step(commands)
        self._frame += 1
        truth = self.core.true_state()
        touches = self._touches.frame(self.core, self._prev_ball, truth)
        if touches:
            self._last_touch = touches[-1]
        if self.scenario == "throw_in":
            terms, events = self._referee_throw_in(truth, touches)
        else:
            terms, events = self._referee_open_play(truth)
        terminated = bool(events["outcome"])
        truncated = not terminated and self._frame >= self.max_frames
        if truncated:
            events["outcome"] = "max_frames"
        self._world = self._align(world)
        obs = self._observe(self._world)
        base = self._metrics(**events)
        rewards, infos = {}, {}
        # _agent_info(base, row, {name: terms[name][row]}) of every agent, column-wise
        columns = [terms[name].tolist() for name in self.reward_terms]
        keys = [f"reward_{name}" for name in self.reward_terms]
        goal = base["goal"]
        for agent, row in self._agents_rows():
            values = [column[row] for column in columns]
            rewards[agent] = float(sum(values))
            info = dict(zip(keys, values, strict=True))
            info.update(base)
            if goal:  # +1 means blue scored: flip for yellow agents
                info["goal"] = int(goal * self._attack[row])
            infos[agent] = info
        terminations = dict.fromkeys(live, terminated)
        truncations = dict.fromkeys(live, truncated)
        if terminated or truncated:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        """A top-down ``(H, W, 3)`` uint8 image (``render_mode="rgb_array"``), drawn by
        :func:`envs.render.render_topdown` (imported on first use) with the tracker's
        estimate overlaid; None without a render mode."""
        if self.render_mode is None:
            gymnasium.logger.warn("render() called without a render_mode; returning None")
            return None
        from envs.render import render_topdown

        return render_topdown(self.core, width=self.render_width, world=self._world)

    def close(self) -> None:
        """Drop the episode's references (the core holds no external resources)."""
        self.agents = []
        self._world = None

    # ------------------------------------------------------------------ helpers

    def _agents_rows(self) -> list[tuple[str, int]]:
        return list(zip(self.possible_agents, self._agent_rows.tolist(), strict=True))

    def _sample_layout(self, rng: np.random.Generator) -> S.Layout:
        cfg = self.sim_config
        if self.scenario == "throw_in":
            return S.sample_throw_in(
                rng, cfg.n_blue, cfg.n_yellow, self.field, self._robot_radius, self.throw_in_params
            )
        return S.sample_kickoff(
            rng,
            cfg.n_blue,
            cfg.n_yellow,
            self.field,
            self._robot_radius,
            self.kickoff_jitter_m,
            self.kickoff_yaw_jitter_rad,
        )

    def _align(self, world: WorldArrays) -> WorldArrays:
        """The tracker's world with one row per core robot, in core order.

        The tracker reports only robots it has seen; a robot it never saw (long vision
        latency, missed detections) gets a zero row with ``visible`` False, so that rows
        stay the core's and the observation layout stays fixed.
        """
        if (
            world.robots.shape[0] == self._n
            and world.robot_team.tolist() == self._team_list  # np.array_equal, 1-D
            and world.robot_ids.tolist() == self._ids_list
        ):
            return world
        robots = np.zeros((self._n, 6))
        visible = np.zeros(self._n, dtype=bool)
        for j, (t, i) in enumerate(
            zip(world.robot_team.tolist(), world.robot_ids.tolist(), strict=True)
        ):
            k = self._row_of.get((t, i))
            if k is not None:
                robots[k] = world.robots[j]
                visible[k] = world.robot_visible[j]
        return WorldArrays(
            t=world.t,
            ball=world.ball,
            ball_visible=world.ball_visible,
            robot_ids=self._ids,
            robot_team=self._team,
            robots=robots,
            robot_visible=visible,
        )

    def _observe(self, world: WorldArrays) -> dict[str, np.ndarray]:
        priors = self.controller.update_priors(world)
        rows = self._agent_rows
        if self.scenario == "throw_in":
            targets = np.repeat(world.ball[None, :2], rows.size, axis=0)
            targets[rows == 0] = world.robots[self._receiver_row, :2]
        else:
            targets = self._goal_targets
        obs: dict[str, np.ndarray] = {}
        for spec, idx in self._spec_groups:
            p = None if priors is None else priors[idx]
            block = build_observations(world, rows[idx], spec, targets[idx], p)
            for i, o in zip(idx.tolist(), block, strict=True):
                obs[self.possible_agents[i]] = o
        return obs

    def _ball_distances(self, truth: WorldArrays) -> np.ndarray:
        """Every robot's distance to the ball in ``truth`` (computed once per ``truth``)."""
        cache = self._dist_cache
        if cache is not None and cache[0] is truth:
            return cache[1]
        dist = np.hypot(*(truth.robots[:, :2] - truth.ball[:2]).T)
        self._dist_cache = (truth, dist)
        return dist

    def _remember(self, truth: WorldArrays) -> None:
        """Ground truth of the frame just ended, for next frame's differences."""
        self._prev_ball = truth.ball.copy()
        self._prev_dist = self._ball_distances(truth).copy()
        if self._receiver_row >= 0:
            self._prev_pass_dist = float(
                np.hypot(*(truth.ball[:2] - truth.robots[self._receiver_row, :2]))
            )

    def _zero_terms(self) -> dict[str, np.ndarray]:
        return {name: np.zeros(self._n) for name in self.reward_terms}

    def _shaping(self, terms: dict[str, np.ndarray], truth: WorldArrays) -> None:
        """The ``ball_distance`` and ``time`` terms (both scenarios)."""
        dist = self._ball_distances(truth)
        w = self.weights["ball_distance"]
        for rows in self._team_rows:
            if rows.size:
                k = int(rows[np.argmin(dist[rows])])
                terms["ball_distance"][k] = w * (self._prev_dist[k] - dist[k])
        terms["time"][:] = self.weights["time"]

    def _zero_sum(self, terms: dict[str, np.ndarray], name: str, blue_value: float) -> None:
        terms[name][:] = np.where(self._is_blue, blue_value, -blue_value)

    def _referee_throw_in(
        self, truth: WorldArrays, touches: list[int]
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        ball = truth.ball
        if 0 in touches:
            self._kicker_touched = True
        yaw = truth.robots[:, 2]
        fronts = truth.robots[:, :2] + self._front * np.stack([np.cos(yaw), np.sin(yaw)], 1)
        slow = math.hypot(ball[3], ball[4]) <= self.receive_speed_m_s
        holds = slow & (np.hypot(*(fronts - ball[:2]).T) <= self.receive_radius_m)
        got = set(touches) | set(np.flatnonzero(holds).tolist())
        receivers = [k for k in got if self._team[k] == BLUE and k != 0]
        defenders = [k for k in got if self._team[k] == YELLOW]
        status = S.ball_status(ball[:3], self.field, self._ball_radius)
        outcome = ""
        if receivers:
            outcome = "success" if self._kicker_touched else "foul"
        elif defenders:
            outcome = "interception"
        elif status != S.BALL_IN_PLAY:
            outcome = "out_of_play"
        terms = self._zero_terms()
        w = self.weights
        if outcome == "success":
            self._zero_sum(terms, "pass", w["pass"])
        elif outcome:
            self._zero_sum(terms, "turnover", -w["turnover"])
        pass_dist = float(np.hypot(*(ball[:2] - truth.robots[self._receiver_row, :2])))
        self._zero_sum(
            terms, "pass_progress", w["pass_progress"] * (self._prev_pass_dist - pass_dist)
        )
        self._shaping(terms, truth)
        self._remember(truth)
        events = {
            "outcome": outcome,
            "success": outcome == "success",
            "goal": 0,
            "restart": "",
            "restart_team": "",
            "status": status,
            "last_touch": self._last_touch_name(),
            "pass_distance_m": (
                float(np.hypot(*(ball[:2] - self._ball_start))) if outcome == "success" else 0.0
            ),
        }
        return terms, events

    def _referee_open_play(
        self, truth: WorldArrays
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        ball = truth.ball
        status = S.ball_status(ball[:3], self.field, self._ball_radius)
        terms = self._zero_terms()
        w = self.weights
        self._zero_sum(terms, "ball_progress", w["ball_progress"] * (ball[0] - self._prev_ball[0]))
        self._shaping(terms, truth)
        outcome, restart, award, goal = "", "", -1, 0
        last_touch = self._last_touch_name()
        if status in (S.GOAL_POS_X, S.GOAL_NEG_X):
            goal = 1 if status == S.GOAL_POS_X else -1  # +1: blue scored
            self._score[BLUE if goal > 0 else YELLOW] += 1
            self._zero_sum(terms, "goal", w["goal"] * goal)
            if self.goal_mode == "terminate":
                outcome = "goal"
            else:
                restart, award = "kickoff", YELLOW if goal > 0 else BLUE  # the conceding team
                self._restart_kickoff()
        elif status != S.BALL_IN_PLAY:
            if self._last_touch >= 0:
                toucher_blue = self._team[self._last_touch] == BLUE
                self._zero_sum(
                    terms, "out_of_play", -w["out_of_play"] * (1 if toucher_blue else -1)
                )
            restart, award = self._restart_out(status, ball)
        if not restart:
            self._remember(truth)
        events = {
            "outcome": outcome,
            "success": False,
            "goal": goal,
            "restart": restart,
            "restart_team": TEAMS[award] if award >= 0 else "",
            "status": status,
            "last_touch": last_touch,
        }
        return terms, events

    # ------------------------------------------------------------------ restarts

    def _restart_out(self, status: str, ball: np.ndarray) -> tuple[str, int]:
        """Place the ball for a throw-in, corner kick or goal kick; return which, and the
        team awarded the ball (:func:`envs.scenarios.restart_placement`)."""
        toucher = int(self._team[self._last_touch]) if self._last_touch >= 0 else -1
        kind, spot, award = S.restart_placement(
            status == S.OVER_TOUCH_LINE,
            self._prev_ball[:2],
            ball,
            toucher,
            self.field,
            self._ball_radius,
            self.corner_inset_m,
        )
        self._place(spot, award)
        return kind, award

    def _place(self, spot: tuple[float, float], award: int) -> None:
        """Put the ball still at ``spot`` and clear the robots around it (class docstring,
        :func:`envs.scenarios.restart_clearance`)."""
        core, data = self.core, self.core.data
        moved = S.restart_clearance(
            spot,
            core.world.robot_qpos(data),
            self._team,
            award,
            self.restart_clearance_m,
            self._robot_radius,
            self._ball_radius,
            self.field,
        )
        for k, pose in moved.items():
            core.world.set_robot(data, k, pose)
        self._set_ball(spot)

    def _restart_kickoff(self) -> None:
        """Put every robot at a fresh kick-off layout and the ball on the centre spot."""
        layout = self._sample_layout(self.np_random)
        data = self.core.data
        for k in range(self._n):
            self.core.world.set_robot(data, k, layout.robot_poses[k])
        self._set_ball(layout.ball_pos)

    def _set_ball(self, xy: tuple[float, float]) -> None:
        self.place_ball((xy[0], xy[1]))

    def place_ball(
        self, position: Sequence[float], velocity: Sequence[float] = (0.0, 0.0, 0.0)
    ) -> None:
        """Put the ball at ``position`` (``(x, y)`` resting, or ``(x, y, z)``) with world
        ``velocity`` (2 or 3 entries), as the referee's restarts do: ``World.set_ball``,
        ``mj_forward`` and the ball model's reset. The last toucher is forgotten and the
        reward terms' differences restart from here. For curricula and tests; the tracker
        sees the ball where it is from the next frames on."""
        core = self.core
        pos = [float(v) for v in position] + [self._ball_radius] * (3 - len(position))
        vel = [float(v) for v in velocity] + [0.0] * (3 - len(velocity))
        core.world.set_ball(core.data, pos, vel)
        mujoco.mj_forward(core.model, core.data)
        core.ball.reset(core.data)
        self._last_touch = -1
        self._remember(core.true_state())

    # ------------------------------------------------------------------ info

    def _last_touch_name(self) -> str:
        return self.core.robot_names[self._last_touch] if self._last_touch >= 0 else ""

    def _metrics(
        self,
        outcome: str,
        success: bool,
        goal: int,
        restart: str,
        restart_team: str,
        status: str,
        last_touch: str,
        pass_distance_m: float = 0.0,
    ) -> dict[str, Any]:
        base: dict[str, Any] = {
            "frame": self._frame,
            "outcome": outcome,
            "success": bool(success),
            "goal": int(goal),
            "score_blue": self._score[BLUE],
            "score_yellow": self._score[YELLOW],
            "restart": restart,
            "restart_team": restart_team,
            "last_touch": last_touch,
            "ball_status": status,
        }
        if self.scenario == "throw_in":
            base["kicker_touched"] = self._kicker_touched
            base["pass_distance_m"] = float(pass_distance_m)
        return base

    def _agent_info(
        self, base: dict[str, Any], row: int, terms: dict[str, float]
    ) -> dict[str, Any]:
        info = {f"reward_{name}": value for name, value in terms.items()}
        info.update(base)
        if base["goal"]:  # +1 means blue scored: flip for yellow agents
            info["goal"] = int(base["goal"] * self._attack[row])
        return info


def parallel_env(scenario: str = "throw_in", **kwargs: Any) -> SSLSoccerEnv:
    """The parallel env (:class:`SSLSoccerEnv`; its docstring lists every keyword).

    Raises:
        TypeError: an unknown keyword, named in the message.
    """
    return SSLSoccerEnv(scenario, **kwargs)


def env(scenario: str = "throw_in", **kwargs: Any) -> AECEnv:
    """The AEC form: :func:`parallel_env` wrapped with ``parallel_to_aec`` (PettingZoo's
    convention; ``OrderEnforcingWrapper`` included)."""
    return parallel_to_aec(parallel_env(scenario, **kwargs))
