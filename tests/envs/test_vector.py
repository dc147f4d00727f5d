"""The batched skill envs (envs.views.skill) against their one-field views, field by field."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.core import SimConfig
from envs.views.skill import (
    CirclePassEnv,
    CirclePassVectorEnv,
    DynamicKickEnv,
    DynamicKickVectorEnv,
)
from envs.vision import VisionConfig
from firmware_model.config import radio_preset

QUIET = SimConfig(vision=VisionConfig.noiseless(), radio=radio_preset("ideal"))
PAIRS = {
    "dk": (DynamicKickVectorEnv, DynamicKickEnv, dict(ball_speed=(0.5, 1.5))),
    "cp": (CirclePassVectorEnv, CirclePassEnv, dict(max_episode_seconds=1.5)),
}
IDS = ["RoboDragons/DynamicKick-v0", "RoboDragons/CirclePass-v0"]


def _actions(rng: np.random.Generator, k: int) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, (k, 6)).astype(np.float32)


def _same(vec_value, value) -> None:
    if value is None:
        assert np.isnan(vec_value)
    else:
        assert vec_value == value, (vec_value, value)


@pytest.mark.parametrize(
    "task, prior", [("dk", None), ("dk", "dynamic_kick"), ("cp", None), ("cp", "circle_pass")]
)
def test_field_i_is_the_one_field_env_seeded_i(task, prior):
    vec_type, env_type, kw = PAIRS[task]
    k, seed, frames = 3, 40, 260
    kwargs = dict(sim_config=QUIET, prior=prior, **kw)
    vec = vec_type(k, **kwargs)
    singles = [env_type(**kwargs) for _ in range(k)]
    obs, _ = vec.reset(seed=seed)
    ref = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    np.testing.assert_array_equal(obs, np.stack(ref))
    rng = np.random.default_rng(0)
    ended = np.zeros(k, dtype=int)
    for _ in range(frames):
        acts = _actions(rng, k) * (0.1 if prior else 1.0)
        obs, reward, term, trunc, infos = vec.step(acts)
        for i, env in enumerate(singles):
            o, r, te, tr, info = env.step(acts[i])
            assert (te, tr, r) == (term[i], trunc[i], reward[i])
            for key, value in info.items():
                _same(infos[key][i], value)
            if te or tr:
                ended[i] += 1
                assert infos["_final_obs"][i]
                np.testing.assert_array_equal(infos["final_obs"][i], o)
                o, _ = env.reset()
            np.testing.assert_array_equal(obs[i], o)
    assert ended.min() >= 1


@pytest.mark.parametrize("env_id", IDS)
def test_make_vec_and_spaces(env_id):
    vec = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point")
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    obs, info = vec.reset(seed=1)
    assert obs.shape == (4, gym.make(env_id).observation_space.shape[0])
    assert obs in vec.observation_space and vec.single_action_space.shape == (6,)
    assert vec.action_space == gym.vector.utils.batch_space(vec.single_action_space, 4)
    obs, reward, term, trunc, infos = vec.step(vec.action_space.sample())
    assert obs.dtype == np.float32 and reward.shape == (4,) and term.dtype == bool
    assert obs in vec.observation_space
    terms = sum(infos[k] for k in infos if k.startswith("reward_"))
    np.testing.assert_array_equal(reward, terms)
    again = gym.make_vec(env_id, num_envs=4, vectorization_mode="vector_entry_point")
    np.testing.assert_array_equal(again.reset(seed=1)[0], vec.reset(seed=1)[0])
    vec.close()


@pytest.mark.parametrize("vec_type", [DynamicKickVectorEnv, CirclePassVectorEnv])
def test_same_seed_same_run_with_noise(vec_type):
    runs = []
    for _ in range(2):
        vec = vec_type(3)
        out = [vec.reset(seed=7)[0]]
        rng = np.random.default_rng(3)
        for _ in range(60):
            out.append(vec.step(_actions(rng, 3))[0])
        runs.append(np.stack(out))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_bad_actions_and_arguments():
    vec = DynamicKickVectorEnv(2)
    with pytest.raises(RuntimeError, match="reset"):
        vec.step(np.zeros((2, 6)))
    vec.reset(seed=0)
    bad = np.zeros((2, 6))
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="field 1"):
        vec.step(bad)
    with pytest.raises(ValueError, match="shape"):
        vec.step(np.zeros((3, 6)))
    with pytest.raises(ValueError, match="prior"):
        DynamicKickVectorEnv(2, prior="no_such_prior")
    with pytest.raises(ValueError, match="prior"):
        DynamicKickVectorEnv(2, prior=lambda world, row: None)  # one object for two fields
    with pytest.raises(ValueError, match="ball_speed"):
        DynamicKickVectorEnv(2, ball_speed=(2.0, 1.0))
    with pytest.raises(ValueError, match="rotation_deg"):
        CirclePassVectorEnv(2, rotation_deg=1000)
    with pytest.raises(TypeError, match="ball_sped"):
        DynamicKickVectorEnv(2, ball_sped=1.0)
    with pytest.raises(ValueError, match="render"):
        CirclePassVectorEnv(2, render_mode="rgb_array")
