"""The firmware ignores stale command frames inside the core (issue 12).

A command frame that a later one overtook in flight is never applied by a robot of
``envs.core.Core``: on the C one-call frame (``pl_core_step``), on the step-by-step C path
that bit errors take (the corrupted frames' decode in Python) and on the Python reference,
which stay equal bit for bit (firmware state included). Without latency jitter the frames
arrive in send order and nothing is stale; the sequence wraps around at 65536; a host
that restarts its counter is followed once the watchdog has stopped the robot.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from envs import _frame_native
from envs.core import Core, SimConfig
from envs.vision import VisionConfig
from firmware_model.config import radio_preset
from host.action import ActionConfig, actions_to_command_rows


def _c_available() -> bool:
    try:
        _frame_native.load()
    except _frame_native.FrameBuildError:  # pragma: no cover - depends on the machine
        return False
    return True


needs_c = pytest.mark.skipif(not _c_available(), reason="the C frame loop does not build here")
BACKENDS = ["python", pytest.param("c", marks=needs_c)]

JITTER = dataclasses.replace(radio_preset("rc2021"), latency_ms=30.0, jitter_ms=20.0)
"""Issue 12's radio: 30 ms latency, 20 ms jitter (frames 16.7 ms apart overtake each other)."""


def _core(backend: str, radio, k: int, n_blue: int = 2, n_yellow: int = 1) -> Core:
    cfg = SimConfig(n_blue=n_blue, n_yellow=n_yellow, vision=VisionConfig.noiseless(), radio=radio)
    core = Core(cfg, k, np.random.default_rng(7), backend=backend)
    rng = np.random.default_rng(1)
    n = core.n_robots
    poses = np.zeros((k, n, 3))
    poses[..., 0] = rng.uniform(-3.0, 3.0, (k, n))
    poses[..., 1] = rng.uniform(-2.0, 2.0, (k, n))
    core.reset(range(k), poses, rng.uniform(-1.0, 1.0, (k, 2)))
    return core


def _numbered(k: int, n: int, frame: int) -> np.ndarray:
    """Command rows whose speed and direction fields carry the frame number."""
    rows = np.zeros((k, n, 8), dtype=np.int32)
    rows[..., 0] = 1
    rows[..., 1] = 1 + frame % 1000
    rows[..., 2] = frame // 1000
    return rows


def _frame_of(commands: np.ndarray) -> np.ndarray:
    """The frame number of each applied command row (-1: none applied)."""
    number = commands[..., 2] * 1000 + commands[..., 1] - 1
    return np.where(commands[..., 0] == 1, number, -1)


@pytest.mark.parametrize("k", [1, 3])
@pytest.mark.parametrize("backend", BACKENDS)
def test_no_older_command_is_applied_at_30_ms_latency_and_20_ms_jitter(
    backend: str, k: int
) -> None:
    core = _core(backend, JITTER, k)
    assert (core._fast is not None) == (backend == "c")  # the one-call frame on C
    n = core.n_robots
    stale0 = core.stale_frames.copy()  # the warm-up's
    newest = np.full((k, n), -1)
    older = applied = 0
    for frame in range(1500):
        core.step(_numbered(k, n, frame))
        got = _frame_of(core.commands)
        valid = got >= 0
        older += int((valid & (got < newest)).sum())
        applied += int(valid.sum())
        newest = np.where(valid, np.maximum(newest, got), newest)
    stale = int((core.stale_frames - stale0).sum())
    assert older == 0
    # what the rule caught: without it these deliveries would have applied an older
    # command (about 11 % of the robot-frames, 515 of 4,500 at K = 1)
    assert stale > 0.05 * 1500 * k * n
    assert applied > 0.5 * 1500 * k * n
    assert np.all(core.last_sequence >= 0)


def _log_run(backend: str, radio, k: int, frames: int) -> tuple[Core, list]:
    core = _core(backend, radio, k)
    rng = np.random.default_rng(2)
    log = []
    for frame in range(frames):
        acts = rng.uniform(-1.0, 1.0, (k, core.n_robots, 6))
        core.step(actions_to_command_rows(acts, core.robot_ids, ActionConfig()))
        if frame == 60 and k > 1:  # a subset resets: its sequences and firmware restart
            core.reset([k - 1], np.zeros((1, core.n_robots, 3)), np.zeros((1, 2)))
        log.append(
            tuple(
                a.copy()
                for a in (
                    core.qpos,
                    core.qvel,
                    core.commands,
                    core.last_sequence,
                    core.missed_frames,
                    core.stale_frames,
                    core.radio_queue.accepted,
                )
            )  # fmt: skip
        )
    return core, log


