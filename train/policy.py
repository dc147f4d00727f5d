"""Policy folders: a trained policy with everything needed to run it, and its loader.

A *policy folder* holds

==================  ==========================================================================
``model.zip``       the SB3 model (PPO or SAC)
``vecnormalize.pkl`` the frozen observation normalisation (``VecNormalize``, or its
                    subclass :class:`train.normalize.FlooredVecNormalize` with
                    ``normalize: {min_std: ...}``; absent when the config has
                    ``normalize: false``)
``metadata.json``   env id, env keywords, algorithm, observation size and blocks, action
                    names, prior, residual scale (6 values), versions, git commit, steps
``config.yaml``     the resolved training config (:mod:`train.config`)
==================  ==========================================================================

A run folder's ``best/``, ``final/`` and ``checkpoints/step_<N>/`` are policy folders, and a
run folder itself resolves to its ``best/``. A shipped policy is a copy of one under
``policies/<EnvName>/``.

:func:`load_policy_dir` returns a :class:`PolicyDir`: ``predict(obs_batch)`` (deterministic,
normalised with the frozen statistics), ``env_kwargs`` (the ``prior`` and ``residual_scale``
the env must be built with) and ``check_env(env)``, which refuses an env that does not fit
(env id, observation size, action layout, prior, residual scale) by name.
"""

from __future__ import annotations

import json
import pickle
import types
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from host.policy_runtime import PolicyMetadata
from train.checkpoint import CheckpointError

__all__ = [
    "METADATA",
    "MODEL",
    "NORMALIZATION",
    "PolicyDir",
    "env_id_of",
    "load_policy_dir",
    "read_metadata",
    "resolve_policy_dir",
]

MODEL, NORMALIZATION, METADATA, CONFIG = (
    "model.zip",
    "vecnormalize.pkl",
    "metadata.json",
    "config.yaml",
)


def resolve_policy_dir(path: str | Path) -> Path:
    """The policy folder ``path`` names: itself, or a run folder's ``best/``.

    Raises:
        CheckpointError: no such folder, or one without ``model.zip`` / ``metadata.json``.
    """
    path = Path(path)
    if not path.is_dir():
        what = "is a file, not a folder" if path.exists() else "does not exist"
        raise CheckpointError(f"policy folder {str(path)!r} {what}")
    if not (path / MODEL).exists() and (path / "best" / MODEL).exists():
        path = path / "best"
    for name in (MODEL, METADATA):
        if not (path / name).is_file():
            raise CheckpointError(f"policy folder {str(path)!r} has no {name}")
    return path


def env_id_of(env: Any) -> str | None:
    """The env id of a Gymnasium env, ``VectorEnv`` or SB3 ``VecEnv`` of ours (its spec's
    id, else looked up by its class in :data:`train.envs.ENV_INFO`), or None."""
    from train.envs import ENV_INFO

    inner = _unwrap(env)
    spec = getattr(env, "spec", None) or getattr(inner, "spec", None)
    if spec is not None and getattr(spec, "id", None):
        return spec.id
    if isinstance(getattr(inner, "env_id", None), str):  # the throw-in's shared VecEnv
        return inner.env_id
    vec = getattr(inner, "_vec", inner)  # a one-field SkillEnv's vector env
    cls = type(vec)
    for env_id, info in ENV_INFO.items():
        if info.vector_type and info.vector_type.split(":")[1] == cls.__name__:
            return env_id
    return None


def _unwrap(env: Any) -> Any:
    """The innermost env: through SB3 wrappers (``venv``), our ``BatchedVecEnv`` (``env``)
    and Gymnasium wrappers (``unwrapped``)."""
    seen = 0
    while seen < 32:
        seen += 1
        if hasattr(env, "venv"):
            env = env.venv
        elif type(env).__name__ == "BatchedVecEnv":
            env = env.env
        elif getattr(env, "unwrapped", env) is not env:
            env = env.unwrapped
        else:
            return env
    return env


def _prior_name(env: Any) -> tuple[bool, str | None]:
    """(known, name) of the env's residual prior: (True, None) without one, (False, None)
    when it cannot be told."""
    from envs.priors import known_priors

    inner = _unwrap(env)
    vec = getattr(inner, "_vec", inner)
    if not hasattr(vec, "priors"):
        return False, None
    if vec.priors is None:
        return True, None
    name = getattr(vec, "prior_name", None)
    if name is not None:
        return True, name
    p = vec.priors[0]
    for name, factory in known_priors().items():
        q = factory()
        if q is p or (not isinstance(p, types.FunctionType) and type(q) is type(p)):
            return True, name
    return True, f"<{type(p).__name__}>"


def read_metadata(folder: Path, keys: Sequence[str]) -> dict[str, Any]:
    """A policy folder's :data:`METADATA`, holding at least ``keys``.

    Raises:
        CheckpointError: the file is missing or not JSON, or a key is absent (named).
    """
    try:
        metadata = json.loads((folder / METADATA).read_text())
    except (OSError, ValueError) as exc:
        raise CheckpointError(f"policy folder {str(folder)!r}: bad {METADATA}: {exc}") from exc
    for key in keys:
        if key not in metadata:
            raise CheckpointError(f"policy folder {str(folder)!r}: {METADATA} has no {key!r}")
    return metadata


