"""SB3 training runs of a resolved config (:mod:`train.config`) into a run folder.

Run folder::

    config.yaml          the resolved config (single-env YAML; ``--resume`` reads it)
    metadata.json        env, algo, layout, prior, residual scale, versions, git commit,
                         steps, wall seconds, status (running / interrupted / done)
    eval.csv             one row per evaluation: policy and classical skill side by side
    classical.json       the classical skill's evaluation (once, at the start)
    learning_curve.png   eval.csv plotted (at the end)
    tb/                  TensorBoard logs (SB3's, plus eval/*)
    checkpoints/step_<N>/  policy folders at step 0, every ``checkpoint_freq`` steps, at
                         the end and at Ctrl-C (SAC: the latest also ``replay_buffer.pkl``)
    best/, final/        policy folders: best by evaluation (success rate, then return;
                         the last for an env without evaluation), and the last

Residual mode (a ``prior``): the actor's last layer (PPO's ``action_net``, SAC's ``mu``) is
zeroed when the model is made, so that the deterministic action is exactly 0 and step 0 of
training is the classical skill; the initial log std is ``log_std_init``.
"""

from __future__ import annotations

import csv
import json
import math
import platform
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from host.action import ACTION_SIZE
from train.config import ALGO_KEYS, ConfigError, algo_kwargs, dump_config, load_config
from train.policy import CONFIG, METADATA, MODEL, NORMALIZATION

__all__ = [
    "RunFolderError",
    "build_model",
    "build_train_env",
    "randomization_of",
    "train",
    "zero_residual",
]

CSV_FIELDS = (
    "steps",
    "wall_s",
    "success_rate",
    "time_s",
    "error_rad",
    "return",
    "classical_success_rate",
    "classical_time_s",
    "classical_error_rad",
    "classical_return",
)
REPLAY = "replay_buffer.pkl"
CHECKPOINTS = "checkpoints"


class RunFolderError(ConfigError):
    """A run folder that cannot be used (occupied, or nothing to resume)."""


def randomization_of(value: Any):
    """The :class:`envs.sim_config.RandomizationConfig` of a config value (None: off)."""
    if value is None:
        return None
    from envs.sim_config import RandomizationConfig

    if value == "typical":
        return RandomizationConfig.typical()
    return RandomizationConfig(**{k: tuple(v) for k, v in value.items()})


