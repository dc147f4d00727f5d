"""Export a policy folder to what the host runs: ONNX, NumPy weights and C99.

:func:`export_policy` turns a policy folder (:mod:`train.policy`) into an *export folder*:

=================  ===========================================================================
``policy.onnx``    one graph (opset 17, dynamic batch): the frozen observation normalisation
                   (``(obs - mean) / sqrt(var + eps)`` clipped at ``±clip_obs``, in float64
                   and then cast to float32, as SB3's ``VecNormalize.normalize_obs`` and
                   ``predict``; with the std floor of
                   :class:`train.normalize.FlooredVecNormalize` when the pickle is one), the
                   deterministic actor (PPO: ``mlp_extractor.policy_net`` + ``action_net``;
                   SAC: ``actor.latent_pi`` + ``mu`` + tanh, then unscaled to the action Box)
                   and the clip to the action Box ``[-1, 1]`` (what SB3's ``predict`` does);
                   input ``obs`` (n, size) float32, output ``action`` (n, 6) float32
``policy.json``    metadata (:data:`FORMAT`): env id, observation size and blocks, action names,
                   prior, residual scale, the normalisation, the network's layers, package
                   versions, the source folder and its ``metadata.json`` copied
``policy.npz``     the same network as arrays (``mean``, ``std``, ``clip_obs`` float64;
                   ``W0``, ``b0``, ..., ``low``, ``high`` float32) for
                   :mod:`host.policy_runtime`'s NumPy runtime
``policy.c/.h``    the same network in dependency-free C99 (libm only): the weights as
                   ``static const`` arrays (hex literals, bit-exact; the normalisation in
                   ``double``, the network in ``float``, each weight matrix input-major so
                   that the compiler vectorises the sums over a layer's outputs),
                   ``int dragons_policy_forward(const float *obs, float *action)``, no allocation
=================  ===========================================================================

The network is read once into a list of layers (:func:`network_of`), from which the torch
module, the arrays and the C source are all written, so the three runtimes are one graph.
The normalisation runs in float64 in all three, so the network's float32 input is SB3's bit
for bit: an entry whose std is ``sqrt(eps)`` (a constant one, without a floor) turns a
float32 rounding of its mean (~1e-8 of it) into ~1e-4 of input, which float32 arithmetic
would carry into the actions. Only the float32 layers differ between the runtimes (their
summation order), by ~1e-7.
Activations supported: ``tanh`` and ``relu`` (SB3's defaults for PPO and SAC); another is
refused by name (:class:`ExportError`).

An RLlib policy folder (``dragons train --engine rllib``: ``algorithm/`` beside
``metadata.json``) exports to the same files: its RLModule's actor and its shared observation
filter become the same list of layers and normalisation (:mod:`train.rllib_policy`), so the
host runs a policy trained on a Ray cluster exactly as one trained with SB3.
"""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "FORMAT",
    "ExportError",
    "Network",
    "export_policy",
    "network_of",
    "torch_module",
]

FORMAT = "dragons-policy-export/1"
ONNX, JSON, NPZ, C_SOURCE, C_HEADER = (
    "policy.onnx",
    "policy.json",
    "policy.npz",
    "policy.c",
    "policy.h",
)
OPSET = 17


class ExportError(ValueError):
    """A policy that cannot be exported (an unsupported layer or algorithm), named."""


@dataclass
class Network:
    """The exported graph: normalisation, layers, output squashing, action Box.

    Attributes:
        mean, std: (size,) float64: ``(obs - mean) / std`` in float64 (std = sqrt(var
            (floored) + eps)), then clipped and cast to float32; None without normalisation.
        clip_obs: the clip of the normalised observation (None: none).
        layers: ``(W (out, in) float32, b (out,) float32, activation)`` with activation
            ``"tanh"``, ``"relu"`` or ``"none"`` (the last layer).
        squash: tanh the last layer's output and unscale it to ``[low, high]`` (SAC).
        low, high: (6,) float32: the action Box the output is clipped to.
        normalization: what the normalisation was (for ``policy.json``).
    """

    mean: np.ndarray | None
    std: np.ndarray | None
    clip_obs: float | None
    layers: list[tuple[np.ndarray, np.ndarray, str]]
    squash: bool
    low: np.ndarray
    high: np.ndarray
    normalization: dict[str, Any] = field(default_factory=dict)

    @property
    def obs_size(self) -> int:
        return int(self.layers[0][0].shape[1])

    @property
    def action_size(self) -> int:
        return int(self.layers[-1][0].shape[0])


