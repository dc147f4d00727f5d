"""The simulator: MuJoCo world, vision model, Gymnasium and PettingZoo envs.

:data:`ENV_IDS` is the one table of env ids; importing :mod:`envs` registers the Gymnasium
ones. The PettingZoo env is :func:`envs.ssl_soccer_v0.parallel_env`.
"""

from __future__ import annotations

import gymnasium as gym

ENV_IDS: dict[str, str] = {
    "RoboDragons/DynamicKick-v0": "envs.views.skill:DynamicKickEnv",
    "RoboDragons/CirclePass-v0": "envs.views.skill:CirclePassEnv",
    "ssl_soccer_v0": "envs.ssl_soccer_v0:parallel_env",
}
"""Env id -> entry point. ``RoboDragons/*`` are Gymnasium ids; ``ssl_soccer_v0`` is
PettingZoo's parallel env factory."""


VECTOR_ENTRY_POINTS: dict[str, str] = {
    "RoboDragons/DynamicKick-v0": "envs.views.skill:DynamicKickVectorEnv",
    "RoboDragons/CirclePass-v0": "envs.views.skill:CirclePassVectorEnv",
}
"""Env id -> batched ``VectorEnv`` (one core for all fields, :mod:`envs.views.skill`):
``gymnasium.make_vec(id, num_envs=K, vectorization_mode="vector_entry_point")``."""


for _id, _entry in ENV_IDS.items():
    if _id.startswith("RoboDragons/") and _id not in gym.registry:
        gym.register(
            id=_id,
            entry_point=_entry,
            vector_entry_point=VECTOR_ENTRY_POINTS.get(_id),
            disable_env_checker=False,
        )


def make(env_id: str, **kwargs):
    """Build any env of :data:`ENV_IDS` by id (Gymnasium or PettingZoo)."""
    if env_id not in ENV_IDS:
        raise ValueError(f"unknown env id {env_id!r}; known: {sorted(ENV_IDS)}")
    if env_id.startswith("RoboDragons/"):
        return gym.make(env_id, **kwargs)
    import importlib

    module, _, attr = ENV_IDS[env_id].partition(":")
    return getattr(importlib.import_module(module), attr)(**kwargs)