def build_train_env(cfg: Mapping[str, Any]):
    """The training ``VecEnv``: the env's builder under ``VecMonitor`` (and ``VecNormalize``
    when ``normalize``, :class:`train.normalize.FlooredVecNormalize` with its ``min_std``;
    fresh statistics)."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from train.envs import ENV_BUILDERS

    venv = ENV_BUILDERS[cfg["env"]](
        cfg["n_envs"],
        cfg["env_kwargs"],
        prior=cfg["prior"],
        residual_scale=cfg["residual_scale"],
        randomization=randomization_of(cfg["domain_randomization"]),
    )
    venv = VecMonitor(venv)
    norm = cfg["normalize"]
    if norm is False:
        return venv
    opts = {} if norm is True else dict(norm)
    if opts.get("min_std") is not None:
        from train.normalize import FlooredVecNormalize

        return FlooredVecNormalize(venv, gamma=cfg["gamma"], **opts)
    opts.pop("min_std", None)
    return VecNormalize(venv, gamma=cfg["gamma"], **opts)


def _policy_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    import torch.nn as nn

    kw = dict(cfg["policy_kwargs"])
    if "activation_fn" in kw:
        kw["activation_fn"] = {
            "tanh": nn.Tanh,
            "relu": nn.ReLU,
            "elu": nn.ELU,
            "leaky_relu": nn.LeakyReLU,
            "gelu": nn.GELU,
        }[kw["activation_fn"]]
    if cfg["prior"] is not None and (cfg["algo"] == "ppo" or cfg.get("use_sde")):
        kw.setdefault("log_std_init", max(np.atleast_1d(cfg["log_std_init"]).tolist()))
    return kw


def set_log_std(model: Any, log_std: float | list[float]) -> None:
    """Set the initial log std of the actions per channel (a number: every channel):
    PPO's state-independent ``log_std``; SAC's state-dependent one through its bias (its
    weights zeroed). A per-channel value lets a channel explore (the kick's arming) while
    the others keep the prior's small noise."""
    import torch

    per_channel = np.broadcast_to(np.asarray(log_std, np.float32), (ACTION_SIZE,))
    value = torch.as_tensor(np.array(per_channel))
    with torch.no_grad():
        if hasattr(model.policy, "action_net"):  # PPO / A2C
            if isinstance(model.policy.log_std, torch.nn.Parameter):
                model.policy.log_std.copy_(value)
        else:
            layer = getattr(model.actor, "log_std", None)
            if isinstance(layer, torch.nn.Linear):
                layer.weight.zero_()
                layer.bias.copy_(value)


def zero_residual(model: Any, log_std_init: float | list[float] | None = None) -> None:
    """Zero the actor's last layer (deterministic action exactly 0) and set the initial
    log std to ``log_std_init`` (:func:`set_log_std`)."""
    import torch

    with torch.no_grad():
        if hasattr(model.policy, "action_net"):  # PPO / A2C
            layer = model.policy.action_net
        else:  # SAC / TD3
            layer = model.actor.mu
        layer.weight.zero_()
        layer.bias.zero_()
    if log_std_init is not None:
        set_log_std(model, log_std_init)


def build_model(cfg: Mapping[str, Any], venv: Any, tensorboard_log: str | None = None):
    """A fresh SB3 model of ``cfg`` on ``venv`` (zero-initialised residual with a prior)."""
    import stable_baselines3 as sb3

    cls = getattr(sb3, cfg["algo"].upper())
    model = cls(
        cfg["policy"],
        venv,
        seed=cfg["seed"],
        device=cfg["device"],
        tensorboard_log=tensorboard_log,
        policy_kwargs=_policy_kwargs(cfg),
        verbose=0,
        **algo_kwargs(cfg),
    )
    if cfg["prior"] is not None and cfg["zero_init_residual"]:
        zero_residual(model, cfg["policy_kwargs"].get("log_std_init", cfg["log_std_init"]))
    return model


# --------------------------------------------------------------------------- run folder


def _git_commit() -> str | None:
    try:
        here = Path(__file__).resolve().parent
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5
        )
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=here,
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    return out.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")


def _versions(engine: str = "stable_baselines3") -> dict[str, str]:
    """The versions a run's metadata records: Python, numpy, torch, the training engine's
    package (``stable_baselines3`` or ``ray``), gymnasium, MuJoCo."""
    import importlib

    import gymnasium
    import mujoco
    import torch

    return {
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        engine: importlib.import_module(engine).__version__,
        "gymnasium": gymnasium.__version__,
        "mujoco": mujoco.__version__,
    }


def base_metadata(cfg: Mapping[str, Any], venv: Any) -> dict[str, Any]:
    """The metadata of a run of ``cfg`` on ``venv`` (steps and status filled later)."""
    from envs.priors import residual_scales
    from host.action import ACTION_NAMES
    from train.envs import describe

    return {
        "env_id": cfg["env"],
        "env_kwargs": dict(cfg["env_kwargs"]),
        "fields": cfg["n_envs"],
        "algo": cfg["algo"],
        **describe(venv),
        "action_names": list(ACTION_NAMES),
        "prior": cfg["prior"],
        "residual_scale": residual_scales(cfg["residual_scale"]).tolist(),
        "normalize": cfg["normalize"] is not False,
        "domain_randomization": cfg["domain_randomization"],
        "seed": cfg["seed"],
        "versions": _versions(),
        "git_commit": _git_commit(),
    }


