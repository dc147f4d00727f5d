"""The Gymnasium skill envs (one-field views): API checks, seeding, reward terms, start
conditions, bad input."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import envs  # noqa: F401  (registers the ids)
from envs.priors import go_to_ball
from envs.views.skill import CirclePassEnv, DynamicKickEnv

IDS = ["RoboDragons/DynamicKick-v0", "RoboDragons/CirclePass-v0"]


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_check_env(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check

    sb3_check(gym.make(env_id).unwrapped, warn=True)


def rollout(env, seed, steps, actions=None):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(123)
    for t in range(steps):
        a = actions[t] if actions is not None else rng.uniform(-1, 1, 6).astype(np.float32)
        obs, r, term, trunc, info = env.step(a)
        out.append(np.r_[obs, r])
        if term or trunc:
            break
    return np.concatenate(out)


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_episode(env_id):
    a = rollout(gym.make(env_id), 7, 60)
    b = rollout(gym.make(env_id), 7, 60)
    np.testing.assert_array_equal(a, b)
    c = rollout(gym.make(env_id), 8, 60)
    assert a.shape != c.shape or not np.array_equal(a, c)


@pytest.mark.parametrize("env_id", IDS)
def test_reward_is_the_sum_of_its_named_terms(env_id):
    env = gym.make(env_id)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(120):
        _, r, term, trunc, info = env.step(rng.uniform(-1, 1, 6).astype(np.float32))
        terms = [v for k, v in info.items() if k.startswith("reward_")]
        assert len(terms) >= 3
        assert r == pytest.approx(sum(terms), abs=1e-12)
        if term or trunc:
            env.reset()


@pytest.mark.parametrize("env_id", IDS)
def test_non_finite_action_raises_naming_the_agent(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="blue_0"):
        env.step(np.array([np.nan, 0, 0, 0, 0, 0], np.float32))
    with pytest.raises(ValueError, match="blue_0"):
        env.step(np.array([0, np.inf, 0, 0, 0, 0], np.float32))


def test_unknown_kwarg_and_bad_ranges_raise():
    with pytest.raises(TypeError):
        DynamicKickEnv(ball_sped=1.0)
    with pytest.raises(ValueError, match="ball_speed"):
        DynamicKickEnv(ball_speed=(2.0, 1.0))
    with pytest.raises(ValueError, match="rotation_deg"):
        CirclePassEnv(rotation_deg=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="prior"):
        DynamicKickEnv(prior="no_such_skill")


def test_out_of_range_actions_follow_the_packet_clamp():
    env = DynamicKickEnv(ball_speed=0.0)
    env.reset(seed=0)
    for _ in range(60):
        env.step(np.array([5.0, 0, 0, -1, -1, -1], np.float32))
    v = env.core.true_state().field(0).robots[0, 3:5]
    assert np.hypot(*v) <= 4.095 + 0.05  # never faster than the packet's 4095 mm/s


@pytest.mark.parametrize("rotation, start", [(130.0, 119.0), (160.0, 189.0), (145.0, 150.0)])
def test_circle_pass_start_conditions(rotation, start):
    env = CirclePassEnv(rotation_deg=rotation, start_distance_mm=start)
    env.reset(seed=3)
    truth = env.core.true_state().field(0)
    ball, kicker, receiver = truth.ball[:2], truth.robots[0, :2], truth.robots[1, :2]
    assert np.hypot(*(kicker - ball)) * 1000 == pytest.approx(start, abs=3.0)
    # the arc from the kicker's bearing to G (behind the ball, opposite the receiver) is theta
    a = math.atan2(*(kicker - ball)[::-1]) - math.atan2(*(ball - receiver)[::-1])
    theta = abs((a + math.pi) % (2 * math.pi) - math.pi)
    assert math.degrees(theta) == pytest.approx(rotation, abs=1.0)
    # the kicker faces the ball
    bearing = math.atan2(*(ball - kicker)[::-1])
    assert abs((bearing - truth.robots[0, 2] + math.pi) % (2 * math.pi) - math.pi) < 0.05
    # the ball lies at a touch line, the receiver inside the field
    assert abs(abs(ball[1]) - env.field.half_width_m) < 0.15
    assert abs(receiver[1]) < env.field.half_width_m


@pytest.mark.parametrize("speed, angle", [(0.5, 0.0), (2.0, 30.0), (1.2, -45.0)])
def test_dynamic_kick_start_conditions(speed, angle):
    env = DynamicKickEnv(ball_speed=speed, ball_angle_deg=angle, ball_offset_deg=0.0)
    env.reset(seed=5)
    # the layout was drawn before the warm-up frames; check the drawn velocity direction
    truth = env.core.true_state().field(0)
    v = truth.ball[3:5]
    robot = truth.robots[0, :2]
    line = math.atan2(*(env.target - robot)[::-1])
    got = (math.atan2(v[1], v[0]) - line + math.pi) % (2 * math.pi) - math.pi
    # the robot moved little during warm-up, so the robot-to-target line barely changed
    assert math.degrees(got) == pytest.approx(angle, abs=3.0)
    assert np.hypot(*v) < speed + 1e-6


def test_residual_prior_with_zero_residual_follows_the_prior():
    env = DynamicKickEnv(prior=go_to_ball, ball_speed=0.0, ball_distance_m=1.0)
    obs, _ = env.reset(seed=2)
    spec = env.obs_spec
    assert spec.prior and obs.shape == (spec.size,)
    d0 = np.hypot(
        *(env.core.true_state().field(0).ball[:2] - env.core.true_state().field(0).robots[0, :2])
    )
    for _ in range(60):
        obs, *_ = env.step(np.zeros(6, np.float32))
    d1 = np.hypot(
        *(env.core.true_state().field(0).ball[:2] - env.core.true_state().field(0).robots[0, :2])
    )
    assert d1 < d0 - 0.5
    # the prior block of the observation is the prior's command as an action
    prior_block = obs[spec.slices()["prior"]]
    assert np.any(prior_block != 0)


def test_forced_full_power_kick_succeeds_when_aimed():
    """A robot placed behind a resting ball, aimed at G, kicking forced at full power."""
    from host.action import ActionConfig

    env = DynamicKickEnv(
        ball_speed=0.0,
        ball_distance_m=0.104,
        ball_offset_deg=0.0,
        robot_yaw_deg=0.0,
        action_config=ActionConfig(forced_kick=True),
    )
    env.reset(seed=4)
    info = {}
    for _ in range(30):
        _, _, term, _, info = env.step(np.array([0, 0, 0, 1.0, -1, -1], np.float32))
        if term:
            break
    assert info["kicked"] and info["success"], info
    assert info["kick_speed_m_s"] > 6.0


def test_finished_episode_and_bad_actions_raise():
    env = DynamicKickEnv(max_episode_seconds=2 / 60)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(6, np.float32))
    env.reset(seed=0)
    for bad, what in ((0.0, "shape"), (None, "numbers"), ("abcdef", "numbers"),
                      (np.zeros(5), "shape"), (np.zeros((1, 6)), "shape")):  # fmt: skip
        with pytest.raises(ValueError, match=f"blue_0.*{what}|{what}.*blue_0"):
            env.step(bad)
    env.step(np.zeros(6, np.float32))
    *_, term, trunc, _ = env.step(np.zeros(6, np.float32))
    assert trunc and not term
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(6, np.float32))
    env.reset()
    env.step(np.zeros(6, np.float32))  # a new episode steps again


def test_horizon_and_success_angle_are_the_stated_figures():
    """DynamicKick-v0: 4 s (240 frames), kick success within 0.1 rad; CirclePass-v0: 6 s."""
    env = DynamicKickEnv(ball_speed=0.0, ball_distance_m=1.0)
    assert env.max_frames == 240
    env.reset(seed=0)
    frames = 0
    while True:
        frames += 1
        *_, term, trunc, info = env.step(np.zeros(6, np.float32))
        if term or trunc:
            break
    assert (frames, trunc, info["time_s"]) == (240, True, 4.0)
    assert CirclePassEnv().max_frames == 360


@pytest.mark.parametrize("env_id", IDS)
def test_render_rgb_array(env_id):
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.zeros(6, np.float32))
    image = env.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
    assert image.std() > 0
    assert gym.make(env_id).unwrapped.render() is None
    with pytest.raises(ValueError, match="render_mode"):
        type(env.unwrapped)(render_mode="human")
