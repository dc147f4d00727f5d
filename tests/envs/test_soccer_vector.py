"""SoccerVectorEnv: field i of K equals the one-field SSLSoccerEnv seeded for field i,
vector-env conventions, seeding, errors, and a 6v6 random run."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from envs.core import RandomizationConfig, SimConfig
from envs.field_config import FieldConfig
from envs.ssl_soccer_v0 import REWARD_TERMS, SSLSoccerEnv, parallel_env
from envs.views.soccer import SoccerVectorEnv
from envs.vision import VisionConfig
from firmware_model.config import GeometryConfig, radio_preset

FIELD = FieldConfig()
HL, HW = FIELD.half_length_m, FIELD.half_width_m
FRONT = GeometryConfig().front_distance_m
R_BALL = 0.0215
EXACT = SimConfig(vision=VisionConfig.noiseless(), radio=radio_preset("ideal"))
KICK = np.array([0, 0, 0, 0.5, -1, -1], dtype=np.float32)


def _check_terms(v: SoccerVectorEnv, reward: np.ndarray, infos: dict) -> None:
    names = REWARD_TERMS[v.scenario]
    keys = sorted(k[len("reward_") :] for k in infos if k.startswith("reward_"))
    assert keys == sorted(names)
    total = sum(infos[f"reward_{name}"] for name in names)
    np.testing.assert_array_equal(reward, total)
    assert np.all(np.isfinite(reward))


def _chase(obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Random actions, the velocity towards the ball (so that robots touch it)."""
    acts = rng.uniform(-1, 1, (obs.shape[0], 6)).astype(np.float32)
    to_ball = obs[:, 7:9] * 4.5
    acts[:, 0:2] = np.clip(3.0 * to_ball, -1, 1)
    acts[:, 2] = np.clip(np.arctan2(to_ball[:, 1], to_ball[:, 0]), -1, 1)
    return acts


def _compare(
    scenario: str,
    n_fields: int,
    frames: int,
    plan: dict,
    seed: int = 10,
    sim_config: SimConfig = EXACT,
    **kwargs,
) -> dict[str, set]:
    """Step SoccerVectorEnv and one SSLSoccerEnv (its K=1 view) per field (seeded seed + i)
    side by side with the same actions; assert equal observations, rewards, terminations,
    truncations and every info key; return what happened (restarts, outcomes, touches,
    resets).

    ``plan[frame]``: ``(field, ball_xy, ball_velocity, robots, hold)`` placements before
    that frame's step; ``hold``: ``(agent, action, frames)`` forced on that field.
    """
    v = SoccerVectorEnv(scenario, n_fields, sim_config=sim_config, **kwargs)
    singles = [parallel_env(scenario, sim_config=sim_config, **kwargs) for _ in range(n_fields)]
    m = v.n_agents
    agents = v.possible_agents
    obs, infos = v.reset(seed=seed)
    assert obs.shape == (v.num_envs, v.single_observation_space.shape[0])
    for i, s in enumerate(singles):
        s_obs, s_infos = s.reset(seed=seed + i)
        for a, name in enumerate(agents):
            np.testing.assert_array_equal(obs[i * m + a], s_obs[name])
            for key, value in s_infos[name].items():
                assert infos[key][i * m + a] == value, key
    rng = np.random.default_rng(seed)
    seen: dict[str, set] = {"restart": set(), "outcome": set(), "touch": set(), "reset": set()}
    holds: list[tuple[int, int, np.ndarray, int]] = []
    for t in range(frames):
        for i, ball, vel, robots, hold in plan.get(t, []):
            v.place_ball(i, ball, vel, robots=robots)
            singles[i].place_ball(ball, vel, robots=robots)
            if hold is not None:
                holds.append((i, agents.index(hold[0]), hold[1], t + hold[2]))
        acts = _chase(obs, rng)
        for i, a, action, until in holds:
            if t < until:
                acts[i * m + a] = action
        obs, reward, term, trunc, infos = v.step(acts)
        _check_terms(v, reward, infos)
        for i, s in enumerate(singles):
            s_obs, s_rew, s_term, s_trunc, s_infos = s.step(
                {name: acts[i * m + a] for a, name in enumerate(agents)}
            )
            for a, name in enumerate(agents):
                j = i * m + a
                where = f"frame {t} field {i} {name}"
                assert reward[j] == s_rew[name], where
                assert term[j] == s_term[name] and trunc[j] == s_trunc[name], where
                for key, value in s_infos[name].items():
                    assert infos[key][j] == value, (where, key, infos[key][j], value)
            info = s_infos[agents[0]]
            seen["restart"].add(info["restart"])
            seen["outcome"].add(info["outcome"])
            if info["last_touch"]:
                seen["touch"].add(info["last_touch"])
            if s_term[agents[0]] or s_trunc[agents[0]]:
                assert infos["_final_obs"][i * m : (i + 1) * m].all()
                for a, name in enumerate(agents):
                    np.testing.assert_array_equal(infos["final_obs"][i * m + a], s_obs[name])
                s_obs, _ = s.reset()
                seen["reset"].add(i)
            for a, name in enumerate(agents):
                np.testing.assert_array_equal(obs[i * m + a], s_obs[name], err_msg=f"{t} {i}")
    return seen