class PolicyDir(PolicyMetadata):
    """A loaded policy folder (module docstring).

    Attributes:
        path: the folder.
        metadata: ``metadata.json``.
        config: ``config.yaml`` (the resolved training config; {} when absent).
        model: the SB3 model (on the CPU).
        normalization: the frozen ``VecNormalize`` (no env attached), or None.
    """

    def __init__(self, path: Path, metadata: dict[str, Any], config: dict[str, Any], model, norm):
        self.path, self.metadata, self.config = path, metadata, config
        self.model, self.normalization = model, norm

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """The keywords the env must be built with to run this policy: ``prior`` and
        ``residual_scale`` (with the training's ``env_kwargs``, which an evaluation may
        replace)."""
        return {
            **self.metadata.get("env_kwargs", {}),
            "prior": self.prior,
            "residual_scale": self.residual_scale,
        }

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        """``obs`` normalised with the frozen statistics (unchanged without them)."""
        if self.normalization is None:
            return obs
        return self.normalization.normalize_obs(obs)

    def predict(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions (n, 6) float32 for observations (n, size) (or one (size,)
        observation -> (6,))."""
        obs = np.asarray(obs, dtype=np.float32)
        actions, _ = self.model.predict(self.normalize(obs), deterministic=True)
        return np.asarray(actions, dtype=np.float32)

    __call__ = predict

    def check_env(self, env: Any) -> None:
        """Refuse an env this policy does not fit.

        Raises:
            CheckpointError: naming the policy folder and the mismatch (env id, observation
                size, action layout, prior or residual scale).
        """
        from host.action import ACTION_NAMES

        where = f"policy {str(self.path)!r}"
        meta = self.metadata
        env_id = env_id_of(env)
        if env_id is not None and env_id != meta["env_id"]:
            raise CheckpointError(f"{where} was trained on {meta['env_id']}, not {env_id}")
        known, prior = _prior_name(env)
        if known and prior != meta.get("prior"):
            raise CheckpointError(
                f"{where} was trained with prior {meta.get('prior')!r}, the env has {prior!r}"
            )
        inner = _unwrap(env)
        vec = getattr(inner, "_vec", inner)
        learners = getattr(vec, "learners", None)
        if meta.get("learners") is not None and learners is not None:
            if list(learners) != list(meta["learners"]):
                raise CheckpointError(
                    f"{where} was trained for learners {meta['learners']}, the env has "
                    f"{list(learners)}"
                )
        scale = getattr(vec, "residual_scale", None)
        if meta.get("prior") is not None and scale is not None:
            mine = np.asarray(meta["residual_scale"], dtype=np.float64)
            theirs = np.broadcast_to(np.asarray(scale, dtype=np.float64), mine.shape)
            if not np.array_equal(mine, theirs):
                raise CheckpointError(
                    f"{where} was trained with residual scale {mine.tolist()}, the env has "
                    f"{theirs.tolist()}"
                )
        space = getattr(env, "single_observation_space", None) or env.observation_space
        size = int(space.shape[-1])
        if size != meta["observation_size"]:
            raise CheckpointError(
                f"{where} takes observations of size {meta['observation_size']}, the env "
                f"gives {size}"
            )
        spec = getattr(getattr(_unwrap(env), "_vec", _unwrap(env)), "obs_spec", None)
        blocks = meta.get("observation_blocks")
        if spec is not None and blocks is not None:
            theirs = [[n, int(k)] for n, k in spec.blocks]
            if theirs != blocks:
                raise CheckpointError(
                    f"{where} takes observation blocks {blocks}, the env gives {theirs}"
                )
        if tuple(meta["action_names"]) != ACTION_NAMES:
            raise CheckpointError(
                f"{where} has actions {meta['action_names']}, the env {list(ACTION_NAMES)}"
            )
        aspace = getattr(env, "single_action_space", None) or env.action_space
        if tuple(aspace.shape[-1:]) != (len(ACTION_NAMES),):
            raise CheckpointError(
                f"{where} has {len(ACTION_NAMES)} actions, the env {aspace.shape[-1]}"
            )


def load_policy_dir(path: str | Path) -> PolicyDir:
    """Load a policy folder (or a run folder's best policy).

    Raises:
        CheckpointError: a missing folder or file, a broken model or normalisation file.
    """
    import stable_baselines3 as sb3

    folder = resolve_policy_dir(path)
    metadata = read_metadata(
        folder, ("env_id", "algo", "observation_size", "action_names", "residual_scale")
    )
    algo = str(metadata["algo"]).upper()
    if not hasattr(sb3, algo):
        raise CheckpointError(f"policy folder {str(folder)!r}: unknown algorithm {algo!r}")
    try:
        model = getattr(sb3, algo).load(folder / MODEL, device="cpu")
    except Exception as exc:  # noqa: BLE001 - reported by name
        raise CheckpointError(
            f"policy folder {str(folder)!r}: {MODEL} could not be loaded as {algo}: {exc}"
        ) from exc
    norm = None
    if (folder / NORMALIZATION).exists():
        try:
            with open(folder / NORMALIZATION, "rb") as fh:
                norm = pickle.load(fh)  # noqa: S301 - our own file
        except Exception as exc:  # noqa: BLE001
            raise CheckpointError(
                f"policy folder {str(folder)!r}: bad {NORMALIZATION}: {exc}"
            ) from exc
        norm.training = False
        norm.norm_reward = False
    elif metadata.get("normalize"):
        raise CheckpointError(f"policy folder {str(folder)!r} has no {NORMALIZATION}")
    config: dict[str, Any] = {}
    if (folder / CONFIG).exists():
        import yaml

        config = yaml.safe_load((folder / CONFIG).read_text()) or {}
    if model.observation_space.shape != (metadata["observation_size"],):
        raise CheckpointError(
            f"policy folder {str(folder)!r}: model observations {model.observation_space.shape}"
            f" differ from metadata's size {metadata['observation_size']}"
        )
    return PolicyDir(folder, metadata, config, model, norm)
