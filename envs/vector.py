"""Vectorised skill envs: one :class:`~envs.batch.BatchCore` under a Gymnasium ``VectorEnv``.

:class:`DynamicKickVectorEnv` is ``RoboDragons/DynamicKick-v0`` on ``num_envs`` fields at
once: the same start conditions (:func:`envs.skills.dynamic_kick_layout`), action,
observation (:func:`host.observation.build_observations_batch`), reward terms, metrics,
termination and truncation as :class:`envs.skills.DynamicKickEnv`, computed with array
arithmetic over the fields. Build it with
``gymnasium.make_vec("RoboDragons/DynamicKick-v0", num_envs=K,
vectorization_mode="vector_entry_point")`` or directly.

Autoreset is Gymnasium's ``SAME_STEP`` mode (what stable-baselines3 expects, see
:mod:`train.vec_env`): a field whose episode ends in :meth:`step` is reset within that
step; the observation returned is the new episode's first, the last one is in
``infos["final_obs"]`` (an object array, set where ``infos["_final_obs"]``).

``infos`` holds, per field, arrays of the scalar env's info keys: ``reward_<term>`` and
the metrics (``kick_direction_error_rad`` is NaN until the kick, where the scalar env has
None).

Seeding: ``reset(seed=s)`` seeds field ``i``'s episode generator with ``s + i`` (the start
conditions and domain randomisation of its episodes, as ``DynamicKickEnv.reset(seed=s +
i)``) and the batch's noise generator with ``s``. With the noiseless vision and ideal radio,
field ``i`` gives exactly the episodes of ``DynamicKickEnv`` seeded ``s + i`` (a test checks
it); with noise, the same statistics from another stream of draws.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from envs.batch import BatchCore, field_generators
from envs.common import known_priors, reset_prior
from envs.skills import DynamicKickEnv, dynamic_kick_layout
from firmware_model.config import FRAME_RATE_HZ
from host.action import (
    ACTION_SIZE,
    actions_to_command_rows,
    command_rows_to_actions,
    command_to_row,
)
from host.observation import build_observations_batch

__all__ = ["DynamicKickVectorEnv"]

_TWO_PI = 2.0 * math.pi


def _wrap(a: np.ndarray) -> np.ndarray:
    return np.mod(a + math.pi, _TWO_PI) - math.pi


class DynamicKickVectorEnv(VectorEnv):
    """``RoboDragons/DynamicKick-v0`` on ``num_envs`` fields of one batched core.

    Every keyword of :class:`envs.skills.DynamicKickEnv` is accepted with the same meaning
    and checked by it (``render_mode`` only as None). ``prior`` is a name of
    :func:`envs.common.known_priors` (each field gets its own instance) or None.

    Args:
        num_envs: fields (>= 1).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": []}

    def __init__(self, num_envs: int = 8, **kwargs: Any) -> None:
        if kwargs.get("render_mode") is not None:
            raise ValueError("DynamicKickVectorEnv does not render; use DynamicKickEnv")
        prior = kwargs.get("prior")
        if prior is not None and not isinstance(prior, str):
            raise ValueError(
                "DynamicKickVectorEnv takes a prior by name (each field gets its own "
                f"instance); known: {sorted(known_priors())}"
            )
        if int(num_envs) != num_envs or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        # the scalar env validates every keyword and holds the spec: one source of truth
        spec = DynamicKickEnv(**kwargs)
        self.sim_config = spec.sim_config
        self.num_envs = k = int(num_envs)
        self.core = BatchCore(self.sim_config, k, np.random.default_rng())
        self.field = spec.field
        self.max_frames = spec.max_frames
        self.action_config = spec.controller.action
        self.residual_scale = spec.controller.residual_scale
        self.priors = None if prior is None else [known_priors()[prior]() for _ in range(k)]
        self.obs_spec = spec.obs_spec
        self.starts = dict(spec.starts)
        self.success_angle_rad = spec.success_angle_rad
        self.min_kick_speed = spec.min_kick_speed
        self.weights = dict(spec.weights)
        spec.close()
        self.single_action_space = spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32)
        self.single_observation_space = spaces.Box(
            -np.inf, np.inf, (self.obs_spec.size,), np.float32
        )
        self.action_space = batch_space(self.single_action_space, k)
        self.observation_space = batch_space(self.single_observation_space, k)
        self.render_mode = None
        self._rngs = [seeding.np_random(None)[0] for _ in range(k)]
        self._agents = np.array([0])
        self._ids = self.core.robot_ids
        self._target = np.zeros((k, 2))
        self._frames = np.zeros(k, dtype=np.int64)
        self._prev_dist = np.zeros(k)
        self._prev_face = np.zeros(k)
        self._prev_xy = np.zeros((k, 2))
        self._travel = np.zeros(k)
        self._prior_actions = np.zeros((k, 1, ACTION_SIZE))
        self._world = None
        self._started = False

    # ------------------------------------------------------------------ episodes

    def _reset_fields(self, fields: np.ndarray) -> None:
        poses, balls, vels = [], [], []
        for i in fields.tolist():
            layout, target = dynamic_kick_layout(self._rngs[i], self.starts, self.field)
            poses.append(layout["robot_poses"])
            balls.append(layout["ball_pos"])
            vels.append(layout["ball_vel"])
            self._target[i] = target
        rngs = [self._rngs[i] for i in fields.tolist()]
        self.core.reset(fields, np.array(poses), np.array(balls), np.array(vels), rngs=rngs)
        self._frames[fields] = 0
        truth = self.core.true_state()
        xy = truth.robots[fields, 0, :2]
        self._prev_dist[fields] = np.hypot(*(truth.ball[fields, :2] - xy).T)
        self._prev_face[fields] = self._facing(truth)[fields]
        self._travel[fields] = 0.0
        self._prev_xy[fields] = xy
        if self.priors is not None:
            for i in fields.tolist():
                reset_prior(self.priors[i], self._target[i])

    def _facing(self, truth) -> np.ndarray:
        r = truth.robots[:, 0]
        d = self._target - r[:, :2]
        return np.cos(_wrap(np.arctan2(d[:, 1], d[:, 0]) - r[:, 2]))

    def reset(
        self, *, seed: int | list[int] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode on every field (see the module docstring for the seeding)."""
        k = self.num_envs
        if seed is not None:
            self._rngs = field_generators(self.core, seed, k)
        self._reset_fields(np.arange(k))
        self._world = self.core.world_state()
        self._started = True
        return self._observe(), {}

    # ------------------------------------------------------------------ stepping

    def _observe(self, fields: np.ndarray | None = None) -> np.ndarray:
        """Every field's observation; the priors are evaluated on ``fields`` only (all when
        None), the others keep the prior actions of their last evaluation."""
        world = self._world
        priors = None
        if self.priors is not None:
            chosen = range(self.num_envs) if fields is None else fields.tolist()
            rows = np.zeros((len(chosen), 1, 8), dtype=np.int32)
            for j, i in enumerate(chosen):
                rows[j, 0] = command_to_row(self.priors[i](world.field(i), 0))
            if fields is None:
                self._prior_actions = command_rows_to_actions(rows, self.action_config)
            else:
                self._prior_actions[fields] = command_rows_to_actions(rows, self.action_config)
            priors = self._prior_actions
        obs = build_observations_batch(
            world, self._agents, self.obs_spec, self._target[:, None, :], priors
        )
        return obs[:, 0]

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        acts = np.asarray(actions, dtype=np.float64)
        k = self.num_envs
        if acts.shape != (k, ACTION_SIZE):
            raise ValueError(f"expected actions of shape ({k}, {ACTION_SIZE}), got {acts.shape}")
        acts = acts[:, None, :]
        if self.priors is not None:
            if not np.all(np.isfinite(acts)):
                bad = int(np.flatnonzero(~np.isfinite(acts).all(axis=(1, 2)))[0])
                raise ValueError(f"action of field {bad} (blue_0) is not finite: {acts[bad, 0]}")
            acts = self._prior_actions + self.residual_scale * acts
        rows = actions_to_command_rows(acts, self._ids, self.action_config)
        self.core.step(rows)
        self._frames += 1
        terms, terminated, metrics = self._evaluate()
        truncated = ~terminated & (self._frames >= self.max_frames)
        reward = sum(terms.values())
        infos: dict[str, Any] = {f"reward_{name}": v for name, v in terms.items()}
        infos.update(metrics)
        self._world = self.core.world_state()
        obs = self._observe()
        done = terminated | truncated
        if done.any():
            ended = np.flatnonzero(done)
            final_obs = np.empty(k, dtype=object)
            for i in ended.tolist():
                final_obs[i] = obs[i].copy()
            infos["final_obs"] = final_obs
            infos["_final_obs"] = done.copy()
            self._reset_fields(ended)
            self._world = self.core.world_state()
            obs[ended] = self._observe(ended)[ended]
        return obs, reward.astype(np.float64), terminated, truncated, infos

    def _evaluate(self) -> tuple[dict[str, np.ndarray], np.ndarray, dict[str, np.ndarray]]:
        truth = self.core.true_state()
        r = truth.robots[:, 0]
        ball = truth.ball
        xy = r[:, :2]
        dist = np.hypot(ball[:, 0] - xy[:, 0], ball[:, 1] - xy[:, 1])
        step = np.hypot(*(xy - self._prev_xy).T)
        face = self._facing(truth)
        self._travel += step
        self._prev_xy = xy.copy()
        w = self.weights
        k = self.num_envs
        kicked = self.core.kicked.copy()
        terms = {
            "approach": w["approach"] * (self._prev_dist - dist),
            "face": w["face"] * (face - self._prev_face),
            "kick": np.zeros(k),
            "success": np.zeros(k),
            "time": np.full(k, w["time"]),
        }
        self._prev_dist, self._prev_face = dist, face
        t = self._target
        err = np.abs(
            _wrap(
                np.arctan2(ball[:, 4], ball[:, 3])
                - np.arctan2(t[:, 1] - ball[:, 1], t[:, 0] - ball[:, 0])
            )
        )
        speed = np.hypot(ball[:, 3], ball[:, 4])
        success = kicked & (err < self.success_angle_rad) & (speed >= self.min_kick_speed)
        terms["kick"] = np.where(kicked, w["kick"] * np.cos(err), 0.0)
        terms["success"] = w["success"] * success
        out = (np.abs(ball[:, 0]) > self.field.half_length_m) | (
            np.abs(ball[:, 1]) > self.field.half_width_m
        )
        metrics = {
            "success": success,
            "kicked": kicked,
            "time_s": self._frames / FRAME_RATE_HZ,
            "kick_direction_error_rad": np.where(kicked, err, np.nan),
            "kick_speed_m_s": np.where(kicked, speed, 0.0),
            "robot_distance_m": self._travel.copy(),
        }
        return terms, kicked | out, metrics

    def close_extras(self, **kwargs: Any) -> None:
        self._world = None