_ACTIVATIONS = {"Tanh": "tanh", "ReLU": "relu"}


def _sequential_layers(module: Any, where: str) -> list[tuple[np.ndarray, np.ndarray, str]]:
    """Linear layers of an ``nn.Sequential`` (or a single ``nn.Linear``), each with the
    activation that follows it."""
    import torch.nn as nn

    mods = [module] if isinstance(module, nn.Linear) else list(module)
    layers: list[tuple[np.ndarray, np.ndarray, str]] = []
    for m in mods:
        if isinstance(m, nn.Linear):
            w = m.weight.detach().cpu().numpy().astype(np.float32)
            b = (
                m.bias.detach().cpu().numpy().astype(np.float32)
                if m.bias is not None
                else np.zeros(w.shape[0], np.float32)
            )
            layers.append((w, b, "none"))
        elif type(m).__name__ in _ACTIVATIONS and layers and layers[-1][2] == "none":
            w, b, _ = layers[-1]
            layers[-1] = (w, b, _ACTIVATIONS[type(m).__name__])
        elif isinstance(m, nn.Identity):
            continue
        else:
            raise ExportError(
                f"{where}: cannot export layer {type(m).__name__} (supported: Linear, "
                f"{', '.join(_ACTIVATIONS)})"
            )
    return layers


def network_of(model: Any, norm: Any = None) -> Network:
    """The deterministic actor of an SB3 PPO or SAC ``model`` with its frozen normalisation
    ``norm`` (a ``VecNormalize`` or None) as a :class:`Network`."""
    import torch.nn as nn
    from stable_baselines3.common.torch_layers import FlattenExtractor

    algo = type(model).__name__
    policy = model.policy
    space = model.action_space
    low = np.asarray(space.low, np.float32)
    high = np.asarray(space.high, np.float32)
    if algo == "PPO":
        if getattr(policy, "use_sde", False):
            raise ExportError("PPO with gSDE (use_sde) cannot be exported")
        if not isinstance(policy.pi_features_extractor, FlattenExtractor):
            raise ExportError(
                f"PPO features extractor {type(policy.pi_features_extractor).__name__} "
                "cannot be exported (FlattenExtractor only)"
            )
        layers = _sequential_layers(policy.mlp_extractor.policy_net, "PPO policy_net")
        layers += _sequential_layers(policy.action_net, "PPO action_net")
        squash = bool(getattr(policy, "squash_output", False))
    elif algo == "SAC":
        actor = policy.actor
        if getattr(actor, "use_sde", False):
            raise ExportError("SAC with gSDE (use_sde) cannot be exported")
        if not isinstance(actor.features_extractor, (FlattenExtractor, nn.Flatten)):
            raise ExportError(
                f"SAC features extractor {type(actor.features_extractor).__name__} "
                "cannot be exported (FlattenExtractor only)"
            )
        layers = _sequential_layers(actor.latent_pi, "SAC latent_pi")
        layers += _sequential_layers(actor.mu, "SAC mu")
        squash = True
    else:
        raise ExportError(f"cannot export algorithm {algo} (PPO or SAC)")
    if layers[-1][2] != "none":
        raise ExportError(f"{algo}: the actor's last layer has an activation")
    mean = std = clip = None
    info: dict[str, Any] = {"kind": None}
    if norm is not None and getattr(norm, "norm_obs", True):
        # as train.normalize.obs_mean_std, whose getattr(norm, "min_std", None) recurses
        # in VecEnvWrapper.__getattr__ on an unpickled plain VecNormalize (no venv)
        floor = vars(norm).get("min_std")
        var = np.asarray(norm.obs_rms.var, np.float64)
        if floor is not None:
            var = np.maximum(var, np.asarray(floor, np.float64) ** 2)
        mean = np.asarray(norm.obs_rms.mean, np.float64).copy()
        std = np.sqrt(var + norm.epsilon)
        clip = float(norm.clip_obs)
        info = {
            "kind": type(norm).__name__,
            "clip_obs": clip,
            "epsilon": float(norm.epsilon),
            "min_std": None if floor is None else np.asarray(floor, np.float64).tolist(),
        }
    return Network(mean, std, clip, layers, squash, low, high, info)