def save_policy_dir(
    folder: Path, model: Any, venv: Any, cfg: Mapping[str, Any], metadata: Mapping[str, Any]
) -> None:
    """Write a policy folder (:mod:`train.policy`): model, normalisation, metadata, config.
    Written beside and renamed into place, so that an interrupted write leaves the old one."""
    from stable_baselines3.common.vec_env import VecNormalize

    tmp = folder.with_name(folder.name + ".tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    model.save(tmp / MODEL)
    if isinstance(venv, VecNormalize):
        venv.save(str(tmp / NORMALIZATION))
    (tmp / METADATA).write_text(json.dumps(dict(metadata), indent=2) + "\n")
    dump_config(cfg, tmp / CONFIG)
    if folder.exists():
        shutil.rmtree(folder)
    tmp.rename(folder)


def check_run_folder(out: Path) -> None:
    """Refuse a folder that holds anything (another run, or other files).

    Raises:
        RunFolderError: naming the folder.
    """
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"--out: {str(out)!r} is a file, not a folder")
    if out.exists() and any(out.iterdir()):
        if (out / CONFIG).exists() or (out / METADATA).exists():
            raise RunFolderError(
                f"--out: {str(out)!r} already holds a run; continue it with --resume "
                f"{str(out)!r} or pick another folder"
            )
        raise RunFolderError(f"--out: {str(out)!r} is not empty")


def latest_checkpoint(run: Path) -> Path:
    """The checkpoint of the most steps in ``run/checkpoints``.

    Raises:
        RunFolderError: none there.
    """
    found = []
    for d in (run / CHECKPOINTS).glob("step_*"):
        tail = d.name[5:]
        if d.is_dir() and tail.isdigit() and (d / MODEL).exists():
            found.append((int(tail), d))
    if not found:
        raise RunFolderError(f"--resume: {str(run)!r} has no checkpoint to resume from")
    return max(found)[1]


# --------------------------------------------------------------------------- evaluation


