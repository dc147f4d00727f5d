"""The pieces RLlib (new API stack: EnvRunner, RLModule, Learner) trains ``ssl_soccer_v0``
with: a vectorised multi-agent env over the batched core, its env runner, the shared
observation filter and the residual PPO module. Needs the ``scale`` extra (``ray``).

**The env.** RLlib's :class:`~ray.rllib.env.multi_agent_env_runner.MultiAgentEnvRunner`
steps a :class:`~ray.rllib.env.vector.vector_multi_agent_env.VectorMultiAgentEnv` of
``num_envs_per_env_runner`` sub-envs; its own vectoriser (``SyncVectorMultiAgentEnv``) would
hold one single-field core per sub-env. :class:`SoccerFieldsVectorEnv` is one instead that
holds **one batched core of K fields** (the SB3 trainer's env, :data:`train.envs.
ENV_BUILDERS`, for the throw-in :func:`train.soccer_vec.build_throw_in`: the same priors,
learners, rewards and randomisation): sub-env ``i`` is field ``i``, its agents the learners
(the throw-in's ``blue_0``, ``blue_1``, ``blue_2``; a skill env's one robot, ``blue_0``); the
scripted robots (yellow) stay inside the core. Each field's episode is an RLlib episode of its own
(``terminated`` and ``truncated`` kept apart: the horizon ``max_frames`` truncates and
bootstraps).

RLlib resets a sub-env on the step *after* its episode ended ("next step" autoreset: that
step's actions for it are empty and what it returns is the new episode's first
observation), while the core resets a field within the step that ended it and steps every
field every frame. So a new episode's first observation is the reset world advanced one
frame by the prior (a zero residual): each RLlib episode starts one frame (1/60 s) after the
reset, with the same horizon frame, and the reward of that frame is not learnt from. The
seeded evaluation (:func:`train.soccer_vec.evaluate_for_training`) is unaffected.

**Parameter sharing.** Every learner maps to one module, ``blue`` (:func:`policy_mapping`:
by team, the agent id's prefix), so one network drives the three robots as SB3's
:class:`train.soccer_vec.SoccerSharedVecEnv` does. :class:`SharedMeanStdFilter` is RLlib's
``MeanStdFilter`` with one running mean/std over every agent's observations (RLlib's own
keeps one per agent id), merged across env runners by RLlib after each iteration, like
SB3's single ``VecNormalize``; ``train.export`` bakes it into the exported graph.
:class:`ResidualPPOModule` is RLlib's default PPO module (separate actor and critic MLPs,
state-independent log std, ``free_log_std``) whose actor's last layer is zeroed at
construction (``zero_init_residual``: step 0 is the classical skill) and whose log std
starts at ``log_std_init`` (6 values).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.connectors.env_to_module.mean_std_filter import MeanStdFilter, _MeanStdFilter
from ray.rllib.env.env_context import EnvContext
from ray.rllib.env.multi_agent_env import MultiAgentEnv
from ray.rllib.env.multi_agent_env_runner import MultiAgentEnvRunner
from ray.rllib.env.vector.vector_multi_agent_env import VectorMultiAgentEnv

__all__ = [
    "EpisodeMetrics",
    "MODULE_ID",
    "ResidualPPOModule",
    "SharedMeanStdFilter",
    "SoccerEnvRunner",
    "SoccerFieldsVectorEnv",
    "policy_mapping",
]

MODULE_ID = "blue"
"""The one shared module of the learning team."""


def policy_mapping(agent_id: str, episode: Any = None, **kwargs: Any) -> str:
    """Agent -> module: by team (``blue_1`` -> ``blue``)."""
    return str(agent_id).rsplit("_", 1)[0]


class _Field(MultiAgentEnv):
    """What RLlib reads of one sub-env (agents and their spaces); the stepping is the
    vector env's."""

    def __init__(self, agents: list[str], obs_space: gym.Space, act_space: gym.Space):
        super().__init__()
        self.possible_agents = list(agents)
        self.agents = list(agents)
        self.observation_spaces = dict.fromkeys(agents, obs_space)
        self.action_spaces = dict.fromkeys(agents, act_space)

    def reset(self, *, seed=None, options=None):  # pragma: no cover - never called
        raise RuntimeError("a field is stepped by SoccerFieldsVectorEnv")

    def step(self, action_dict):  # pragma: no cover - never called
        raise RuntimeError("a field is stepped by SoccerFieldsVectorEnv")


SKILL_AGENT = "blue_0"
"""The agent id of a skill env's one robot (CirclePass-v0, DynamicKick-v0)."""


