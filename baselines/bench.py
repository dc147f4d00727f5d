"""``dragons bench``: measured figures, printed as a table and written as JSON.

Every speed figure the README quotes comes from here. Each benchmark returns rows of
``(key, value, unit, note)``; ``--json PATH`` writes ``{key: value}`` plus the machine and the
rows. Timings are the best of ``--repeats`` runs (the least disturbed by a noisy machine);
ratios are only meaningful between figures of one run.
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


def _raw_sim_rate(model, data, seconds: float) -> float:
    """Simulated seconds per wall second of bare ``mj_step`` on ``model``/``data``."""
    import mujoco

    steps = max(100, int(seconds / model.opt.timestep))
    mujoco.mj_step(model, data, 50)
    t0 = time.perf_counter()
    mujoco.mj_step(model, data, steps)
    return steps * model.opt.timestep / (time.perf_counter() - t0)


def _env_rate(step: Callable[[], bool], frames: int, frame_dt: float, reset) -> float:
    t0 = time.perf_counter()
    for _ in range(frames):
        if step():
            reset()
    return frames * frame_dt / (time.perf_counter() - t0)


def bench_sim(repeats: int) -> list[Row]:
    """The 1-robot skill env and the 6v6 PettingZoo env against raw ``mj_step``."""
    import gymnasium as gym

    import envs  # noqa: F401
    from envs.ssl_soccer_v0 import parallel_env
    from firmware_model.config import FRAME_RATE_HZ

    frame_dt = 1.0 / FRAME_RATE_HZ
    rows: list[Row] = []
    # 1 robot: DynamicKick-v0 under random actions
    env = gym.make("RoboDragons/DynamicKick-v0").unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (4096, 6)).astype(np.float32)
    i = [0]

    def step1() -> bool:
        i[0] = (i[0] + 1) & 4095
        _, _, term, trunc, _ = env.step(acts[i[0]])
        return term or trunc

    frames = 1800
    sim_1 = max(_env_rate(step1, frames, frame_dt, env.reset) for _ in range(repeats))
    raw_1 = max(
        _raw_sim_rate(env.core.model, env.core.data, frames * frame_dt) for _ in range(repeats)
    )
    # 6v6: open play, all twelve robots under random actions
    penv = parallel_env(scenario="open_play", n_blue=6, n_yellow=6)
    penv.reset(seed=0)

    def step12() -> bool:
        actions = {a: acts[(i[0] + k) & 4095] for k, a in enumerate(penv.agents)}
        i[0] = (i[0] + 1) & 4095
        _, _, term, trunc, _ = penv.step(actions)
        return not penv.agents or any(term.values()) or any(trunc.values())

    frames12 = 600
    sim_6v6 = max(
        _env_rate(step12, frames12, frame_dt, lambda: penv.reset()) for _ in range(repeats)
    )
    core = penv.unwrapped.core if hasattr(penv, "unwrapped") else penv.core
    raw_6v6 = max(_raw_sim_rate(core.model, core.data, frames12 * frame_dt) for _ in range(repeats))
    for key, value, note in (
        ("sim_1", sim_1, "RoboDragons/DynamicKick-v0, random actions, full loop"),
        ("raw_1", raw_1, "bare mj_step of the same model"),
        ("sim_6v6", sim_6v6, "ssl_soccer_v0 open_play 6v6, random actions, full loop"),
        ("raw_6v6", raw_6v6, "bare mj_step of the same model"),
    ):
        rows.append((key, value, "x", f"simulated s per wall s; {note}"))
    rows.append(("steps_per_s_1", sim_1 * FRAME_RATE_HZ, "1/s", "env steps (1/60 s frames)"))
    rows.append(("steps_per_s_6v6", sim_6v6 * FRAME_RATE_HZ, "1/s", "env steps (1/60 s frames)"))
    rows.append(("overhead_1_pct", 100 * (raw_1 / sim_1 - 1), "%", "env time over raw mj_step"))
    rows.append(
        ("overhead_6v6_pct", 100 * (raw_6v6 / sim_6v6 - 1), "%", "env time over raw mj_step")
    )
    return rows


BATCH_FIELDS = 128
"""Fields of the batched 1-robot bench (``--fields``); the 6v6 bench runs a quarter as many
(each 6v6 field has twelve robots, so as many agents as sub-envs: 32 fields, 384 agents)."""


def _batch_rates(make_env, frames: int, repeats: int, seed: int = 0) -> tuple[float, float]:
    """(env, raw) simulated s per wall s of a batched env under fixed random actions, totals
    over its fields, measured in pairs: at each frame every field's ``MjData`` is saved, the
    fields are stepped by bare ``mj_step`` (one frame's physics steps each, timed), restored,
    and then the env steps the frame (timed). Both thus see the same states and the same
    machine load; the best of ``repeats`` runs of each is returned."""
    import mujoco

    from firmware_model.config import FRAME_RATE_HZ

    env = make_env()
    acts = np.random.default_rng(seed).uniform(-1, 1, (64, env.num_envs, 6)).astype(np.float32)
    core = env.core
    fields = core.n_fields
    steps = core.steps_per_frame
    clock = time.perf_counter
    best_env = best_raw = 0.0
    for _ in range(repeats):
        env.reset(seed=seed)
        saved = [mujoco.MjData(f.model) for f in core.fields]
        t_env = t_raw = 0.0
        for f in range(frames):
            pairs = [
                (field.model, field.data, copy)
                for field, copy in zip(core.fields, saved, strict=True)
            ]
            for m, d, copy in pairs:
                mujoco.mj_copyData(copy, m, d)
            t0 = clock()
            for m, d, _ in pairs:
                mujoco.mj_step(m, d, steps)
            t_raw += clock() - t0
            for m, d, copy in pairs:
                mujoco.mj_copyData(d, m, copy)
            t0 = clock()
            env.step(acts[f & 63])
            t_env += clock() - t0
        simulated = fields * frames / FRAME_RATE_HZ
        best_env = max(best_env, simulated / t_env)
        best_raw = max(best_raw, simulated / t_raw)
    env.close()
    return best_env, best_raw


def bench_batch(repeats: int, fields: int = BATCH_FIELDS) -> list[Row]:
    """The batched envs (one BatchCore for all fields) against bare ``mj_step`` of the same
    fields from the same states (:func:`_batch_rates`), totals over the fields."""
    from envs.soccer_vector import SoccerVectorEnv
    from envs.vector import DynamicKickVectorEnv
    from firmware_model.config import FRAME_RATE_HZ

    rows: list[Row] = []
    fields12 = max(1, fields // 4)
    cases = (
        (
            "1",
            fields,
            lambda: DynamicKickVectorEnv(fields),
            max(30, 7680 // fields),
            f"{fields} fields of RoboDragons/DynamicKick-v0 (DynamicKickVectorEnv)",
        ),
        (
            "6v6",
            fields12,
            lambda: SoccerVectorEnv("open_play", fields12, n_blue=6, n_yellow=6),
            max(20, 1920 // fields12),
            f"{fields12} fields of ssl_soccer_v0 open_play 6v6 (SoccerVectorEnv)",
        ),
    )
    for key, _, make_env, frames, note in cases:
        sim, raw = _batch_rates(make_env, frames, repeats)
        rows += [
            (
                f"sim_{key}_batch",
                sim,
                "x",
                f"simulated s per wall s, total; {note}, random actions",
            ),
            (
                f"raw_{key}_batch",
                raw,
                "x",
                "bare mj_step of the same fields from the same states, total",
            ),
            (f"steps_per_s_{key}_batch", sim * FRAME_RATE_HZ, "1/s", "field frames, total"),
            (f"overhead_{key}_batch_pct", 100 * (raw / sim - 1), "%", "env time over raw mj_step"),
        ]
    return rows


def bench_skills(repeats: int) -> list[Row]:
    """Cost of one dynamic-kick plan (section 4) and of one ERRT plan around robots."""
    from classical.dynamic_kick import PlanParams, benchmark_plan

    fixed = benchmark_plan(n=2000, repeat=max(1, repeats))
    adaptive = benchmark_plan(
        n=2000, repeat=max(1, repeats), params=PlanParams.from_configs(adaptive_split=True)
    )
    return [
        ("dynamic_kick_plan_us", fixed, "us", "one plan: Eq. (1), Fig. 8/9, Newton (CPU time)"),
        ("dynamic_kick_plan_adaptive_us", adaptive, "us", "the skill's two-solve plan"),
    ]


BENCHES: dict[str, Callable[[int], list[Row]]] = {
    "codec": bench_codec,
    "firmware": bench_firmware,
    "sim": bench_sim,
    "skills": bench_skills,
    "batch": bench_batch,
}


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

    if args.rounds < 1:
        raise SystemExit(f"--rounds must be >= 1, got {args.rounds}")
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
        if name == "batch":
            rows.extend(bench_batch(args.repeats, args.fields))
        else:
            rows.extend(BENCHES[name](args.repeats))
    width = max(len(r[0]) for r in rows)
    print(f"{'figure':<{width}}  {'value':>14}  unit  note")
    print("-" * (width + 40))
    for key, value, unit, note in rows:
        print(f"{key:<{width}}  {value:>14,.2f}  {unit:<4}  {note}")
    if args.json is not None:
        out = {key: value for key, value, _, _ in rows}
        out["_rows"] = [dict(key=k, value=v, unit=u, note=n) for k, v, u, n in rows]
        out["_machine"] = {
            "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
        }
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2))
        print(f"wrote {args.json}")
    return 0
