"""stable-baselines3's ``VecEnv`` over a batched Gymnasium ``VectorEnv``.

SB3 steps its own ``VecEnv`` interface; our batched envs (:mod:`envs.views.skill`) are Gymnasium
``VectorEnv`` s with ``SAME_STEP`` autoreset. :class:`BatchedVecEnv` translates: ``done =
terminated or truncated``, one info dict per field with SB3's ``terminal_observation`` and
``TimeLimit.truncated`` where an episode ended. The env's per-field info arrays (reward terms
and metrics) go into a sub-env's dict when its episode ends (the episode's last values:
``success``, ``outcome`` ...), and every step only for the keys named in ``info_keys``:
building hundreds of dicts of a dozen entries each step would cost more than the step.
The envs' seeding follows SB3's: ``seed(s)`` makes the next :meth:`reset` seed field ``i``
with ``s + i``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnv as SB3VecEnv

__all__ = ["BatchedVecEnv"]


class BatchedVecEnv(SB3VecEnv):
    """An SB3 ``VecEnv`` view of a ``SAME_STEP``-autoreset Gymnasium ``VectorEnv``.

    Args:
        env: the vector env (for example :class:`envs.views.skill.CirclePassVectorEnv`).
        info_keys: info keys copied into every sub-env's dict at every step (all keys are
            copied at the end of an episode).

    Raises:
        ValueError: the env does not autoreset in the same step.
    """

    def __init__(self, env: VectorEnv, info_keys: Sequence[str] = ()) -> None:
        mode = env.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(f"BatchedVecEnv needs SAME_STEP autoreset, the env has {mode!r}")
        self.env = env
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._actions: np.ndarray | None = None
        self.info_keys = tuple(info_keys)

    def reset(self) -> np.ndarray:
        seed = self._seeds[0] if self._seeds else None
        obs, _ = self.env.reset(seed=seed)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async()")
        obs, reward, terminated, truncated, infos = self.env.step(self._actions)
        self._actions = None
        done = terminated | truncated
        final = infos.get("final_obs")
        keys = [k for k in infos if not k.startswith("_") and k != "final_obs"]
        every = {k: infos[k].tolist() for k in self.info_keys if k in infos}
        per_field: list[dict[str, Any]] = [
            {k: v[i] for k, v in every.items()} for i in range(self.num_envs)
        ]
        for i in np.flatnonzero(done).tolist():
            info = per_field[i]
            for k in keys:
                v = infos[k][i]
                info[k] = v.item() if isinstance(v, np.generic) else v
            info["terminal_observation"] = final[i]
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, np.asarray(reward, dtype=np.float32), done, per_field

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.env, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        raise AttributeError(
            f"{type(self.env).__name__} fields share one core: cannot set {attr_name!r} per field"
        )

    def env_method(
        self, method_name: str, *method_args, indices=None, **method_kwargs
    ) -> list[Any]:
        fn = getattr(self.env, method_name)
        return [fn(*method_args, **method_kwargs) for _ in self._indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def _indices(self, indices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices
