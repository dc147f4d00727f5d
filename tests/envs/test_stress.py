"""10^5 random steps: no NaN, no MuJoCo warning, nothing leaves the field."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from envs.core import Core, SimConfig
from envs.priors import go_to_ball
from envs.views.skill import DynamicKickEnv
from firmware_model.packet import RobotCommand
from host.action import command_to_row


def inside(core: Core) -> bool:
    """Every robot and ball of every field inside the walls, the ball below their top."""
    f = core.config.field
    truth = core.true_state()
    xy = np.concatenate([truth.robots[..., :2], truth.ball[:, None, :2]], axis=1)
    return bool(
        np.all(np.abs(xy[..., 0]) < f.wall_inner_x_m + 1e-3)
        and np.all(np.abs(xy[..., 1]) < f.wall_inner_y_m + 1e-3)
        and np.all((-1e-3 < truth.ball[:, 2]) & (truth.ball[:, 2] < f.wall_collision_height_m))
    )


@pytest.mark.slow
def test_1e5_random_steps_of_the_skill_env():
    env = DynamicKickEnv()
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.5, 1.5, (100_000, 6)).astype(np.float32)  # beyond the clamp too
    episodes = 0
    for t in range(100_000):
        obs, r, term, trunc, _ = env.step(actions[t])
        assert np.all(np.isfinite(obs)) and np.isfinite(r), t
        if term or trunc:
            assert env.core.warnings() == {}, env.core.warnings()
            assert inside(env.core)
            env.reset()
            episodes += 1
    assert env.core.warnings() == {}
    assert episodes > 100


def test_6v6_random_commands_with_kicks_chips_and_dribbling():
    core = Core(SimConfig(n_blue=6, n_yellow=6), 1, np.random.default_rng(1))
    rng = np.random.default_rng(1)
    poses = np.column_stack(
        [rng.uniform(-4, 4, 12), rng.uniform(-2.5, 2.5, 12), rng.uniform(-3, 3, 12)]
    )
    core.reset([0], poses[None], np.zeros((1, 2)), np.array([[2.0, 1.0, 0.0]]))
    kicks = 0
    world = core.world_state().field(0)
    for frame in range(3000):  # 3 * 10^4 physics steps
        if frame % 20 == 0:
            cmds = [
                RobotCommand(
                    robot_id=int(i),
                    speed=int(rng.integers(0, 4096)),
                    direction=int(rng.integers(512)),
                    dribble=int(rng.integers(16)),
                    rotate_cw=int(rng.integers(2)),
                    angular_speed=int(rng.integers(0, 720)),
                    kick_power=int(rng.integers(256)),
                    kick_mode=int(rng.integers(8)),
                )
                for i in core.robot_ids
            ]
        # three robots chase the ball with an armed kicker (straight or chip) so kicks happen
        for k in range(3):
            chase = go_to_ball(world, k)
            cmds[k] = dataclasses.replace(chase, kick_power=200, kick_mode=4 | (2 * (k == 1)))
        core.step(np.array([[command_to_row(c) for c in cmds]], dtype=np.int32))
        world = core.world_state().field(0)
        kicks += len(core.kicks)
        assert np.all(np.isfinite(world.robots)) and np.all(np.isfinite(world.ball))
        assert inside(core), frame
    assert core.warnings() == {}
    assert kicks > 0
