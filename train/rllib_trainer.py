"""``dragons train --engine rllib``: PPO on Ray RLlib (new API stack), from the same YAML
block as the SB3 run, into a run folder of the same layout: the throw-in with parameter
sharing over ``ssl_soccer_v0`` (one module for the blue learners), and the skill envs (one
robot per field). Needs the ``scale`` extra (``pip install -e .[scale]``).

**Config.** :func:`ppo_config` maps the resolved config (:mod:`train.config`) onto RLlib's
``PPOConfig``; the block's ``rllib`` mapping (same keys, validated) replaces keys for this
engine only. A key RLlib has no counterpart for is refused by name (:class:`ConfigError`):
``target_kl`` (SB3 stops an update's epochs early; RLlib's ``kl_target`` is an adaptive
penalty), ``normalize.norm_reward`` (RLlib has no return normalisation),
``normalize.min_std``, ``normalize_advantage: false`` (RLlib always standardises), ``use_sde``,
``device`` other than cpu and ``policy_kwargs`` other than ``net_arch``, ``activation_fn``
and ``log_std_init``. The mapping, per iteration of ``R`` env runners of ``K = n_envs``
fields each: ``rollout_fragment_length = n_steps`` per field, so
``train_batch_size_per_learner = n_steps * K * R`` env steps (``* L`` learner samples, L
the learners per field, 3 in the throw-in, 1 in a skill env: R times SB3's rollout),
``minibatch_size = batch_size``, ``num_epochs = n_epochs``, ``lr`` (``lin_<x>``: RLlib's
piecewise schedule to 0 at ``n_timesteps``), ``gamma``,
``lambda_ = gae_lambda``, ``clip_param = clip_range``, ``entropy_coeff = ent_coef``,
``vf_loss_coeff = vf_coef``, ``grad_clip = max_grad_norm`` (global norm), no value clip and
no KL loss (as SB3), ``seed``; ``normalize.norm_obs`` -> :class:`train.rllib_env.
SharedMeanStdFilter` with ``clip_obs``. ``n_timesteps`` counts learner samples (agent
steps), as SB3's sub-env steps do.

**Run folder.** As :mod:`train.trainer`'s: ``config.yaml``, ``metadata.json`` (``engine:
rllib``), ``eval.csv`` and ``classical.json`` (:func:`train.soccer_vec.
evaluate_for_training` of the deterministic RLModule with the frozen filter, beside the
classical line-up, on the same seeds), ``tb/`` (RLlib's results flattened, and ``eval/*``),
``learning_curve.png``, and the policy folders ``checkpoints/step_<N>/``, ``best/`` and
``final/``: ``metadata.json``, ``config.yaml`` and ``algorithm/``, RLlib's checkpoint of
the whole algorithm (``Algorithm.save_to_path``; the module at
``algorithm/learner_group/learner/rl_module/blue``, the filter in
``algorithm/env_runner/env_to_module_connector``), which ``dragons export`` reads
(:func:`train.export.network_of_rllib`). Resume rebuilds the algorithm from ``config.yaml``
(with the ``--env-runners`` and ``--address`` given now) and restores the latest checkpoint
into it (``Algorithm.restore_from_path``). Ctrl-C saves a checkpoint and returns 130.

**Ray.** ``address=None`` starts a local Ray instance (``num_cpus`` = max(cores, runners +
1) logical CPUs: the learner runs in this process, each env runner in its own; dashboard
off; a small object store; workers at nice 0, not Ray's default 15, unless
``RAY_worker_niceness`` says otherwise); ``"auto"``, ``"HOST:PORT"`` or
``"ray://HOST:PORT"`` joins a cluster (its own settings) and ships this checkout's packages
to its workers (:func:`code_runtime_env`: ``runtime_env`` ``py_modules``, without build
outputs; each node builds the C hot paths from the shipped sources), unless ``ship_code``
is false (``--no-ship-code``: the nodes have the package installed). ``metadata.json``'s
``ray`` says where the env runners ran and which code they imported
(:func:`ray_placement`).
"""

from __future__ import annotations

