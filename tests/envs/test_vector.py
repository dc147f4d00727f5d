"""The batched DynamicKick-v0 (envs.vector) against the scalar env, field by field."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the ids)
from envs.core import SimConfig
from envs.skills import DynamicKickEnv
from envs.vector import DynamicKickVectorEnv
from envs.vision import VisionConfig
from firmware_model.config import radio_preset
from tests.native import require_frame_library

require_frame_library()

QUIET = SimConfig(vision=VisionConfig.noiseless(), radio=radio_preset("ideal"))
INFO_KEYS = (
    "reward_approach",
    "reward_face",
    "reward_kick",
    "reward_success",
    "reward_time",
    "success",
    "kicked",
    "time_s",
    "kick_speed_m_s",
    "robot_distance_m",
)


def _actions(rng: np.random.Generator, k: int) -> np.ndarray:
    return rng.uniform(-1.0, 1.0, (k, 6)).astype(np.float32)


@pytest.mark.parametrize("prior", [None, "dynamic_kick"])
def test_fields_are_the_scalar_env_when_nothing_is_random(prior):
    k, seed, frames = 3, 40, 330  # > max_frames (240): every field resets at least once
    kwargs = dict(sim_config=QUIET, prior=prior, ball_speed=(0.5, 1.5))
    vec = DynamicKickVectorEnv(k, **kwargs)
    scalars = [DynamicKickEnv(**kwargs) for _ in range(k)]
    obs, _ = vec.reset(seed=seed)
    ref = [env.reset(seed=seed + i)[0] for i, env in enumerate(scalars)]
    np.testing.assert_array_equal(obs, np.stack(ref))
    rng = np.random.default_rng(0)
    ended = np.zeros(k, dtype=int)
    kicked = 0
    for _ in range(frames):
        acts = _actions(rng, k) * (0.1 if prior else 1.0)  # a small residual on the prior
        obs, reward, term, trunc, infos = vec.step(acts)
        for i, env in enumerate(scalars):
            o, r, te, tr, info = env.step(acts[i])
            assert (te, tr) == (term[i], trunc[i])
            np.testing.assert_allclose(reward[i], r, rtol=1e-9, atol=1e-12)
            for key in INFO_KEYS:
                np.testing.assert_allclose(infos[key][i], info[key], rtol=1e-9, atol=1e-12)
            if info["kick_direction_error_rad"] is None:
                assert np.isnan(infos["kick_direction_error_rad"][i])
            else:
                assert infos["kick_direction_error_rad"][i] == pytest.approx(
                    info["kick_direction_error_rad"], rel=1e-9, abs=1e-12
                )
            kicked += bool(info["kicked"])
            if te or tr:
                ended[i] += 1
                assert infos["_final_obs"][i]
                np.testing.assert_allclose(infos["final_obs"][i], o, rtol=1e-6, atol=1e-7)
                o, _ = env.reset()
            np.testing.assert_allclose(obs[i], o, rtol=1e-6, atol=1e-7)
    assert ended.min() >= 1
    assert kicked >= (2 if prior else 0)  # the classical kick scores kicks


def test_make_vec_and_spaces():
    vec = gym.make_vec(
        "RoboDragons/DynamicKick-v0", num_envs=4, vectorization_mode="vector_entry_point"
    )
    obs, info = vec.reset(seed=1)
    assert obs.shape == (4, DynamicKickEnv().observation_space.shape[0])
    assert vec.single_action_space.shape == (6,)
    obs, reward, term, trunc, infos = vec.step(vec.action_space.sample())
    assert obs.dtype == np.float32 and reward.shape == (4,) and term.dtype == bool
    terms = sum(infos[k] for k in infos if k.startswith("reward_"))
    np.testing.assert_allclose(reward, terms)
    vec.close()


def test_same_seed_same_run_with_noise():
    runs = []
    for _ in range(2):
        vec = DynamicKickVectorEnv(3)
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
    with pytest.raises(ValueError, match="ball_speed"):
        DynamicKickVectorEnv(2, ball_speed=(2.0, 1.0))
