"""The core's host-side pipeline in C (envs/csrc/pipeline.c) against the NumPy reference.

The radio queue (``RadioQueue.send`` / ``stage``) and the vision (BatchVision's C backend)
of ``Core(backend="c")`` must give the run of ``Core(backend="python")`` bit for bit:
the same commands staged each frame, the same delivery steps, counters, decoders, frames in
flight and trajectories, with loss, bit errors (the corrupted frames take the Python
decode) and latencies long enough for frames to arrive in later frames and overtake each
other.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from envs.core import Core, RandomizationConfig, SimConfig
from firmware_model.config import radio_preset
from host.action import ActionConfig, actions_to_command_rows
from tests.native import require_frame_library

require_frame_library()

RADIOS = {
    "noisy": radio_preset("noisy"),
    "latency": dataclasses.replace(radio_preset("rc2021"), latency_ms=25.0, jitter_ms=8.0),
    # frames several frames in flight: the rings grow (from 4 slots)
    "long": dataclasses.replace(radio_preset("noisy"), latency_ms=70.0, jitter_ms=30.0),
}


def _same(a: object, b: object) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


class _Recorder:
    """Wraps a core's ``radio_queue.stage``: what it staged, and how the frames in flight
    looked (the core's fused one-call step is turned off so that the stage is seen)."""

    def __init__(self, core: Core) -> None:
        self.core = core.radio_queue
        self.commands = core.commands
        self.stage = core.radio_queue.stage
        self.log: list[tuple[np.ndarray, ...]] = []
        self.multi = 0  # (field, team) frames with several arrivals at once
        self.overtaken = 0  # arrivals staged before an earlier send still in flight
        self.rare = 0  # (field, team) frames with a corrupted arrival among them
        core.radio_queue.stage = self
        core._fast = None

    def __call__(self, fields: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        core = self.core
        before = [(core._arrival[t].copy(), core._order[t].copy()) for t in core._teams]
        bad = [core._bad[t].copy() for t in core._teams]
        deliver, post = self.stage(fields)
        for (arrival, order), was_bad, team in zip(before, bad, core._teams, strict=True):
            gone = np.isinf(core._arrival[team]) & ~np.isinf(arrival)
            still = ~np.isinf(core._arrival[team])
            self.multi += int((gone.sum(axis=1) > 1).sum())
            self.rare += int((gone & was_bad).any(axis=1).sum())
            first_left = np.where(still, order, np.iinfo(np.int64).max).min(axis=1)
            last_gone = np.where(gone, order, -1).max(axis=1)
            self.overtaken += int((last_gone > first_left).sum())
        self.log.append((deliver.copy(), post.copy(), self.commands.copy()))
        return deliver, post


def _layout(rng: np.random.Generator, m: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    poses = np.zeros((m, n, 3))
    poses[..., 0] = rng.uniform(-3.0, 3.0, (m, n))
    poses[..., 1] = rng.uniform(-2.0, 2.0, (m, n))
    poses[..., 2] = rng.uniform(-np.pi, np.pi, (m, n))
    return poses, np.c_[rng.uniform(-1.0, 1.0, (m, 2)), np.full(m, 0.0215)]


def _run(backend: str, cfg: SimConfig, k: int, frames: int) -> tuple[Core, _Recorder]:
    core = Core(cfg, k, np.random.default_rng(3), backend=backend)
    n = core.n_robots
    rng = np.random.default_rng(1)
    randomized = cfg.randomization.active

    def rngs(m: int, s: int) -> list[np.random.Generator] | None:
        return [np.random.default_rng(s + j) for j in range(m)] if randomized else None

    poses, balls = _layout(rng, k, n)
    core.reset(range(k), poses, balls, rngs=rngs(k, 100))
    rec = _Recorder(core)
    for frame in range(frames):
        acts = rng.uniform(-1.0, 1.0, (k, n, 6))
        rows = actions_to_command_rows(acts, core.robot_ids, ActionConfig())
        core.step(rows if frame % 2 else rows.astype(np.int64))  # any integer dtype
        if frame in (40, 90):  # a subset resets mid-run (its warm-up steps a subset)
            p, b = _layout(rng, 2, n)
            core.reset([k - 1, 1], p, b, rngs=rngs(2, frame))
    return core, rec


def _compare(a: Core, b: Core, ra: _Recorder, rb: _Recorder) -> None:
    assert len(ra.log) == len(rb.log)
    for frame, (x, y) in enumerate(zip(ra.log, rb.log, strict=True)):
        for u, v in zip(x, y, strict=True):
            assert _same(u, v), frame
    for name in ("qpos", "qvel", "t", "frame", "accepted", "commands"):
        assert _same(getattr(a, name), getattr(b, name)), name
    assert _same(a.touches, b.touches) and a.touch_order == b.touch_order
    qa, qb = a.radio_queue, b.radio_queue
    assert _same(qa._sequence, qb._sequence)
    assert qa._sends == qb._sends
    for name in ("sent", "lost", "bits_flipped"):
        assert _same(getattr(a.radio, name), getattr(b.radio, name)), name
    for team in (0, 1):
        for name in ("_arrival", "_order", "_payload", "_bad"):
            assert _same(getattr(qa, name)[team], getattr(qb, name)[team]), (name, team)
        assert qa._bad_bytes[team] == qb._bad_bytes[team]
    for da, db in zip(a.decoders, b.decoders, strict=True):
        assert [vars(d) for d in da] == [vars(d) for d in db]
    assert a.kicks == b.kicks
    wa, wb = a.world_state(), b.world_state()
    for name in ("robots", "ball", "robot_visible", "ball_visible"):
        assert _same(getattr(wa, name), getattr(wb, name)), name
    for name in ("_meas", "_times", "_head", "_count", "_fnum", "_seen"):
        assert _same(getattr(a.vision, name), getattr(b.vision, name)), name
    assert a._rng.bit_generator.state == b._rng.bit_generator.state


@pytest.mark.parametrize("radio", list(RADIOS))
@pytest.mark.parametrize(("n_blue", "n_yellow"), [(1, 0), (2, 2), (0, 2)])
def test_c_pipeline_equals_numpy(radio: str, n_blue: int, n_yellow: int) -> None:
    cfg = SimConfig(n_blue=n_blue, n_yellow=n_yellow, radio=RADIOS[radio])
    k, frames = 5, 150
    (a, ra), (b, rb) = _run("python", cfg, k, frames), _run("c", cfg, k, frames)
    assert a.vision.backend == "numpy" and b.vision.backend == "c"
    assert a.radio_queue._queue is None and b.radio_queue._queue is not None
    assert a.backend == "python" and b.backend == "c"
    _compare(a, b, ra, rb)
    assert (ra.multi, ra.overtaken, ra.rare) == (rb.multi, rb.overtaken, rb.rare)
    if radio != "noisy":
        assert ra.multi > 10 and ra.overtaken > 5  # frames arrive late and out of order
    if radio != "latency":
        assert ra.rare > 0  # corrupted frames took the Python decode
        assert sum(d.corrected + d.rejected for ds in b.decoders for d in ds) > 0
    if radio == "long":
        q = b.radio_queue
        assert max(q._arrival[t].shape[1] for t in q._teams) > 4  # the rings grew


def test_c_pipeline_equals_numpy_with_randomisation() -> None:
    """Per-field radio latency and vision parameters (domain randomisation)."""
    cfg = SimConfig(
        n_blue=2,
        n_yellow=1,
        radio=RADIOS["noisy"],
        randomization=RandomizationConfig.typical(),
    )
    (a, ra), (b, rb) = _run("python", cfg, 4, 120), _run("c", cfg, 4, 120)
    assert len(set(b.radio.latency_ms.tolist())) > 1
    _compare(a, b, ra, rb)


def test_backend_argument() -> None:
    cfg = SimConfig()
    with pytest.raises(ValueError, match="backend"):
        Core(cfg, 1, np.random.default_rng(0), backend="cuda")
    core = Core(cfg, 1, np.random.default_rng(0))
    assert core.vision.backend == "c" and core.radio_queue._queue is not None


def test_core_keeps_no_vision_output() -> None:
    """Core and its tracker copy what they need from a poll: scribbling over the C
    vision's output buffers after a step changes nothing the core reports."""
    cfg = SimConfig(n_blue=2, n_yellow=1)
    core = Core(cfg, 3, np.random.default_rng(0), backend="c")
    poses, balls = _layout(np.random.default_rng(1), 3, 3)
    core.reset(range(3), poses, balls)
    rows = np.zeros((3, 3, 8), np.int32)
    rows[..., 0] = 1
    for _ in range(20):
        core.step(rows)
    before = core.world_state()
    v = core.vision
    for buf in (v._o_times, v._o_meas):
        buf[...] = 1e6
    v._o_seen[...] = True
    v._o_present[...] = True
    after = core.world_state()
    for name in ("robots", "ball", "robot_visible", "ball_visible"):
        assert _same(getattr(before, name), getattr(after, name)), name


@pytest.mark.parametrize("fields", [None, np.array([3, 0, 2])])
def test_c_stage_equals_numpy_on_crafted_queues(fields: np.ndarray | None) -> None:
    """Equal arrival times (the later send wins), several arrivals, frames still in
    flight, empty rings: the C stage picks what the NumPy one picks."""
    cfg = SimConfig(n_blue=2, n_yellow=3)
    k, q = 4, 6
    cores = [Core(cfg, k, np.random.default_rng(0), backend=b) for b in ("python", "c")]
    rng = np.random.default_rng(5)
    for trial in range(30):
        t = rng.choice([0.0, 0.5, 1.0 / 3.0], k)
        arrival, order, payload = [], [], []
        for rows in cores[0].radio_queue._team_rows:
            offsets = rng.choice([-0.02, 0.0, 0.004, 0.004, 0.0125, 0.05, np.inf], (k, q))
            offsets[trial % k] = np.inf  # a field with nothing in flight
            arrival.append(t[:, None] + offsets)
            order.append(rng.permutation(k * q).reshape(k, q).astype(np.int64) + 1)
            payload.append(rng.integers(-5, 5, (k, q, rows.size, 8), dtype=np.int32))
        out = []
        for c in cores:
            core = c.radio_queue
            core.t[:] = t
            for team in (0, 1):
                core._arrival[team] = arrival[team].copy()
                core._order[team] = order[team].copy()
                core._payload[team] = payload[team].copy()
                core._bad[team] = np.zeros((k, q), dtype=bool)
            if core._queue is not None:
                core._bind_queue()
            deliver, post = core.stage(fields)
            out.append((deliver.copy(), post.copy(), core.commands.copy(), core.accepted.copy()))
            out[-1] += tuple(a.copy() for a in core._arrival)
        for u, v in zip(*out, strict=True):
            assert _same(u, v), trial
    assert cores[1].accepted.sum() > 50