# ---------------------------------------------------------------------------- equivalence


def test_open_play_matches_the_one_field_envs_with_restarts_and_autoreset() -> None:
    """K=3 fields of 2v2: throw-ins (one after a kick), goal kicks, a corner kick, goals
    restarting at kick-off, truncation at max_frames and its autoreset."""
    beside = {1: (1.0, HW - 0.4, math.pi / 2)}  # blue_1 facing the +y touch line
    ball_front = (1.0, HW - 0.4 + FRONT + R_BALL + 0.002)
    corner = {3: (HL - 0.4, -1.5, 0.0)}  # yellow_1 kicking over its own goal line
    plan = {
        5: [
            (0, ball_front, (0.0, 0.0), beside, ("blue_1", KICK, 20)),
            (1, (-2.0, -HW + 0.2), (0.5, -2.0), None, None),
            (2, (HL - 0.3, 0.35), (2.5, 0.0), None, None),
        ],
        60: [(0, (HL - 0.3, 1.5), (3.0, 0.0), None, None)],
        90: [
            (
                1,
                (HL - 0.4 + FRONT + R_BALL + 0.002, -1.5),
                (0.0, 0.0),
                corner,
                ("yellow_1", KICK, 20),
            )
        ],
        200: [(2, (-HL + 0.3, -0.35), (-2.5, 0.0), None, None)],
    }
    seen = _compare(
        "open_play", 3, 300, plan, n_blue=2, n_yellow=2, max_frames=150, goal_mode="kickoff"
    )
    assert {"throw_in", "goal_kick", "corner_kick", "kickoff"} <= seen["restart"]
    assert "max_frames" in seen["outcome"] and seen["reset"] == {0, 1, 2}
    assert {"blue_1", "yellow_1"} <= seen["touch"]


def test_goal_terminates_and_autoresets_as_the_one_field_envs() -> None:
    plan = {3: [(1, (HL - 0.3, 0.35), (2.5, 0.0), None, None)]}
    seen = _compare("open_play", 2, 80, plan, n_blue=2, n_yellow=1, max_frames=60)
    assert "goal" in seen["outcome"] and seen["reset"] == {0, 1}


def test_throw_in_with_scripted_defenders_matches_the_one_field_envs() -> None:
    seen = _compare("throw_in", 3, 200, {}, n_blue=3, n_yellow=2, max_frames=90)
    assert seen["reset"] == {0, 1, 2} and len(seen["outcome"] - {"", "max_frames"}) >= 1


def test_prior_and_driven_team_match_the_one_field_envs() -> None:
    """Blue learns a residual over go_to_ball; yellow is the scripted open-play team."""
    _compare("open_play", 2, 60, {}, n_blue=2, n_yellow=2, controlled=("blue",), prior="go_to_ball")


def test_domain_randomisation_draws_as_the_one_field_envs() -> None:
    """Layout, then randomisation, from each field's generator; again at the autoreset."""
    cfg = dataclasses.replace(EXACT, randomization=RandomizationConfig.typical())
    seen = _compare("open_play", 2, 90, {}, sim_config=cfg, n_blue=2, n_yellow=2, max_frames=40)
    assert seen["reset"] == {0, 1}


# ---------------------------------------------------------------------------- conventions


def test_vector_env_conventions() -> None:
    v = SoccerVectorEnv("open_play", 3, n_blue=2, n_yellow=3, max_frames=20)
    assert v.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    assert v.n_agents == 5 and v.num_envs == 15
    assert v.sub_env_agents[:5] == v.possible_agents and v.field_of.tolist()[4:6] == [0, 1]
    assert v.index(2, "yellow_1") == 13
    single = SSLSoccerEnv("open_play", n_blue=2, n_yellow=3)
    for a in single.possible_agents:
        assert single.observation_space(a).shape == v.single_observation_space.shape
    assert v.single_action_space == spaces.Box(-1, 1, (6,), np.float32)
    assert v.observation_space.shape == (15, v.single_observation_space.shape[0])
    assert v.action_space.shape == (15, 6)
    obs, infos = v.reset(seed=0)
    assert obs.dtype == np.float32 and obs in v.observation_space
    assert all(len(value) == 15 for value in infos.values())
    assert not any(k.startswith("reward_") for k in infos)
    ended = False
    for _ in range(25):
        obs, reward, term, trunc, infos = v.step(v.action_space.sample())
        assert obs.shape == (15, v.single_observation_space.shape[0]) and obs.dtype == np.float32
        assert reward.shape == term.shape == trunc.shape == (15,) and reward.dtype == np.float64
        assert term.dtype == trunc.dtype == bool
        assert all(len(value) == 15 for value in infos.values())
        _check_terms(v, reward, infos)
        if trunc.any():
            ended = True
            assert trunc.all() and infos["_final_obs"].all()
            assert infos["final_obs"][7].shape == v.single_observation_space.shape
            assert infos["outcome"][0] == "max_frames" and infos["frame"][0] == 20
    assert ended and infos["frame"][0] == 5  # the autoreset episode goes on
    v.close()


def test_same_seed_same_run_with_noise() -> None:
    def run(seed: int) -> list[np.ndarray]:
        v = SoccerVectorEnv("open_play", 2, n_blue=2, n_yellow=2)
        obs, _ = v.reset(seed=seed)
        rng = np.random.default_rng(0)
        out = [obs]
        for _ in range(40):
            obs, reward, *_ = v.step(rng.uniform(-1, 1, (v.num_envs, 6)))
            out += [obs, reward]
        return out

    a, b, c = run(3), run(3), run(4)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_action_names_the_field_and_agent(bad) -> None:
    v = SoccerVectorEnv("open_play", 2, n_blue=2, n_yellow=2)
    v.reset(seed=0)
    acts = np.zeros((v.num_envs, 6), dtype=np.float32)
    acts[v.index(1, "yellow_0"), 2] = bad
    with pytest.raises(ValueError, match=r"field 1, agent yellow_0"):
        v.step(acts)
    with pytest.raises(ValueError, match="shape"):
        v.step(np.zeros((3, 6)))


def test_invalid_arguments() -> None:
    with pytest.raises(TypeError, match="backend"):
        SoccerVectorEnv("open_play", 2, backend="python")
    with pytest.raises(TypeError):
        SoccerVectorEnv("open_play", 2, no_such_keyword=1)
    with pytest.raises(ValueError, match="n_fields"):
        SoccerVectorEnv("open_play", 0)
    with pytest.raises(ValueError, match="scenario"):
        SoccerVectorEnv("penalty", 2)
    with pytest.raises(ValueError, match="render"):
        SoccerVectorEnv("open_play", 2, render_mode="rgb_array")
    v = SoccerVectorEnv("open_play", 1, n_blue=1, n_yellow=1)
    with pytest.raises(RuntimeError, match="reset"):
        v.step(np.zeros((2, 6)))


def test_6v6_random_play_is_finite_warning_free_and_walled() -> None:
    v = SoccerVectorEnv("open_play", 2, max_frames=1800)
    assert v.num_envs == 24
    v.reset(seed=0)
    rng = np.random.default_rng(0)
    lim = np.array([FIELD.wall_inner_x_m, FIELD.wall_inner_y_m])
    for _ in range(300):
        obs, reward, term, trunc, infos = v.step(rng.uniform(-1, 1, (v.num_envs, 6)))
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
        ball = v.core.true_state().ball
        assert np.all(np.abs(ball[:, :2]) <= lim)
    assert v.core.warnings() == {}
    assert np.all(np.isfinite(v.core.qpos)) and np.all(np.isfinite(v.core.qvel))
