"""The core's fixed cost per frame against bare ``mj_step`` (``dragons bench --only core``).

Run alone: ``python -m baselines.bench_core [--fields 1 128] [--frames 2000]``. Prints, per
field count K, the core's time per frame and per field step, and 10 bare ``mj_step`` calls
of the same one-robot model (``steps_per_frame`` of them: what one field's frame of physics
costs).
"""

from __future__ import annotations

import argparse

import numpy as np


def core_overhead(n_fields: int = 1, frames: int = 500, repeats: int = 9) -> dict[str, float]:
    """Best-of-``repeats`` seconds per frame of ``Core(n_fields)`` (one blue robot driving
    forward, the default noisy vision and radio) and of bare ``mj_step`` of the same fields
    from the same states, measured in pairs
    (:func:`baselines.bench_compare._paired_rates`); ``overhead`` is core / bare - 1."""
    from baselines.bench_compare import _paired_rates
    from envs.core import Core, SimConfig

    core = Core(SimConfig(), n_fields=n_fields, rng=np.random.default_rng(0))
    k, n = core.n_fields, core.n_robots
    poses = np.zeros((k, n, 3))
    poses[..., 0] = -1.0
    core.reset(range(k), poses, np.zeros((k, 2)))
    rows = np.zeros((k, n, 8), dtype=np.int32)
    rows[..., 0] = 1
    rows[..., 1] = 200  # drive forward: wheels, contacts

    def step() -> bool:
        core.step(rows)
        return False

    best_env = best_raw = 0.0
    for _ in range(repeats):  # the best of each: a loaded machine's noise
        env, raw = _paired_rates(step, lambda: None, lambda: core, frames)
        best_env, best_raw = max(best_env, env), max(best_raw, raw)
    return {
        "fields": k,
        "frame_s": 1.0 / best_env,
        "field_frame_s": 1.0 / (best_env * k),
        "bare_s": 1.0 / (best_raw * k),
        "overhead": best_raw / best_env - 1.0,
        "field_steps_per_s": best_env * k,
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
            f"/field frame, bare per field {r['bare_s'] * 1e6:6.1f} us, overhead "
            f"{100 * r['overhead']:5.1f} %, {r['field_steps_per_s']:8.0f} field steps/s"
        )


if __name__ == "__main__":
    main()
