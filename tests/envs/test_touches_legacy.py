"""Core's touches against the legacy per-step record (``BallTouches`` of ssl_soccer_v0 on a
Python-loop SimCore): the same robots, in the same order of first touch, the same last
touch. Delete with BallTouches and SimCore."""

from __future__ import annotations

import numpy as np

from envs.core import Core, SimConfig, SimCore
from envs.ssl_soccer_v0 import BallTouches
from envs.vision import VisionConfig
from firmware_model.config import radio_preset
from host.action import ActionConfig, actions_to_command_rows, actions_to_commands
from tests.envs.test_one_core import _layout, _toward_ball


def test_touches_equal_the_legacy_per_step_record() -> None:
    cfg = SimConfig(
        n_blue=2, n_yellow=2, vision=VisionConfig.noiseless(), radio=radio_preset("ideal")
    )
    rng = np.random.default_rng(11)
    poses, balls, vels = _layout(rng, 1, 4)
    core = Core(cfg, 1)
    core.reset([0], poses, balls, vels)
    old = SimCore(cfg, backend="python")
    old.reset(np.random.default_rng(0), poses[0], balls[0], vels[0])
    touches = BallTouches()
    touches.attach(old)
    names = [f"r{j}" for j in range(4)]
    seen = 0
    for _ in range(300):
        acts = _toward_ball(core.true_state(), rng)
        core.step(actions_to_command_rows(acts, core.robot_ids, ActionConfig()))
        prev = old.true_state().ball.copy()
        old.step(actions_to_commands(acts[0], old.robot_ids, ActionConfig(), names))
        rows = touches.frame(old, prev, old.true_state())
        first = list(dict.fromkeys(rows))
        assert core.touch_order[0] == first
        assert core.last_touch[0] == (rows[-1] if rows else -1)
        seen += bool(rows)
    assert seen > 20