def build_fields(n_fields: int, env_config: Mapping[str, Any]):
    """The SB3 trainer's ``VecEnv`` of ``env_config["env_id"]`` on ``n_fields`` fields
    (:data:`train.envs.ENV_BUILDERS`) and its learners (the throw-in's, or
    :data:`SKILL_AGENT`)."""
    from train.envs import ENV_BUILDERS

    venv = ENV_BUILDERS[env_config["env_id"]](
        int(n_fields),
        dict(env_config.get("env_kwargs") or {}),
        prior=env_config.get("prior"),
        residual_scale=env_config.get("residual_scale"),
        randomization=env_config.get("randomization"),
    )
    inner = venv
    while not hasattr(inner, "learners") and hasattr(inner, "venv"):
        inner = inner.venv
    learners = list(getattr(inner, "learners", [SKILL_AGENT]))
    return venv, learners


class SoccerFieldsVectorEnv(VectorMultiAgentEnv):
    """K fields of one batched core as RLlib's vector multi-agent env (module docstring).

    Args:
        n_fields: K.
        env_config: ``env_id`` (a trainable env: the throw-in, or a skill env whose one
            robot is :data:`SKILL_AGENT`), ``env_kwargs``, ``prior``, ``residual_scale``,
            ``randomization`` (an :class:`envs.sim_config.RandomizationConfig` or None), as
            the SB3 trainer's builder (:data:`train.envs.ENV_BUILDERS`).
    """

    metadata = {"autoreset_mode": "next_step"}

    def __init__(self, n_fields: int, env_config: Mapping[str, Any]) -> None:
        self.venv, self.agents = venv, agents = build_fields(n_fields, env_config)
        self.n_learners = n = len(agents)
        self.num_envs = k = venv.num_envs // n
        obs_space, act_space = venv.observation_space, venv.action_space
        self.envs = [_Field(self.agents, obs_space, act_space) for _ in range(k)]
        self.single_observation_spaces = dict.fromkeys(self.agents, obs_space)
        self.single_action_spaces = dict.fromkeys(self.agents, act_space)
        self.single_observation_space = gym.spaces.Dict(self.single_observation_spaces)
        self.single_action_space = gym.spaces.Dict(self.single_action_spaces)
        self.observation_space = self.single_observation_space
        self.action_space = self.single_action_space
        self._acts = np.zeros((k, n, act_space.shape[0]), np.float32)
        self._autoreset = np.zeros(k, dtype=bool)
        self.render_mode = None

    def _dicts(self, rows: np.ndarray, i: int) -> dict[str, np.ndarray]:
        n = self.n_learners
        return {a: rows[i * n + l] for l, a in enumerate(self.agents)}

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.venv.seed(int(seed))
        obs = self.venv.reset()
        self._autoreset[:] = False
        k = self.num_envs
        return [self._dicts(obs, i) for i in range(k)], [
            {a: {} for a in self.agents} for _ in range(k)
        ]

    def step(self, actions):
        k, n, agents = self.num_envs, self.n_learners, self.agents
        acts = self._acts
        acts[:] = 0.0  # a field's missing actions (its autoreset step): the prior alone
        for i, d in enumerate(actions):
            for l, a in enumerate(agents):
                if a in d:
                    acts[i, l] = d[a]
        np.clip(acts, -1.0, 1.0, out=acts)
        obs, reward, done, infos = self.venv.step(acts.reshape(k * n, -1))
        reward = reward.tolist()
        out_obs, out_rew, out_term, out_trunc, out_info = [], [], [], [], []
        ended = done[::n]
        for i in range(k):
            j = i * n
            if self._autoreset[i]:  # the new episode's first observation
                out_obs.append(self._dicts(obs, i))
                out_rew.append(dict.fromkeys(agents, 0.0))
                flags = dict.fromkeys(agents, False)
                out_term.append({**flags, "__all__": False})
                out_trunc.append({**flags, "__all__": False})
                out_info.append({a: {} for a in agents})
                continue
            out_rew.append({a: reward[j + l] for l, a in enumerate(agents)})
            if ended[i]:
                info = infos[j]
                truncated = bool(info["TimeLimit.truncated"])
                out_obs.append(
                    {a: infos[j + l]["terminal_observation"] for l, a in enumerate(agents)}
                )
                out_term.append({**dict.fromkeys(agents, not truncated), "__all__": not truncated})
                out_trunc.append({**dict.fromkeys(agents, truncated), "__all__": truncated})
                first = {"success": float(bool(info.get("success", False)))}
                if "frame" in info:
                    first["frame"] = int(info["frame"])
                out_info.append({a: (first if l == 0 else {}) for l, a in enumerate(agents)})
            else:
                out_obs.append(self._dicts(obs, i))
                flags = dict.fromkeys(agents, False)
                out_term.append({**flags, "__all__": False})
                out_trunc.append({**flags, "__all__": False})
                out_info.append({a: {} for a in agents})
        # a field that ended now starts its next episode at the next step; one that ended
        # again in its autoreset step (a first-frame end) already holds its reset obs
        self._autoreset = ended & ~self._autoreset
        return out_obs, out_rew, out_term, out_trunc, out_info

    def render(self):
        return None

    def close_extras(self, **kwargs: Any) -> None:
        self.venv.close()


