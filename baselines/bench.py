"""``dragons bench``: measured figures, printed as a table and written as JSON.

Every speed figure the README quotes comes from here. Each benchmark returns rows of
``(key, value, unit, note)``; ``--json PATH`` writes ``{key: value}`` plus the machine and the
rows. Timings are the best of ``--repeats`` runs (the least disturbed by a noisy machine),
except the ``policy`` section's, which are medians of blocks of single decisions, and the
``host`` section's, medians and percentiles of single host frames; ratios are
only meaningful between figures of one run. A figure with a target (:data:`TARGETS`: the
most it should be) shows it in the table's target column.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

Row = tuple[str, float, str, str]


def _best_time(fn: Callable[[], None], n: int, repeats: int) -> float:
    """Best wall time of ``repeats`` runs of ``n`` calls of ``fn``, in seconds per call."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, time.perf_counter() - t0)
    return best / n


def bench_codec(repeats: int) -> list[Row]:
    from firmware_model.frame import FrameDecoder, encode_frame
    from firmware_model.packet import RobotCommand, decode_command, encode_command

    rng = np.random.default_rng(0)
    cmds = [
        RobotCommand(
            robot_id=i % 16,
            speed=int(rng.integers(4096)),
            direction=int(rng.integers(512)),
            dribble=int(rng.integers(16)),
            rotate_cw=int(rng.integers(2)),
            angular_speed=int(rng.integers(2048)),
            kick_power=int(rng.integers(256)),
            kick_mode=int(rng.integers(8)),
        )
        for i in range(256)
    ]
    wires = [encode_command(c) for c in cmds]
    n = len(cmds)

    def enc() -> None:
        for c in cmds:
            encode_command(c)

    def dec() -> None:
        for w in wires:
            decode_command(w)

    t_enc = _best_time(enc, 20, repeats) / n
    t_dec = _best_time(dec, 20, repeats) / n
    frame = encode_frame(cmds[:6], sequence=1)
    decoder = FrameDecoder()
    t_fenc = _best_time(lambda: encode_frame(cmds[:6], sequence=1), 200, repeats)
    t_fdec = _best_time(lambda: decoder.decode(frame), 200, repeats)
    bad = bytearray(frame)
    bad[17] ^= 0x10
    bad = bytes(bad)
    t_fcor = _best_time(lambda: decoder.decode(bad), 200, repeats)
    return [
        ("commands_encoded_per_s", 1.0 / t_enc, "1/s", "encode_command, 8-byte Table 2 command"),
        ("commands_decoded_per_s", 1.0 / t_dec, "1/s", "decode_command incl. CRC-8 check"),
        ("frame_encode_us", t_fenc * 1e6, "us", "71-byte frame, 6 commands, SECDED"),
        ("frame_decode_us", t_fdec * 1e6, "us", "clean frame"),
        ("frame_decode_corrected_us", t_fcor * 1e6, "us", "frame with one bit error"),
    ]


def bench_firmware(repeats: int) -> list[Row]:
    from firmware_model.firmware import Firmware
    from firmware_model.packet import RobotCommand

    rows: list[Row] = []
    n_robots = 12
    cmds = [
        RobotCommand(robot_id=i % 16, speed=1500, direction=37 * i % 512, angular_speed=90)
        for i in range(n_robots)
    ]
    for backend in ("c", "numpy"):
        try:
            fw = Firmware(n_robots, backend=backend)
        except (RuntimeError, OSError) as exc:  # no compiler: report, do not fake a number
            rows.append(
                (f"firmware_step_12_{backend}_us", float("nan"), "us", f"unavailable: {exc}")
            )
            continue
        fw.receive(cmds)
        fw.wheel_speed[:] = 0.5
        step = fw.step
        t_step = _best_time(step, 2000 if backend == "c" else 300, repeats)
        t_recv = _best_time(lambda fw=fw: fw.receive(cmds), 300, repeats)
        ticks = fw.ticks_per_step
        rows.append(
            (
                f"firmware_step_12_{backend}_us",
                t_step * 1e6,
                "us",
                f"12 robots, one physics step = {ticks} PID ticks, {backend} backend",
            )
        )
        rows.append(
            (f"firmware_receive_12_{backend}_us", t_recv * 1e6, "us", "12 commands, once a frame")
        )
    return rows


ENV_CASES = {"1": "dk", "cp": "cp", "6v6": "soccer_6v6"}
"""Bench key -> :func:`baselines.bench_compare.probe_case` env: DynamicKick-v0 (one robot),
CirclePass-v0 (kicker and receiver), ``ssl_soccer_v0`` open play 6v6."""

BATCH_FIELDS = 128
"""Fields of the batched 1-robot and CirclePass benches (``--fields``); the 6v6 bench runs a
quarter as many (each 6v6 field has twelve robots, so as many agents as sub-envs: 32 fields,
384 agents)."""


def _env_rows(key: str, case: str, frames: int, repeats: int, note: str) -> list[Row]:
    """The best of ``repeats`` probes of one case, as rows (simulated s per wall s, total)."""
    from baselines.bench_compare import probe_case
    from firmware_model.config import FRAME_RATE_HZ

    best: dict[str, float] = {}
    for _ in range(repeats):
        for name, value in probe_case(case, frames).items():
            best[name] = max(best.get(name, 0.0), value)
    env = best.get("field_frames_per_s", best["frames_per_s"]) / FRAME_RATE_HZ
    raw = best["raw_frames_per_s"] / FRAME_RATE_HZ
    return [
        (f"sim_{key}", env, "x", f"simulated s per wall s, total; {note}, random actions"),
        (f"raw_{key}", raw, "x", "bare mj_step of the same fields from the same states, total"),
        (f"steps_per_s_{key}", env * FRAME_RATE_HZ, "1/s", "field frames (1/60 s), total"),
        (f"overhead_{key}_pct", 100 * (raw / env - 1), "%", "env time over bare mj_step"),
    ]


def bench_sim(repeats: int) -> list[Row]:
    """The one-field envs (``gym.make``, PettingZoo ``parallel_env``) against bare
    ``mj_step`` of the same model from the same states, measured in pairs."""
    rows: list[Row] = []
    for key, env in ENV_CASES.items():
        frames = 600 if key == "6v6" else 1800
        note = {"1": "RoboDragons/DynamicKick-v0", "cp": "RoboDragons/CirclePass-v0"}.get(
            key, "ssl_soccer_v0 open_play 6v6"
        )
        rows += _env_rows(key, f"{env}_1", frames, repeats, note + ", one field")
    return rows


