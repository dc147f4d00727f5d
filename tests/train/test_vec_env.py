"""SB3's VecEnv over the batched DynamicKick-v0."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecMonitor

from envs.views.skill import CirclePassVectorEnv, DynamicKickVectorEnv
from train.vec_env import BatchedVecEnv


def test_episodes_end_with_sb3_conventions():
    vec = BatchedVecEnv(DynamicKickVectorEnv(3, max_episode_seconds=0.25))  # 15 frames
    vec.seed(11)
    obs = vec.reset()
    assert obs.shape == (3, vec.observation_space.shape[0])
    ends = 0
    for frame in range(40):
        obs, reward, done, infos = vec.step(np.zeros((3, 6), np.float32))
        assert reward.dtype == np.float32 and done.shape == (3,)
        for i in np.flatnonzero(done):
            ends += 1
            info = infos[i]
            assert info["terminal_observation"].shape == obs[i].shape
            assert not np.array_equal(info["terminal_observation"], obs[i])  # obs: new episode
            assert info["TimeLimit.truncated"] == (not info["kicked"] and frame + 1 >= 15)
            assert {"reward_approach", "success", "time_s"} <= set(info)
        assert all(not info or "terminal_observation" in info for info in infos)
    assert ends >= 6
    every = BatchedVecEnv(DynamicKickVectorEnv(2), info_keys=("time_s",))
    every.reset()
    _, _, _, infos = every.step(np.zeros((2, 6), np.float32))
    assert [info["time_s"] for info in infos] == [1 / 60, 1 / 60]
    with pytest.raises(AttributeError, match="share one core"):
        vec.set_attr("max_frames", 3)
    assert vec.get_attr("max_frames") == [15, 15, 15]
    vec.close()


def test_reseeding_repeats_the_run():
    vec = BatchedVecEnv(DynamicKickVectorEnv(2))
    runs = []
    for _ in range(2):
        vec.seed(5)
        out = [vec.reset()]
        for _ in range(10):
            out.append(vec.step(np.full((2, 6), 0.3, np.float32))[0])
        runs.append(np.stack(out))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_ppo_learns_on_it():
    vec = VecMonitor(BatchedVecEnv(DynamicKickVectorEnv(8, max_episode_seconds=0.5)))
    model = PPO("MlpPolicy", vec, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=8 * 32 * 2)
    assert model.num_timesteps >= 512
    assert len(model.ep_info_buffer) > 0  # VecMonitor saw whole episodes end


def test_circle_pass_on_many_fields_under_sb3():
    vec = BatchedVecEnv(CirclePassVectorEnv(4, max_episode_seconds=0.5), info_keys=("kicked",))
    vec.seed(3)
    obs = vec.reset()
    ends = 0
    for _ in range(45):
        obs, reward, done, infos = vec.step(np.zeros((4, 6), np.float32))
        assert [set(i) >= {"kicked"} for i in infos] == [True] * 4
        for i in np.flatnonzero(done):
            ends += 1
            assert infos[i]["TimeLimit.truncated"] and not infos[i]["success"]
            assert {"reward_distance", "moving_distance_mm", "pass_error_rad"} <= set(infos[i])
    assert ends == 4  # every field truncated once at 30 frames (nothing kicks)
    vec.close()
