"""RLlib policy folders (:mod:`train.rllib_trainer`): loading one without a Ray cluster, and
its deterministic actor as :class:`train.export.Network` for ``dragons export``.

An RLlib policy folder holds ``metadata.json`` (``engine: rllib``), ``config.yaml`` and
``algorithm/``, RLlib's checkpoint of the algorithm. Of it the export reads the learner's
module (``algorithm/learner_group/learner/rl_module/<module_id>``, restored with
``RLModule.from_checkpoint``) and the env runner's observation filter
(``algorithm/env_runner/env_to_module_connector/SharedMeanStdFilter``, the merged statistics
of every env runner), nothing else: no Ray instance is started.

The exported graph is what the env runners computed: the filter's ``clip((obs - mean) /
(std + 1e-8), ±clip)`` in float64 (:func:`train.rllib_env.filter_arrays`), then the actor
MLP (``encoder.actor_encoder``) and the policy head's mean (``pi``; the log std is a free
parameter, not an output), then the clip to the action Box as RLlib's module-to-env
connector does before the env.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from host.policy_runtime import PolicyMetadata
from train.checkpoint import CheckpointError
from train.policy import read_metadata

__all__ = ["RLlibPolicy", "load_rllib_policy", "network_of_rllib", "resolve_rllib_policy_dir"]

ALGORITHM, METADATA, CONFIG = "algorithm", "metadata.json", "config.yaml"
FILTER = ("env_runner", "env_to_module_connector", "SharedMeanStdFilter")


def resolve_rllib_policy_dir(path: str | Path) -> Path:
    """The RLlib policy folder ``path`` names: itself, or a run folder's ``best/``.

    Raises:
        CheckpointError: not one.
    """
    p = Path(path)
    if not (p / ALGORITHM).is_dir() and (p / "best" / ALGORITHM).is_dir():
        p = p / "best"
    for name in (ALGORITHM, METADATA):
        if not (p / name).exists():
            raise CheckpointError(f"RLlib policy folder {str(p)!r} has no {name}")
    return p


class RLlibPolicy(PolicyMetadata):
    """A loaded RLlib policy folder: ``metadata``, ``module`` (the RLModule on the CPU),
    ``filter_state`` (the shared filter's state, or None), ``predict(obs)`` (deterministic
    actions (n, 6)) and, as :class:`train.policy.PolicyDir`, ``env_id``, ``prior`` and
    ``residual_scale``."""

    def __init__(self, path: Path, metadata: dict[str, Any], module: Any, filter_state):
        self.path, self.metadata, self.module, self.filter_state = (
            path,
            metadata,
            module,
            filter_state,
        )
        from train.rllib_trainer import make_act

        self.predict = make_act(module, filter_state)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.predict(obs)


def load_rllib_policy(path: str | Path) -> RLlibPolicy:
    """Load an RLlib policy folder (module docstring).

    Raises:
        CheckpointError: a missing or broken folder, named.
    """
    try:
        from ray.rllib.core.rl_module.rl_module import RLModule

        from train.rllib_env import filter_arrays
    except ImportError as exc:  # pragma: no cover - the scale extra
        raise CheckpointError(
            f"{str(path)!r} is an RLlib checkpoint: install the scale extra (ray): {exc}"
        ) from exc
    folder = resolve_rllib_policy_dir(path)
    metadata = read_metadata(
        folder, ("env_id", "observation_size", "action_names", "residual_scale", "module_id")
    )
    ckpt = folder / ALGORITHM
    where = ckpt / "learner_group" / "learner" / "rl_module" / metadata["module_id"]
    try:
        module = RLModule.from_checkpoint(str(where.resolve()))
    except Exception as exc:  # noqa: BLE001 - reported by name
        raise CheckpointError(
            f"RLlib checkpoint {str(where)!r} could not be loaded: {exc}"
        ) from exc
    module.eval()
    filter_state = None
    fdir = ckpt.joinpath(*FILTER)
    if fdir.is_dir():
        import pickle

        try:  # the filter's get_state(), as Checkpointable.save_to_path pickled it
            with open(fdir / "state.pkl", "rb") as fh:
                filter_state = pickle.load(fh)  # noqa: S301 - our own checkpoint
            filter_arrays(filter_state)
        except Exception as exc:  # noqa: BLE001
            raise CheckpointError(f"RLlib filter {str(fdir)!r} could not be loaded: {exc}") from exc
    elif metadata.get("normalize"):
        raise CheckpointError(f"policy folder {str(folder)!r}: no observation filter in {ckpt}")
    return RLlibPolicy(folder, metadata, module, filter_state)


def network_of_rllib(policy: RLlibPolicy):
    """The deterministic actor of an :class:`RLlibPolicy` as a :class:`train.export.Network`.

    Raises:
        train.export.ExportError: a module of another layout (a shared encoder, a
            state-dependent log std, another activation), named.
    """
    from train.export import ExportError, Network, _sequential_layers
    from train.rllib_env import filter_arrays

    m = policy.module
    enc = getattr(getattr(m, "encoder", None), "actor_encoder", None)
    if enc is None:
        raise ExportError(
            f"{str(policy.path)!r}: the module has no separate actor encoder "
            "(vf_share_layers must be false)"
        )
    if not hasattr(m.pi, "log_std"):
        raise ExportError(f"{str(policy.path)!r}: only a free log std (free_log_std) exports")
    layers = _sequential_layers(enc.net.mlp, "RLlib actor_encoder")
    layers += _sequential_layers(m.pi.net.mlp, "RLlib pi head")
    if layers[-1][2] != "none":
        raise ExportError(f"{str(policy.path)!r}: the policy head's last layer has an activation")
    space = m.action_space
    low = np.asarray(space.low, np.float32)
    high = np.asarray(space.high, np.float32)
    mean = std = clip = None
    info: dict[str, Any] = {"kind": None}
    if policy.filter_state is not None:
        mean, std, clip = filter_arrays(policy.filter_state)
        if clip is None:
            raise ExportError(f"{str(policy.path)!r}: a filter without a clip does not export")
        info = {"kind": "RLlib SharedMeanStdFilter", "clip_obs": clip, "std_offset": 1e-8}
    return Network(mean, std, clip, layers, False, low, high, info)