def bench_batch(repeats: int, fields: int = BATCH_FIELDS) -> list[Row]:
    """The batched envs (one :class:`~envs.core.Core` for all fields: ``gym.make_vec``,
    ``SoccerVectorEnv``) against bare ``mj_step`` of the same fields from the same states,
    measured in pairs, totals over the fields."""
    rows: list[Row] = []
    for key, env in ENV_CASES.items():
        k = max(1, fields // 4) if key == "6v6" else fields
        note = {"1": "RoboDragons/DynamicKick-v0", "cp": "RoboDragons/CirclePass-v0"}.get(
            key, "ssl_soccer_v0 open_play 6v6"
        )
        rows += _env_rows(f"{key}_batch", f"{env}_{k}", 60 * 8, repeats, f"{k} fields of {note}")
    return rows


def bench_core(repeats: int) -> list[Row]:
    """The core alone (no task, no view): ``Core(n_fields=K)`` stepping one robot, against
    ``steps_per_frame`` bare ``mj_step`` calls of the same model, K = 1 and 128."""
    from baselines.bench_core import core_overhead

    rows: list[Row] = []
    for k in (1, BATCH_FIELDS):
        r = core_overhead(k, max(5, 1000 // k), max(3, repeats))
        rows += [
            (f"core_{k}_frame_us", r["frame_s"] * 1e6, "us", f"Core({k} fields) step, 1 robot"),
            (f"core_{k}_bare_us", r["bare_s"] * 1e6, "us", "bare mj_step per field frame, paired"),
            (f"core_{k}_overhead_pct", 100 * r["overhead"], "%", "per field frame over bare"),
        ]
    return rows


def bench_skills(repeats: int) -> list[Row]:
    """Cost of one dynamic-kick plan (section 4) and of one ERRT plan around robots."""
    from classical.kick_params import PlanParams
    from classical.kick_plan import benchmark_plan

    fixed = benchmark_plan(n=2000, repeat=max(1, repeats))
    adaptive = benchmark_plan(
        n=2000, repeat=max(1, repeats), params=PlanParams.from_configs(adaptive_split=True)
    )
    return [
        ("dynamic_kick_plan_us", fixed, "us", "one plan: Eq. (1), Fig. 8/9, Newton (CPU time)"),
        ("dynamic_kick_plan_adaptive_us", adaptive, "us", "the skill's two-solve plan"),
    ]


TRAIN_ENVS = {
    "dk": "RoboDragons/DynamicKick-v0",
    "cp": "RoboDragons/CirclePass-v0",
    "throw_in": "ssl_soccer_v0-throw_in",
}
"""Bench key -> env id of the ``train`` section; an id not in :data:`train.envs.ENV_BUILDERS`
when the bench runs (the throw-in before its builder is registered) is left out."""

TRAIN_N_STEPS = 8
"""PPO's ``n_steps`` in the ``train`` section (the config's other hyperparameters kept): a
rollout of ``n_steps`` x sub-envs steps, then ``n_epochs`` passes over it. The learner's
work per step (``n_epochs`` x samples / ``batch_size`` gradient steps per rollout) does not
depend on ``n_steps``, so the throughput is that of the full rollouts, less the start."""


def train_config(env_id: str, fields: int) -> dict:
    """The resolved PPO config of ``env_id`` (``train/hyperparams/ppo.yml``; the defaults of
    :mod:`train.config` where the file has no block) on ``fields`` fields, ``n_steps`` =
    :data:`TRAIN_N_STEPS` and ``batch_size`` at most a rollout."""
    from train.config import ConfigError, load_config, validate

    try:
        cfg = load_config(None, env_id, "ppo", {"n_envs": fields})
    except ConfigError:
        cfg = {"env": env_id, "algo": "ppo", **validate({"n_envs": fields}, "ppo", "bench")}
    cfg["n_steps"] = TRAIN_N_STEPS
    cfg["batch_size"] = min(cfg["batch_size"], TRAIN_N_STEPS * fields)
    return cfg


def _env_alone(cfg: dict, prior: object, frames: int, repeats: int, venv: object = None) -> float:
    """Sub-env steps per wall second of the training env's builder alone (no monitor, no
    normalisation, zero actions) with ``prior`` (or of ``venv``, such a builder's env),
    best of ``repeats``."""
    from train.envs import ENV_BUILDERS
    from train.trainer import randomization_of

    if venv is None:
        venv = ENV_BUILDERS[cfg["env"]](
            cfg["n_envs"],
            cfg["env_kwargs"],
            prior=prior,
            residual_scale=cfg["residual_scale"],
            randomization=randomization_of(cfg["domain_randomization"]),
        )
        venv.reset()
    zeros = np.zeros((venv.num_envs, *venv.action_space.shape), np.float32)
    best = _best_time(lambda: venv.step(zeros), frames, repeats)
    return venv.num_envs / best


def bench_train(repeats: int, fields: int = BATCH_FIELDS, rollouts: int = 2) -> list[Row]:
    """Training throughput: sub-env steps per wall second inside PPO's ``learn`` (env,
    ``VecMonitor``, ``VecNormalize``, rollout collection and the gradient steps), on the
    repo's hyperparameters with ``n_steps`` = :data:`TRAIN_N_STEPS`, best of ``repeats``
    runs of ``rollouts`` rollouts after one to warm up; and the env alone with the config's
    prior and without one (zero actions), so the prior's cost."""
    import torch

    from train.envs import ENV_BUILDERS
    from train.trainer import build_model, build_train_env

    rows: list[Row] = []
    for key, env_id in TRAIN_ENVS.items():
        if env_id not in ENV_BUILDERS:
            continue
        cfg = train_config(env_id, fields)
        torch.set_num_threads(cfg["threads"])
        venv = build_train_env(cfg)
        model = build_model(cfg, venv)
        per_rollout = cfg["n_steps"] * venv.num_envs
        model.learn(per_rollout)  # warm-up: the first reset, torch's first passes
        best = float("inf")
        for _ in range(repeats):
            t0 = time.perf_counter()
            model.learn(per_rollout * rollouts, reset_num_timesteps=False)
            best = min(best, time.perf_counter() - t0)
        train_sps = per_rollout * rollouts / best
        frames = rollouts * cfg["n_steps"]
        inner = venv.venv.venv  # the builder's env under VecNormalize and VecMonitor
        with_prior = _env_alone(cfg, cfg["prior"], frames, repeats, inner)
        venv.close()
        unit = f"{venv.num_envs} sub-envs" + (
            f" on {fields} fields" if venv.num_envs != fields else ""
        )
        rows += [
            (
                f"train_steps_per_s_{key}",
                train_sps,
                "1/s",
                f"PPO learn loop, {env_id}, {unit}, ppo.yml with n_steps {cfg['n_steps']}, "
                f"batch {cfg['batch_size']}, {cfg['n_epochs']} epochs, prior {cfg['prior']}",
            ),
            (
                f"train_env_share_{key}_pct",
                100 * train_sps / with_prior,
                "%",
                "of the learn loop's wall time that the env alone takes for its steps",
            ),
            (
                f"env_steps_per_s_{key}_prior",
                with_prior,
                "1/s",
                f"the training env alone, prior {cfg['prior']}, zero residual",
            ),
        ]
        try:
            without = _env_alone(cfg, None, frames, repeats)
        except (TypeError, ValueError) as exc:  # an env that needs its prior
            rows.append((f"env_steps_per_s_{key}_no_prior", float("nan"), "1/s", f"{exc}"))
            continue
        rows += [
            (f"env_steps_per_s_{key}_no_prior", without, "1/s", "the same env, no prior, zeros"),
            (
                f"prior_cost_{key}_pct",
                100 * (without / with_prior - 1),
                "%",
                "env time with the classical prior over without",
            ),
        ]
    return rows


POLICY_ENV = "RoboDragons/CirclePass-v0"
SHIPPED_POLICY = Path(__file__).resolve().parents[1] / "policies" / "CirclePass-v0"
"""The ``policy`` section times the export of this shipped folder where it exists, else of a
freshly built untrained PPO of ``train/hyperparams/ppo.yml``'s :data:`POLICY_ENV` config."""

POLICY_CALLS, POLICY_BLOCKS = 100, 100
"""The ``policy`` section's timing: the median over ``POLICY_BLOCKS x --repeats`` blocks of
``POLICY_CALLS`` decisions each (the C loop: ten times as many blocks). A block lasts a few
ms at most, shorter than a scheduler's time slice, so that the median is that of
undisturbed blocks on a machine that other work shares."""

TARGETS: dict[str, float] = {"policy_onnx_us": 50.0, "policy_c_us": 10.0, "policy_c_loop_us": 10.0}
"""Figure -> the most it should be (printed as the table's target column, in the JSON's
``_targets`` and rows): one policy decision, single-threaded, ONNX 50 us, C 10 us."""

C_LOOP_DRIVER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "policy.h"

/* argv: an observation file (DRAGONS_POLICY_OBS_SIZE float32), calls a block, blocks;
 * prints the ns per call of each block, one a line. */
static double now_ns(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

int main(int argc, char **argv) {
    float obs[DRAGONS_POLICY_OBS_SIZE], act[DRAGONS_POLICY_ACTION_SIZE];
    volatile float sink = 0.0f;
    FILE *in;
    long n, blocks, i, k;
    if (argc != 4) return 1;
    in = fopen(argv[1], "rb");
    if (in == NULL) return 1;
    if (fread(obs, sizeof(float), DRAGONS_POLICY_OBS_SIZE, in) != DRAGONS_POLICY_OBS_SIZE)
        return 1;
    fclose(in);
    n = atol(argv[2]);
    blocks = atol(argv[3]);
    for (i = 0; i < n; ++i) dragons_policy_forward(obs, act); /* warm-up */
    for (k = 0; k < blocks; ++k) {
        double t0 = now_ns();
        for (i = 0; i < n; ++i) {
            dragons_policy_forward(obs, act);
            sink += act[0];
        }
        printf("%.3f\n", (now_ns() - t0) / (double)n);
    }
    return sink != sink; /* NaN: 1 */
}
"""


def _median_time(fn: Callable[[], object], n: int, blocks: int) -> float:
    """Median over ``blocks`` timed blocks of ``n`` calls of ``fn`` (after one untimed
    block), in seconds per call."""
    for _ in range(n):
        fn()
    times = []
    for _ in range(blocks):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        times.append((time.perf_counter() - t0) / n)
    return float(np.median(times))


def _policy_export(workdir: Path) -> tuple[Path, str]:
    """(export folder, what it is) of the policy the ``policy`` section times: the shipped
    :data:`SHIPPED_POLICY` where it exists, else a fresh untrained PPO of the shipped
    architecture (``ppo.yml``'s :data:`POLICY_ENV` config) with the normalisation statistics
    of a few zero-residual steps, saved as a policy folder; exported by :mod:`train.export`
    into ``workdir``."""
    from train.export import export_policy
    from train.trainer import base_metadata, build_model, build_train_env, save_policy_dir

    out = workdir / "export"
    if (SHIPPED_POLICY / "metadata.json").is_file():
        export_policy(SHIPPED_POLICY, out)
        return out, f"shipped {SHIPPED_POLICY.name}"
    from train.config import load_config

    cfg = load_config(None, POLICY_ENV, "ppo", {"n_envs": 2})
    cfg["batch_size"] = min(cfg["batch_size"], cfg["n_steps"] * cfg["n_envs"])  # no warning
    venv = build_train_env(cfg)
    model = build_model(cfg, venv)
    venv.reset()
    zeros = np.zeros((venv.num_envs, *venv.action_space.shape), np.float32)
    for _ in range(16):  # statistics that are not the fresh ones (mean 0, var 1)
        venv.step(zeros)
    meta = {**base_metadata(cfg, venv), "steps": 0, "status": "untrained (bench)"}
    save_policy_dir(workdir / "policy", model, venv, cfg, meta)
    venv.close()
    export_policy(workdir / "policy", out)
    return out, f"untrained PPO of ppo.yml's {POLICY_ENV.split('/')[-1]} config"


def _c_compiler() -> list[str] | None:
    """The C compiler command (``$CC``, default ``cc``), or None where there is none."""
    import shlex
    import shutil

    cmd = shlex.split(os.environ.get("CC", "cc"))
    return cmd if cmd and shutil.which(cmd[0]) else None


def bench_policy(repeats: int, workdir: Path | None = None) -> list[Row]:
    """One policy decision per robot (one observation, single-threaded) of an exported
    policy (:func:`_policy_export`): ``act`` of :mod:`host.policy_runtime`'s ONNX runtime
    (onnxruntime, one intra- and inter-op thread) and NumPy runtime; the C export built with
    ``$CC -O2 -shared -fPIC`` and called through ctypes (ctypes' call included); and the C
    forward in a C loop (what a C host sees). Medians of short blocks (:data:`POLICY_CALLS`).
    Without a C compiler the C rows are left out (said so)."""
    import subprocess
    import tempfile

    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="dragons_bench_policy_") as tmp:
            return bench_policy(repeats, Path(tmp))
    import torch

    from host.policy_runtime import load_exported

    torch.set_num_threads(1)
    export, what = _policy_export(Path(workdir))
    onnx = load_exported(export, runtime="onnx", threads=1)
    numpy_rt = load_exported(export, runtime="numpy")
    layers = " -> ".join(f"{o} {a}" for _, o, a in onnx.metadata["network"]["layers"])
    net = f"{what}: {onnx.size} -> {layers}"
    z = np.random.default_rng(0).normal(0.0, 1.0, onnx.size)
    with np.load(export / "policy.npz") as npz:  # an observation of the statistics' spread
        obs = (npz["mean"] + npz["std"] * z if "mean" in npz.files else z).astype(np.float32)
    n, blocks = POLICY_CALLS, POLICY_BLOCKS * repeats
    rows: list[Row] = [
        (
            "policy_onnx_us",
            _median_time(lambda: onnx.act(obs), n, blocks) * 1e6,
            "us",
            f"one decision, host.policy_runtime onnx, 1 thread; {net}",
        ),
        (
            "policy_numpy_us",
            _median_time(lambda: numpy_rt.act(obs), n, blocks) * 1e6,
            "us",
            "one decision, host.policy_runtime numpy (BLAS threads as the environment sets)",
        ),
    ]
    cc = _c_compiler()
    if cc is None:
        print("bench policy: no C compiler ($CC, default cc): the C export's rows skipped")
        return rows
    import ctypes

    build = Path(workdir) / "c"
    build.mkdir(exist_ok=True)
    lib_path = build / "libdragons_policy.so"
    flags = ["-std=c99", "-O2"]
    try:
        subprocess.run(
            [*cc, *flags, "-shared", "-fPIC", "-I", str(export), str(export / "policy.c")]
            + ["-o", str(lib_path), "-lm"],
            check=True,
            capture_output=True,
            timeout=120,
        )
    except (OSError, subprocess.SubprocessError) as exc:
        print(f"bench policy: the C export did not build ({exc}): its rows skipped")
        return rows
    lib = ctypes.CDLL(str(lib_path))
    forward = lib.dragons_policy_forward
    forward.argtypes = [ctypes.POINTER(ctypes.c_float), ctypes.POINTER(ctypes.c_float)]
    forward.restype = ctypes.c_int
    act = np.zeros(len(onnx.metadata["action_names"]), np.float32)
    obs_p = obs.ctypes.data_as(ctypes.POINTER(ctypes.c_float))
    act_p = act.ctypes.data_as(ctypes.POINTER(ctypes.c_float))
    rows.append(
        (
            "policy_c_us",
            _median_time(lambda: forward(obs_p, act_p), n, blocks) * 1e6,
            "us",
            f"one decision, the C export ({' '.join([*cc, *flags])} -shared -fPIC) via ctypes",
        )
    )
    driver, exe = build / "loop.c", build / "policy_loop"
    driver.write_text(C_LOOP_DRIVER)
    obs.tofile(build / "obs.bin")
    try:
        subprocess.run(
            [*cc, *flags, "-I", str(export), str(export / "policy.c"), str(driver)]
            + ["-o", str(exe), "-lm"],
            check=True,
            capture_output=True,
            timeout=120,
        )
        done = subprocess.run(
            [str(exe), str(build / "obs.bin"), str(n), str(10 * blocks)],
            check=True,
            capture_output=True,
            text=True,
            timeout=300,
        )
        per_call = [float(v) for v in done.stdout.split()]
    except (OSError, subprocess.SubprocessError, ValueError) as exc:
        print(f"bench policy: the C loop driver failed ({exc}): its row skipped")
        return rows
    rows.append(
        (
            "policy_c_loop_us",
            float(np.median(per_call)) / 1e3,
            "us",
            "one decision, dragons_policy_forward in a C loop (what a C host sees)",
        )
    )
    return rows


HOST_FRAMES = 300
"""The ``host`` section's frames per strategy and per ``--repeats``: host frames sent (the
first :data:`HOST_SKIP` of each episode left out), timed one by one."""

HOST_SKIP = 3
"""Frames left out at the start of each of the ``host`` section's episodes (a fresh host
whose tracks are being born)."""

HOST_EPISODE = 300
"""The most frames of one of the ``host`` section's episodes."""

TARGETS["host_freekick_median_ms"] = TARGETS["host_normal_median_ms"] = 2.0
TARGETS["host_view_median_ms"] = 2.0
TARGETS["host_flood_p99_ms"] = 16.7  # a flood must not push a frame past the frame
HOST_FLOOD = 1000
"""Random datagrams a frame on the host's vision port in the ``host`` section's flood row
(the host reads at most :data:`host.rserver.MAX_DATAGRAMS_PER_FRAME` of them a frame)."""


def _host_starts(strategy: str, rng: np.random.Generator) -> tuple[np.ndarray, tuple]:
    """(poses (12, 3), ball) of one ``host`` episode: 6v6 in the kick-off formation; for
    the free kick CirclePass-v0's kicker and receiver (blue 0 and 1) about a throw-in's ball,
    for normal play the ball anywhere in the middle of the field, away from every robot."""
    from classical.field import FieldConfig
    from envs.scene import home_poses
    from envs.tasks.circle_pass import default_config, sample_start

    f = FieldConfig()
    poses = home_poses(6, 6, f)
    if strategy == "freekick":
        cfg = default_config()
        pair, ball, _, _, _ = sample_start(rng, cfg.starts, f.half_width_m, cfg.ball_inset_m)
        poses[:2] = pair
        return poses, (float(ball[0]), float(ball[1]))
    while True:
        ball = rng.uniform([-0.6 * f.half_length_m, -0.6 * f.half_width_m],
                           [0.6 * f.half_length_m, 0.6 * f.half_width_m])  # fmt: skip
        if np.hypot(*(poses[:, :2] - ball).T).min() > 0.4:
            return poses, (float(ball[0]), float(ball[1]))


def _host_frames(
    strategy: str, policy: object, frames: int, seed: int = 0, flood: int = 0,
    view: tuple[str, int] | None = None,
) -> dict:  # fmt: skip
    """Whole :meth:`host.host_loop.HostLoop.step` times of ``frames`` sent host frames of
    six blue robots against six yellow, closed-loop against an in-process
    :class:`envs.sim_server.SimServer` (``realtime=False``, vision and radio over
    127.0.0.1) stepped before each host frame in this thread; only the host's step is timed.
    ``strategy``: ``"freekick"`` (FREE_KICK_OURS, ``policy`` on the kicker; frames counted
    while the set piece lasts, a new episode once the kick is taken and play goes on) or
    ``"normal"`` (NORMAL_PLAY; a new episode when the ball leaves the field). Each episode
    a fresh host (Rserver, Soccer, HostLoop; no referee: the strategy is the Soccer
    module's default) and the field reset (:func:`_host_starts`). ``flood``: that many
    random datagrams (1-200 bytes) sent to the host's vision port before each frame (not
    timed), as a flood on the field's network would. ``view``: the View module's address:
    the host gets a :class:`host.view_link.ViewLink` to it on every other frame (the
    frames with it in ``whole``, those without in ``whole_off``: pairs of one run, frame
    by frame), and ``view`` sums the time its publishing took.

    Returns ``whole`` (s per frame, array) and the split sums ``tracker``, ``soccer``,
    ``policy``, ``encode`` (s, over the counted frames), ``policy_frames`` and
    ``episodes``."""
    import socket

    from envs.sim_config import SimConfig
    from envs.sim_server import ServerConfig, SimServer
    from host.host_loop import HostLoop
    from host.referee import Strategy
    from host.rserver import Rserver
    from host.soccer import Soccer, SoccerConfig

    loopback = "127.0.0.1"
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind((loopback, 0))
    port = probe.getsockname()[1]
    probe.close()
    free_kick = strategy == "freekick"
    play = Strategy.FREE_KICK_OURS if free_kick else Strategy.NORMAL_PLAY
    config = SoccerConfig(default_strategy=play)
    rng = np.random.default_rng(seed)
    split = ("tracker", "soccer", "policy", "encode", "view")
    out: dict = dict.fromkeys(split, 0.0)
    whole: list[float] = []
    whole_off: list[float] = []
    view_each: list[float] = []
    link = None
    if view is not None:
        from host.view_link import ViewLink

        link = ViewLink(view)
    policy_frames = episodes = 0
    perf = time.perf_counter
    flooder = socket.socket(socket.AF_INET, socket.SOCK_DGRAM) if flood else None
    junk = [rng.bytes(int(n)) for n in rng.integers(1, 201, size=max(flood, 1))]
    server = SimServer(
        SimConfig(n_blue=6, n_yellow=6),
        ServerConfig(vision=(loopback, port), radio=(loopback, 0)),
        seed=seed,
        realtime=False,
    )
    try:
        while len(whole) < frames:
            poses, ball = _host_starts(strategy, rng)
            server.reset(poses, ball)
            episodes += 1
            rserver = Rserver("blue", vision=(loopback, port),
                              radio=(loopback, server.radio_port), referee=None,
                              clock=server.now)  # fmt: skip
            try:
                soccer = Soccer(config, policy=policy if free_kick else None)
                loop = HostLoop(rserver, soccer, log=None)
                sent = 0
                for i in range(HOST_EPISODE):
                    on = link is None or i % 2 == 0
                    loop.view = link if on else None
                    server.step()
                    if flooder is not None:
                        for data in junk:
                            flooder.sendto(data, (loopback, port))
                    before = {k: getattr(loop.times, k) for k in split}
                    t0 = perf()
                    ok = loop.step()
                    dt = perf() - t0
                    if not ok:
                        continue
                    sent += 1
                    if free_kick and soccer.strategy is not play:
                        break  # the kick is taken: play goes on
                    if sent <= HOST_SKIP:
                        continue
                    if not on:
                        whole_off.append(dt)
                        continue
                    whole.append(dt)
                    view_each.append(loop.last_split[4])
                    for k in split:
                        out[k] += getattr(loop.times, k) - before[k]
                    policy_frames += soccer.timing > 0.0
                    if len(whole) >= frames:
                        break
                    if not free_kick:
                        b = server.core.true_state().ball[0]
                        f = server.sim.field
                        if abs(b[0]) > f.half_length_m or abs(b[1]) > f.half_width_m:
                            break
            finally:
                rserver.close()
    finally:
        server.close()
        if flooder is not None:
            flooder.close()
        if link is not None:
            out["view_sent"], out["view_dropped"] = link.sent, link.dropped
            link.close()
    out.update(whole=np.array(whole), whole_off=np.array(whole_off),
               view_each=np.array(view_each),
               policy_frames=policy_frames, episodes=episodes)  # fmt: skip
    return out


def bench_host(repeats: int, workdir: Path | None = None) -> list[Row]:
    """One whole host frame (:meth:`host.host_loop.HostLoop.step`: vision drained and
    tracked, the Soccer module's strategy, roles and commands, the 71-byte frame encoded
    and sent) for six robots of ours against six, over loopback against the simulator in
    the same thread (:func:`_host_frames`; the simulator's step is not timed): our free
    kick with the exported residual policy (:func:`_policy_export`, onnxruntime, one
    thread) on the kicker, and normal play (``dynamic_kick`` on the robot nearest the ball,
    the others holding their places). Median, 99th percentile and mean of
    :data:`HOST_FRAMES` x ``repeats`` frames each, and the mean split per frame
    (``tracker``, ``soccer`` without the policy, ``policy``, ``encode``), in ms; then the
    frame with the View module attached, paired with the frame without in one run
    (:func:`_bench_host_view`)."""
    import tempfile

    if workdir is None:
        with tempfile.TemporaryDirectory(prefix="dragons_bench_host_") as tmp:
            return bench_host(repeats, Path(tmp))
    from host.policy_runtime import load_exported

    export, what = _policy_export(Path(workdir))
    policy = load_exported(export, runtime="onnx", threads=1)
    policy.act(np.zeros(policy.size, np.float32))  # onnxruntime's first call, untimed
    frames = HOST_FRAMES * max(1, repeats)
    rows: list[Row] = []
    cases = (
        ("freekick", f"FREE_KICK_OURS, {what} (onnx, 1 thread) on the kicker", 0),
        ("normal", "NORMAL_PLAY, dynamic_kick on the nearest robot, the rest holding", 0),
        ("flood", f"NORMAL_PLAY under a flood of {HOST_FLOOD} random datagrams a frame on "
         "the vision port", HOST_FLOOD),
    )  # fmt: skip
    for name, play, flood in cases:
        r = _host_frames("normal" if name == "flood" else name, policy, frames, flood=flood)
        rows += _host_rows(name, play, r)
    rows += _bench_host_view(frames, Path(workdir))
    return rows


def _bench_host_view(frames: int, workdir: Path) -> list[Row]:
    """The host frame with the View module attached: ``dragons view`` in its own process
    receiving the host's state datagrams, a page attached to it over its WebSocket
    (:func:`baselines.view_demo.page_client`, reading every state message), and NORMAL_PLAY
    frames that publish to it (every other frame) paired with the frames of the same run
    that do not (:func:`_host_frames`' ``view``)."""
    import socket

    from baselines.view_demo import page_client, view_process

    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    budget_s = 600.0
    proc, url = view_process(port, workdir, budget_s)
    page = page_client(url, budget_s)
    try:
        time.sleep(0.5)  # the page connects
        # half the frames publish, half not: together the normal row's frames and episodes
        r = _host_frames("normal", None, max(1, frames // 2), view=("127.0.0.1", port))
    finally:
        page.terminate()
        proc.terminate()
        page.wait(timeout=10)
        proc.wait(timeout=10)
    on, off = r["whole"] * 1e3, r["whole_off"] * 1e3
    n = len(on)
    who = (f"NORMAL_PLAY, 6 vs 6, {n} frames publishing and {len(off)} not, alternating "
           f"frame by frame in {r['episodes']} episodes; dragons view in its own process "
           f"with a page attached over its WebSocket; {r['view_sent']} datagrams sent, "
           f"{r['view_dropped']} dropped")  # fmt: skip
    return [
        ("host_view_median_ms", float(np.median(on)), "ms",
         f"one whole HostLoop.step with the view attached, median; {who}"),
        ("host_view_p99_ms", float(np.percentile(on, 99)), "ms", "99th percentile"),
        ("host_view_off_median_ms", float(np.median(off)), "ms",
         "the paired frames without the view, median"),
        ("host_view_off_p99_ms", float(np.percentile(off, 99)), "ms", "99th percentile"),
        ("host_view_ratio", float(np.median(on) / np.median(off)), "x",
         "median with the view / median without, same run"),
        ("host_view_publish_median_us", 1e6 * float(np.median(r["view_each"])), "us",
         "the view stage of a frame, median: control polled, snapshot encoded and sent"),
        ("host_view_publish_us", 1e6 * r["view"] / n, "us", "the view stage, mean per frame"),
    ]  # fmt: skip


def _host_rows(name: str, play: str, r: dict) -> list[Row]:
    """The rows of one ``host`` case."""
    rows: list[Row] = []
    n = len(r["whole"])
    ms = r["whole"] * 1e3
    who = f"6 blue robots vs 6 yellow, {n} frames in {r['episodes']} episodes"
    if name == "freekick":
        who += f", the policy in {r['policy_frames']} of them"
    key = f"host_{name}"
    rows += [
        (f"{key}_median_ms", float(np.median(ms)), "ms",
         f"one whole HostLoop.step, median; {play}; {who}"),
        (f"{key}_p99_ms", float(np.percentile(ms, 99)), "ms", "99th percentile"),
        (f"{key}_mean_ms", float(ms.mean()), "ms", "mean"),
    ]  # fmt: skip
    for part in ("tracker", "soccer", "policy", "encode"):
        note = {
            "tracker": "mean per frame: vision drained, tracker updated and predicted",
            "soccer": "mean per frame: strategy, roles, commands (without the policy)",
            "policy": "mean per frame: the kicker's command (circle_pass prior, observation, "
            "inference)",
            "encode": "mean per frame: the 71-byte frame encoded and sent",
        }[part]
        if name != "freekick" and part == "policy":
            continue
        rows.append((f"{key}_{part}_ms", 1e3 * r[part] / n, "ms", note))
    return rows


BENCHES: dict[str, Callable[[int], list[Row]]] = {
    "codec": bench_codec,
    "firmware": bench_firmware,
    "core": bench_core,
    "sim": bench_sim,
    "batch": bench_batch,
    "skills": bench_skills,
    "train": bench_train,
    "policy": bench_policy,
    "host": bench_host,
}


def _bench_rllib(repeats: int) -> list[Row]:
    """:func:`baselines.bench_rllib.bench_rllib` (ray imported there, on use)."""
    from baselines.bench_rllib import bench_rllib

    return bench_rllib(repeats)


BENCHES["rllib"] = _bench_rllib


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", type=Path, default=None, help="write the figures here")
    parser.add_argument(
        "--only", nargs="+", choices=sorted(BENCHES), default=None, help="run only these"
    )
    parser.add_argument("--repeats", type=int, default=3, help="best of this many runs")
    parser.add_argument(
        "--fields", type=int, default=BATCH_FIELDS, help="fields of the batched benches"
    )
    parser.add_argument(
        "--against",
        metavar="REV",
        default=None,
        help="instead: this checkout's env speeds against commit REV's, interleaved "
        "(baselines.bench_compare)",
    )
    parser.add_argument(
        "--rounds", type=int, default=3, help="--against: interleaved rounds (best kept)"
    )


def _run_against(args: argparse.Namespace) -> int:
    from baselines import bench_compare

    result = bench_compare.compare(args.against, rounds=args.rounds)
    print("\n".join(bench_compare.table(result)))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2))
        print(f"wrote {args.json}")
    return 0


def run(args: argparse.Namespace) -> int:
    if args.against is not None:
        return _run_against(args)
    names = args.only or list(BENCHES)
    rows: list[Row] = []
    for name in names:
        if name in ("batch", "train"):
            rows.extend(BENCHES[name](args.repeats, args.fields))
        else:
            rows.extend(BENCHES[name](args.repeats))
    width = max(len(r[0]) for r in rows)
    print(f"{'figure':<{width}}  {'value':>14}  unit  {'target':>8}  note")
    print("-" * (width + 50))
    for key, value, unit, note in rows:
        target = f"<= {TARGETS[key]:g}" if key in TARGETS else ""
        print(f"{key:<{width}}  {value:>14,.2f}  {unit:<4}  {target:>8}  {note}")
    if args.json is not None:
        out = {key: value for key, value, _, _ in rows}
        out["_rows"] = [
            dict(key=k, value=v, unit=u, note=n, target=TARGETS.get(k)) for k, v, u, n in rows
        ]
        out["_targets"] = {k: TARGETS[k] for k, _, _, _ in rows if k in TARGETS}
        out["_machine"] = {
            "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2))
        print(f"wrote {args.json}")
    return 0
