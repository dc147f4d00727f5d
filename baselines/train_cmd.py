"""``dragons train``: PPO or SAC on a batched skill env, into a run folder.

``dragons train --config FILE [--env ID] [--algo ppo|sac] [--seed S] [--steps N]
[--fields K] [--threads T] --out DIR``, or ``dragons train --resume DIR [--steps N]``.
Without ``--config`` the settings come from ``train/hyperparams/<algo>.yml``. The config's
layout and keys: :mod:`train.config`; the run folder: :mod:`train.trainer`.

``--engine rllib [--address auto|HOST:PORT|ray://HOST:PORT] [--no-ship-code]
[--env-runners N]``: the same config on Ray RLlib (:mod:`train.rllib_trainer`, the ``scale``
extra): PPO with parameter sharing over ``ssl_soccer_v0``, N env runners of ``--fields``
fields each, on a local Ray instance or the cluster at ``--address`` (whose workers get this
checkout's packages shipped, unless ``--no-ship-code``: the nodes have them installed). A
resumed run keeps its engine (``metadata.json``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from baselines.cli import UsageError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config", type=Path, help="YAML (zoo layout or single env); default train/hyperparams"
    )
    parser.add_argument("--env", help="env id (RoboDragons/CirclePass-v0, ...DynamicKick-v0)")
    parser.add_argument("--algo", choices=("ppo", "sac"), help="default: the file's / ppo")
    parser.add_argument("--seed", type=int, help="override the config's seed")
    parser.add_argument("--steps", type=int, help="override n_timesteps (the total)")
    parser.add_argument("--fields", type=int, help="override n_envs (fields of one core)")
    parser.add_argument("--threads", type=int, help="torch threads (default the config's, 1)")
    parser.add_argument("--out", type=Path, help="the run folder (must be new or empty)")
    parser.add_argument("--resume", type=Path, metavar="RUN_DIR", help="continue a run")
    parser.add_argument(
        "--engine",
        choices=("sb3", "rllib"),
        default=None,
        help="sb3 (default: one process) or rllib (Ray; pip install -e .[scale])",
    )
    parser.add_argument(
        "--address",
        default=None,
        help="--engine rllib: the Ray cluster (auto, HOST:PORT or ray://HOST:PORT; default: "
        "a local one)",
    )
    parser.add_argument(
        "--no-ship-code",
        dest="ship_code",
        action="store_false",
        default=None,
        help="--address: the cluster's nodes have this package installed; do not ship the "
        "checkout's packages to its workers (Ray's runtime_env py_modules)",
    )
    parser.add_argument(
        "--env-runners",
        type=int,
        default=None,
        help="--engine rllib: env runners, each a process of --fields fields (default 2)",
    )
    parser.add_argument(
        "--progress",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="tqdm progress bar (default on)",
    )


def run(args: argparse.Namespace) -> int:
    from train.config import ConfigError

    try:
        return _run(args)
    except ConfigError as exc:  # names the key and the file: the whole story
        raise UsageError(str(exc)) from exc


def _engine(args: argparse.Namespace) -> str:
    """The engine: ``--engine``, or a resumed run's (its ``metadata.json``)."""
    import json

    engine = args.engine
    if args.resume is not None and (args.resume / "metadata.json").is_file():
        try:
            ran = json.loads((args.resume / "metadata.json").read_text()).get("engine", "sb3")
        except ValueError:
            ran = "sb3"
        if engine is not None and engine != ran:
            raise UsageError(f"--engine: {str(args.resume)!r} was trained with --engine {ran}")
        engine = ran
    engine = engine or "sb3"
    if engine == "sb3":
        for flag in ("address", "env_runners"):
            if getattr(args, flag) is not None:
                raise UsageError(f"--{flag.replace('_', '-')}: only with --engine rllib")
    elif args.env_runners is not None and args.env_runners < 0:
        raise UsageError(f"--env-runners must be >= 0, got {args.env_runners}")
    if args.ship_code is not None and args.address is None:
        raise UsageError("--no-ship-code: only with --address (a local Ray uses this checkout)")
    return engine


def _run_rllib(args: argparse.Namespace) -> int:
    try:
        from train.rllib_trainer import train_rllib
    except ImportError as exc:  # pragma: no cover - without the extra
        raise UsageError(f"--engine rllib needs ray: pip install -e '.[scale]' ({exc})") from exc
    from train.config import load_config
    from train.trainer import overrides_of

    runners = 2 if args.env_runners is None else args.env_runners
    if args.resume is not None:
        if args.out is not None and args.out.resolve() != args.resume.resolve():
            raise UsageError("--out: give --resume RUN_DIR alone (the run folder is RUN_DIR)")
        for flag in ("config", "seed", "fields", "threads"):
            if getattr(args, flag) is not None:
                raise UsageError(f"--{flag}: a resumed run keeps its config (only --steps)")
        given = {"env": args.env, "algo": args.algo}
        return train_rllib(
            given,
            args.resume,
            resume=True,
            steps=args.steps,
            address=args.address,
            env_runners=runners,
            progress=args.progress,
            ship_code=args.ship_code is not False,
            log=_log,
        )
    if args.out is None:
        raise UsageError("--out: name the run folder (or --resume RUN_DIR)")
    cfg = load_config(args.config, args.env, args.algo, overrides_of(args))
    return train_rllib(
        cfg,
        args.out,
        address=args.address,
        env_runners=runners,
        progress=args.progress,
        ship_code=args.ship_code is not False,
        log=_log,
    )


def _run(args: argparse.Namespace) -> int:
    from train.config import load_config
    from train.trainer import overrides_of, train

    if _engine(args) == "rllib":
        return _run_rllib(args)
    if args.resume is not None:
        if args.out is not None and args.out.resolve() != args.resume.resolve():
            raise UsageError("--out: give --resume RUN_DIR alone (the run folder is RUN_DIR)")
        for flag in ("config", "seed", "fields", "threads"):
            if getattr(args, flag) is not None:
                raise UsageError(f"--{flag}: a resumed run keeps its config (only --steps)")
        given = {"env": args.env, "algo": args.algo}
        return train(
            given, args.resume, resume=True, progress=args.progress, steps=args.steps, log=_log
        )
    if args.out is None:
        raise UsageError("--out: name the run folder (or --resume RUN_DIR)")
    cfg = load_config(args.config, args.env, args.algo, overrides_of(args))
    return train(cfg, args.out, progress=args.progress, log=_log)


def _log(*a, file=None, **kw) -> None:
    print(*a, file=file or sys.stdout, **kw)
