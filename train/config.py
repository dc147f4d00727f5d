"""Training configurations: rl-baselines3-zoo's YAML layout, validated key by key.

A hyperparameter file (``train/hyperparams/ppo.yml``, ``sac.yml``) maps env ids to their
settings, as in rl-baselines3-zoo::

    RoboDragons/CirclePass-v0:
      n_envs: 64
      n_timesteps: 2000000
      policy: MlpPolicy
      n_steps: 256
      ...

A *single-env* file holds one such block at top level plus ``env`` and ``algo`` (the run
folder's ``config.yaml`` is one, with every key filled in). :func:`load_config` picks the
block, checks every key against :data:`COMMON` and the algorithm's table (:data:`ALGO_KEYS`),
fills the defaults and applies the command line's overrides. An unknown key or a value of
the wrong type raises :class:`ConfigError` naming the key, the file and what was expected.

No value is ever ``eval`` ed: an activation function is a name of :data:`ACTIVATIONS`, a
linear learning-rate schedule the string ``"lin_<initial>"``.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

__all__ = [
    "ACTIVATIONS",
    "ALGO_KEYS",
    "ALGOS",
    "COMMON",
    "ConfigError",
    "HYPERPARAMS_DIR",
    "RANDOMIZATION_PRESETS",
    "algo_kwargs",
    "default_config_file",
    "dump_config",
    "load_config",
    "validate",
]

HYPERPARAMS_DIR = Path(__file__).with_name("hyperparams")
ALGOS = ("ppo", "sac")
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu")
RANDOMIZATION_PRESETS = ("typical",)


class ConfigError(ValueError):
    """A configuration that cannot be used; the message names the key and the file."""


Check = tuple[Callable[[Any], bool], str]


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return (isinstance(v, (int, float)) and not isinstance(v, bool)) and math.isfinite(v)


def _int(low: int) -> Check:
    return (lambda v: _is_int(v) and v >= low), f"a whole number >= {low}"


def _num(low: float | None = None, high: float | None = None, what: str = "") -> Check:
    def ok(v: Any) -> bool:
        return _is_num(v) and (low is None or v >= low) and (high is None or v <= high)

    if what:
        return ok, what
    if low is not None and high is not None:
        return ok, f"a number in [{low:g}, {high:g}]"
    return ok, "a finite number" + (f" >= {low:g}" if low is not None else "")


def _or_null(check: Check) -> Check:
    ok, what = check
    return (lambda v: v is None or ok(v)), f"{what} or null"


def _bool() -> Check:
    return (lambda v: isinstance(v, bool)), "true or false"


def _dict() -> Check:
    return (lambda v: isinstance(v, dict) and all(isinstance(k, str) for k in v)), "a mapping"


def _str() -> Check:
    return (lambda v: isinstance(v, str) and bool(v)), "a string"


def _lr() -> Check:
    def ok(v: Any) -> bool:
        if isinstance(v, str) and v.startswith("lin_"):
            try:
                return float(v[4:]) > 0
            except ValueError:
                return False
        return _is_num(v) and v > 0

    return ok, 'a number > 0 or "lin_<initial>" (a linear schedule to 0)'


def _scale() -> Check:
    def ok(v: Any) -> bool:
        if isinstance(v, list):
            return len(v) == 6 and all(_is_num(x) and x >= 0 for x in v)
        return _is_num(v) and v >= 0

    return ok, "a number >= 0 or a list of 6 numbers >= 0 (vx, vy, omega, kick, chip, dribble)"


def _log_std() -> Check:
    def ok(v: Any) -> bool:
        if isinstance(v, list):
            return len(v) == 6 and all(_is_num(x) for x in v)
        return _is_num(v)

    return ok, (
        "a finite number or a list of 6 (the initial log std of the actions: vx, vy, omega, "
        "kick, chip, dribble)"
    )


def _randomization() -> Check:
    from envs.sim_config import RandomizationConfig

    def ok(v: Any) -> bool:
        if v is None or v in RANDOMIZATION_PRESETS:
            return True
        if not isinstance(v, dict):
            return False
        names = set(RandomizationConfig.__dataclass_fields__)
        return all(
            k in names and isinstance(r, list) and len(r) == 2 and all(map(_is_num, r))
            for k, r in v.items()
        )

    names = ", ".join(RandomizationConfig.__dataclass_fields__)
    return ok, f'null, "typical" or a mapping of {names} to [low, high]'


def _normalize() -> Check:
    keys = {
        "norm_obs": bool,
        "norm_reward": bool,
        "clip_obs": float,
        "clip_reward": float,
        "min_std": float,
    }

    def ok(v: Any) -> bool:
        if isinstance(v, bool):
            return True
        if not isinstance(v, dict) or not set(v) <= set(keys):
            return False
        return all(
            isinstance(x, bool) if keys[k] is bool else _is_num(x) and x > 0 for k, x in v.items()
        )

    return ok, (
        "true, false or a mapping of norm_obs, norm_reward (bools), clip_obs, clip_reward, "
        "min_std (numbers > 0)"
    )


def _policy_kwargs() -> Check:
    def arch(v: Any) -> bool:
        if isinstance(v, list):
            return all(_is_int(x) and x >= 1 for x in v)
        return isinstance(v, dict) and set(v) <= {"pi", "vf", "qf"} and all(map(arch, v.values()))

    checks: dict[str, Callable[[Any], bool]] = {
        "net_arch": arch,
        "activation_fn": lambda v: v in ACTIVATIONS,
        "log_std_init": _is_num,
        "ortho_init": lambda v: isinstance(v, bool),
        "squash_output": lambda v: isinstance(v, bool),
        "n_critics": lambda v: _is_int(v) and v >= 1,
        "share_features_extractor": lambda v: isinstance(v, bool),
    }

    def ok(v: Any) -> bool:
        return isinstance(v, dict) and all(k in checks and checks[k](x) for k, x in v.items())

    return ok, (
        "a mapping of net_arch (list of widths or {pi, vf | qf}), activation_fn (one of "
        f"{', '.join(ACTIVATIONS)}), log_std_init, ortho_init, n_critics, "
        "share_features_extractor"
    )


# key -> (check, default). The defaults make the resolved config complete.
COMMON: dict[str, tuple[Check, Any]] = {
    "n_envs": (_int(1), 16),
    "n_timesteps": (_int(1), 1_000_000),
    "policy": ((lambda v: v == "MlpPolicy", '"MlpPolicy"'), "MlpPolicy"),
    "policy_kwargs": (_policy_kwargs(), {}),
    "normalize": (_normalize(), True),
    "seed": (_int(0), 0),
    "env_kwargs": (_dict(), {}),
    "prior": (_or_null(_str()), None),
    "residual_scale": (_scale(), 0.5),
    "log_std_init": (_log_std(), -2.5),
    "zero_init_residual": (_bool(), True),
    "eval_freq": (_int(1), 50_000),
    "eval_episodes": (_int(1), 32),
    "eval_seed": (_int(0), 1_000_000),
    "eval_env_kwargs": (_dict(), {}),
    "eval_domain_randomization": (_randomization(), None),
    "domain_randomization": (_randomization(), None),
    "baseline_prior": (_or_null(_str()), None),
    "checkpoint_freq": (_int(1), 200_000),
    "threads": (_int(1), 1),
    "device": ((lambda v: v in ("cpu", "cuda", "auto"), '"cpu", "cuda" or "auto"'), "cpu"),
    "rllib": (_dict(), {}),
}
"""Keys of every algorithm. Ours besides the zoo's: ``env_kwargs`` (the task config's
keywords, ``reward_<term>_weight`` included), ``prior`` (a name of
:func:`envs.priors.known_priors`; null trains from scratch), ``residual_scale``,
``log_std_init`` (with a prior; ``policy_kwargs.log_std_init`` wins), ``zero_init_residual``
(zero the actor's last layer, so that step 0 is the prior), ``eval_*`` (evaluation on fixed
seeds), ``domain_randomization`` (training only; ``eval_domain_randomization`` for
evaluation), ``normalize`` (``VecNormalize``'s keywords, and ``min_std``: a floor under each
observation entry's std, :class:`train.normalize.FlooredVecNormalize`; default none),
``baseline_prior`` (the classical skill evaluated beside the policy: the prior,
else the env's own skill), ``checkpoint_freq``, ``threads`` (torch threads), ``device``,
``rllib`` (keys of this table that replace the block's under ``dragons train --engine
rllib``, checked there: :func:`train.rllib_trainer.rllib_config`; SB3 ignores it)."""

ALGO_KEYS: dict[str, dict[str, tuple[Check, Any]]] = {
    "ppo": {
        "n_steps": (_int(2), 256),
        "batch_size": (_int(2), 1024),
        "n_epochs": (_int(1), 10),
        "learning_rate": (_lr(), 3e-4),
        "gamma": (_num(0, 1), 0.99),
        "gae_lambda": (_num(0, 1), 0.95),
        "clip_range": (_num(0, 1e9, "a number > 0"), 0.2),
        "ent_coef": (_num(0), 0.0),
        "vf_coef": (_num(0), 0.5),
        "max_grad_norm": (_num(0), 0.5),
        "target_kl": (_or_null(_num(0)), None),
        "normalize_advantage": (_bool(), True),
        "use_sde": (_bool(), False),
        "sde_sample_freq": (_int(-1), -1),
    },
    "sac": {
        "learning_rate": (_lr(), 3e-4),
        "buffer_size": (_int(1), 1_000_000),
        "learning_starts": (_int(0), 10_000),
        "batch_size": (_int(1), 256),
        "tau": (_num(0, 1), 0.005),
        "gamma": (_num(0, 1), 0.99),
        "train_freq": (_int(1), 1),
        "gradient_steps": (_int(-1), 1),
        "ent_coef": (
            (
                lambda v: (
                    (_is_num(v) and v > 0)
                    or (isinstance(v, str) and (v == "auto" or v.startswith("auto_")))
                ),
                'a number > 0, "auto" or "auto_<initial>"',
            ),
            "auto",
        ),
        "target_update_interval": (_int(1), 1),
        "target_entropy": (
            ((lambda v: v == "auto" or _is_num(v)), 'a number or "auto"'),
            "auto",
        ),
        "use_sde": (_bool(), False),
        "sde_sample_freq": (_int(-1), -1),
    },
}
"""Each algorithm's own keys: the SB3 constructor's keywords of the same names."""

_SINGLE = ("env", "algo")  # the keys of a single-env file besides the settings


def default_config_file(algo: str) -> Path:
    """``train/hyperparams/<algo>.yml``."""
    return HYPERPARAMS_DIR / f"{algo}.yml"


def _read(path: Path) -> Any:
    import yaml

    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ConfigError(f"--config: {str(path)!r} does not exist") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"--config: {str(path)!r} is not valid YAML: {exc}") from None


def validate(
    block: Mapping[str, Any], algo: str, where: str, complete: bool = True
) -> dict[str, Any]:
    """``block``'s settings checked and (``complete``) completed with the defaults.

    Raises:
        ConfigError: an unknown key or a wrong value, naming the key and ``where``.
    """
    table = {**COMMON, **ALGO_KEYS[algo]}
    out: dict[str, Any] = {}
    for key, value in block.items():
        if key not in table:
            others = [a for a in ALGOS if a != algo and key in ALGO_KEYS[a]]
            hint = f" (a key of {others[0]})" if others else ""
            raise ConfigError(
                f"{where}: unknown key {key!r} for {algo}{hint}; known: {sorted(table)}"
            )
        (ok, what), _ = table[key]
        if not ok(value):
            raise ConfigError(f"{where}: key {key!r} must be {what}, got {value!r}")
        out[key] = value
    if complete:
        for key, (_, default) in table.items():
            out.setdefault(key, copy.deepcopy(default))
    return out


def load_config(
    path: str | Path | None,
    env: str | None = None,
    algo: str | None = None,
    overrides: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The resolved single-env config: ``{"env", "algo", <every setting>}``.

    Args:
        path: a zoo-layout or single-env YAML file; None: ``train/hyperparams/<algo>.yml``.
        env: the env id (needed for a zoo file of several envs; checked against a
            single-env file's).
        algo: ``ppo`` or ``sac`` (default: the single-env file's ``algo``, else the file's
            name's first word, ``ppo.yml`` or ``sac_tiny.yml`` -> ``sac``, else ``ppo``).
        overrides: settings that replace the file's (``seed``, ``n_timesteps``,
            ``n_envs``), checked like them.

    Raises:
        ConfigError: naming the key and the file.
    """
    from envs import ENV_IDS

    if algo is not None and algo not in ALGOS:
        raise ConfigError(f"--algo: unknown algorithm {algo!r}; known: {list(ALGOS)}")
    if path is None:
        path = default_config_file(algo or "ppo")
    path = Path(path)
    where = str(path)
    data = _read(path)
    if not isinstance(data, dict) or not data:
        raise ConfigError(f"{where}: expected a mapping of env ids (or env, algo and settings)")
    if "env" in data:  # a single-env file
        block = {k: v for k, v in data.items() if k not in _SINGLE}
        file_env, file_algo = data["env"], data.get("algo")
        if env is not None and env != file_env:
            raise ConfigError(f"--env: {env!r} differs from {where}'s env {file_env!r}")
        env = file_env
        if algo is not None and file_algo is not None and algo != file_algo:
            raise ConfigError(f"--algo: {algo!r} differs from {where}'s algo {file_algo!r}")
        algo = algo or file_algo
    else:
        if env is None:
            if len(data) != 1:
                raise ConfigError(f"--env: {where} holds several envs, pick one: {sorted(data)}")
            env = next(iter(data))
        if env not in data:
            raise ConfigError(f"--env: {where} has no settings for {env!r}; it has {sorted(data)}")
        block = data[env]
        if not isinstance(block, dict):
            raise ConfigError(f"{where}: the settings of {env!r} must be a mapping")
        where = f"{where} [{env}]"
    if algo is None:  # from the file's name: ppo.yml, sac_circle_pass.yml
        word = path.stem.replace("-", "_").split("_")[0].lower()
        algo = word if word in ALGOS else "ppo"
    from train.envs import ENV_BUILDERS

    if not isinstance(env, str) or (env not in ENV_IDS and env not in ENV_BUILDERS):
        raise ConfigError(f"--env: unknown env id {env!r}; trainable: {sorted(ENV_BUILDERS)}")
    if env not in ENV_BUILDERS:
        raise ConfigError(
            f"--env: {env!r} cannot be trained yet; trainable: {sorted(ENV_BUILDERS)}"
        )
    cfg = validate(block, algo, where)
    if overrides:
        given = {k: v for k, v in overrides.items() if v is not None}
        cfg.update(validate(given, algo, "command line", complete=False))
    return {"env": env, "algo": algo, **cfg}


def dump_config(cfg: Mapping[str, Any], path: str | Path) -> None:
    """Write the resolved config as a single-env YAML file."""
    import yaml

    Path(path).write_text(yaml.safe_dump(dict(cfg), sort_keys=False))


def algo_kwargs(cfg: Mapping[str, Any]) -> dict[str, Any]:
    """The SB3 constructor's keywords of ``cfg`` (its algorithm's keys, schedules built)."""
    out = {k: copy.deepcopy(cfg[k]) for k in ALGO_KEYS[cfg["algo"]]}
    lr = out["learning_rate"]
    if isinstance(lr, str):
        out["learning_rate"] = linear_schedule(float(lr[4:]))
    return out


class linear_schedule:  # noqa: N801 - used like a function; a class so that it pickles
    """SB3 schedule ``progress_remaining -> initial * progress_remaining``."""

    def __init__(self, initial: float) -> None:
        self.initial = initial

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial
