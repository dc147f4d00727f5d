"""Timing helper (not a test): the core's fixed cost per frame against bare ``mj_step``.

Run: ``python -m tests.bench_core [--fields 1 128] [--frames 2000]``. Prints, per field count
K, the core's time per frame and per field step, and 10 bare ``mj_step`` calls of the same
one-robot model (``steps_per_frame`` of them: what one field's frame of physics costs).
The function :func:`core_overhead` is what a bench section would call.
"""

from __future__ import annotations

import argparse
import time

import mujoco
import numpy as np


def _core_class():
    try:
        from envs.core import Core
    except ImportError:  # before the one core: the batched one
        from envs.batch import BatchCore as Core
    return Core


def core_overhead(n_fields: int = 1, frames: int = 500, repeats: int = 9) -> dict[str, float]:
    """Best-of-``repeats`` seconds per frame of ``Core(n_fields)`` (one blue robot, the
    default noisy vision and radio) and of ``steps_per_frame`` bare ``mj_step`` calls of the
    same model on one ``MjData``; ``overhead`` is core per field frame / bare - 1."""
    from envs.core import SimConfig

    core_cls = _core_class()
    core = core_cls(SimConfig(), n_fields=n_fields, rng=np.random.default_rng(0))
    k, n = core.n_fields, core.n_robots
    poses = np.zeros((k, n, 3))
    poses[..., 0] = -1.0
    core.reset(range(k), poses, np.zeros((k, 2)))
    rows = np.zeros((k, n, 8), dtype=np.int32)
    rows[..., 0] = 1
    rows[..., 1] = 200  # drive forward: wheels, contacts
    f = core.fields[0]
    model = f.world.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    spf = core.steps_per_frame
    best = bare = np.inf
    for _ in range(repeats):  # interleaved, the best of each: a loaded machine's noise
        t0 = time.perf_counter()
        for _ in range(frames):
            core.step(rows)
        best = min(best, (time.perf_counter() - t0) / frames)
        t0 = time.perf_counter()
        for _ in range(frames):
            for _ in range(spf):
                mujoco.mj_step(model, data)
        bare = min(bare, (time.perf_counter() - t0) / frames)
    per_field = best / k
    return {
        "fields": k,
        "frame_s": best,
        "field_frame_s": per_field,
        "bare_s": bare,
        "overhead": per_field / bare - 1.0,
        "field_steps_per_s": k / best,
    }


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--fields", type=int, nargs="+", default=[1, 128])
    parser.add_argument("--frames", type=int, default=500)
    parser.add_argument("--repeats", type=int, default=9)
    args = parser.parse_args()
    for k in args.fields:
        r = core_overhead(k, max(5, args.frames // k), args.repeats)
        print(
            f"K={k:4d}: {r['frame_s'] * 1e6:9.1f} us/frame, {r['field_frame_s'] * 1e6:7.1f} us"
            f"/field frame, bare 10 mj_step {r['bare_s'] * 1e6:6.1f} us, overhead "
            f"{100 * r['overhead']:5.1f} %, {r['field_steps_per_s']:8.0f} field steps/s"
        )


if __name__ == "__main__":
    main()
