"""The host's policy runtime: an exported policy (:mod:`train.export`) without torch.

An *export folder* holds ``policy.onnx``, ``policy.json``, ``policy.npz`` and
``policy.c``/``policy.h``. :func:`load_exported` returns an :class:`ExportedPolicy` whose
``act(obs)`` maps observations (n, size) (or one (size,)) of :mod:`host.observation` to
normalised actions (n, 6) float32 (:mod:`host.action`'s layout), deterministically, with the
frozen observation normalisation and the action clip inside the graph:

- ``runtime="onnx"``: onnxruntime on ``policy.onnx`` (``threads`` intra-op threads, 1 by
  default: one robot's observation is too small to share);
- ``runtime="numpy"``: the same plain MLP from ``policy.npz`` in NumPy float32, no
  onnxruntime needed.

``check(obs_spec_blocks, prior, residual_scale, ...)`` refuses a host set-up that does not
fit the policy (env id, observation size and blocks, action layout, prior, residual scale)
with a :class:`PolicyMismatch` naming what differs. The classical prior and the residual
scale are the caller's (the env's or the host's ``Controller``): the exported network is
only the residual's actor.

Imports numpy (and onnxruntime for the ONNX runtime) only: no torch, MuJoCo, gymnasium or
stable-baselines3.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from host.action import ACTION_NAMES

__all__ = [
    "PolicyMetadata",
    "RUNTIMES",
    "ExportedPolicy",
    "PolicyMismatch",
    "is_export_dir",
    "load_exported",
]

RUNTIMES = ("onnx", "numpy")
ONNX, JSON, NPZ = "policy.onnx", "policy.json", "policy.npz"


class PolicyMismatch(ValueError):
    """An exported policy that does not fit the host or env it is given to (named), or an
    export folder that cannot be read."""


def is_export_dir(path: str | Path) -> bool:
    """Whether ``path`` is an export folder (``policy.onnx`` and ``policy.json``)."""
    p = Path(path)
    return p.is_dir() and (p / ONNX).is_file() and (p / JSON).is_file()


class PolicyMetadata:
    """What a policy's ``metadata`` (a dict) says it was trained on: ``env_id``, the
    residual's ``prior`` (None: from scratch) and its ``residual_scale``; shared by the
    exported policies here and the SB3 and RLlib policy folders of ``train/``."""

    metadata: dict

    @property
    def env_id(self) -> str:
        return self.metadata["env_id"]

    @property
    def prior(self) -> str | None:
        return self.metadata.get("prior")

    @property
    def residual_scale(self) -> list[float]:
        return list(self.metadata["residual_scale"])


class _NumpyMLP:
    """The exported graph in NumPy (``policy.npz``): the normalisation in float64 (as SB3's
    ``VecNormalize``), the layers in float32."""

    def __init__(self, path: Path) -> None:
        with np.load(path) as z:
            data = {k: z[k] for k in z.files}
        self.normalize = "mean" in data
        if self.normalize:
            self.mean = data["mean"].astype(np.float64)
            self.std = data["std"].astype(np.float64)
            self.clip = np.float64(data["clip_obs"])
        acts = [str(a) for a in data["activations"]]
        self.layers = [
            (data[f"W{i}"].astype(np.float32).T.copy(), data[f"b{i}"].astype(np.float32), a)
            for i, a in enumerate(acts)
        ]
        for _, _, a in self.layers:
            if a not in ("tanh", "relu", "none"):
                raise PolicyMismatch(f"{str(path)!r}: unknown activation {a!r}")
        self.squash = bool(data["squash"])
        self.low = data["low"].astype(np.float32)
        self.high = data["high"].astype(np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        x = obs
        if self.normalize:
            x = np.clip((x - self.mean) / self.std, -self.clip, self.clip).astype(np.float32)
        for w_t, b, act in self.layers:
            x = x @ w_t + b
            if act == "tanh":
                x = np.tanh(x)
            elif act == "relu":
                x = np.maximum(x, np.float32(0))
        if self.squash:
            x = self.low + np.float32(0.5) * (np.tanh(x) + np.float32(1)) * (self.high - self.low)
        return np.minimum(np.maximum(x, self.low), self.high).astype(np.float32, copy=False)


class ExportedPolicy(PolicyMetadata):
    """A loaded export folder (module docstring).

    Attributes:
        path: the folder.
        metadata: ``policy.json``.
        runtime: ``"onnx"`` or ``"numpy"``.
    """

    def __init__(self, path: Path, metadata: dict[str, Any], runtime: str, threads: int = 1):
        self.path, self.metadata, self.runtime = path, metadata, runtime
        self.size = int(metadata["observation_size"])
        if runtime == "onnx":
            import onnxruntime as ort

            opts = ort.SessionOptions()
            opts.intra_op_num_threads = int(threads)
            opts.inter_op_num_threads = 1
            opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
            self._session = ort.InferenceSession(
                str(path / ONNX), sess_options=opts, providers=["CPUExecutionProvider"]
            )
            inp, out = self._session.get_inputs()[0], self._session.get_outputs()[0]
            self._input = inp.name
            sizes = (inp.shape[-1], out.shape[-1])
            self._forward = lambda x: self._session.run(None, {self._input: x})[0]
        elif runtime == "numpy":
            mlp = _NumpyMLP(path / NPZ)
            sizes = (mlp.layers[0][0].shape[0], mlp.layers[-1][0].shape[1])
            self._forward = mlp
        else:
            raise PolicyMismatch(f"runtime {runtime!r} is not one of {list(RUNTIMES)}")
        want = (self.size, len(metadata["action_names"]))
        if tuple(sizes) != want:
            raise PolicyMismatch(
                f"export folder {str(path)!r}: the {runtime} network maps {sizes[0]} -> "
                f"{sizes[1]}, {JSON} says observations of {want[0]} -> {want[1]} actions"
            )

    @property
    def env_kwargs(self) -> dict[str, Any]:
        """``prior`` and ``residual_scale`` the env must be built with (with the training's
        ``env_kwargs``), as :attr:`train.policy.PolicyDir.env_kwargs`."""
        src = self.metadata.get("source_metadata") or {}
        return {
            **src.get("env_kwargs", {}),
            "prior": self.prior,
            "residual_scale": self.residual_scale,
        }

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Deterministic actions (n, 6) float32 for observations (n, size); one (size,)
        observation gives (6,)."""
        x = np.asarray(obs, dtype=np.float32)
        one = x.ndim == 1
        if one:
            x = x[None]
        if x.ndim != 2 or x.shape[1] != self.size:
            raise PolicyMismatch(
                f"exported policy {str(self.path)!r} takes observations (n, {self.size}), "
                f"got {tuple(np.shape(obs))}"
            )
        out = self._forward(np.ascontiguousarray(x))
        return out[0] if one else out

    __call__ = act
    predict = act

    def check(
        self,
        obs_spec_blocks: Any,
        prior: str | None,
        residual_scale: Any,
        *,
        env_id: str | None = None,
        action_names: Any = ACTION_NAMES,
    ) -> None:
        """Refuse a set-up this policy does not fit.

        Args:
            obs_spec_blocks: the observation's ``[(name, size), ...]``
                (``ObservationSpec.blocks``), or its total size as an int.
            prior: the classical prior's name the host runs (None: none).
            residual_scale: a number or six: the residual's per-channel scale.
            env_id: the env id, when there is one (None: not checked).
            action_names: the action layout (default :data:`host.action.ACTION_NAMES`).

        Raises:
            PolicyMismatch: naming the export folder and what differs.
        """
        where = f"exported policy {str(self.path)!r}"
        meta = self.metadata
        if env_id is not None and env_id != meta["env_id"]:
            raise PolicyMismatch(f"{where} was trained on {meta['env_id']}, not {env_id}")
        if isinstance(obs_spec_blocks, (int, np.integer)):
            size, blocks = int(obs_spec_blocks), None
        else:
            blocks = [[str(n), int(k)] for n, k in obs_spec_blocks]
            size = sum(k for _, k in blocks)
        if size != meta["observation_size"]:
            raise PolicyMismatch(
                f"{where} takes observations of size {meta['observation_size']}, the host "
                f"gives {size}"
            )
        mine = meta.get("observation_blocks")
        if blocks is not None and mine is not None and [list(b) for b in mine] != blocks:
            raise PolicyMismatch(
                f"{where} takes observation blocks {mine}, the host gives {blocks}"
            )
        if list(action_names) != list(meta["action_names"]):
            raise PolicyMismatch(
                f"{where} has actions {meta['action_names']}, the host {list(action_names)}"
            )
        if prior != meta.get("prior"):
            raise PolicyMismatch(
                f"{where} was trained with prior {meta.get('prior')!r}, the host has {prior!r}"
            )
        if meta.get("prior") is not None:
            ours = np.asarray(meta["residual_scale"], np.float64)
            try:
                theirs = np.broadcast_to(np.asarray(residual_scale, np.float64), ours.shape)
            except ValueError:
                theirs = np.asarray(residual_scale, np.float64)
            if theirs.shape != ours.shape or not np.array_equal(ours, theirs):
                raise PolicyMismatch(
                    f"{where} was trained with residual scale {ours.tolist()}, the host has "
                    f"{np.asarray(theirs).tolist()}"
                )