@needs_c
@pytest.mark.parametrize("k", [1, 3])
@pytest.mark.parametrize("radio", ["jitter", "jitter_bit_errors"])
def test_python_equals_c_with_stale_frames(radio: str, k: int) -> None:
    cfg = JITTER
    if radio == "jitter_bit_errors":  # the step-by-step C path, the decode in Python
        noisy = radio_preset("noisy")
        cfg = dataclasses.replace(
            noisy, latency_ms=30.0, jitter_ms=20.0, ber_bad=0.05, p_good_to_bad=1e-3
        )
    (a, la), (b, lb) = _log_run("python", cfg, k, 200), _log_run("c", cfg, k, 200)
    assert (b._fast is not None) == (radio == "jitter")
    assert len(la) == len(lb)
    for frame, (x, y) in enumerate(zip(la, lb, strict=True)):
        for u, v in zip(x, y, strict=True):
            assert u.dtype == v.dtype and u.tobytes() == v.tobytes(), frame
    assert b.stale_frames.sum() > 0
    for name in ("_seq", "_arrival", "_order"):
        for team in b.radio_queue._teams:
            u, v = getattr(a.radio_queue, name)[team], getattr(b.radio_queue, name)[team]
            assert u.tobytes() == v.tobytes(), name
    if radio == "jitter_bit_errors":
        decoded = sum(d.corrected + d.rejected for ds in b.decoders for d in ds)
        assert decoded > 0  # corrupted frames took the decode path
        assert [vars(d) for ds in a.decoders for d in ds] == [
            vars(d) for ds in b.decoders for d in ds
        ]


@pytest.mark.parametrize("backend", BACKENDS)
def test_without_jitter_nothing_is_stale(backend: str) -> None:
    radio = dataclasses.replace(radio_preset("rc2021"), latency_ms=30.0, jitter_ms=0.0)
    core = _core(backend, radio, 2)
    n = core.n_robots
    for frame in range(300):
        core.step(_numbered(2, n, frame))
        got = _frame_of(core.commands)
        assert np.all((got < 0) | (got == frame - 1) | (got == frame - 2)), frame
    assert core.stale_frames.sum() == 0
    assert core.radio.lost.sum() > 0  # lost frames skip sequences: still newer


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_sequence_wraps_around(backend: str) -> None:
    core = _core(backend, radio_preset("ideal"), 2)
    n = core.n_robots
    core.radio_queue._sequence[:] = 65530
    core.last_sequence[:] = 65529
    for frame in range(12):
        core.step(_numbered(2, n, frame))
        assert np.all(_frame_of(core.commands) == frame), frame
    assert core.stale_frames.sum() == 0
    assert np.all(core.last_sequence == 5)  # 65530 + 11 - 65536


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_restarted_host_counter_is_followed_after_the_watchdog(backend: str) -> None:
    core = _core(backend, radio_preset("ideal"), 1)
    n = core.n_robots
    wf = core.config.robot.communication.watchdog_frames
    for frame in range(20):
        core.step(_numbered(1, n, frame))
    core.radio_queue._sequence[:] = 3  # the host restarts its counter: every frame is stale
    for frame in range(20, 20 + wf):
        core.step(_numbered(1, n, frame))
        assert np.all(core.commands[..., 0] == 0)  # missed for the watchdog
    assert np.all(core.missed_frames == wf) and np.all(core.stale_frames == wf)
    core.step(_numbered(1, n, 20 + wf))  # the watchdog stopped the robot: taken again
    assert np.all(_frame_of(core.commands) == 20 + wf)
    assert np.all(core.last_sequence == 3 + wf) and np.all(core.missed_frames == 0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_reset_restarts_the_sequence_check_of_its_fields_only(backend: str) -> None:
    core = _core(backend, JITTER, 3)
    n = core.n_robots
    for frame in range(120):
        core.step(_numbered(3, n, frame))
    before = core.stale_frames.copy(), core.last_sequence.copy()
    assert before[0][[0, 2]].sum() > 0
    core.reset([1], np.zeros((1, n, 3)), np.zeros((1, 2)))
    for i in (0, 2):
        assert np.array_equal(core.stale_frames[i], before[0][i])
        assert np.array_equal(core.last_sequence[i], before[1][i])
    # the warm-up ran from sequence 0 on a firmware with no sequence in force
    assert np.all(core.last_sequence[1] < core.config.warmup_frames)
    fw = core.fields[1].firmware
    assert np.shares_memory(fw.stale_frames, core.stale_frames)
    assert np.shares_memory(fw.last_sequence, core.last_sequence)
    assert np.shares_memory(fw.missed_frames, core.missed_frames)
