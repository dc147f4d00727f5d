"""``dragons bench --only rllib``: training throughput of the throw-in's shared PPO on Ray
RLlib with 1 and 2 env runners, against SB3's learn loop on the same env and config, in
one run (one local Ray instance), and the scaling law they give.

Both engines run ``train/hyperparams/ppo.yml``'s ``ssl_soccer_v0-throw_in`` block as
``--engine rllib`` resolves it (its ``rllib`` mapping: no ``target_kl``, no reward
normalisation, for SB3 too, so that both do the same learner work) with ``n_steps`` =
:data:`N_STEPS` on :data:`FIELDS` fields per env runner. A figure is *learner samples*
(agent steps: 3 per field and frame) per wall second of whole iterations (sampling, the
update, weight and filter syncs), best of ``repeats`` after one warm-up iteration.

The scaling law: an iteration of ``R`` runners samples ``R * B`` in parallel in ``t_s``
(each runner its own process and core) and then updates on them in ``R * t_l`` (one
learner, linear in the batch), so ``T(R) = R * B / (t_s + R * t_l)``: it rises with R
while sampling dominates and saturates at the learner's ``B / t_l``. ``t_s`` and ``t_l``
are RLlib's timers of the 1-runner iteration (``env_runner_sampling_timer``: the sampling
and the episodes' transfer; ``learner_update_timer``), ``t_o`` the rest of its wall time
(syncs), so ``T(R) = R * B / (t_s + R * t_l + t_o)``; :func:`bench_rllib` reports the law's
prediction for a 16-core node (15 runners, the learner on the 16th core) beside the
measured 2-runner figure.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

Row = tuple[str, float, str, str]

ENV_ID = "ssl_soccer_v0-throw_in"
FIELDS = 32
"""Fields per env runner (the block's ``n_envs``)."""
N_STEPS = 64
"""Frames per field and iteration: ``64 x 32 = 2048`` env steps (RLlib's minibatch of
``batch_size`` 2048 must fit one runner's batch)."""
RUNNERS = (1, 2)
NODE_CORES = 16


def _config() -> dict[str, Any]:
    from train.config import load_config
    from train.rllib_trainer import rllib_config

    cfg = rllib_config(load_config(None, ENV_ID, "ppo", {"n_envs": FIELDS}))
    cfg["n_steps"] = N_STEPS
    cfg["rllib"] = {}
    return cfg


def _sb3(cfg: dict[str, Any], repeats: int) -> float:
    """SB3's learn loop (env, VecMonitor, VecNormalize, rollout, update): samples/s."""
    import torch

    from train.trainer import build_model, build_train_env

    torch.set_num_threads(cfg["threads"])
    venv = build_train_env(cfg)
    model = build_model(cfg, venv)
    per_rollout = cfg["n_steps"] * venv.num_envs
    model.learn(per_rollout)  # warm-up
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        model.learn(per_rollout, reset_num_timesteps=False)
        best = min(best, time.perf_counter() - t0)
    venv.close()
    return per_rollout / best


def _env_alone(cfg: dict[str, Any], repeats: int) -> float:
    """The training env alone (:func:`train.soccer_vec.build_throw_in`, zero residual, no
    learner, no RLlib): samples/s over ``n_steps`` frames, best of ``repeats``."""
    import numpy as np

    from train.envs import ENV_BUILDERS
    from train.trainer import randomization_of

    venv = ENV_BUILDERS[ENV_ID](
        cfg["n_envs"],
        cfg["env_kwargs"],
        prior=cfg["prior"],
        residual_scale=cfg["residual_scale"],
        randomization=randomization_of(cfg["domain_randomization"]),
    )
    venv.reset()
    zeros = np.zeros((venv.num_envs, *venv.action_space.shape), np.float32)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(cfg["n_steps"]):
            venv.step(zeros)
        best = min(best, time.perf_counter() - t0)
    venv.close()
    return cfg["n_steps"] * venv.num_envs / best


def _rllib(cfg: dict[str, Any], runners: int, repeats: int) -> dict[str, float]:
    """RLlib's iterations with ``runners`` env runners, best of ``repeats`` after a warm-up:
    samples/s, and of that iteration RLlib's own timers (``sample_s``: the runners sampling
    in parallel and the episodes' transfer; ``learn_s``: the learner's update; ``other_s``:
    the rest, weight and filter syncs), each timer cleared before the iteration so that it
    holds that iteration alone (RLlib keeps an average over iterations)."""
    from ray.rllib.utils.metrics import (
        ENV_RUNNER_RESULTS,
        ENV_RUNNER_SAMPLING_TIMER,
        LEARNER_UPDATE_TIMER,
        NUM_ENV_STEPS_SAMPLED,
        TIMERS,
    )

    from train.rllib_trainer import build_algo, ppo_config

    logdir = tempfile.TemporaryDirectory(prefix="bench_rllib_")
    algo = build_algo(ppo_config(cfg, runners), Path(logdir.name))
    try:
        algo.train()  # warm-up: the runners' first reset, torch's first passes
        best: dict[str, float] | None = None
        for _ in range(repeats):
            for timer in (ENV_RUNNER_SAMPLING_TIMER, LEARNER_UPDATE_TIMER):
                algo.metrics.delete(TIMERS, timer, key_error=False)
            t0 = time.perf_counter()
            result = algo.train()
            wall = time.perf_counter() - t0
            samples = 3 * int(result[ENV_RUNNER_RESULTS][NUM_ENV_STEPS_SAMPLED])
            sample_s = float(result[TIMERS][ENV_RUNNER_SAMPLING_TIMER])
            learn_s = float(result[TIMERS][LEARNER_UPDATE_TIMER])
            row = {
                "samples_per_s": samples / wall,
                "samples": samples,
                "wall_s": wall,
                "sample_s": sample_s,
                "learn_s": learn_s,
                "other_s": wall - sample_s - learn_s,
            }
            if best is None or row["samples_per_s"] > best["samples_per_s"]:
                best = row
        assert best is not None
        return best
    finally:
        algo.stop()
        logdir.cleanup()


def bench_rllib(repeats: int) -> list[Row]:
    """The rows of the module docstring (NaN rows naming the cause without ray)."""
    try:
        import ray
    except ImportError as exc:
        return [("rllib_samples_per_s_1_runner", float("nan"), "1/s", f"no ray: {exc}")]
    from train.rllib_trainer import start_ray

    cfg = _config()
    repeats = max(1, int(repeats))
    unit = f"{FIELDS} fields x 3 learners per runner, n_steps {N_STEPS}"
    alone = _env_alone(cfg, repeats)
    sb3 = _sb3(cfg, repeats)
    started = start_ray(None, max(RUNNERS))
    try:
        got = {r: _rllib(cfg, r, repeats) for r in RUNNERS}
    finally:
        if started:
            ray.shutdown()
    one, two = got[1], got[2]
    rows: list[Row] = [
        (
            "env_alone_samples_per_s",
            alone,
            "1/s",
            f"the training env alone ({FIELDS} fields x 3 learners, zero residual, one process)",
        ),
        (
            "sb3_samples_per_s",
            sb3,
            "1/s",
            f"SB3 PPO learn loop, {ENV_ID}, {FIELDS} fields x 3 learners, n_steps {N_STEPS}, "
            f"batch {cfg['batch_size']}, {cfg['n_epochs']} epochs (one process)",
        ),
    ]
    for r in RUNNERS:
        g = got[r]
        rows += [
            (
                f"rllib_samples_per_s_{r}_runner",
                g["samples_per_s"],
                "1/s",
                f"RLlib PPO iterations, {r} env runner(s), {unit}: {g['samples']} samples "
                f"in {g['wall_s']:.2f} s",
            ),
            (
                f"rllib_sample_s_{r}_runner",
                g["sample_s"],
                "s",
                "of that iteration: the runners sampling in parallel + the episodes' transfer",
            ),
            (
                f"rllib_learn_s_{r}_runner",
                g["learn_s"],
                "s",
                "of that iteration: the learner's update (RLlib's learner_update_timer)",
            ),
        ]
    per_runner = one["samples"] / one["sample_s"]
    b, t_s, t_l, t_o = one["samples"], one["sample_s"], one["learn_s"], max(0.0, one["other_s"])
    n = NODE_CORES - 1
    law = n * b / (t_s + n * t_l + t_o)
    rows += [
        (
            "rllib_vs_sb3_1_runner_pct",
            100 * one["samples_per_s"] / sb3,
            "%",
            "RLlib with one env runner over SB3's learn loop",
        ),
        (
            "rllib_scaling_2_over_1",
            two["samples_per_s"] / one["samples_per_s"],
            "x",
            "2 runners over 1 (2.0 is linear; this machine has 2 cores for 3 processes)",
        ),
        (
            "rllib_sampling_per_runner_per_s",
            per_runner,
            "1/s",
            "samples one env runner gathers per second of its sampling (no learner)",
        ),
        (
            "rllib_runner_overhead_pct",
            100 * (1 - per_runner / alone),
            "%",
            "of an env runner's sampling time spent outside the env (RLlib's episodes, "
            "connectors, the module's forward, the transfer)",
        ),
        (
            "rllib_law_2_runners_per_s",
            2 * b / (t_s + 2 * t_l + t_o),
            "1/s",
            "T(2) = 2B / (t_s + 2 t_l + t_o) from the 1-runner timers, against the measured",
        ),
        (
            f"rllib_law_{NODE_CORES}_core_node_per_s",
            law,
            "1/s",
            f"T({n}) = {n}B / (t_s + {n} t_l + t_o): {n} runners and the learner on a "
            f"{NODE_CORES}-core node",
        ),
        (
            "rllib_learner_bound_per_s",
            b / t_l,
            "1/s",
            "B / t_l: the most one CPU learner takes in, whatever the runners",
        ),
    ]
    return rows