def load_exported(path: str | Path, runtime: str = "onnx", threads: int = 1) -> ExportedPolicy:
    """Load an export folder (module docstring).

    Raises:
        PolicyMismatch: not an export folder, a bad ``policy.json``, an unknown runtime, or
            an export whose action layout is not :data:`host.action.ACTION_NAMES`.
    """
    folder = Path(path)
    if runtime not in RUNTIMES:
        raise PolicyMismatch(f"runtime {runtime!r} is not one of {list(RUNTIMES)}")
    needed = (JSON, ONNX if runtime == "onnx" else NPZ)
    if not folder.is_dir():
        raise PolicyMismatch(f"export folder {str(folder)!r} does not exist")
    for name in needed:
        if not (folder / name).is_file():
            raise PolicyMismatch(f"export folder {str(folder)!r} has no {name}")
    try:
        metadata = json.loads((folder / JSON).read_text())
    except (OSError, ValueError) as exc:
        raise PolicyMismatch(f"export folder {str(folder)!r}: bad {JSON}: {exc}") from exc
    for key in ("env_id", "observation_size", "action_names", "residual_scale"):
        if key not in metadata:
            raise PolicyMismatch(f"export folder {str(folder)!r}: {JSON} has no {key!r}")
    if tuple(metadata["action_names"]) != ACTION_NAMES:
        raise PolicyMismatch(
            f"export folder {str(folder)!r} has actions {metadata['action_names']}, the host "
            f"{list(ACTION_NAMES)}"
        )
    return ExportedPolicy(folder, metadata, runtime, threads)