class SoccerEnvRunner(MultiAgentEnvRunner):
    """RLlib's multi-agent env runner holding a :class:`SoccerFieldsVectorEnv` of
    ``num_envs_per_env_runner`` fields (``env_config``: its builder's keywords), torch on
    ``env_config["threads"]`` threads."""

    def make_env(self) -> None:
        import torch

        if self.env is not None:
            self.env.close()
            self.env = None
        env_ctx = self.config.env_config
        if not isinstance(env_ctx, EnvContext):
            env_ctx = EnvContext(
                env_ctx,
                worker_index=self.worker_index,
                num_workers=self.config.num_env_runners,
                remote=self.config.remote_worker_envs,
            )
        torch.set_num_threads(int(env_ctx.get("threads", 1)))
        self.env = SoccerFieldsVectorEnv(self.config.num_envs_per_env_runner, env_ctx)
        self.num_envs = self.env.num_envs
        self._needs_initial_reset = True


class SharedMeanStdFilter(MeanStdFilter):
    """RLlib's ``MeanStdFilter`` with one running mean/std for every agent (module
    docstring): the parameter-sharing counterpart of SB3's ``VecNormalize``. Its state is
    ``{None: ...}`` (RLlib's single-agent layout)."""

    def _init_new_filters(self) -> None:
        space = self.input_observation_space
        if isinstance(space, gym.spaces.Dict):
            space = next(iter(space.spaces.values()))
        self._filters = {
            None: _MeanStdFilter(
                np.array(space.shape),
                demean=self.de_mean_to_zero,
                destd=self.de_std_to_one,
                clip=self.clip_by_value,
            )
        }

    def recompute_output_observation_space(self, input_observation_space, input_action_space):
        return input_observation_space  # the filter keeps every shape (an unbounded Box)

    def __call__(self, *, rl_module, batch, episodes, explore=None, persistent_data=None, **kw):
        if self._filters is None:
            self._init_new_filters()
        shared = self._filters[None]
        for sa_episode in self.single_agent_episode_iterator(episodes):
            sa_obs = sa_episode.get_observations(indices=-1)
            normalized = shared(sa_obs, update=self._update_stats)
            sa_episode.set_observations(
                at_indices=-1, new_data=np.asarray(normalized, dtype=np.float32)
            )
        return batch


def filter_arrays(state: Mapping[Any, Any]) -> tuple[np.ndarray, np.ndarray, float | None]:
    """``(mean, std, clip)`` (float64) of a :class:`SharedMeanStdFilter` state: the filter
    computes ``clip((obs - mean) / (std + 1e-8))`` with RLlib's ``RunningStat.std``; the
    arrays returned make that one float64 division, bit for bit."""
    from ray.rllib.utils.filter import RunningStat

    if None in state:
        agent = state[None]
    elif len(state) == 1:
        agent = next(iter(state.values()))
    else:
        raise ValueError(f"expected one shared filter, got {sorted(map(str, state))}")
    stats = [RunningStat.from_state(s) for s in agent["running_stats"]]
    if len(stats) != 1:
        raise ValueError(f"expected one running stat, got {len(stats)}")
    rs = stats[0]
    mean = np.asarray(rs.mean, np.float64)
    # the filter's own arithmetic: a float32 std plus 1e-8 in float32, the rest in float64
    std = np.asarray(rs.std + 1e-8).astype(np.float64)
    clip = agent["clip_by_value"]
    return mean, std, None if clip is None else float(clip)


class ResidualPPOModule(DefaultPPOTorchRLModule):
    """RLlib's default PPO module with the actor's last layer zeroed and the log std set
    (``model_config``: ``zero_init_residual``, ``log_std_init``: 6 values)."""

    def setup(self) -> None:
        super().setup()
        import torch

        cfg = self.model_config if isinstance(self.model_config, dict) else {}
        log_std = cfg.get("log_std_init")
        with torch.no_grad():
            if cfg.get("zero_init_residual"):
                last = self.pi.net.mlp[-1]
                last.weight.zero_()
                last.bias.zero_()
            if log_std is not None and hasattr(self.pi, "log_std"):
                self.pi.log_std.copy_(torch.as_tensor(np.asarray(log_std, np.float32)))


class EpisodeMetrics(RLlibCallback):
    """Per-field episode outcomes into RLlib's metrics (``episode/success_rate``,
    ``episode/frames``)."""

    def on_episode_end(self, *, episode, metrics_logger=None, **kwargs) -> None:
        if metrics_logger is None:
            return
        for info in episode.get_infos(-1).values():
            if "success" in info:
                metrics_logger.log_value("episode/success_rate", info["success"], window=100)
            if "frame" in info:
                metrics_logger.log_value("episode/frames", info["frame"], window=100)
