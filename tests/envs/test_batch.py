"""BatchCore: K fields of SimCore's loop in one go."""

from __future__ import annotations

import numpy as np
import pytest

from envs.batch import BatchCore
from envs.core import RandomizationConfig, SimConfig, SimCore
from envs.vision import VisionConfig
from firmware_model.config import radio_preset
from host.action import ActionConfig, actions_to_command_rows, actions_to_commands
from tests.native import require_frame_library

require_frame_library()

QUIET = dict(vision=VisionConfig.noiseless(), radio=radio_preset("ideal"))


def _layout(rng: np.random.Generator, m: int, n: int):
    poses = np.zeros((m, n, 3))
    poses[..., 0] = rng.uniform(-3.0, 3.0, (m, n))
    poses[..., 1] = rng.uniform(-2.0, 2.0, (m, n))
    poses[..., 2] = rng.uniform(-np.pi, np.pi, (m, n))
    balls = np.c_[rng.uniform(-1.0, 1.0, (m, 2)), np.full(m, 0.0215)]
    vels = np.c_[rng.uniform(-2.0, 2.0, (m, 2)), np.zeros(m)]
    return poses, balls, vels


def _toward_ball(truth_robots, ball, rng):
    """Actions that drive each robot at the ball and kick: kicks and dribbling happen."""
    k, n, _ = truth_robots.shape
    d = ball[:, None, :2] - truth_robots[..., :2]
    yaw = truth_robots[..., 2]
    c, s = np.cos(yaw), np.sin(yaw)
    a = rng.uniform(-1.0, 1.0, (k, n, 6))
    a[..., 0] = np.clip(c * d[..., 0] + s * d[..., 1], -1, 1)
    a[..., 1] = np.clip(-s * d[..., 0] + c * d[..., 1], -1, 1)
    return a


@pytest.mark.parametrize(("n_blue", "n_yellow"), [(1, 0), (2, 2)])
def test_fields_are_simcore_when_nothing_is_random(n_blue, n_yellow):
    cfg = SimConfig(n_blue=n_blue, n_yellow=n_yellow, **QUIET)
    k, n = 3, n_blue + n_yellow
    rng = np.random.default_rng(4)
    batch = BatchCore(cfg, k, np.random.default_rng(0))
    poses, balls, vels = _layout(rng, k, n)
    batch.reset(range(k), poses, balls, vels)
    cores = [SimCore(cfg) for _ in range(k)]
    for i, core in enumerate(cores):
        core.reset(np.random.default_rng(i), poses[i], balls[i], vels[i])
    names = [f"r{j}" for j in range(n)]
    kicks = 0
    for frame in range(240):
        truth = batch.true_state()
        acts = _toward_ball(truth.robots, truth.ball, rng)
        batch.step(actions_to_command_rows(acts, batch.robot_ids, ActionConfig()))
        for i, core in enumerate(cores):
            core.step(actions_to_commands(acts[i], core.robot_ids, ActionConfig(), names))
        if frame == 120:  # a mid-run reset of one field matches a fresh SimCore episode
            p, b, v = _layout(rng, 1, n)
            batch.reset([1], p, b, v)
            cores[1].reset(np.random.default_rng(9), p[0], b[0], v[0])
        mine, mine_truth = batch.world_state(), batch.true_state()
        for i, core in enumerate(cores):
            ref, ref_truth = core.world_state(), core.true_state()
            np.testing.assert_array_equal(mine_truth.robots[i], ref_truth.robots)
            np.testing.assert_array_equal(mine_truth.ball[i], ref_truth.ball)
            np.testing.assert_array_equal(mine.robots[i], ref.robots)
            np.testing.assert_array_equal(mine.ball[i], ref.ball)
            assert mine.ball_visible[i] == ref.ball_visible
            if frame == 120 and i == 1:
                continue  # the warm-up's kicks (none) replaced the step's
            ev = [(r, t, s, c) for f, r, t, s, c in batch.kicks if f == i]
            assert ev == core.kicks
            kicks += len(ev)
    assert kicks > 0
    assert batch.warnings() == {} or not any(batch.warnings().values())


