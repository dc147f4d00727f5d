"""``dragons evaluate``: seeded episodes of one env, several skills side by side.

Every skill runs the same seeds, so the comparison is paired. A *skill* is

- a classical skill's name (``dynamic_kick``, ``circle_pass``, ``traditional_throw_in``, or a
  simple prior such as ``go_to_ball``): it drives the robot as the env's residual prior with a
  zero residual, so the env executes exactly the skill's commands;
- ``zero`` (a zero action, no prior) or ``random`` (uniform actions from the seeded env);
- a path to a trained policy (an SB3 ``.zip`` checkpoint), run deterministically.

Outputs: ``--json PATH`` writes ``{"<skill>": {"episodes": n, "success_rate": x,
"<metric>": {"mean": m, "std": s}, ...}}`` with the env's numeric ``info`` metrics at episode
end; ``--out DIR`` also writes ``evaluate.md`` (the table) and ``evaluate.png`` (a bar chart per
metric).
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from baselines.report import write_json, write_table

SPECIAL = ("zero", "random")


def _resolve(name: str, env_id: str, env_kwargs: dict[str, Any]):
    """(env, action function) for a skill name, ``zero``, ``random`` or a policy path."""
    import gymnasium as gym

    from envs.priors import known_priors

    factories = known_priors()
    if name in factories:
        env = gym.make(env_id, prior=factories[name](), **env_kwargs)
        zeros = np.zeros(env.action_space.shape, np.float32)
        return env, lambda obs: zeros
    env = gym.make(env_id, **env_kwargs)
    if name == "zero":
        zeros = np.zeros(env.action_space.shape, np.float32)
        return env, lambda obs: zeros
    if name == "random":
        return env, lambda obs: env.action_space.sample()
    path = Path(name)
    if path.suffix == ".zip" or path.exists():
        from train.checkpoint import load_policy

        model = load_policy(path)
        return env, lambda obs: model.predict(obs, deterministic=True)[0]
    raise ValueError(
        f"unknown skill {name!r}: not one of {sorted([*SPECIAL, *factories])} and not a file"
    )


def evaluate(
    env_id: str,
    skills: Sequence[str],
    episodes: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    progress: bool = True,
) -> dict[str, dict[str, Any]]:
    """Run ``episodes`` seeded episodes of ``env_id`` for every skill.

    Returns:
        ``{skill: {"episodes", "success_rate", "<metric>": {"mean", "std"}, "per_episode":
        [info, ...]}}``.
    """
    from tqdm import tqdm

    import envs  # noqa: F401  (registers the ids)

    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    results: dict[str, dict[str, Any]] = {}
    for skill in skills:
        env, act = _resolve(skill, env_id, env_kwargs or {})
        finals = []
        bar = tqdm(range(episodes), desc=f"{skill}", disable=not progress, leave=False)
        for ep in bar:
            obs, info = env.reset(seed=seed + ep)
            env.action_space.seed(seed + ep)
            done = False
            while not done:
                obs, _, term, trunc, info = env.step(act(obs))
                done = term or trunc
            finals.append({k: v for k, v in info.items() if not k.startswith("reward_")})
        env.close()
        results[skill] = summarise(finals)
    return results


def summarise(finals: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate and mean/std of every numeric metric (None entries skipped)."""
    out: dict[str, Any] = {"episodes": len(finals)}
    out["success_rate"] = float(np.mean([bool(f.get("success", False)) for f in finals]))
    keys = [k for k in finals[0] if k != "success"]
    for key in keys:
        raw = [f.get(key) for f in finals]
        if all(isinstance(v, (bool, np.bool_)) for v in raw):  # a flag: its rate
            values = [float(v) for v in raw]
        else:
            values = [
                float(v)
                for v in raw
                if isinstance(v, (int, float, np.floating, np.integer))
                and not isinstance(v, bool)
                and math.isfinite(float(v))
            ]
        if values:
            out[key] = {
                "mean": float(np.mean(values)),
                "std": float(np.std(values)),
                "n": len(values),
            }
    out["per_episode"] = finals
    return out


def markdown_table(results: dict[str, dict[str, Any]]) -> str:
    """One row per skill; success rate then every metric as mean ± std."""
    skills = list(results)
    metrics = sorted({k for r in results.values() for k, v in r.items() if isinstance(v, dict)})
    head = "| skill | episodes | success | " + " | ".join(metrics) + " |"
    sep = "| --- " * (3 + len(metrics)) + "|"
    rows = [head, sep]
    for s in skills:
        r = results[s]
        cells = [f"{r[m]['mean']:.3g} ± {r[m]['std']:.2g}" if m in r else "–" for m in metrics]
        rows.append(
            f"| {s} | {r['episodes']} | {r['success_rate']:.0%} | " + " | ".join(cells) + " |"
        )
    return "\n".join(rows)


def plot(results: dict[str, dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    metrics = ["success_rate"] + sorted(
        {k for r in results.values() for k, v in r.items() if isinstance(v, dict)}
    )
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics), 3.2), squeeze=False)
    names = list(results)
    for ax, m in zip(axes[0], metrics, strict=True):
        if m == "success_rate":
            vals, errs = [results[n]["success_rate"] for n in names], None
        else:
            vals = [results[n].get(m, {}).get("mean", np.nan) for n in names]
            errs = [results[n].get(m, {}).get("std", 0.0) for n in names]
        ax.bar(names, vals, yerr=errs, color=plt.cm.tab10.colors[: len(names)])
        ax.set_title(m, fontsize=9)
        ax.tick_params(axis="x", labelrotation=30, labelsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--env", required=True, help="a Gymnasium env id of envs.ENV_IDS")
    parser.add_argument(
        "--skill", nargs="+", required=True, help="skill names, zero, random or policy paths"
    )
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--env-kwargs", type=json.loads, default=None, help="JSON object")
    parser.add_argument("--json", type=Path, default=None, help="write the summary here")
    parser.add_argument("--out", type=Path, default=None, help="also write table + plot here")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    if args.env_kwargs is not None and not isinstance(args.env_kwargs, dict):
        raise SystemExit("--env-kwargs must be a JSON object")
    results = evaluate(
        args.env, args.skill, args.episodes, args.seed, args.env_kwargs, not args.no_progress
    )
    table = markdown_table(results)
    print(f"{args.env}, {args.episodes} episodes from seed {args.seed}\n")
    print(table)
    slim = {k: {m: v for m, v in r.items() if m != "per_episode"} for k, r in results.items()}
    if args.json is not None:
        write_json(args.json, slim)
    if args.out is not None:
        write_table(args.out, "evaluate.md", table)
        plot(results, args.out / "evaluate.png")
        print(f"wrote {args.out / 'evaluate.md'} and {args.out / 'evaluate.png'}")
    return 0
