"""The soccer task's config (figures pinned by value), start ranges (issue 12), reward terms
weighted by name, and the PettingZoo view's action checks."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from envs import scenarios as S
from envs.ssl_soccer_v0 import parallel_env
from envs.tasks.referee import RESTART_BALL_GAP_M
from envs.tasks.soccer import TERMS
from envs.tasks.soccer_config import REWARD_TERMS, default_config, soccer_config
from envs.views.soccer import SoccerVectorEnv


def test_scenario_defaults_by_value() -> None:
    t = default_config("throw_in")
    assert (t.n_blue, t.n_yellow, t.controlled, t.max_frames) == (3, 2, ("blue",), 300)
    o = default_config("open_play")
    assert (o.n_blue, o.n_yellow, o.controlled, o.max_frames) == (6, 6, ("blue", "yellow"), 1800)
    assert o.goal_mode == "terminate"
    assert (t.receive_radius_m, t.receive_speed_m_s) == (0.15, 1.0)
    assert (t.kickoff_jitter_m, t.kickoff_yaw_jitter_rad) == (0.1, 0.3)
    assert (t.corner_inset_m, t.restart_clearance_m, RESTART_BALL_GAP_M) == (0.1, 0.6, 0.01)
    assert (t.pass_speed_m_s, t.shot_speed_m_s, t.residual_scale) == (3.0, 6.0, 0.5)


def test_reward_weights_by_name() -> None:
    assert default_config().weights.as_dict() == {
        "goal": 10.0,
        "ball_progress": 1.0,
        "out_of_play": 1.0,
        "pass": 10.0,
        "turnover": 5.0,
        "pass_progress": 1.0,
        "ball_distance": 0.5,
        "time": -0.001,
    }
    assert REWARD_TERMS == {
        "throw_in": ("pass", "turnover", "pass_progress", "ball_distance", "time"),
        "open_play": ("goal", "ball_progress", "out_of_play", "ball_distance", "time"),
    }
    assert set(TERMS) == {name for names in REWARD_TERMS.values() for name in names}


def test_throw_in_start_ranges_and_limits_by_value() -> None:
    p = default_config().throw_in
    assert (p.ball_x_m, p.ball_inset_m, p.kicker_distance_m) == ((-3.5, 3.5), 0.0, (0.119, 0.189))
    assert (p.rotation_deg, p.receiver_distance_m) == ((90.0, 180.0), (1.5, 3.0))
    assert (p.defender_distance_m, p.spread_deg) == ((0.6, 2.5), 75.0)
    limits = {k: v[:2] for k, v in S.ThrowInParams.LIMITS.items()}
    assert limits == {
        "ball_x_m": (-6.0, 6.0),
        "ball_inset_m": (0.0, 1.0),
        "kicker_distance_m": (0.111, 1.0),
        "rotation_deg": (0.0, 180.0),
        "receiver_distance_m": (0.3, 6.0),
        "defender_distance_m": (0.5, 6.0),
        "spread_deg": (0.0, 90.0),
    }


def test_overrides_nest_and_the_config_is_frozen() -> None:
    c = soccer_config("open_play", n_blue=2, reward_goal_weight=3.0, rotation_deg=120.0)
    assert c.n_blue == 2 and c.n_yellow == 6 and c.weights.goal == 3.0
    assert c.throw_in.rotation_deg == 120.0 and c.max_frames == 1800
    again = soccer_config(base=c, max_frames=50)
    assert again.weights.goal == 3.0 and again.max_frames == 50 and again.n_blue == 2
    with pytest.raises(dataclasses.FrozenInstanceError):
        c.max_frames = 5  # type: ignore[misc]
    e = parallel_env(config=again)
    assert e.max_frames == 50 and e.weights["goal"] == 3.0 and e.scenario == "open_play"
    with pytest.raises(TypeError, match="bogus"):
        soccer_config("throw_in", bogus=1)


@pytest.mark.parametrize(
    ("keyword", "value", "range_"),
    [
        ("rotation_deg", 1000, "[0.0, 180.0]"),
        ("rotation_deg", -500, "[0.0, 180.0]"),
        ("rotation_deg", (90.0, 1000.0), "[0.0, 180.0]"),
        ("kicker_distance_m", 0, "[0.111, 1.0]"),
        ("kicker_distance_m", (0.0, 0.15), "[0.111, 1.0]"),
        ("ball_x_m", 100, "[-6.0, 6.0]"),
        ("ball_x_m", 5.0, "[-4.5, 4.5]"),  # inside the limit, beyond this field's ends
        ("ball_inset_m", -0.5, "[0.0, 1.0]"),
        ("receiver_distance_m", 0.1, "[0.3, 6.0]"),
        ("defender_distance_m", (0.6, 50.0), "[0.5, 6.0]"),
        ("kickoff_jitter_m", 3.0, "[0.0, 1.0]"),
        ("kickoff_yaw_jitter_rad", 7.0, "[0.0, 3.14"),
    ],
)
def test_a_start_that_cannot_happen_is_refused(keyword, value, range_) -> None:
    for build in (
        lambda: parallel_env("throw_in", **{keyword: value}),
        lambda: SoccerVectorEnv("throw_in", 1, **{keyword: value}),
    ):
        with pytest.raises(ValueError) as err:
            build()
        message = str(err.value)
        assert keyword in message and repr(value) in message and range_ in message, message


def test_old_messages_still_hold() -> None:
    with pytest.raises(ValueError, match="defender_distance_m must keep >= 0.5 m"):
        parallel_env("throw_in", defender_distance_m=(0.2, 1.0))
    with pytest.raises(ValueError, match=r"spread_deg must be in \(0, 90\]"):
        parallel_env("throw_in", spread_deg=120.0)
    with pytest.raises(ValueError, match="low <= high"):
        parallel_env("throw_in", rotation_deg=(170.0, 100.0))
    with pytest.raises(ValueError, match="receive_radius_m must be a finite number >= 0"):
        parallel_env("throw_in", receive_radius_m=-1)
    with pytest.raises(ValueError, match="max_frames must be >= 1"):
        parallel_env("throw_in", max_frames=0)


def test_terms_are_weighted_by_name() -> None:
    """Doubling one weight doubles that term exactly and leaves the others."""

    def run(**weights) -> list[dict]:
        e = parallel_env("throw_in", n_blue=2, n_yellow=1, max_frames=40, **weights)
        e.reset(seed=3)
        rng = np.random.default_rng(0)
        out = []
        while e.agents:
            step = e.step({a: rng.uniform(-1, 1, 6).astype(np.float32) for a in e.agents})
            out.append(step[4]["blue_0"])
        return out

    base, double = run(), run(reward_pass_progress_weight=2.0, reward_ball_distance_weight=1.0)
    assert len(base) == len(double) > 5
    assert any(info["reward_pass_progress"] != 0 for info in base)
    for a, b in zip(base, double, strict=True):
        assert b["reward_pass_progress"] == 2.0 * a["reward_pass_progress"]
        assert b["reward_ball_distance"] == 2.0 * a["reward_ball_distance"]
        assert b["reward_time"] == a["reward_time"] == -0.001


def test_bad_actions_name_the_agent() -> None:
    e = parallel_env("open_play", n_blue=2, n_yellow=2)
    e.reset(seed=0)
    zeros = {a: np.zeros(6, np.float32) for a in e.agents}
    with pytest.raises(TypeError, match="dict"):
        e.step([np.zeros(6)] * 4)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="yellow_0"):
        e.step({**zeros, "yellow_0": np.zeros(4)})
    with pytest.raises(ValueError, match="blue_1"):
        e.step({**zeros, "blue_1": "fast"})
    with pytest.raises(ValueError, match="blue_0"):
        e.step({**zeros, "blue_0": None})
    e.step(zeros)  # nothing was stepped by the refused calls
    assert e.core.frame[0] == 1 and math.isfinite(e.core.t[0])