def test_radio_loss_and_bit_errors_reach_the_firmware():
    cfg = SimConfig(n_blue=2, n_yellow=1, radio=radio_preset("noisy"))
    k = 8
    batch = BatchCore(cfg, k, np.random.default_rng(1))
    poses = np.zeros((k, 3, 3))
    poses[..., 0] = -3.0  # in a column, facing +x, clear of each other and the walls
    poses[..., 1] = [-1.0, 0.0, 1.0]
    batch.reset(range(k), poses, np.tile([3.0, 2.5], (k, 1)))
    acts = np.zeros((k, 3, 6))
    acts[..., 0] = 0.25  # forward at 1 m/s
    rows = actions_to_command_rows(acts, batch.robot_ids, ActionConfig())
    for _ in range(90):
        batch.step(rows)
    sent = batch.radio.sent.sum()
    lost = batch.radio.lost.sum()
    assert 0.01 < lost / sent < 0.06  # 3 % loss
    assert batch.radio.bits_flipped.sum() > 0
    decoded = sum(d.accepted + d.corrected for ds in batch.decoders for d in ds)
    assert decoded > 0  # corrupted frames took the real decoder
    # the robots keep driving through the loss and the corrupted frames
    speeds = np.hypot(*batch.true_state().robots[..., 3:5].transpose(2, 0, 1))
    np.testing.assert_allclose(speeds, 1.0, atol=0.05)


def test_randomisation_per_field_and_needs_generators():
    cfg = SimConfig(randomization=RandomizationConfig.typical())
    batch = BatchCore(cfg, 3, np.random.default_rng(0))
    poses, balls, vels = _layout(np.random.default_rng(1), 3, 1)
    with pytest.raises(ValueError, match="rngs"):
        batch.reset(range(3), poses, balls, vels)
    batch.reset(range(3), poses, balls, vels, rngs=[np.random.default_rng(s) for s in range(3)])
    masses = {batch.field_config(i).robot.geometry.mass_kg for i in range(3)}
    assert len(masses) == 3
    delays = batch.vision.field_params()["total_delay_s"]
    assert len(set(np.round(delays, 9).tolist())) == 3
    batch.step(np.tile(np.array([1, 0, 0, 0, 0, 0, 0, 0], np.int32), (3, 1, 1)))


def test_same_seed_same_run():
    out = []
    for _ in range(2):
        batch = BatchCore(SimConfig(n_blue=2), 4, np.random.default_rng(5))
        poses, balls, vels = _layout(np.random.default_rng(6), 4, 2)
        batch.reset(range(4), poses, balls, vels)
        rng = np.random.default_rng(7)
        for _ in range(50):
            acts = rng.uniform(-1, 1, (4, 2, 6))
            batch.step(actions_to_command_rows(acts, batch.robot_ids, ActionConfig()))
        out.append(batch.world_state().robots)
    np.testing.assert_array_equal(out[0], out[1])


def test_bad_input():
    batch = BatchCore(SimConfig(), 2, np.random.default_rng(0))
    rows = np.zeros((2, 1, 8), np.int32)
    with pytest.raises(RuntimeError, match="never reset"):
        batch.step(rows)
    poses, balls, vels = _layout(np.random.default_rng(1), 2, 1)
    with pytest.raises(ValueError, match="distinct"):
        batch.reset([0, 0], poses, balls, vels)
    with pytest.raises(ValueError, match="distinct"):
        batch.reset([0, 2], poses, balls, vels)
    bad = poses.copy()
    bad[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="robot_poses"):
        batch.reset([0, 1], bad, balls, vels)
    batch.reset([0, 1], poses, balls, vels)
    with pytest.raises(ValueError, match="shape"):
        batch.step(np.zeros((2, 2, 8), np.int32))
    with pytest.raises(ValueError, match="n_fields"):
        BatchCore(SimConfig(), 0)
