"""``dragons bench --against REV``: this checkout's env speeds against another commit's, in
one run, interleaved.

The commit ``REV`` is exported (``git archive``) into a temporary folder; then, for
``--rounds`` rounds, the probe of this module runs once in each checkout, alternately (a
fresh process each time, with the checkout's own packages first on ``sys.path`` and its C
sources compiled into the checkout's own build folders). Each probe times the same envs
through the public API that both versions share — ``gym.make`` (one field),
``gym.make_vec(..., vectorization_mode="vector_entry_point")`` and ``SoccerVectorEnv``
(many fields), the PettingZoo ``parallel_env`` — under the same fixed random actions, and
bare ``mj_step`` of the same model in the same process. The best of the rounds is kept per
figure and checkout (the least disturbed by a shared machine); the ratio new / old is what
to quote, as both sides saw the same machine in the same minutes.

A figure that a version cannot make (CirclePass-v0 had no vector form before the one-core
change) is reported as missing, never estimated.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

CASES = ("dk_1", "cp_1", "soccer_6v6_1", "dk_128", "cp_128", "soccer_6v6_32")
"""Probe cases: env, fields (1 = the one-field Gymnasium / PettingZoo env)."""


def _pairs(core) -> list:
    """(model, data) of every field of either core version (the one-field core of before
    the one-core change had ``model`` / ``data``, the batched ones ``fields``)."""
    if hasattr(core, "fields"):
        return [(f.model, f.data) for f in core.fields]
    return [(core.model, core.data)]


def _paired_rates(step, reset, core_of, frames: int) -> tuple[float, float]:
    """(env, bare ``mj_step``) frames per wall second, measured in pairs: before each env
    step every field's ``MjData`` is saved, stepped by bare ``mj_step`` for one frame's
    physics steps (timed), restored, and then the env steps (timed), so both see the same
    states and the same machine load. An episode end resets (untimed)."""
    import mujoco

    clock = time.perf_counter
    t_env = t_raw = 0.0
    saved: dict[int, object] = {}
    for _ in range(frames):
        core = core_of()
        steps = int(core.steps_per_frame)
        pairs = _pairs(core)
        copies = []
        for m, d in pairs:
            c = saved.get(id(d))
            if c is None:
                c = saved[id(d)] = mujoco.MjData(m)
            mujoco.mj_copyData(c, m, d)
            copies.append(c)
        t0 = clock()
        for m, d in pairs:
            mujoco.mj_step(m, d, steps)
        t_raw += clock() - t0
        for (m, d), c in zip(pairs, copies, strict=True):
            mujoco.mj_copyData(d, m, c)
        t0 = clock()
        done = step()
        t_env += clock() - t0
        if done:
            reset()
            saved.clear()
    return frames / t_env, frames / t_raw


def probe_case(case: str, frames: int) -> dict[str, float]:
    """One case ``<env>_<fields>`` (env ``dk``, ``cp`` or ``soccer_6v6``): the env's frames
    per wall second under fixed random actions and bare ``mj_step`` of the same fields from
    the same states (:func:`_paired_rates`), ``frames`` frames (a batch runs an eighth of
    them, at least 60). Batched cases add ``field_frames_per_s`` (frames times fields); their
    ``raw_frames_per_s`` is in field frames too."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the ids)

    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (64, 384, 6)).astype(np.float32)
    i = [0]
    name, _, k = case.rpartition("_")
    k = int(k)
    if name in ("dk", "cp") and k == 1:
        env_id = "RoboDragons/DynamicKick-v0" if name == "dk" else "RoboDragons/CirclePass-v0"
        env = gym.make(env_id).unwrapped
        env.reset(seed=0)

        def step() -> bool:
            i[0] = (i[0] + 1) & 63
            _, _, term, trunc, _ = env.step(acts[i[0], 0])
            return bool(term or trunc)

        rate, raw = _paired_rates(step, lambda: env.reset(), lambda: env.core, frames)
        return {"frames_per_s": rate, "raw_frames_per_s": raw}
    if name == "soccer_6v6" and k == 1:
        from envs.ssl_soccer_v0 import parallel_env

        penv = parallel_env(scenario="open_play", n_blue=6, n_yellow=6)
        penv.reset(seed=0)

        def step12() -> bool:
            i[0] = (i[0] + 1) & 63
            actions = {a: acts[i[0], j] for j, a in enumerate(penv.agents)}
            _, _, term, trunc, _ = penv.step(actions)
            return not penv.agents or any(term.values()) or any(trunc.values())

        rate, raw = _paired_rates(
            step12, lambda: penv.reset(), lambda: getattr(penv, "unwrapped", penv).core, frames
        )
        return {"frames_per_s": rate, "raw_frames_per_s": raw}
    if name in ("dk", "cp"):
        env_id = "RoboDragons/DynamicKick-v0" if name == "dk" else "RoboDragons/CirclePass-v0"
        try:
            venv = gym.make_vec(env_id, num_envs=k, vectorization_mode="vector_entry_point")
        except Exception as exc:  # noqa: BLE001  (an older version without the vector form)
            return {"missing": f"{type(exc).__name__}: {exc}"}
    else:
        try:
            from envs.views.soccer import SoccerVectorEnv
        except ImportError:
            from envs.soccer_vector import SoccerVectorEnv
        venv = SoccerVectorEnv("open_play", k, n_blue=6, n_yellow=6)
    venv.reset(seed=0)
    n = venv.num_envs
    core = getattr(venv, "unwrapped", venv).core

    def stepk() -> bool:
        i[0] = (i[0] + 1) & 63
        venv.step(acts[i[0], :n] if n <= acts.shape[1] else np.resize(acts[i[0]], (n, 6)))
        return False

    rate, raw = _paired_rates(stepk, lambda: None, lambda: core, max(60, frames // 8))
    return {
        "frames_per_s": rate,  # batched frames per s (each steps k fields)
        "field_frames_per_s": rate * k,
        "raw_frames_per_s": raw * k,  # bare physics of the same k fields, field frames per s
    }


def probe(frames: int = 1200) -> dict[str, dict[str, float]]:
    """Every case of :data:`CASES` in this process, from the current directory's packages."""
    return {case: probe_case(case, frames) for case in CASES}


def _export(rev: str, dest: Path) -> None:
    root = Path(__file__).resolve().parent.parent
    archive = subprocess.run(
        ["git", "-C", str(root), "archive", "--format=tar", rev],
        check=True,
        capture_output=True,
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)


def _run_probe(checkout: Path, frames: int) -> dict:
    code = (
        "import sys, json; sys.path.insert(0, '.');"
        f"sys.path.insert(1, {str(Path(__file__).resolve().parent)!r});"
        "import bench_compare as b;"
        f"print(json.dumps(b.probe({frames})))"
    )
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=checkout,
        check=True,
        capture_output=True,
        text=True,
        env=env,
    ).stdout
    return json.loads(out.strip().splitlines()[-1])


def compare(rev: str, rounds: int = 3, frames: int = 1200) -> dict:
    """Interleaved probes of this checkout and ``rev``; the best of ``rounds`` per figure."""
    here = Path(__file__).resolve().parent.parent
    best: dict[str, dict[str, dict[str, float]]] = {"new": {}, "old": {}}
    with tempfile.TemporaryDirectory(prefix="dragons-bench-") as tmp:
        old = Path(tmp)
        _export(rev, old)
        for _ in range(rounds):
            for side, checkout in (("old", old), ("new", here)):
                for case, figs in _run_probe(checkout, frames).items():
                    cur = best[side].setdefault(case, {})
                    for key, value in figs.items():
                        if isinstance(value, str):
                            cur[key] = value
                        else:
                            cur[key] = max(cur.get(key, 0.0), value)
    return {"against": rev, "rounds": rounds, "frames": frames, **best}


def table(result: dict) -> list[str]:
    """Markdown rows: case, old and new frames/s, ratio, overhead over bare mj_step."""
    lines = [
        "| case | old frames/s | new frames/s | new / old | old overhead | new overhead |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for case in CASES:
        o, n = result["old"].get(case, {}), result["new"].get(case, {})

        def rate(d: dict) -> float | None:
            return d.get("field_frames_per_s", d.get("frames_per_s"))

        def over(d: dict) -> str:
            r = rate(d)
            if r is None or "raw_frames_per_s" not in d:
                return "–"
            return f"{100 * (d['raw_frames_per_s'] / r - 1):.0f} %"

        ro, rn = rate(o), rate(n)
        ratio = f"{rn / ro:.2f}" if ro and rn else "–"
        lines.append(
            f"| {case} | {f'{ro:,.0f}' if ro else 'missing'} | {f'{rn:,.0f}' if rn else 'missing'}"
            f" | {ratio} | {over(o)} | {over(n)} |"
        )
    return lines