import copy
import json
import math
import os
import shutil
import socket
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from train.config import ConfigError, dump_config, load_config
from train.policy import CONFIG, METADATA
from train.trainer import (
    CHECKPOINTS,
    RunFolderError,
    _git_commit,
    _interruptible,
    _plot,
    _Recorder,
    _versions,
    check_run_folder,
    randomization_of,
)

__all__ = [
    "ALGORITHM",
    "ENGINE",
    "PACKAGES",
    "check_address",
    "code_runtime_env",
    "is_rllib_policy_dir",
    "ppo_config",
    "ray_placement",
    "rllib_config",
    "start_ray",
    "train_rllib",
]

ENGINE = "rllib"
ALGORITHM = "algorithm"
"""The RLlib checkpoint inside an RLlib policy folder."""

_POLICY_KWARGS = ("net_arch", "activation_fn", "log_std_init")
_ACTIVATIONS = {"tanh": "tanh", "relu": "relu", "elu": "elu", "gelu": "gelu"}


def rllib_config(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """``cfg`` with its ``rllib`` block's keys in place (validated as the block's)."""
    from train.config import validate

    over = cfg.get("rllib") or {}
    out = copy.deepcopy(dict(cfg))
    out.update(validate(over, cfg["algo"], "rllib", complete=False))
    return out


def _refuse(key: str, why: str) -> ConfigError:
    return ConfigError(
        f"--engine rllib: key {key!r} {why}; set it in the block's 'rllib' mapping (the keys "
        "that replace the block's for RLlib)"
    )


def _check(cfg: Mapping[str, Any]) -> None:
    if cfg["algo"] != "ppo":
        raise ConfigError(f"--engine rllib: algo {cfg['algo']!r} is not supported (ppo only)")
    if cfg["target_kl"] is not None:
        raise _refuse(
            "target_kl",
            "(SB3's early stop of an update's epochs) has no RLlib counterpart: must be null",
        )
    if not cfg["normalize_advantage"]:
        raise _refuse("normalize_advantage", "must be true (RLlib always standardises)")
    if cfg["use_sde"]:
        raise _refuse("use_sde", "(gSDE) has no RLlib counterpart: must be false")
    if cfg["device"] != "cpu":
        raise _refuse("device", "must be cpu (RLlib's learner here runs on the CPU)")
    norm = cfg["normalize"]
    if isinstance(norm, dict):
        if norm.get("norm_reward", True):
            raise _refuse(
                "normalize.norm_reward", "has no RLlib counterpart: set norm_reward: false"
            )
        if norm.get("min_std") is not None:
            raise _refuse("normalize.min_std", "has no RLlib counterpart")
        if norm.get("clip_reward") is not None:
            raise _refuse("normalize.clip_reward", "has no RLlib counterpart")
    elif norm is True:
        raise _refuse(
            "normalize",
            "true normalises rewards too, which RLlib cannot: give {norm_obs: true, "
            "norm_reward: false}",
        )
    for key in cfg["policy_kwargs"]:
        if key not in _POLICY_KWARGS:
            raise _refuse(f"policy_kwargs.{key}", f"has no RLlib counterpart ({_POLICY_KWARGS})")
    act = cfg["policy_kwargs"].get("activation_fn", "tanh")
    if act not in _ACTIVATIONS:
        raise _refuse("policy_kwargs.activation_fn", f"{act!r} is not one of {list(_ACTIVATIONS)}")


def _arch(cfg: Mapping[str, Any]) -> list[int]:
    arch = cfg["policy_kwargs"].get("net_arch", {"pi": [64, 64], "vf": [64, 64]})
    if isinstance(arch, list):
        return list(arch)
    pi, vf = arch.get("pi", [64, 64]), arch.get("vf", [64, 64])
    if list(pi) != list(vf):
        raise _refuse(
            "policy_kwargs.net_arch", f"pi {pi} and vf {vf} must be equal (RLlib's two MLPs)"
        )
    return list(pi)


def _log_std(cfg: Mapping[str, Any]) -> list[float]:
    value = cfg["policy_kwargs"].get("log_std_init", cfg["log_std_init"])
    return np.broadcast_to(np.asarray(value, np.float64), (6,)).tolist()


def env_config(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The env runners' ``env_config`` (:class:`train.rllib_env.SoccerFieldsVectorEnv`)."""
    return {
        "env_id": cfg["env"],
        "env_kwargs": dict(cfg["env_kwargs"]),
        "prior": cfg["prior"],
        "residual_scale": cfg["residual_scale"],
        "randomization": randomization_of(cfg["domain_randomization"]),
        "threads": cfg["threads"],
    }


def ppo_config(cfg: Mapping[str, Any], env_runners: int = 2):
    """RLlib's ``PPOConfig`` of the resolved config ``cfg`` (module docstring).

    Raises:
        ConfigError: a key RLlib cannot honour, named.
    """
    import gymnasium as gym
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.multi_rl_module import MultiRLModuleSpec
    from ray.rllib.core.rl_module.rl_module import RLModuleSpec

    from train.rllib_env import (
        MODULE_ID,
        EpisodeMetrics,
        ResidualPPOModule,
        SharedMeanStdFilter,
        SoccerEnvRunner,
        policy_mapping,
    )

    cfg = rllib_config(cfg)
    _check(cfg)
    if isinstance(env_runners, bool) or int(env_runners) < 0:
        raise ConfigError(f"--env-runners must be >= 0, got {env_runners!r}")
    runners = int(env_runners)
    k, n_steps = cfg["n_envs"], cfg["n_steps"]
    if cfg["batch_size"] > n_steps * k * max(1, runners):
        raise ConfigError(
            f"--engine rllib: key 'batch_size' ({cfg['batch_size']}) must be at most n_steps x "
            f"n_envs x env runners ({n_steps} x {k} x {max(1, runners)}: RLlib's "
            "train_batch_size_per_learner in env steps)"
        )
    norm = cfg["normalize"]
    norm_obs = norm is not False and (not isinstance(norm, dict) or norm.get("norm_obs", True))
    clip_obs = float(norm.get("clip_obs", 10.0)) if isinstance(norm, dict) else 10.0
    ec = env_config(cfg)
    probe = _probe_spaces(ec)
    n_learners = probe["learners"]
    lr = cfg["learning_rate"]
    if isinstance(lr, str):  # lin_<x>: to 0 at n_timesteps (RLlib counts env steps)
        x = float(lr[4:])
        lr = [[0, x], [max(1, cfg["n_timesteps"] // n_learners), 0.0]]
    model_config = {
        "fcnet_hiddens": _arch(cfg),
        "fcnet_activation": _ACTIVATIONS[cfg["policy_kwargs"].get("activation_fn", "tanh")],
        "head_fcnet_hiddens": [],
        "vf_share_layers": False,
        "free_log_std": True,
        "zero_init_residual": bool(cfg["prior"] is not None and cfg["zero_init_residual"]),
        "log_std_init": _log_std(cfg),
    }
    spec = RLModuleSpec(
        module_class=ResidualPPOModule,
        observation_space=gym.spaces.Box(-np.inf, np.inf, (probe["obs_size"],), np.float32),
        action_space=gym.spaces.Box(-1.0, 1.0, (6,), np.float32),
        model_config=model_config,
    )
    connector = None
    if norm_obs:

        def connector(env, spaces=None, device=None):
            return SharedMeanStdFilter(clip_by_value=clip_obs)

    config = (
        PPOConfig()
        .environment(env=cfg["env"], env_config=ec, disable_env_checking=True)
        .env_runners(
            env_runner_cls=SoccerEnvRunner,
            num_env_runners=runners,
            num_envs_per_env_runner=k,
            rollout_fragment_length=n_steps,
            env_to_module_connector=connector,
            num_cpus_per_env_runner=1,
        )
        .multi_agent(
            policies={MODULE_ID},
            policy_mapping_fn=policy_mapping,
            policies_to_train=[MODULE_ID],
        )
        .rl_module(rl_module_spec=MultiRLModuleSpec(rl_module_specs={MODULE_ID: spec}))
        .training(
            train_batch_size_per_learner=n_steps * k * max(1, runners),
            minibatch_size=cfg["batch_size"],
            num_epochs=cfg["n_epochs"],
            lr=lr,
            gamma=cfg["gamma"],
            lambda_=cfg["gae_lambda"],
            clip_param=cfg["clip_range"],
            entropy_coeff=cfg["ent_coef"],
            vf_loss_coeff=cfg["vf_coef"],
            grad_clip=cfg["max_grad_norm"],
            grad_clip_by="global_norm",
            vf_clip_param=float("inf"),
            use_kl_loss=False,
        )
        .learners(num_learners=0)
        .callbacks(EpisodeMetrics)
        .debugging(seed=cfg["seed"], log_level="ERROR")
    )
    return config


_PROBES: dict[str, dict[str, Any]] = {}


def _probe_spaces(ec: Mapping[str, Any]) -> dict[str, Any]:
    """The learners' observation size and count of the env (one field built here)."""
    from train.rllib_env import build_fields

    key = repr(sorted((k, repr(v)) for k, v in ec.items() if k != "threads"))
    if key not in _PROBES:
        venv, learners = build_fields(1, ec)
        _PROBES[key] = {
            "obs_size": int(venv.observation_space.shape[0]),
            "learners": len(learners),
            "describe": {"observation_size": int(venv.observation_space.shape[0]), **_desc(venv)},
        }
        venv.close()
    return _PROBES[key]


def _desc(venv: Any) -> dict[str, Any]:
    from train.envs import describe

    return describe(venv)


PACKAGES = ("firmware_model", "classical", "host", "envs", "train", "baselines")
"""The project's packages, shipped to a cluster's workers (:func:`code_runtime_env`)."""

SHIP_EXCLUDES = ["_build/", "__pycache__/", "*.pyc", "*.so", ".ipynb_checkpoints/"]
"""Left out of the shipped packages (gitignore patterns, as Ray reads ``excludes``): the
compiled C libraries (each node builds its own from the shipped ``csrc/``) and caches."""


def code_runtime_env() -> dict[str, Any]:
    """Ray's ``runtime_env`` that ships this checkout's packages (:data:`PACKAGES`) to every
    worker of the job: ``py_modules`` of the package folders (Ray zips each, without
    :data:`SHIP_EXCLUDES` and what a ``.gitignore`` inside names, uploads it to the cluster
    once per content hash and puts the unpacked copy first on the workers' ``sys.path``)."""
    root = Path(__file__).resolve().parents[1]
    return {"py_modules": [str(root / p) for p in PACKAGES], "excludes": list(SHIP_EXCLUDES)}


def check_address(address: str, timeout: float = 5.0) -> None:
    """Refuse a ``HOST:PORT`` or ``ray://HOST:PORT`` where nothing accepts a TCP connection
    (``auto`` is Ray's to find): Ray itself retries such an address for minutes.

    Raises:
        ConfigError: a malformed address, or one nothing listens at, in one line.
    """
    if address == "auto":
        return
    rest = address[len("ray://") :] if address.startswith("ray://") else address
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(
            f"--address {address!r}: give auto, HOST:PORT or ray://HOST:PORT (the head's GCS "
            "port, 6379 by default, or its Ray Client port, 10001)"
        )
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ConfigError(
            f"--address {address!r}: no Ray cluster there ({exc.strerror or exc}); start one "
            "with ray start --head, or leave --address out for a local Ray"
        ) from exc


def start_ray(
    address: str | None, env_runners: int, temp_dir: str | None = None, ship_code: bool = True
) -> bool:
    """Start (``address=None``) or join (``"auto"``, ``"HOST:PORT"``, ``"ray://HOST:PORT"``)
    Ray; returns whether this call started it (and so should shut it down). An already
    initialised Ray is used as it is.

    A local instance's workers import the packages from this checkout (``PYTHONPATH``). A
    joined cluster's workers get them shipped (:func:`code_runtime_env`) unless
    ``ship_code`` is false (the cluster's nodes have the package installed)."""
    import ray

    if address is not None:
        check_address(address)
    if ray.is_initialized():
        return False
    kw: dict[str, Any] = {"log_to_driver": False, "logging_level": "ERROR"}
    if address is None:
        here = str(Path(__file__).resolve().parents[1])
        path = os.environ.get("PYTHONPATH", "")
        if here not in path.split(os.pathsep):  # the workers import train/ and envs/ from here
            os.environ["PYTHONPATH"] = here + (os.pathsep + path if path else "")
        # Ray runs its workers at nice 15 by default: on a shared machine the env runners,
        # which do the sampling, would yield to every other job while the learner does not
        os.environ.setdefault("RAY_worker_niceness", "0")
        kw.update(
            num_cpus=max(os.cpu_count() or 1, int(env_runners) + 1),
            include_dashboard=False,
            object_store_memory=256 * 1024**2,
        )
        if temp_dir is not None:
            kw["_temp_dir"] = str(temp_dir)
    else:
        kw["address"] = address
        if ship_code:
            kw["runtime_env"] = code_runtime_env()
    try:
        ray.init(**kw)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        if address is None:
            raise
        raise ConfigError(f"--address {address!r}: {exc}") from exc
    return True


def ray_placement(algo: Any, address: str | None, shipped: bool) -> dict[str, Any]:
    """The run's Ray side for ``metadata.json``: the cluster's alive nodes, the driver's
    node, whether the code was shipped, and where each remote env runner runs (none with 0
    runners): its Ray node id, pid, the folder each of :data:`PACKAGES` was imported from
    there, and each C hot path's library (or ``"numpy: <why>"``, the fallback);
    ``env_runners_unprobed`` counts the runners that did not answer."""
    import ray

    packages = PACKAGES

    def probe(runner: Any) -> dict[str, Any]:
        # defined here, so that it travels by value: it runs whatever copy of the packages
        # the node has (shipped or installed), even one without this function
        import importlib
        import os
        from pathlib import Path

        import ray

        libs: dict[str, str] = {}
        for name, mod in (
            ("firmware", "firmware_model.native"),
            ("frame", "envs._frame_native"),
            ("host", "host._native"),
        ):
            try:
                lib = importlib.import_module(mod)
                lib.load()
                libs[name] = str(lib.library_path())
            except Exception as exc:  # noqa: BLE001 - the fallback, reported
                libs[name] = f"numpy: {type(exc).__name__}: {exc}"
        code = {p: str(Path(importlib.import_module(p).__file__).parent) for p in packages}
        return {
            "node_id": ray.get_runtime_context().get_node_id(),
            "pid": os.getpid(),
            "code": code,
            "native": libs,
        }

    group = algo.env_runner_group
    runners = list(group.foreach_env_runner(probe, local_env_runner=False))
    return {
        "address": address,
        "code_shipped": shipped,
        "nodes": sorted(n["NodeID"] for n in ray.nodes() if n.get("Alive")),
        "driver_node_id": ray.get_runtime_context().get_node_id(),
        "env_runners": runners,
        "env_runners_unprobed": group.num_remote_env_runners() - len(runners),
    }


def is_rllib_policy_dir(path: str | Path) -> bool:
    """Whether ``path`` is an RLlib policy folder (or a run folder whose ``best/`` is)."""
    p = Path(path)
    if (p / ALGORITHM).is_dir() and (p / METADATA).is_file():
        return True
    return (p / "best" / ALGORITHM).is_dir() and (p / "best" / METADATA).is_file()


# --------------------------------------------------------------------------- the run


def _learner_module(algo: Any):
    from train.rllib_env import MODULE_ID

    learner = getattr(algo.learner_group, "_learner", None)
    if learner is not None:
        return learner.module[MODULE_ID]
    return algo.get_module(MODULE_ID)


def _filter_state(algo: Any) -> dict | None:
    """The merged :class:`~train.rllib_env.SharedMeanStdFilter` state of the local env
    runner (None without one)."""
    from train.rllib_env import SharedMeanStdFilter

    runner = algo.env_runner
    pipe = getattr(runner, "_env_to_module", None)
    if pipe is None:
        return None
    for piece in pipe.connectors:
        if isinstance(piece, SharedMeanStdFilter):
            return piece.get_state()
    return None


def make_act(module: Any, filter_state: Mapping | None):
    """``act(obs (n, size)) -> actions (n, 6)``: the module's deterministic action (the
    Gaussian's mean) on observations through the frozen filter, clipped to [-1, 1]."""
    import torch

    from train.rllib_env import filter_arrays

    if filter_state is not None:
        mean, std, clip = filter_arrays(filter_state)
    n_act = 6

    def act(obs: np.ndarray) -> np.ndarray:
        x = np.asarray(obs, np.float64)
        if filter_state is not None:
            x = (x - mean) / std
            if clip is not None:
                x = np.clip(x, -clip, clip)
        with torch.no_grad():
            out = module.forward_inference({"obs": torch.as_tensor(x, dtype=torch.float32)})
        mu = out["action_dist_inputs"][:, :n_act].numpy()
        return np.clip(mu, -1.0, 1.0).astype(np.float32)

    return act


class _RLlibRecorder(_Recorder):
    """The SB3 recorder's evaluations (eval.csv, classical.json, best/) of an RLlib policy."""

    def evaluate_act(self, act, steps: int, writer: Any, save_best) -> dict[str, float]:
        if not self.enabled:
            return {}
        summary, _ = self._episodes(act, self.cfg["prior"])

        def emit(scalars: dict[str, float]) -> None:
            if writer is not None:
                for k, v in scalars.items():
                    writer.add_scalar(k, v, steps)
                writer.flush()

        if self.record(summary, steps, emit):
            save_best(summary)
        return summary


def _metadata(cfg: Mapping[str, Any], env_runners: int) -> dict[str, Any]:
    from envs.priors import residual_scales
    from host.action import ACTION_NAMES
    from train.rllib_env import MODULE_ID

    probe = _probe_spaces(env_config(cfg))
    return {
        "env_id": cfg["env"],
        "env_kwargs": dict(cfg["env_kwargs"]),
        "fields": cfg["n_envs"],
        "algo": "ppo",
        "engine": ENGINE,
        "module_id": MODULE_ID,
        "env_runners": int(env_runners),
        **probe["describe"],
        "action_names": list(ACTION_NAMES),
        "prior": cfg["prior"],
        "residual_scale": residual_scales(cfg["residual_scale"]).tolist(),
        "normalize": rllib_config(cfg)["normalize"] is not False,
        "domain_randomization": cfg["domain_randomization"],
        "seed": cfg["seed"],
        "versions": _versions("ray"),
        "git_commit": _git_commit(),
    }


def save_rllib_policy_dir(folder: Path, algo: Any, cfg: Mapping[str, Any], meta) -> None:
    """A policy folder: ``algorithm/`` (RLlib's checkpoint), metadata, config; written
    beside and renamed into place."""
    tmp = folder.with_name(folder.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    algo.save_to_path(str((tmp / ALGORITHM).resolve()))
    (tmp / METADATA).write_text(json.dumps(dict(meta), indent=2) + "\n")
    dump_config(cfg, tmp / CONFIG)
    if folder.exists():
        shutil.rmtree(folder)
    tmp.rename(folder)


def latest_rllib_checkpoint(run: Path) -> Path:
    found = []
    for d in (run / CHECKPOINTS).glob("step_*"):
        tail = d.name[5:]
        if d.is_dir() and tail.isdigit() and (d / ALGORITHM).is_dir():
            found.append((int(tail), d))
    if not found:
        raise RunFolderError(f"--resume: {str(run)!r} has no RLlib checkpoint to resume from")
    return max(found)[1]


def _scalars(result: Mapping[str, Any], prefix: str = "") -> dict[str, float]:
    out: dict[str, float] = {}
    for k, v in result.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_scalars(v, key + "/"))
        elif isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool):
            if math.isfinite(float(v)):
                out[key] = float(v)
    return out


def train_rllib(
    cfg: dict[str, Any] | None,
    out: str | Path,
    resume: bool = False,
    steps: int | None = None,
    address: str | None = None,
    env_runners: int = 2,
    progress: bool = True,
    ray_temp_dir: str | None = None,
    ship_code: bool = True,
    log=print,
) -> int:
    """Train ``cfg`` on RLlib into the run folder ``out`` (or continue it: ``resume``, with
    ``steps`` a new total); returns 0, or 130 after Ctrl-C (a checkpoint saved).

    Raises:
        ConfigError: a bad config or one RLlib cannot honour, an occupied run folder,
            nothing to resume.
    """
    import ray
    import torch

    run = Path(out)
    t0 = time.monotonic()
    if resume:
        if not (run / CONFIG).exists():
            raise RunFolderError(f"--resume: {str(run)!r} holds no run (no {CONFIG})")
        saved = load_config(run / CONFIG)
        old_meta = json.loads((run / METADATA).read_text()) if (run / METADATA).exists() else {}
        if old_meta.get("engine") != ENGINE:
            raise RunFolderError(
                f"--resume: {str(run)!r} is not an RLlib run (resume it without --engine rllib)"
            )
        if cfg is not None:
            for key in ("env", "algo"):
                if cfg.get(key) is not None and cfg[key] != saved[key]:
                    raise RunFolderError(
                        f"--{key}: {cfg[key]!r} differs from the run's {saved[key]!r}"
                    )
        cfg = saved
        if steps is not None:
            cfg["n_timesteps"] = steps
        ckpt = latest_rllib_checkpoint(run)
    else:
        assert cfg is not None
        check_run_folder(run)
        ckpt = None
    config = ppo_config(cfg, env_runners)  # refuses what RLlib cannot do, before Ray starts
    torch.set_num_threads(cfg["threads"])
    started = start_ray(address, env_runners, ray_temp_dir, ship_code)
    try:
        algo = build_algo(config, run / "ray")
        try:
            placement = ray_placement(algo, address, address is not None and ship_code)
            return _loop(algo, cfg, run, ckpt, env_runners, t0, progress, log, placement)
        finally:
            algo.stop()
    finally:
        if started:
            ray.shutdown()


def build_algo(config, logdir: Path):
    """``config.build_algo()`` with the algorithm's log folder made under ``logdir``.

    Built outside Tune, Ray's ``Trainable`` makes its log folder in ``~/ray_results`` (its
    ``DEFAULT_STORAGE_PATH``, read when the algorithm is built), one folder a run left
    behind in the user's home; the path is pointed at ``logdir`` for the build."""
    import ray.tune.trainable.trainable as trainable

    saved = trainable.DEFAULT_STORAGE_PATH
    trainable.DEFAULT_STORAGE_PATH = str(Path(logdir).resolve())
    try:
        return config.build_algo()
    finally:
        trainable.DEFAULT_STORAGE_PATH = saved


def _loop(algo, cfg, run, ckpt, env_runners, t0, progress, log, placement) -> int:
    """:func:`train_rllib`'s run on a built algorithm: step 0, iterations, evaluations,
    checkpoints, the end (or Ctrl-C)."""
    from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED
    from torch.utils.tensorboard import SummaryWriter

    n_learners = _probe_spaces(env_config(cfg))["learners"]
    metadata = {**_metadata(cfg, env_runners), "ray": placement}
    if ckpt is None:
        run.mkdir(parents=True, exist_ok=True)
        dump_config(cfg, run / CONFIG)
        done_before, wall_before, env_steps_before = 0, 0.0, 0
    else:
        old = json.loads((ckpt / METADATA).read_text())
        for key in ("env_id", "observation_size", "action_names", "prior", "residual_scale"):
            if old.get(key) != metadata[key]:
                raise RunFolderError(
                    f"--resume: checkpoint {str(ckpt)!r} has {key} {old.get(key)!r}, the "
                    f"run's env has {metadata[key]!r}"
                )
        algo.restore_from_path(str((ckpt / ALGORITHM).resolve()))
        done_before = int(old["steps"])
        env_steps_before = int(old.get("env_steps", done_before // n_learners))
        wall_before = float(old.get("wall_s", 0.0))
        log(f"resuming {str(run)!r} from {ckpt.name} ({done_before} steps)")
    state = {"steps": done_before, "env_steps": env_steps_before}

    def meta(status: str) -> dict[str, Any]:
        return {
            **metadata,
            "steps": int(state["steps"]),
            "env_steps": int(state["env_steps"]),
            "wall_s": round(wall_before + time.monotonic() - t0, 3),
            "status": status,
        }

    def write_meta(status: str) -> None:
        (run / METADATA).write_text(json.dumps(meta(status), indent=2) + "\n")

    def checkpoint(status: str) -> Path:
        folder = run / CHECKPOINTS / f"step_{state['steps']}"
        save_rllib_policy_dir(folder, algo, cfg, meta(status))
        return folder

    write_meta("running")
    writer = SummaryWriter(str(run / "tb" / "RLlib_PPO"))
    recorder = _RLlibRecorder(run, cfg, metadata, t0 - wall_before)
    recorder.classical_once()

    def evaluate() -> dict[str, float]:
        act = make_act(_learner_module(algo), _filter_state(algo))

        def save_best(summary):
            m = {**meta("running"), "evaluation": {**summary, "steps": state["steps"]}}
            save_rllib_policy_dir(run / "best", algo, cfg, m)

        return recorder.evaluate_act(act, state["steps"], writer, save_best)

    if ckpt is None:
        evaluate()  # step 0: the classical skill in residual mode
        checkpoint("running")
    next_eval = (state["steps"] // cfg["eval_freq"] + 1) * cfg["eval_freq"]
    next_ckpt = (state["steps"] // cfg["checkpoint_freq"] + 1) * cfg["checkpoint_freq"]
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg["n_timesteps"], initial=state["steps"], unit="step")
        bar.set_description(f"rllib ppo {cfg['env']}")
    interrupted = False
    restore = _interruptible()
    try:
        while state["steps"] < cfg["n_timesteps"]:
            result = algo.train()
            # this iteration's env steps (RLlib's lifetime counter is restored on resume too)
            state["env_steps"] += int(result[ENV_RUNNER_RESULTS][NUM_ENV_STEPS_SAMPLED])
            state["steps"] = state["env_steps"] * n_learners
            for k, v in _scalars(result).items():
                if not k.startswith("config/"):
                    writer.add_scalar(k, v, state["steps"])
            if bar is not None:
                bar.update(state["steps"] - bar.n)
            n = state["steps"]
            if n >= next_eval and n < cfg["n_timesteps"]:
                next_eval = (n // cfg["eval_freq"] + 1) * cfg["eval_freq"]
                s = evaluate()
                if bar is not None and s:
                    bar.set_postfix(success=f"{s['success_rate']:.2f}")
            if n >= next_ckpt:
                next_ckpt = (n // cfg["checkpoint_freq"] + 1) * cfg["checkpoint_freq"]
                checkpoint("running")
    except KeyboardInterrupt:
        interrupted = True
    finally:
        restore()
        if bar is not None:
            bar.close()
    if interrupted:
        folder = checkpoint("interrupted")
        write_meta("interrupted")
        writer.close()
        log(
            f"interrupted at {state['steps']} steps: checkpoint {str(folder)!r}; continue "
            f"with: dragons train --engine rllib --resume {str(run)!r}",
            file=sys.stderr,
        )
        return 130
    final_eval = evaluate()
    checkpoint("done")
    final_meta = {**meta("done"), "evaluation": {**final_eval, "steps": state["steps"]}}
    save_rllib_policy_dir(run / "final", algo, cfg, final_meta)
    if not recorder.enabled:
        save_rllib_policy_dir(run / "best", algo, cfg, final_meta)
    write_meta("done")
    writer.close()
    _plot(run)
    log(
        f"trained {state['steps'] - done_before} steps ({state['steps']} in all) on RLlib in "
        f"{time.monotonic() - t0:.1f} s: {str(run)!r}"
    )
    return 0