class _Recorder:
    """Evaluations of the policy beside the classical skill; eval.csv, TensorBoard, best/."""

    def __init__(self, run: Path, cfg: Mapping[str, Any], metadata: dict[str, Any], t0: float):
        from train.envs import ENV_INFO

        self.run, self.cfg, self.metadata, self.t0 = run, cfg, metadata, t0
        info = ENV_INFO[cfg["env"]]
        self.info = info
        self.enabled = info.evaluated
        self.skill = cfg["baseline_prior"] or cfg["prior"] or info.skill
        self.env_kwargs = {**cfg["env_kwargs"], **cfg["eval_env_kwargs"]}
        self.randomization = randomization_of(cfg["eval_domain_randomization"])
        self.best: tuple[float, float] | None = None
        self.classical: dict[str, float] | None = None
        self.last_steps: int | None = None  # of the last row of eval.csv
        if (run / "eval.csv").exists():
            with open(run / "eval.csv") as fh:
                rows = list(csv.DictReader(fh))
            self.last_steps = int(rows[-1]["steps"]) if rows else None
        best_file = run / "best" / METADATA
        if best_file.exists():
            ev = json.loads(best_file.read_text()).get("evaluation")
            if ev:
                self.best = (ev["success_rate"], ev["return"])

    def _episodes(self, act, prior):
        import functools
        import importlib

        from train.evaluation import evaluate_episodes, summarize

        if self.info.evaluator is not None:  # the env's own evaluation
            module, _, name = self.info.evaluator.partition(":")
            run = getattr(importlib.import_module(module), name)
        else:
            run = functools.partial(evaluate_episodes, self.cfg["env"])
        per = run(
            act,
            self.cfg["eval_episodes"],
            self.cfg["eval_seed"],
            self.env_kwargs,
            prior=prior,
            residual_scale=self.cfg["residual_scale"],
            randomization=self.randomization,
        )
        return summarize(per), per

    def classical_once(self) -> dict[str, float] | None:
        """The classical skill's evaluation (read from classical.json when there)."""
        if not self.enabled or self.skill is None:
            return None
        path = self.run / "classical.json"
        if path.exists():
            self.classical = json.loads(path.read_text())["summary"]
            return self.classical

        def zero(obs):
            return np.zeros((len(obs), 6), np.float32)

        summary, per = self._episodes(zero, self.skill)
        path.write_text(
            json.dumps({"skill": self.skill, "summary": summary, "per_episode": per}, indent=2)
        )
        self.classical = summary
        return summary

    def evaluate(self, model: Any, venv: Any, steps: int, logger: Any = None) -> dict[str, float]:
        """Evaluate the deterministic policy (frozen normalisation), record it; save best/."""
        from stable_baselines3.common.vec_env import VecNormalize

        if not self.enabled:
            return {}
        norm = venv if isinstance(venv, VecNormalize) else None

        def act(obs):
            x = norm.normalize_obs(obs) if norm is not None else obs
            return model.predict(x, deterministic=True)[0]

        summary, _ = self._episodes(act, self.cfg["prior"])
        meta = {**self.metadata, "steps": steps, "evaluation": {**summary, "steps": steps}}

        def emit(scalars: dict[str, float]) -> None:
            if logger is not None:
                for k, v in scalars.items():
                    logger.record(k, v)
                logger.dump(steps)

        if self.record(summary, steps, emit):
            save_policy_dir(self.run / "best", model, venv, self.cfg, meta)
        return summary

    def record(self, summary: dict[str, float], steps: int, emit) -> bool:
        """One evaluation recorded: its row in eval.csv (beside the classical skill's),
        ``emit({"eval/<name>": value, ...})`` for TensorBoard; whether it is the best so far
        (success rate, then return), which the caller then saves as best/."""
        self.last_steps = steps
        row = {"steps": steps, "wall_s": round(time.monotonic() - self.t0, 3), **summary}
        for k, v in (self.classical or {}).items():
            row[f"classical_{k}"] = v
        path = self.run / "eval.csv"
        new = not path.exists()
        with open(path, "a", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=CSV_FIELDS, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow(row)
        scalars = {f"eval/{k}": v for k, v in summary.items()}
        scalars.update({f"eval/classical_{k}": v for k, v in (self.classical or {}).items()})
        emit(scalars)
        ret = summary["return"]
        key = (summary["success_rate"], ret if not math.isnan(ret) else -math.inf)
        if self.best is None or key > self.best:
            self.best = key
            return True
        return False


def _callback(recorder: _Recorder, run: Path, cfg: Mapping[str, Any], meta_fn, progress: bool):
    from stable_baselines3.common.callbacks import BaseCallback

    class RunCallback(BaseCallback):
        """Evaluations every ``eval_freq`` steps, checkpoints every ``checkpoint_freq``, and
        the progress bar."""

        def _on_training_start(self) -> None:
            n = self.num_timesteps
            if (
                n == 0 and recorder.last_steps is None
            ):  # step 0: the classical skill in residual mode (into TensorBoard too)
                recorder.evaluate(self.model, self.training_env, 0, self.logger)
            self.next_eval = (n // cfg["eval_freq"] + 1) * cfg["eval_freq"]
            self.next_ckpt = (n // cfg["checkpoint_freq"] + 1) * cfg["checkpoint_freq"]
            self.bar = None
            if progress:
                from tqdm import tqdm

                self.bar = tqdm(
                    total=cfg["n_timesteps"], initial=n, unit="step", dynamic_ncols=True
                )
                self.bar.set_description(f"{cfg['algo']} {cfg['env'].split('/')[-1]}")

        def _on_step(self) -> bool:
            n = self.num_timesteps
            if self.bar is not None:
                self.bar.update(n - self.bar.n)
            if n >= self.next_eval and n < cfg["n_timesteps"]:  # the last: after learn
                self.next_eval = (n // cfg["eval_freq"] + 1) * cfg["eval_freq"]
                s = recorder.evaluate(self.model, self.training_env, n, self.logger)
                if self.bar is not None and s:
                    self.bar.set_postfix(success=f"{s['success_rate']:.2f}")
            if n >= self.next_ckpt:
                self.next_ckpt = (n // cfg["checkpoint_freq"] + 1) * cfg["checkpoint_freq"]
                save_checkpoint(run, self.model, self.training_env, cfg, meta_fn("running"))
            return True

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()

    return RunCallback()


def save_checkpoint(run: Path, model: Any, venv: Any, cfg: Mapping[str, Any], meta) -> Path:
    """``checkpoints/step_<N>/``: a policy folder (+ SAC's replay buffer)."""
    folder = run / CHECKPOINTS / f"step_{model.num_timesteps}"
    save_policy_dir(folder, model, venv, cfg, {**meta, "steps": model.num_timesteps})
    if hasattr(model, "save_replay_buffer") and getattr(model, "replay_buffer", None) is not None:
        model.save_replay_buffer(folder / REPLAY)
        for old in (run / CHECKPOINTS).glob(f"step_*/{REPLAY}"):  # hundreds of MB each:
            if old.parent != folder:  # only the latest checkpoint keeps one
                old.unlink()
    return folder


def _plot(run: Path) -> None:
    path = run / "eval.csv"
    if not path.exists():
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return
    steps = [int(r["steps"]) for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, key, label in (
        (axes[0], "success_rate", "success rate"),
        (axes[1], "return", "return"),
    ):
        ax.plot(steps, [float(r[key]) for r in rows], marker="o", label="policy")
        classical = [float(r[f"classical_{key}"] or "nan") for r in rows]
        ax.plot(steps, classical, linestyle="--", label="classical")
        ax.set_xlabel("steps")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend()
    fig.suptitle(run.name)
    fig.tight_layout()
    fig.savefig(run / "learning_curve.png", dpi=100)
    plt.close(fig)


# --------------------------------------------------------------------------- the run


def train(
    cfg: dict[str, Any] | None,
    out: str | Path,
    resume: bool = False,
    progress: bool = True,
    steps: int | None = None,
    log=print,
) -> int:
    """Train ``cfg`` into the run folder ``out`` (or continue the run there: ``resume``, with
    ``steps`` a new total); returns 0, or 130 after Ctrl-C (a resumable checkpoint saved).

    Raises:
        ConfigError: a bad config, an occupied run folder, nothing to resume.
    """
    import torch

    run = Path(out)
    t0 = time.monotonic()
    if resume:
        if not (run / CONFIG).exists():
            raise RunFolderError(f"--resume: {str(run)!r} holds no run (no {CONFIG})")
        saved = load_config(run / CONFIG)
        if cfg is not None:
            for key in ("env", "algo"):
                if cfg.get(key) is not None and cfg[key] != saved[key]:
                    raise RunFolderError(
                        f"--{key}: {cfg[key]!r} differs from the run's {saved[key]!r} in "
                        f"{str(run)!r}"
                    )
        cfg = saved
        if steps is not None:
            cfg["n_timesteps"] = steps
        ckpt = latest_checkpoint(run)
    else:
        assert cfg is not None
        check_run_folder(run)
        ckpt = None
    torch.set_num_threads(cfg["threads"])
    venv = build_train_env(cfg)
    tb = str(run / "tb")
    if ckpt is None:
        run.mkdir(parents=True, exist_ok=True)
        dump_config(cfg, run / CONFIG)
        model = build_model(cfg, venv, tb)
        done_before, wall_before = 0, 0.0
    else:
        import stable_baselines3 as sb3
        from stable_baselines3.common.vec_env import VecNormalize

        from train.policy import load_policy_dir

        old = load_policy_dir(ckpt)
        meta_now = base_metadata(cfg, venv)
        for key in ("env_id", "observation_size", "action_names", "prior", "residual_scale"):
            if old.metadata.get(key) != meta_now[key]:
                raise RunFolderError(
                    f"--resume: checkpoint {str(ckpt)!r} has {key} {old.metadata.get(key)!r}, "
                    f"the run's env has {meta_now[key]!r}"
                )
        if isinstance(venv, VecNormalize):
            venv = VecNormalize.load(str(ckpt / NORMALIZATION), venv.venv)
        cls = getattr(sb3, cfg["algo"].upper())
        model = cls.load(
            ckpt / MODEL, env=venv, device=cfg["device"], tensorboard_log=tb, verbose=0
        )
        if (ckpt / REPLAY).exists():
            model.load_replay_buffer(ckpt / REPLAY)
        done_before = model.num_timesteps
        wall_before = float(old.metadata.get("wall_s", 0.0))
        log(f"resuming {str(run)!r} from {ckpt.name} ({done_before} steps)")
    metadata = base_metadata(cfg, venv)

    def meta(status: str) -> dict[str, Any]:
        return {
            **metadata,
            "steps": int(model.num_timesteps),
            "wall_s": round(wall_before + time.monotonic() - t0, 3),
            "status": status,
        }

    def write_meta(status: str) -> None:
        (run / METADATA).write_text(json.dumps(meta(status), indent=2) + "\n")

    write_meta("running")
    recorder = _Recorder(run, cfg, metadata, t0 - wall_before)
    recorder.classical_once()
    if ckpt is None:
        save_checkpoint(run, model, venv, cfg, meta("running"))  # resumable from the start
    remaining = cfg["n_timesteps"] - model.num_timesteps
    interrupted = False
    if remaining > 0:
        callback = _callback(recorder, run, cfg, meta, progress)
        restore = _interruptible()
        try:
            model.learn(
                remaining,
                callback=callback,
                reset_num_timesteps=ckpt is None,
                tb_log_name=cfg["algo"].upper(),
            )
        except KeyboardInterrupt:
            interrupted = True
            bar = getattr(callback, "bar", None)
            if bar is not None:
                bar.close()
        finally:
            restore()
    if interrupted:
        folder = save_checkpoint(run, model, model.get_env(), cfg, meta("interrupted"))
        write_meta("interrupted")
        log(
            f"interrupted at {model.num_timesteps} steps: checkpoint {str(folder)!r}; continue "
            f"with: dragons train --resume {str(run)!r}",
            file=sys.stderr,
        )
        return 130
    venv = model.get_env()
    logger = getattr(model, "_logger", None)  # set by learn
    final_eval = recorder.evaluate(model, venv, model.num_timesteps, logger)
    save_checkpoint(run, model, venv, cfg, meta("done"))
    final_meta = {**meta("done"), "evaluation": {**final_eval, "steps": model.num_timesteps}}
    save_policy_dir(run / "final", model, venv, cfg, final_meta)
    if not recorder.enabled:  # no evaluation to pick by: the best is the last
        save_policy_dir(run / "best", model, venv, cfg, final_meta)
    write_meta("done")
    _plot(run)
    venv.close()
    log(
        f"trained {model.num_timesteps - done_before} steps ({model.num_timesteps} in all) in "
        f"{time.monotonic() - t0:.1f} s: {str(run)!r}"
    )
    return 0


def _interruptible():
    """Let SIGINT interrupt the run (a checkpoint that resumes) even where the process was
    started with SIGINT ignored, as a shell without job control starts a background job
    (``cmd &`` in a script): Python keeps an inherited ignore, so ``kill -INT`` would do
    nothing. Returns the function that puts the previous disposition back."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None
    previous = signal.getsignal(signal.SIGINT)
    if previous is not signal.SIG_IGN:
        return lambda: None
    signal.signal(signal.SIGINT, signal.default_int_handler)
    return lambda: signal.signal(signal.SIGINT, previous)


def overrides_of(args: Any) -> dict[str, Any]:
    """The config keys set on the command line."""
    return {
        "seed": args.seed,
        "n_timesteps": args.steps,
        "n_envs": args.fields,
        "threads": args.threads,
    }


_ = ALGO_KEYS  # re-exported for the CLI's help
