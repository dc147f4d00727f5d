"""``ssl_soccer_v0`` on K fields: a Gymnasium ``VectorEnv`` of (field, agent) sub-envs.

:class:`SoccerVectorEnv` is the batched form of :class:`envs.ssl_soccer_v0.SSLSoccerEnv`
for parameter-sharing multi-agent training: one :class:`~envs.batch.BatchCore` runs
``n_fields`` fields, and every agent of every field is one sub-env of the vector env
(``num_envs = n_fields * len(possible_agents)``). The spec (agents, action, observation,
scenarios, referee, reward terms, termination) is :class:`SSLSoccerEnv`'s; the class
docstring below says only what the batching changes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs import scenarios as S
from envs.batch import BatchCore, field_generators
from envs.common import reset_prior, resolve_prior
from envs.ssl_soccer_v0 import BallTouches, SSLSoccerEnv
from firmware_model.firmware import CMD_FIELDS
from host.action import (
    ACTION_SIZE,
    actions_to_command_rows,
    command_rows_to_actions,
    command_to_row,
)
from host.observation import ObservationSpec, build_observations_batch
from host.world import BLUE, TEAMS, YELLOW, BatchWorldArrays

__all__ = ["SoccerVectorEnv"]

# ball_status codes as small ints (index into _STATUS)
_IN_PLAY, _GOAL_POS, _GOAL_NEG, _TOUCH, _GOAL_LINE = range(5)
_STATUS = np.array(
    [S.BALL_IN_PLAY, S.GOAL_POS_X, S.GOAL_NEG_X, S.OVER_TOUCH_LINE, S.OVER_GOAL_LINE],
    dtype=object,
)
_NOT_HERE = ("backend", "render_width")  # SSLSoccerEnv keywords without meaning here
_SCAN_SLACK_M = 0.05
"""A field's end-of-frame contacts (found at the last physics step's start) are scanned
when some robot's hull is within this gap of the ball plus one physics step of travel of
the ball and of a 6 m/s robot: a ball-robot contact then always passes the test, so the
scan skips only fields that have none."""


def _subset(world: BatchWorldArrays, idx: np.ndarray) -> BatchWorldArrays:
    return BatchWorldArrays(
        t=world.t[idx],
        ball=world.ball[idx],
        ball_visible=world.ball_visible[idx],
        robot_ids=world.robot_ids,
        robot_team=world.robot_team,
        robots=world.robots[idx],
        robot_visible=world.robot_visible[idx],
    )


class SoccerVectorEnv(VectorEnv):
    """``ssl_soccer_v0`` on ``n_fields`` fields of one batched core; sub-envs are the
    (field, agent) pairs.

    **Sub-envs.** ``num_envs = n_fields * n_agents``, field-major: sub-env ``j`` is agent
    ``possible_agents[j % n_agents]`` of field ``j // n_agents`` (:attr:`field_of`,
    :attr:`agent_of`, :meth:`index`). Every agent has the same spaces
    (``single_observation_space``, ``single_action_space``: :class:`SSLSoccerEnv`'s
    per-agent ones). The observation size is ``21 + 7 (n_blue + n_yellow - 1)`` (+ 6 with
    a prior) for both teams (checked at construction: a ``ValueError`` if they differed);
    with unequal teams both controlled the teammate / opponent slots differ, so one shared
    policy reads two layouts.

    **Keywords.** Every keyword of :class:`SSLSoccerEnv` with its meaning and default
    (validated by it: a template ``SSLSoccerEnv`` is built from them and never stepped),
    except ``backend`` (the batch is the C frame loop: touches are per frame, as
    SSLSoccerEnv's ``"c"`` backend) and ``render_width``; ``render_mode`` only None. A
    ``prior`` given by name gets one instance per field (reset at each episode start with
    ``reset(None)``); a callable prior or driver is shared by the fields (drivers and
    priors are called per field with ``world.field(i)``, the only per-frame loop over the
    fields, and only when there are driven robots or a prior).

    **Autoreset** is Gymnasium's ``SAME_STEP`` (:mod:`train.vec_env`): a field whose episode
    ends (every agent of a field terminates or truncates together) is reset within
    :meth:`step`; the observations returned for its sub-envs are the new episode's first,
    the last ones are in ``infos["final_obs"]`` (object array, set where
    ``infos["_final_obs"]``). As :class:`envs.vector.DynamicKickVectorEnv`, the other
    ``infos`` entries are those of the step that ended the episode.

    **Touches** follow :class:`~envs.ssl_soccer_v0.BallTouches`' per-frame path (what
    SSLSoccerEnv does with the C loop): end-of-frame ball-robot contacts, the impact
    inferred from the ball's velocity, the kicks. The impact test runs on arrays (NumPy's
    ``hypot`` and a two-term dot product where BallTouches takes ``math.hypot`` and
    ``np.dot``), which could only differ from it on a threshold within an ulp.

    **infos**: every key of SSLSoccerEnv's per-agent info as a ``(num_envs,)`` array
    (``reward_<term>`` float64, ``frame`` / ``goal`` / ``score_*`` int64, ``success`` /
    ``kicker_touched`` bool, the strings as object arrays); the reward is the sum of the
    ``reward_<term>`` arrays in :data:`~envs.ssl_soccer_v0.REWARD_TERMS` order.

    **Seeding.** ``reset(seed=s)`` seeds field ``i``'s generator with ``s + i`` (or
    ``seed[i]`` for a list): its layouts, kick-off restarts and domain randomisation, in
    the order ``SSLSoccerEnv.reset(seed=s + i)`` draws them, and the batch's noise
    generator (radio, vision) with ``s``. With the noiseless vision and the ideal radio
    field ``i`` plays exactly SSLSoccerEnv's episodes seeded ``s + i`` (its later episodes:
    ``reset()`` without a seed); with noise, the same statistics from another stream.

    Args:
        scenario: ``"open_play"`` (default) or ``"throw_in"``.
        n_fields: fields (>= 1).
        render_mode: None only.
        **kwargs: :class:`SSLSoccerEnv`'s keywords.

    Raises:
        TypeError: an unknown keyword, or ``backend`` / ``render_width``.
        ValueError: a value out of its domain.
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(
        self,
        scenario: str = "open_play",
        n_fields: int = 8,
        *,
        render_mode: str | None = None,
        **kwargs: Any,
    ) -> None:
        if render_mode is not None:
            raise ValueError("SoccerVectorEnv does not render; use SSLSoccerEnv")
        for key in _NOT_HERE:
            if key in kwargs:
                raise TypeError(f"SoccerVectorEnv takes no keyword {key!r}")
        if isinstance(n_fields, bool) or int(n_fields) != n_fields or n_fields < 1:
            raise ValueError(f"n_fields must be a positive integer, got {n_fields!r}")
        spec = SSLSoccerEnv(scenario, backend="python", **kwargs)
        self._spec = spec
        self.scenario = spec.scenario
        self.goal_mode = spec.goal_mode
        self.max_frames = spec.max_frames
        self.controlled = spec.controlled
        self.weights = dict(spec.weights)
        self.reward_terms = spec.reward_terms
        self.sim_config = cfg = spec.sim_config
        self.field = spec.field
        self.receive_radius_m = spec.receive_radius_m
        self.receive_speed_m_s = spec.receive_speed_m_s
        self.corner_inset_m = spec.corner_inset_m
        self.restart_clearance_m = spec.restart_clearance_m
        self.render_mode = None

        self.n_fields = k = int(n_fields)
        self.core = core = BatchCore(cfg, k, np.random.default_rng())
        self.possible_agents: list[str] = list(spec.possible_agents)
        self.n_agents = m = len(self.possible_agents)
        self.num_envs = k * m
        self.field_of = np.repeat(np.arange(k), m)
        self.agent_of = np.tile(np.arange(m), k)
        self.sub_env_agents = [self.possible_agents[a] for a in self.agent_of.tolist()]

        sizes = {a: spec.observation_spaces[a].shape for a in self.possible_agents}
        if len(set(sizes.values())) != 1:
            raise ValueError(
                f"the agents' observation sizes differ ({sizes}): one shared space cannot hold them"
            )
        self.single_observation_space = spaces.Box(
            -np.inf, np.inf, sizes[self.possible_agents[0]], np.float32
        )
        self.single_action_space = spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)

        # robots and teams (core rows, blue first)
        self._n = n = core.n_robots
        self._team = core.robot_team.copy()
        self._ids = core.robot_ids.copy()
        self._is_blue = self._team == BLUE
        self._attack = np.where(self._is_blue, 1.0, -1.0)
        self._team_rows = [np.flatnonzero(self._team == t) for t in (BLUE, YELLOW)]
        self._names = np.array([*core.robot_names, ""], dtype=object)  # [-1] -> ""
        self._agent_rows = spec.controller.rows.copy()
        self._action = spec.controller.action
        self._residual_scale = spec.controller.residual_scale
        self._drivers = [(row, spec._drivers[row]) for row in sorted(spec._drivers)]
        self._robot_radius = cfg.robot.geometry.radius_m
        self._front = cfg.robot.geometry.front_distance_m
        self._ball_radius = cfg.ball.radius_m
        self._receiver_row = 1 if self.scenario == "throw_in" else -1
        self._receiver_agents = self._agent_rows == 0  # agents whose target is the receiver

        # priors: one instance per field for a named prior, a callable shared
        prior = kwargs.get("prior")
        if prior is None:
            self._priors: list | None = None
        elif isinstance(prior, str):
            self._priors = [resolve_prior(prior) for _ in range(k)]
        else:
            self._priors = [prior] * k
        self._per_field_priors = isinstance(prior, str)
        self._prior_actions = np.zeros((k, m, ACTION_SIZE))

        counts = (cfg.n_blue, cfg.n_yellow)
        agent_specs = [
            ObservationSpec(
                n_team=counts[t] - 1,
                n_opp=counts[1 - t],
                prior=self._priors is not None,
                half_length_m=self.field.half_length_m,
                half_width_m=self.field.half_width_m,
            )
            for t in self._team[self._agent_rows].tolist()
        ]
        self._spec_groups = [
            (s, np.array([i for i, t in enumerate(agent_specs) if t == s]))
            for s in dict.fromkeys(agent_specs)
        ]
        goal_targets = np.stack(
            [self._attack[self._agent_rows] * self.field.half_length_m, np.zeros(m)], axis=1
        )
        self._goal_targets = np.broadcast_to(goal_targets, (k, m, 2))

        # ball touches, per frame (BallTouches' per-frame path, array-wise)
        touches = BallTouches()
        self._speed_tol = touches.speed_tol_m_s
        self._cos_turn = math.cos(touches.turn_tol_rad)
        self._reach = touches.reach_m
        self._hull = self._robot_radius + self._ball_radius
        self._slide = np.zeros(k)  # per field: a frame of sliding deceleration
        self._ground = np.zeros(k)  # per field: resting height + tolerance
        self._geom_maps: dict[int, tuple[int, np.ndarray, object]] = {}

        # per-field episode state
        self._rngs = [seeding.np_random(None)[0] for _ in range(k)]
        self._frames = np.zeros(k, dtype=np.int64)
        self._score = np.zeros((k, 2), dtype=np.int64)
        self._last_touch = np.full(k, -1, dtype=np.int64)
        self._kicker_touched = np.zeros(k, dtype=bool)
        self._ball_start = np.zeros((k, 2))
        self._prev_ball = np.zeros((k, 6))
        self._prev_dist = np.zeros((k, n))
        self._prev_pass_dist = np.zeros(k)
        self._rows = np.zeros((k, n, CMD_FIELDS), dtype=np.int32)
        self._dist_cache: tuple[object, np.ndarray] | None = None
        self._world: BatchWorldArrays | None = None
        self._started = False

    # ------------------------------------------------------------------ helpers

    def index(self, field: int, agent: str) -> int:
        """The sub-env of ``agent`` on ``field``."""
        return int(field) * self.n_agents + self.possible_agents.index(agent)

    def _distances(self, truth: BatchWorldArrays) -> np.ndarray:
        """(K, n) robot-to-ball distances in ``truth`` (computed once per ``truth``)."""
        cache = self._dist_cache
        if cache is not None and cache[0] is truth:
            return cache[1]
        r, b = truth.robots, truth.ball
        dist = np.hypot(r[..., 0] - b[:, None, 0], r[..., 1] - b[:, None, 1])
        self._dist_cache = (truth, dist)
        return dist

    def _remember(self, truth: BatchWorldArrays, idx: np.ndarray | None = None) -> None:
        """Ground truth of the frame just ended, for the next frame's differences."""
        sel = slice(None) if idx is None else idx
        self._prev_ball[sel] = truth.ball[sel]
        self._prev_dist[sel] = self._distances(truth)[sel]
        if self._receiver_row >= 0:
            d = truth.ball[sel, :2] - truth.robots[sel, self._receiver_row, :2]
            self._prev_pass_dist[sel] = np.hypot(d[:, 0], d[:, 1])

    def _geom_map(self, i: int) -> tuple[int, np.ndarray]:
        """Field ``i``'s ball geom and geom -> robot row map (-1: not a robot)."""
        world = self.core.fields[i].world
        hit = self._geom_maps.get(id(world))
        if hit is None or hit[2] is not world:
            geom_robot = np.full(world.model.ngeom, -1, dtype=np.int64)
            geom_robot[world.robot_geom_id] = np.arange(world.n_robots)
            hit = (int(world.ball_geom_id), geom_robot, world)
            self._geom_maps[id(world)] = hit
        return hit[0], hit[1]

    # ------------------------------------------------------------------ episodes

    def reset(
        self, *, seed: int | Sequence[int] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode on every field (class docstring: Seeding); ``options`` are
        accepted and unused."""
        k = self.n_fields
        if seed is not None:
            self._rngs = field_generators(self.core, seed, k)
        idx = np.arange(k)
        self._reset_fields(idx)
        self._world = self.core.world_state()
        self._started = True
        obs = self._observe(self._world)
        base = self._base_infos(
            outcome=np.full(k, "", dtype=object),
            success=np.zeros(k, dtype=bool),
            goal=np.zeros(k, dtype=np.int64),
            restart=np.full(k, "", dtype=object),
            restart_team=np.full(k, "", dtype=object),
            status=np.full(k, S.BALL_IN_PLAY, dtype=object),
            last_touch=np.full(k, "", dtype=object),
            pass_distance=np.zeros(k),
        )
        return obs.reshape(self.num_envs, -1), base

    def _reset_fields(self, idx: np.ndarray) -> None:
        poses, balls = [], []
        for i in idx.tolist():
            layout = self._spec._sample_layout(self._rngs[i])
            poses.append(layout.robot_poses)
            balls.append(layout.ball_pos)
        rngs = [self._rngs[i] for i in idx.tolist()]
        self.core.reset(idx, np.array(poses), np.array(balls), rngs=rngs)
        dt = self.core.frame_dt
        for i in idx.tolist():
            ball_cfg = self.core.field_config(i).ball
            self._slide[i] = ball_cfg.slide_deceleration_m_s2 * dt
            self._ground[i] = ball_cfg.radius_m + ball_cfg.ground_tolerance_m
            if self._priors is not None and self._per_field_priors:
                reset_prior(self._priors[i], None)
        self._ball_start[idx] = np.array(balls, dtype=np.float64).reshape(-1, 2)
        self._frames[idx] = 0
        self._score[idx] = 0
        self._last_touch[idx] = -1
        self._kicker_touched[idx] = False
        self._remember(self.core.true_state(), idx)

    # ------------------------------------------------------------------ stepping

    def _observe(self, world: BatchWorldArrays, idx: np.ndarray | None = None) -> np.ndarray:
        """(fields, n_agents, size) observations of ``world`` (all fields, or ``idx``)."""
        w = world if idx is None else _subset(world, idx)
        kk = w.ball.shape[0]
        rows = self._agent_rows
        priors = None
        if self._priors is not None:
            cmd_rows = np.zeros((kk, rows.size, CMD_FIELDS), dtype=np.int32)
            fields = range(kk) if idx is None else idx.tolist()
            for j, i in enumerate(fields):
                wf = w.field(j)
                prior = self._priors[i]
                cmd_rows[j] = [command_to_row(prior(wf, row)) for row in rows.tolist()]
            priors = command_rows_to_actions(cmd_rows, self._action)
            if idx is None:
                self._prior_actions[:] = priors
            else:
                self._prior_actions[idx] = priors
        if self.scenario == "throw_in":
            targets = np.repeat(w.ball[:, None, :2], rows.size, axis=1)
            targets[:, self._receiver_agents] = w.robots[:, None, self._receiver_row, :2]
        else:
            targets = self._goal_targets[:kk]
        obs = np.empty((kk, rows.size, self.single_observation_space.shape[0]), np.float32)
        for spec, a in self._spec_groups:
            p = None if priors is None else priors[:, a]
            obs[:, a] = build_observations_batch(w, rows[a], spec, targets[:, a], p)
        return obs

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Advance every field one 1/60 s frame with one action per sub-env.

        Raises:
            ValueError: actions not of shape ``(num_envs, 6)``, or a non-finite action (the
                message names the sub-env, its field and its agent).
            RuntimeError: :meth:`reset` was never called.
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        k, m = self.n_fields, self.n_agents
        acts = np.asarray(actions, dtype=np.float64)
        if acts.shape != (self.num_envs, ACTION_SIZE):
            raise ValueError(
                f"expected actions of shape ({self.num_envs}, {ACTION_SIZE}), got {acts.shape}"
            )
        finite = np.isfinite(acts).all(axis=1)
        if not finite.all():
            j = int(np.flatnonzero(~finite)[0])
            raise ValueError(
                f"action of sub-env {j} (field {j // m}, agent {self.sub_env_agents[j]}) is "
                f"not finite: {acts[j].tolist()}"
            )
        acts = acts.reshape(k, m, ACTION_SIZE)
        if self._priors is not None:
            acts = self._prior_actions + self._residual_scale * acts
        rows = self._rows
        rows[:, self._agent_rows] = actions_to_command_rows(
            acts, self._ids[self._agent_rows], self._action
        )
        if self._drivers:
            world = self._world
            for i in range(k):
                wf = world.field(i)
                for row, driver in self._drivers:
                    rows[i, row] = command_to_row(driver(wf, row))
        self.core.step(rows)
        self._frames += 1
        truth = self.core.true_state()
        touched = self._touches(truth)
        if self.scenario == "throw_in":
            terms, ev = self._referee_throw_in(truth, touched)
        else:
            terms, ev = self._referee_open_play(truth)
        terminated = ev["outcome"] != ""
        truncated = ~terminated & (self._frames >= self.max_frames)
        ev["outcome"][truncated] = "max_frames"
        self._world = self.core.world_state()
        obs = self._observe(self._world)
        ar = self._agent_rows
        infos = {f"reward_{name}": terms[name][:, ar].reshape(-1) for name in self.reward_terms}
        reward = sum(infos.values())
        infos.update(self._base_infos(**ev))
        done = terminated | truncated
        if done.any():
            idx = np.flatnonzero(done)
            final_obs = np.empty(self.num_envs, dtype=object)
            final_mask = np.repeat(done, m)
            for i in idx.tolist():
                for a in range(m):
                    final_obs[i * m + a] = obs[i, a].copy()
            infos["final_obs"] = final_obs
            infos["_final_obs"] = final_mask
            self._reset_fields(idx)
            self._world = self.core.world_state()
            obs[idx] = self._observe(self._world, idx)
        return (
            obs.reshape(self.num_envs, -1),
            np.asarray(reward, dtype=np.float64),
            np.repeat(terminated, m),
            np.repeat(truncated, m),
            infos,
        )

    # ------------------------------------------------------------------ touches

    def _touches(self, truth: BatchWorldArrays) -> np.ndarray | None:
        """:meth:`BallTouches.frame <envs.ssl_soccer_v0.BallTouches.frame>`'s per-frame
        path on every field: updates the last toucher; returns the (K, n) touched mask
        (throw_in) or None.

        The impact inference is array arithmetic over the fields; contacts are scanned only
        on fields with a robot within reach of the ball, and the touch lists are assembled
        only on fields with a contact, an impact or a kick.
        """
        k = self.n_fields
        ball, prev = truth.ball, self._prev_ball
        dist = self._distances(truth)
        gap = dist - self._hull
        k_near = gap.argmin(axis=1)
        g_near = gap[np.arange(k), k_near]
        v0x, v0y, v1x, v1y = prev[:, 3], prev[:, 4], ball[:, 3], ball[:, 4]
        s0 = np.hypot(v0x, v0y)
        s1 = np.hypot(v1x, v1y)
        tol = self._speed_tol
        hit = (s1 > s0 + tol) | (s0 - s1 > self._slide + tol)
        turn = ~hit & (s0 > tol) & (s1 > tol)
        if turn.any():
            with np.errstate(divide="ignore", invalid="ignore"):
                cos = (v0x * v1x + v0y * v1y) / (s0 * s1)
            hit |= turn & (cos < self._cos_turn)
        hit &= (prev[:, 2] <= self._ground) & (ball[:, 2] <= self._ground)
        impact = np.where(
            hit & (g_near <= self._reach + np.maximum(s0, s1) * self.core.frame_dt), k_near, -1
        )
        scan_reach = _SCAN_SLACK_M + (s1 + 6.0) * self.core.dt
        near = np.flatnonzero(g_near <= scan_reach)
        contact = [i for i in near.tolist() if self.core.fields[i].data.ncon]
        rare = set(contact) | set(np.flatnonzero(impact >= 0).tolist())
        kicks: dict[int, list[int]] = {}
        if self.core.kicked.any():
            for kick in self.core.kicks:
                kicks.setdefault(kick[0], []).append(kick[1])
            rare |= set(kicks)
        touched = np.zeros((k, self._n), dtype=bool) if self.scenario == "throw_in" else None
        scanned = set(contact)
        for i in sorted(rare):
            rows: list[int] = []
            if i in scanned:
                bg, geom_robot = self._geom_map(i)
                g = self.core.fields[i].data.contact.geom
                r = np.where(
                    g[:, 0] == bg,
                    geom_robot[g[:, 1]],
                    np.where(g[:, 1] == bg, geom_robot[g[:, 0]], -1),
                )
                r = r[r >= 0]
                if r.size:
                    keep = np.ones(r.size, dtype=bool)
                    keep[1:] = r[1:] != r[:-1]  # BallTouches._scan: no repeat of the last
                    rows = r[keep].tolist()
            kr = int(impact[i])
            if kr >= 0 and kr not in rows:
                rows.append(kr)
            for robot in kicks.get(i, ()):
                if robot not in rows:
                    rows.append(robot)
            if rows:
                self._last_touch[i] = rows[-1]
                if touched is not None:
                    touched[i, rows] = True
        return touched

    # ------------------------------------------------------------------ referee

    def _ball_status(self, ball: np.ndarray) -> np.ndarray:
        """:func:`envs.scenarios.ball_status` of every field, as codes into ``_STATUS``."""
        f, r = self.field, self._ball_radius
        x, y, z = ball[:, 0], ball[:, 1], ball[:, 2]
        over_x = np.abs(x) > f.half_length_m + r
        in_goal = (np.abs(y) < 0.5 * f.goal_width_m) & (z < f.goal_height_m)
        goal = np.where(x > 0, _GOAL_POS, _GOAL_NEG)
        touch = np.where(np.abs(y) > f.half_width_m + r, _TOUCH, _IN_PLAY)
        return np.where(over_x, np.where(in_goal, goal, _GOAL_LINE), touch)

    def _zero_sum(self, value: np.ndarray) -> np.ndarray:
        """(K, n): ``value`` (K,) to blue's robots, its negation to yellow's."""
        v = value[:, None]
        return np.where(self._is_blue[None, :], v, -v)

    def _shaping(self, terms: dict[str, np.ndarray], truth: BatchWorldArrays) -> None:
        """The ``ball_distance`` and ``time`` terms (both scenarios)."""
        dist = self._distances(truth)
        w = self.weights["ball_distance"]
        ar = np.arange(self.n_fields)
        for rows in self._team_rows:
            if rows.size:
                kk = rows[dist[:, rows].argmin(axis=1)]
                terms["ball_distance"][ar, kk] = w * (self._prev_dist[ar, kk] - dist[ar, kk])
        terms["time"][:] = self.weights["time"]

    def _zero_terms(self) -> dict[str, np.ndarray]:
        return {name: np.zeros((self.n_fields, self._n)) for name in self.reward_terms}

    def _referee_open_play(
        self, truth: BatchWorldArrays
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        k = self.n_fields
        ball = truth.ball
        status = self._ball_status(ball)
        w = self.weights
        terms = self._zero_terms()
        terms["ball_progress"][:] = self._zero_sum(
            w["ball_progress"] * (ball[:, 0] - self._prev_ball[:, 0])
        )
        self._shaping(terms, truth)
        goal = np.where(status == _GOAL_POS, 1, np.where(status == _GOAL_NEG, -1, 0))
        outcome = np.full(k, "", dtype=object)
        restart = np.full(k, "", dtype=object)
        award = np.full(k, -1, dtype=np.int64)
        last_touch = self._names[self._last_touch]
        scored = goal != 0
        if scored.any():
            self._score[:, BLUE] += goal > 0
            self._score[:, YELLOW] += goal < 0
            terms["goal"][scored] = self._zero_sum(w["goal"] * goal[scored])
            if self.goal_mode == "terminate":
                outcome[scored] = "goal"
        out = (status != _IN_PLAY) & ~scored
        if out.any():
            known = out & (self._last_touch >= 0)
            if known.any():
                toucher_blue = self._team[self._last_touch[known]] == BLUE
                sign = np.where(toucher_blue, 1, -1)
                terms["out_of_play"][known] = self._zero_sum(-w["out_of_play"] * sign)
        restarted = out.copy()
        if self.goal_mode != "terminate":
            restarted |= scored
        for i in np.flatnonzero(restarted).tolist():
            if scored[i]:
                restart[i] = "kickoff"
                award[i] = YELLOW if goal[i] > 0 else BLUE  # the conceding team
                self._restart_kickoff(i)
            else:
                restart[i], award[i] = self._restart_out(i, int(status[i]), ball[i])
        if restarted.any():
            self._remember(truth, np.flatnonzero(~restarted))
        else:
            self._remember(truth)
        teams = np.array([*TEAMS, ""], dtype=object)
        events = {
            "outcome": outcome,
            "success": np.zeros(k, dtype=bool),
            "goal": goal,
            "restart": restart,
            "restart_team": teams[award],
            "status": _STATUS[status],
            "last_touch": last_touch,
            "pass_distance": np.zeros(k),
        }
        return terms, events

    def _referee_throw_in(
        self, truth: BatchWorldArrays, touched: np.ndarray
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        k = self.n_fields
        ball = truth.ball
        robots = truth.robots
        self._kicker_touched |= touched[:, 0]
        yaw = robots[..., 2]
        fx = robots[..., 0] + self._front * np.cos(yaw)
        fy = robots[..., 1] + self._front * np.sin(yaw)
        slow = np.hypot(ball[:, 3], ball[:, 4]) <= self.receive_speed_m_s
        holds = slow[:, None] & (
            np.hypot(fx - ball[:, None, 0], fy - ball[:, None, 1]) <= self.receive_radius_m
        )
        got = touched | holds
        receiver = self._is_blue.copy()
        receiver[0] = False
        receivers = (got & receiver[None, :]).any(axis=1)
        defenders = (got & ~self._is_blue[None, :]).any(axis=1)
        status = self._ball_status(ball)
        outcome = np.full(k, "", dtype=object)
        outcome[status != _IN_PLAY] = "out_of_play"
        outcome[defenders] = "interception"
        outcome[receivers] = np.where(self._kicker_touched[receivers], "success", "foul")
        success = outcome == "success"
        terms = self._zero_terms()
        w = self.weights
        if success.any():
            terms["pass"][success] = self._zero_sum(np.full(int(success.sum()), w["pass"]))
        lost = (outcome != "") & ~success
        if lost.any():
            terms["turnover"][lost] = self._zero_sum(np.full(int(lost.sum()), -w["turnover"]))
        d = ball[:, :2] - robots[:, self._receiver_row, :2]
        pass_dist = np.hypot(d[:, 0], d[:, 1])
        terms["pass_progress"][:] = self._zero_sum(
            w["pass_progress"] * (self._prev_pass_dist - pass_dist)
        )
        self._shaping(terms, truth)
        self._remember(truth)
        travel = ball[:, :2] - self._ball_start
        events = {
            "outcome": outcome,
            "success": success,
            "goal": np.zeros(k, dtype=np.int64),
            "restart": np.full(k, "", dtype=object),
            "restart_team": np.full(k, "", dtype=object),
            "status": _STATUS[status],
            "last_touch": self._names[self._last_touch],
            "pass_distance": np.where(success, np.hypot(travel[:, 0], travel[:, 1]), 0.0),
        }
        return terms, events

    # ------------------------------------------------------------------ restarts

    def _restart_out(self, i: int, status: int, ball: np.ndarray) -> tuple[str, int]:
        """SSLSoccerEnv's throw-in / corner kick / goal kick placement on field ``i``."""
        last = int(self._last_touch[i])
        kind, spot, award = S.restart_placement(
            status == _TOUCH,
            self._prev_ball[i, :2],
            ball,
            int(self._team[last]) if last >= 0 else -1,
            self.field,
            self._ball_radius,
            self.corner_inset_m,
        )
        self._place(i, spot, award)
        return kind, award

    def _place(self, i: int, spot: tuple[float, float], award: int) -> None:
        """Ball still at ``spot`` on field ``i``, robots cleared around it (SSLSoccerEnv)."""
        moved = S.restart_clearance(
            spot,
            self.core.qpos[i, : 3 * self._n].reshape(self._n, 3),
            self._team,
            award,
            self.restart_clearance_m,
            self._robot_radius,
            self._ball_radius,
            self.field,
        )
        self.place_ball(i, spot, robots=moved)

    def _restart_kickoff(self, i: int) -> None:
        """A fresh kick-off layout on field ``i`` (drawn from its generator)."""
        layout = self._spec._sample_layout(self._rngs[i])
        robots = {k: layout.robot_poses[k] for k in range(self._n)}
        self.place_ball(i, layout.ball_pos, robots=robots)

    def place_ball(
        self,
        field: int,
        position: Sequence[float],
        velocity: Sequence[float] = (0.0, 0.0, 0.0),
        robots: dict[int, Sequence[float]] | None = None,
    ) -> None:
        """:meth:`SSLSoccerEnv.place_ball <envs.ssl_soccer_v0.SSLSoccerEnv.place_ball>` on
        one field (curricula, tests): the ball to ``position`` with ``velocity`` (and robot
        rows to world poses ``robots[row] = (x, y, yaw)`` at rest, first); the field's last
        toucher is forgotten and its reward differences restart from here."""
        i = int(field)
        if not 0 <= i < self.n_fields:
            raise ValueError(f"field must be in 0..{self.n_fields - 1}, got {field!r}")
        self.core.place(i, ball=tuple(position), ball_vel=tuple(velocity), robots=robots)
        self._last_touch[i] = -1
        self._remember(self.core.true_state(), np.array([i]))

    # ------------------------------------------------------------------ info

    def _base_infos(
        self,
        outcome: np.ndarray,
        success: np.ndarray,
        goal: np.ndarray,
        restart: np.ndarray,
        restart_team: np.ndarray,
        status: np.ndarray,
        last_touch: np.ndarray,
        pass_distance: np.ndarray,
    ) -> dict[str, np.ndarray]:
        """SSLSoccerEnv's per-agent metrics, one entry per sub-env."""
        m = self.n_agents

        def rep(a: np.ndarray) -> np.ndarray:
            return np.repeat(a, m)

        attack = np.tile(self._attack[self._agent_rows], self.n_fields)
        base: dict[str, np.ndarray] = {
            "frame": rep(self._frames),
            "outcome": rep(outcome),
            "success": rep(success),
            "goal": (rep(goal) * attack).astype(np.int64),
            "score_blue": rep(self._score[:, BLUE]),
            "score_yellow": rep(self._score[:, YELLOW]),
            "restart": rep(restart),
            "restart_team": rep(restart_team),
            "last_touch": rep(last_touch),
            "ball_status": rep(status),
        }
        if self.scenario == "throw_in":
            base["kicker_touched"] = rep(self._kicker_touched)
            base["pass_distance_m"] = rep(pass_distance)
        return base

    def close_extras(self, **kwargs: Any) -> None:
        self._world = None
        self._started = False