def torch_module(net: Network):
    """``net`` as one torch ``nn.Module``: obs (n, size) float32 -> action (n, 6) float32."""
    import torch
    import torch.nn as nn

    class ExportedPolicy(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.normalize = net.mean is not None
            if self.normalize:
                self.register_buffer("mean", torch.from_numpy(net.mean.copy()))
                self.register_buffer("std", torch.from_numpy(net.std.copy()))
                self.clip_obs = float(net.clip_obs)
            mods: list[nn.Module] = []
            for w, b, act in net.layers:
                lin = nn.Linear(w.shape[1], w.shape[0])
                with torch.no_grad():
                    lin.weight.copy_(torch.from_numpy(w))
                    lin.bias.copy_(torch.from_numpy(b))
                mods.append(lin)
                if act == "tanh":
                    mods.append(nn.Tanh())
                elif act == "relu":
                    mods.append(nn.ReLU())
            self.actor = nn.Sequential(*mods)
            self.squash = net.squash
            self.register_buffer("low", torch.from_numpy(net.low.copy()))
            self.register_buffer("high", torch.from_numpy(net.high.copy()))

        def forward(self, obs: torch.Tensor) -> torch.Tensor:
            x = obs
            if self.normalize:
                x = (x.to(torch.float64) - self.mean) / self.std
                x = torch.clamp(x, -self.clip_obs, self.clip_obs).to(torch.float32)
            x = self.actor(x)
            if self.squash:
                x = self.low + 0.5 * (torch.tanh(x) + 1.0) * (self.high - self.low)
            return torch.maximum(torch.minimum(x, self.high), self.low)

    return ExportedPolicy().eval()


def _versions() -> dict[str, str]:
    import onnx
    import stable_baselines3
    import torch

    out = {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "onnx": onnx.__version__,
    }
    try:
        import onnxruntime

        out["onnxruntime"] = onnxruntime.__version__
    except ImportError:  # pragma: no cover - a pyproject dependency
        pass
    return out


def _write_onnx(net: Network, path: Path) -> None:
    import torch

    module = torch_module(net)
    dummy = torch.zeros((2, net.obs_size), dtype=torch.float32)
    torch.onnx.export(
        module,
        (dummy,),
        str(path),
        dynamo=False,
        opset_version=OPSET,
        input_names=["obs"],
        output_names=["action"],
        dynamic_axes={"obs": {0: "batch"}, "action": {0: "batch"}},
    )


def _write_npz(net: Network, path: Path) -> None:
    arrays: dict[str, np.ndarray] = {
        "low": net.low,
        "high": net.high,
        "squash": np.asarray(net.squash),
        "activations": np.asarray([act for _, _, act in net.layers]),
    }
    if net.mean is not None:
        arrays.update(mean=net.mean, std=net.std, clip_obs=np.float64(net.clip_obs))
    for i, (w, b, _) in enumerate(net.layers):
        arrays[f"W{i}"], arrays[f"b{i}"] = w, b
    np.savez(path, **arrays)


def _c_floats(values: np.ndarray, per_line: int = 6, double: bool = False) -> str:
    """Bit-exact C99 hex literals (``float``, or ``double`` with ``double``), ``per_line``
    a line."""
    flat = np.asarray(values, np.float64 if double else np.float32).ravel()
    lits = [_c_float(v, double) for v in flat]
    lines = [", ".join(lits[i : i + per_line]) for i in range(0, len(lits), per_line)]
    return "    " + ",\n    ".join(lines)


def _c_float(v: np.floating, double: bool = False) -> str:
    v = float(v)
    if not np.isfinite(v):
        raise ExportError(f"cannot export a non-finite weight ({v})")
    return v.hex() if double else f"{v.hex()}f"


def _c_sources(net: Network, meta: dict[str, Any]) -> tuple[str, str]:
    """(policy.h, policy.c) of ``net``."""
    n_obs, n_act = net.obs_size, net.action_size
    width = max(max(w.shape[0] for w, _, _ in net.layers), n_obs)
    header = f"""/* Exported RoboDragons policy ({FORMAT}).
 * Generated by train/export.py: do not edit.
 *
 * env: {meta["env_id"]}; prior: {meta["prior"]}; residual scale: {meta["residual_scale"]}
 * actions: {", ".join(meta["action_names"])} (normalised, in [-1, 1])
 *
 * int dragons_policy_forward(const float *obs, float *action): one observation of
 * DRAGONS_POLICY_OBS_SIZE floats (host/observation.py's layout) to DRAGONS_POLICY_ACTION_SIZE
 * actions; no allocation, no state, thread-safe. Returns 0, or -1 for a NULL pointer.
 */
#ifndef DRAGONS_POLICY_H
#define DRAGONS_POLICY_H

#define DRAGONS_POLICY_OBS_SIZE {n_obs}
#define DRAGONS_POLICY_ACTION_SIZE {n_act}

#ifdef __cplusplus
extern "C" {{
#endif

int dragons_policy_forward(const float *obs, float *action);

#ifdef __cplusplus
}}
#endif

#endif /* DRAGONS_POLICY_H */
"""
    parts = [
        f"/* Exported RoboDragons policy ({FORMAT}): generated by train/export.py. C99, libm. */",
        '#include "policy.h"',
        "",
        "#include <math.h>",
        "#include <stddef.h>",
        "",
        f"#define WIDTH {width}",
        "",
    ]
    if net.mean is not None:
        parts += [
            "/* the normalisation in double, as SB3's VecNormalize */",
            f"static const double OBS_MEAN[{n_obs}] = {{\n{_c_floats(net.mean, 3, True)}\n}};",
            f"static const double OBS_STD[{n_obs}] = {{\n{_c_floats(net.std, 3, True)}\n}};",
            f"static const double CLIP_OBS = {_c_float(net.clip_obs, True)};",
            "",
        ]
    parts.append("/* W<i>[c * rows + r]: the weight of input c in output r (input-major) */")
    for i, (w, b, _) in enumerate(net.layers):
        parts += [
            f"static const float W{i}[{w.shape[1]} * {w.shape[0]}] = {{\n{_c_floats(w.T)}\n}};",
            f"static const float B{i}[{w.shape[0]}] = {{\n{_c_floats(b)}\n}};",
        ]
    parts += [
        f"static const float ACTION_LOW[{n_act}] = {{\n{_c_floats(net.low)}\n}};",
        f"static const float ACTION_HIGH[{n_act}] = {{\n{_c_floats(net.high)}\n}};",
        "",
        "/* out[r] = act(b[r] + sum_c w[c * rows + r] * in[c]), summed in the order of c; the",
        " * inner loop runs over the outputs, independent sums the compiler vectorises */",
        "static void dense(const float *restrict w, const float *restrict b, int rows, int cols,",
        "                  const float *restrict in, float *restrict out, int act) {",
        "    for (int r = 0; r < rows; ++r) out[r] = b[r];",
        "    for (int c = 0; c < cols; ++c) {",
        "        const float x = in[c];",
        "        const float *restrict col = w + (size_t)c * (size_t)rows;",
        "        for (int r = 0; r < rows; ++r) out[r] += col[r] * x;",
        "    }",
        "    if (act == 1) {",
        "        for (int r = 0; r < rows; ++r) out[r] = tanhf(out[r]);",
        "    } else if (act == 2) {",
        "        for (int r = 0; r < rows; ++r) out[r] = out[r] > 0.0f ? out[r] : 0.0f;",
        "    }",
        "}",
        "",
        "int dragons_policy_forward(const float *obs, float *action) {",
        "    float a[WIDTH], b[WIDTH];",
        "    if (obs == NULL || action == NULL) return -1;",
        f"    for (int i = 0; i < {n_obs}; ++i) {{",
    ]
    if net.mean is not None:
        parts += [
            "        double x = ((double)obs[i] - OBS_MEAN[i]) / OBS_STD[i];",
            "        a[i] = (float)(x < -CLIP_OBS ? -CLIP_OBS : (x > CLIP_OBS ? CLIP_OBS : x));",
        ]
    else:
        parts += ["        a[i] = obs[i];"]
    parts += ["    }"]
    codes = {"none": 0, "tanh": 1, "relu": 2}
    src, dst = "a", "b"
    for i, (w, _, act) in enumerate(net.layers):
        rows, cols = w.shape
        parts.append(
            f"    dense(W{i}, B{i}, {rows}, {cols}, {src}, {dst}, {codes[act]}); /* {act} */"
        )
        src, dst = dst, src
    parts += [f"    for (int j = 0; j < {n_act}; ++j) {{", f"        float y = {src}[j];"]
    if net.squash:
        parts.append(
            "        y = ACTION_LOW[j]"
            " + 0.5f * (tanhf(y) + 1.0f) * (ACTION_HIGH[j] - ACTION_LOW[j]);"
        )
    parts += [
        "        if (y < ACTION_LOW[j]) y = ACTION_LOW[j];",
        "        if (y > ACTION_HIGH[j]) y = ACTION_HIGH[j];",
        "        action[j] = y;",
        "    }",
        "    return 0;",
        "}",
        "",
    ]
    return header, "\n".join(parts)


def export_policy(policy_dir: str | Path, out_dir: str | Path) -> dict[str, Any]:
    """Export the policy folder (or a run folder's ``best/``) ``policy_dir`` into
    ``out_dir`` (module docstring); returns the ``policy.json`` written.

    Raises:
        train.checkpoint.CheckpointError: a policy folder that cannot be loaded.
        ExportError: a network that cannot be exported.
    """
    from train.policy import load_policy_dir
    from train.rllib_trainer import is_rllib_policy_dir

    if is_rllib_policy_dir(policy_dir):  # dragons train --engine rllib
        from train.rllib_policy import load_rllib_policy, network_of_rllib

        policy = load_rllib_policy(policy_dir)
        net = network_of_rllib(policy)
    else:
        policy = load_policy_dir(policy_dir)
        net = network_of(policy.model, policy.normalization)
    src = policy.metadata
    if net.obs_size != int(src["observation_size"]):
        raise ExportError(
            f"policy {str(policy.path)!r}: network input {net.obs_size} differs from "
            f"observation size {src['observation_size']}"
        )
    if net.action_size != len(src["action_names"]):
        raise ExportError(
            f"policy {str(policy.path)!r}: network output {net.action_size} differs from "
            f"{len(src['action_names'])} action names"
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    meta = {
        "format": FORMAT,
        "env_id": src["env_id"],
        "algo": str(src["algo"]).upper(),
        "engine": src.get("engine", "sb3"),
        "observation_size": int(src["observation_size"]),
        "observation_blocks": src.get("observation_blocks"),
        "action_names": list(src["action_names"]),
        "action_low": net.low.tolist(),
        "action_high": net.high.tolist(),
        "prior": src.get("prior"),
        "residual_scale": [float(v) for v in src["residual_scale"]],
        "learners": src.get("learners"),
        "players": src.get("players"),
        "scenario": src.get("scenario"),
        "normalization": net.normalization,
        "network": {
            "layers": [[int(w.shape[1]), int(w.shape[0]), act] for w, _, act in net.layers],
            "squash": net.squash,
            "output_clip": [net.low.tolist(), net.high.tolist()],
        },
        "onnx": {"opset": OPSET, "input": "obs", "output": "action"},
        "files": [ONNX, NPZ, C_SOURCE, C_HEADER],
        "versions": _versions(),
        "source": str(policy.path.resolve()),
        "source_metadata": src,
    }
    _write_onnx(net, out / ONNX)
    _write_npz(net, out / NPZ)
    header, source = _c_sources(net, meta)
    (out / C_HEADER).write_text(header)
    (out / C_SOURCE).write_text(source)
    (out / JSON).write_text(json.dumps(meta, indent=2) + "\n")
    return meta
