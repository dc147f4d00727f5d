"""ssl_soccer_v0: PettingZoo API, seeding, rewards, referee, scripted drivers, priors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test

from envs import scenarios as S
from envs.core import SimConfig
from envs.field_config import FieldConfig
from envs.priors import stand_still
from envs.ssl_soccer_v0 import REWARD_TERMS, SSLSoccerEnv, env, parallel_env
from envs.tasks import referee as R
from envs.vision import VisionConfig
from firmware_model.config import GeometryConfig
from host.observation import ObservationSpec, build_observations
from host.world_state import BLUE

FIELD = FieldConfig()
HL, HW = FIELD.half_length_m, FIELD.half_width_m
GEOMETRY = GeometryConfig()
R_ROBOT = GEOMETRY.radius_m
R_BALL = 0.0215
ZERO = np.zeros(6, dtype=np.float32)
ZERO_SUM = {"goal", "ball_progress", "out_of_play", "pass", "turnover", "pass_progress"}


def _zeros(e: SSLSoccerEnv) -> dict[str, np.ndarray]:
    return {a: ZERO for a in e.agents}


def _check_terms(e: SSLSoccerEnv, rewards: dict, infos: dict) -> None:
    """Reward == sum of the named terms, for every agent; exactly the scenario's terms."""
    names = REWARD_TERMS[e.scenario]
    for agent, reward in rewards.items():
        info = infos[agent]
        terms = {k[len("reward_") :]: v for k, v in info.items() if k.startswith("reward_")}
        assert set(terms) == set(names), (agent, sorted(terms))
        assert reward == pytest.approx(sum(terms.values()), abs=1e-12)
        assert all(math.isfinite(v) for v in terms.values())


def _run(e: SSLSoccerEnv, actions_fn, frames: int, check: bool = True) -> list[tuple]:
    """Step until the episode ends or ``frames``; return (obs, rew, term, trunc, info)."""
    out = []
    for _ in range(frames):
        if not e.agents:
            break
        step = e.step(actions_fn(e))
        if check:
            _check_terms(e, step[1], step[4])
        out.append(step)
    return out


def _truth(e: SSLSoccerEnv):
    return e.core.true_state().field(0)


# ---------------------------------------------------------------------------- PettingZoo API


def test_parallel_api_throw_in_2v2() -> None:
    e = parallel_env("throw_in", n_blue=2, n_yellow=2, controlled=("blue", "yellow"), max_frames=60)
    parallel_api_test(e, num_cycles=80)


def test_parallel_api_open_play_3v3() -> None:
    parallel_api_test(parallel_env("open_play", n_blue=3, n_yellow=3, max_frames=60), 80)


@pytest.mark.parametrize("scenario", ["throw_in", "open_play"])
def test_parallel_seed_test(scenario) -> None:
    parallel_seed_test(
        lambda: parallel_env(scenario, n_blue=2, n_yellow=2, max_frames=40), num_cycles=40
    )


def test_aec_env_api() -> None:
    aec = env("throw_in", n_blue=2, n_yellow=1, max_frames=30)
    assert aec.metadata["is_parallelizable"]
    api_test(aec, num_cycles=40)


def test_metadata_agents_and_cached_spaces() -> None:
    e = parallel_env("throw_in")  # defaults: 3v2, blue under learning
    assert e.metadata["name"] == "ssl_soccer_v0"
    assert e.metadata["render_modes"] == ["rgb_array"]
    assert e.metadata["render_fps"] == 60 and e.metadata["is_parallelizable"]
    assert e.possible_agents == ["blue_0", "blue_1", "blue_2"]
    assert e.agents == []
    obs, infos = e.reset(seed=0)
    assert e.agents == e.possible_agents and set(obs) == set(infos) == set(e.agents)
    spec = ObservationSpec(n_team=2, n_opp=2, half_length_m=HL, half_width_m=HW)
    for a in e.agents:
        assert e.action_space(a) is e.action_space(a)
        assert e.observation_space(a) is e.observation_space(a)
        box = e.action_space(a)
        assert box.shape == (6,) and box.dtype == np.float32
        assert np.all(box.low == -1) and np.all(box.high == 1)
        assert e.observation_space(a).shape == (spec.size,)
        assert obs[a].dtype == np.float32 and obs[a] in e.observation_space(a)
    both = parallel_env("open_play", n_blue=2, n_yellow=3)
    assert both.possible_agents == ["blue_0", "blue_1", "yellow_0", "yellow_1", "yellow_2"]
    sizes = {a: both.observation_space(a).shape[0] for a in both.possible_agents}
    assert sizes["blue_0"] == ObservationSpec(1, 3).size
    assert sizes["yellow_0"] == ObservationSpec(2, 2).size


def test_observations_come_from_the_tracker() -> None:
    e = parallel_env("open_play", n_blue=2, n_yellow=2)
    e.reset(seed=3)
    obs = _run(e, _zeros, 20)[-1][0]
    spec = ObservationSpec(1, 2, half_length_m=HL, half_width_m=HW)
    targets = np.array([[HL, 0.0]])
    tracked = build_observations(e.core.world_state().field(0), np.array([0]), spec, targets)[0]
    truth = build_observations(_truth(e), np.array([0]), spec, targets)[0]
    np.testing.assert_array_equal(obs["blue_0"], tracked)
    assert not np.array_equal(obs["blue_0"], truth)  # vision noise and latency


# ---------------------------------------------------------------------------- seeding


def test_same_seed_same_episode_and_reseeding() -> None:
    def episode(seed: int) -> list[tuple]:
        e = parallel_env("throw_in", max_frames=120)  # scripted yellow defenders
        first = e.reset(seed=seed)[0]
        rng = np.random.default_rng(7)
        steps = _run(
            e, lambda env_: {a: rng.uniform(-1, 1, 6).astype(np.float32) for a in env_.agents}, 120
        )
        return [first, *steps]

    a, b = episode(11), episode(11)
    assert len(a) == len(b) > 1
    for agent in a[0]:
        np.testing.assert_array_equal(a[0][agent], b[0][agent])
    for x, y in zip(a[1:], b[1:], strict=True):
        for part_x, part_y in zip(x, y, strict=True):
            assert part_x.keys() == part_y.keys()
            for k in part_x:
                if isinstance(part_x[k], np.ndarray):
                    np.testing.assert_array_equal(part_x[k], part_y[k])
                else:
                    assert part_x[k] == part_y[k]
    other = episode(12)
    assert not np.array_equal(a[0]["blue_0"], other[0]["blue_0"])
    e = parallel_env("open_play", n_blue=2, n_yellow=2)
    first = e.reset(seed=5)[0]
    _run(e, _zeros, 5)
    again = e.reset(seed=5)[0]
    for agent in first:
        np.testing.assert_array_equal(first[agent], again[agent])


# ---------------------------------------------------------------------------- errors


def test_unknown_and_invalid_kwargs_raise() -> None:
    with pytest.raises(TypeError, match="bogus_option"):
        parallel_env("throw_in", bogus_option=1)
    with pytest.raises(TypeError, match="bogus_option"):
        env("open_play", bogus_option=1)
    with pytest.raises(ValueError, match="scenario"):
        parallel_env("penalty_shootout")
    with pytest.raises(ValueError, match="controlled"):
        parallel_env("open_play", controlled=("red",))
    with pytest.raises(ValueError, match="n_blue"):
        parallel_env("throw_in", n_blue=1)
    with pytest.raises(ValueError, match="goal_mode"):
        parallel_env("open_play", goal_mode="golden_goal")
    with pytest.raises(ValueError, match="reward_goal_weight"):
        parallel_env("open_play", reward_goal_weight=float("nan"))
    with pytest.raises(ValueError, match="defender_distance_m"):
        parallel_env("throw_in", defender_distance_m=(0.2, 1.0))
    with pytest.raises(ValueError, match="render_mode"):
        parallel_env("throw_in", render_mode="human")
    with pytest.raises(ValueError, match="blue_0"):  # an agent cannot also be driven
        parallel_env("throw_in", drivers={"blue_0": S.Receiver()})
    with pytest.raises(ValueError, match="yellow_7"):
        parallel_env("throw_in", drivers={"yellow_7": S.Receiver()})


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_action_names_the_agent(bad) -> None:
    e = parallel_env("open_play", n_blue=2, n_yellow=2)
    e.reset(seed=0)
    actions = _zeros(e)
    actions["yellow_1"] = np.array([0, bad, 0, 0, 0, 0], dtype=np.float32)
    with pytest.raises(ValueError, match="yellow_1"):
        e.step(actions)


def test_actions_must_match_the_live_agents() -> None:
    e = parallel_env("throw_in", n_blue=2, n_yellow=1, max_frames=3)
    e.reset(seed=0)
    with pytest.raises(ValueError, match="yellow_0"):  # driven, not an agent
        e.step({**_zeros(e), "yellow_0": ZERO})
    with pytest.raises(ValueError, match="blue_1"):
        e.step({"blue_0": ZERO})
    # out-of-range values follow the packet's clamp, they are not an error
    e.step({a: np.full(6, 5.0, dtype=np.float32) for a in e.agents})
    _run(e, _zeros, 5)
    assert e.agents == []
    with pytest.raises(RuntimeError, match="reset"):
        e.step({})


# ---------------------------------------------------------------------------- rewards


@pytest.mark.parametrize(
    ("scenario", "kwargs"),
    [
        ("throw_in", {"controlled": ("blue", "yellow"), "n_blue": 3, "n_yellow": 3}),
        ("open_play", {"n_blue": 3, "n_yellow": 3}),
    ],
)
def test_reward_is_the_sum_of_named_terms_and_zero_sum(scenario, kwargs) -> None:
    e = parallel_env(scenario, max_frames=150, **kwargs)
    rng = np.random.default_rng(1)
    for seed in (0, 1):
        e.reset(seed=seed)
        steps = _run(
            e, lambda env_: {a: rng.uniform(-1, 1, 6).astype(np.float32) for a in env_.agents}, 150
        )
        for _, rewards, _, _, infos in steps:
            for name in REWARD_TERMS[scenario]:
                total = sum(infos[a][f"reward_{name}"] for a in rewards)
                if name in ZERO_SUM:  # equal team sizes: the teams' terms cancel
                    assert total == pytest.approx(0.0, abs=1e-12), name
        assert steps[-1][4]["blue_0"]["outcome"]  # the episode ended with a reason


def test_terms_follow_their_weights() -> None:
    e = parallel_env(
        "open_play",
        n_blue=2,
        n_yellow=2,
        reward_time_weight=-0.25,
        reward_ball_progress_weight=0.0,
        reward_ball_distance_weight=0.0,
    )
    e.reset(seed=0)
    _, rewards, _, _, infos = e.step(_zeros(e))
    assert all(infos[a]["reward_time"] == -0.25 for a in rewards)
    assert all(r == pytest.approx(-0.25) for r in rewards.values())


# ---------------------------------------------------------------------------- referee


def test_goal_is_detected_and_terminates() -> None:
    e = parallel_env("open_play", n_blue=3, n_yellow=3)
    e.reset(seed=0)
    e.place_ball((HL - 0.3, 0.35, R_BALL), (2.5, 0.0, 0.0))
    steps = _run(e, _zeros, 30)
    obs, rewards, terms, truncs, infos = steps[-1]
    assert all(terms.values()) and not any(truncs.values()) and e.agents == []
    assert infos["blue_0"]["outcome"] == "goal" and len(steps) < 15
    assert infos["blue_0"]["goal"] == 1 and infos["yellow_2"]["goal"] == -1
    assert infos["blue_1"]["reward_goal"] == 10.0 and infos["yellow_0"]["reward_goal"] == -10.0
    assert (infos["blue_0"]["score_blue"], infos["blue_0"]["score_yellow"]) == (1, 0)
    assert _truth(e).ball[0] > HL + R_BALL


def test_goal_restarts_at_kickoff_when_asked() -> None:
    e = parallel_env("open_play", n_blue=2, n_yellow=2, goal_mode="kickoff")
    e.reset(seed=1)
    e.place_ball((-HL + 0.3, -0.35), (-2.5, 0.0))  # into blue's own goal
    steps = _run(e, _zeros, 30)
    goal = next(s for s in steps if s[4]["blue_0"]["goal"])
    info = goal[4]
    assert info["blue_0"]["goal"] == -1 and info["yellow_0"]["goal"] == 1
    assert info["blue_0"]["restart"] == "kickoff" and info["blue_0"]["restart_team"] == "blue"
    assert info["yellow_1"]["score_yellow"] == 1 and not any(goal[2].values())
    assert e.agents  # play goes on
    truth = _truth(e)
    assert np.hypot(*truth.ball[:2]) < 0.05  # back on the centre spot (it may be nudged)
    blue = truth.robot_team == BLUE
    assert np.all(truth.robots[blue, 0] < 0) and np.all(truth.robots[~blue, 0] > 0)


@pytest.mark.parametrize("backend", ["python", "auto"])
def test_ball_kicked_over_the_touch_line_is_a_throw_in_for_the_opponents(backend) -> None:
    """blue_1 kicks the ball over the +y touch line: the last toucher comes from the frame
    loop's touches (ball-robot contacts and kicks, per physics step, in both backends)."""
    e = parallel_env("open_play", n_blue=3, n_yellow=3, backend=backend)
    e.reset(seed=2)
    x0, y0 = 1.0, HW - 0.4
    robots = {1: (x0, y0, math.pi / 2), 4: (x0 + 0.3, HW - 0.2, 0.0)}  # yellow_1 by the spot
    e.place_ball((x0, y0 + GEOMETRY.front_distance_m + R_BALL + 0.002), robots=robots)
    kick = {**_zeros(e), "blue_1": np.array([0, 0, 0, 0.5, -1, -1], dtype=np.float32)}
    steps = _run(e, lambda _: kick, 40)
    restart = next(s for s in steps if s[4]["blue_0"]["restart"])
    info = restart[4]
    assert info["blue_0"]["restart"] == "throw_in"
    assert info["blue_0"]["last_touch"] == "blue_1"
    assert info["yellow_0"]["restart_team"] == "yellow"
    assert info["blue_2"]["reward_out_of_play"] == -1.0
    assert info["yellow_2"]["reward_out_of_play"] == 1.0
    assert e.agents  # open play goes on
    truth = _truth(e)
    assert truth.ball[1] == pytest.approx(HW) and truth.ball[0] == pytest.approx(x0, abs=0.05)
    np.testing.assert_allclose(truth.ball[3:6], 0.0, atol=1e-9)
    gap = np.hypot(*(truth.robots[:, :2] - truth.ball[:2]).T)
    assert np.all(gap[truth.robot_team == BLUE] >= 0.6 - 1e-9)  # not awarded: kept away
    assert gap[1] == pytest.approx(0.6)  # the kicker, pushed out radially
    assert gap[4] == pytest.approx(math.hypot(0.3, 0.2))  # awarded: left where it was
    assert np.all(gap >= R_ROBOT + R_BALL)


@pytest.mark.parametrize("backend", ["python", "auto"])
def test_ball_kicked_over_the_own_goal_line_is_a_corner_kick(backend) -> None:
    e = parallel_env("open_play", n_blue=2, n_yellow=2, backend=backend)
    e.reset(seed=2)
    x0, y0 = HL - 0.4, -1.5  # yellow_1 (row 3) kicks over its own goal line, wide of the post
    e.place_ball((x0 + GEOMETRY.front_distance_m + R_BALL + 0.002, y0), robots={3: (x0, y0, 0.0)})
    kick = {**_zeros(e), "yellow_1": np.array([0, 0, 0, 0.5, -1, -1], dtype=np.float32)}
    steps = _run(e, lambda _: kick, 40)
    info = next(s for s in steps if s[4]["blue_0"]["restart"])[4]
    assert info["yellow_0"]["restart"] == "corner_kick"
    assert (info["yellow_0"]["last_touch"], info["yellow_0"]["restart_team"]) == (
        "yellow_1",
        "blue",
    )
    assert info["yellow_0"]["reward_out_of_play"] == -1.0
    assert info["blue_0"]["reward_out_of_play"] == 1.0
    np.testing.assert_allclose(_truth(e).ball[:2], (HL - 0.1, -HW + 0.1))


@pytest.mark.parametrize(
    ("start", "velocity", "kind", "team", "spot"),
    [
        ((-2.0, -HW + 0.2), (0.5, -2.0), "throw_in", "blue", None),
        ((HL - 0.3, 1.5), (3.0, 0.0), "goal_kick", "yellow", (HL - 0.1, HW - 0.1)),
        ((-HL + 0.3, -1.5), (-3.0, 0.0), "goal_kick", "blue", (-HL + 0.1, -HW + 0.1)),
    ],
)
def test_untouched_ball_out_of_play_restarts(start, velocity, kind, team, spot) -> None:
    e = parallel_env("open_play", n_blue=2, n_yellow=2)
    e.reset(seed=0)
    e.place_ball(start, velocity)
    steps = _run(e, _zeros, 40)
    info = next(s for s in steps if s[4]["blue_0"]["restart"])[4]["blue_0"]
    assert (info["restart"], info["restart_team"], info["last_touch"]) == (kind, team, "")
    assert info["reward_out_of_play"] == 0.0  # no toucher known
    ball = _truth(e).ball
    if spot is None:  # where it crossed: x advanced by the interpolated crossing
        t = (HW + R_BALL - (HW - 0.2)) / 2.0
        assert ball[1] == -HW and ball[0] == pytest.approx(start[0] + 0.5 * t, abs=0.03)
    else:
        np.testing.assert_allclose(ball[:2], spot)


def test_ball_status_and_crossing() -> None:
    def status(x: float, y: float, z: float = R_BALL) -> str:
        return R.ball_status(np.array([x, y, z]), FIELD, R_BALL)

    assert status(0.0, HW) == R.BALL_IN_PLAY  # on the line is in play
    assert status(0.0, HW + R_BALL + 1e-3) == R.OVER_TOUCH_LINE
    assert status(HL + R_BALL + 1e-3, 0.4) == R.GOAL_POS_X
    assert status(-HL - R_BALL - 1e-3, -0.4) == R.GOAL_NEG_X
    assert status(HL + R_BALL + 1e-3, 0.6) == R.OVER_GOAL_LINE
    assert status(HL + R_BALL + 1e-3, 0.0, 0.5) == R.OVER_GOAL_LINE  # over the goal
    x = R.touch_line_crossing(np.array([1.0, HW]), np.array([1.2, HW + 0.1]), FIELD, R_BALL)
    assert x == pytest.approx(1.0 + 0.2 * R_BALL / 0.1)


# ---------------------------------------------------------------------------- throw-in


def test_throw_in_layout() -> None:
    params = S.ThrowInParams()
    for seed in range(40):
        rng = np.random.default_rng(seed)
        lay = S.sample_throw_in(rng, 4, 3, FIELD, R_ROBOT, params)
        ball = np.asarray(lay.ball_pos)
        assert abs(ball[1]) == HW and abs(ball[0]) <= 3.5
        p = lay.robot_poses
        d = np.hypot(*(p[:, :2] - ball).T)
        assert 0.119 <= d[0] <= 0.189
        assert np.all((d[1:4] >= 1.5) & (d[1:4] <= 3.0))
        assert np.all(d[4:] >= 0.6)
        inside = (np.abs(p[1:, 0]) < HL - R_ROBOT) & (np.abs(p[1:, 1]) < HW - R_ROBOT)
        assert np.all(inside)
        bearing = np.arctan2(ball[1] - p[:, 1], ball[0] - p[:, 0])
        np.testing.assert_allclose(np.cos(bearing - p[:, 2]), 1.0, atol=1e-12)  # facing it
        to_recv = p[1, :2] - ball
        to_kick = p[0, :2] - ball
        cos = np.dot(to_recv, to_kick) / (np.linalg.norm(to_recv) * np.linalg.norm(to_kick))
        assert 90.0 - 1e-6 <= math.degrees(math.acos(np.clip(cos, -1, 1))) <= 180.0 + 1e-6
        gaps = np.hypot(*(p[:, None, :2] - p[None, :, :2]).transpose(2, 0, 1))
        assert np.all(gaps[~np.eye(7, dtype=bool)] >= 2 * R_ROBOT)


def test_kickoff_layout() -> None:
    for seed in range(20):
        lay = S.sample_kickoff(np.random.default_rng(seed), 6, 6, FIELD, R_ROBOT, 0.3, 0.5)
        p = lay.robot_poses
        assert np.all(p[:6, 0] < 0) and np.all(p[6:, 0] > 0)
        assert np.all(np.hypot(p[:, 0], p[:, 1]) >= FIELD.center_circle_radius_m + R_ROBOT - 1e-9)
        assert lay.ball_pos == (0.0, 0.0)


def test_scripted_throw_in_pass_succeeds() -> None:
    e = parallel_env("throw_in", controlled=("yellow",))  # blue scripted, defenders still
    for seed in range(3):
        e.reset(seed=seed)
        steps = _run(e, _zeros, 300)
        info = steps[-1][4]["yellow_0"]
        assert info["outcome"] == "success" and info["success"] and info["kicker_touched"]
        assert info["last_touch"] in ("blue_1", "blue_2")
        assert info["pass_distance_m"] > 1.0
        assert info["reward_pass"] == -10.0  # zero-sum: the defenders lose it


def test_defenders_move_onto_the_pass_line_and_keep_their_distance() -> None:
    e = parallel_env("throw_in", n_blue=2, n_yellow=2)
    e.reset(seed=4)

    def line_distance(truth) -> np.ndarray:
        b, r = truth.ball[:2], truth.robots[1, :2]
        seg = r - b
        t = np.clip((truth.robots[2:, :2] - b) @ seg / (seg @ seg), 0.0, 1.0)
        return np.hypot(*(truth.robots[2:, :2] - (b + t[:, None] * seg)).T)

    before = line_distance(_truth(e))
    for _ in range(90):
        e.step(_zeros(e))  # blue stands still: the ball is not played
        truth = _truth(e)
        assert np.all(np.hypot(*(truth.robots[2:, :2] - truth.ball[:2]).T) >= 0.55)
    after = line_distance(_truth(e))
    assert np.all((after < 0.5 * before) | (after < 0.05)), (before, after)


def test_receiver_getting_the_unplayed_ball_is_a_foul() -> None:
    e = parallel_env("throw_in", n_blue=2, n_yellow=2)
    e.reset(seed=0)
    x, y, yaw = _truth(e).robots[1, :3]
    reach = GEOMETRY.front_distance_m + R_BALL + 0.005
    e.place_ball((x + reach * math.cos(yaw), y + reach * math.sin(yaw)))  # at its front
    steps = _run(e, _zeros, 10)
    info = steps[-1][4]["blue_1"]
    assert len(steps) == 1 and info["outcome"] == "foul" and not info["kicker_touched"]
    assert info["reward_turnover"] == -5.0 and info["reward_pass"] == 0.0


def test_custom_drivers_replace_the_scripted_ones() -> None:
    e = parallel_env("throw_in", n_blue=2, n_yellow=2, drivers={"yellow_0": stand_still})
    e.reset(seed=4)
    start = _truth(e).robots[2:, :2].copy()
    _run(e, _zeros, 20)
    moved = np.hypot(*(_truth(e).robots[2:, :2] - start).T)
    assert moved[0] < 0.02 and moved[1] > 0.1  # yellow_0 stands, yellow_1 intercepts
    everyone = parallel_env("throw_in", n_blue=2, n_yellow=2, drivers=stand_still)
    everyone.reset(seed=4)
    start = _truth(everyone).robots[2:, :2].copy()
    _run(everyone, _zeros, 40)
    assert np.all(np.hypot(*(_truth(everyone).robots[2:, :2] - start).T) < 0.02)


# ---------------------------------------------------------------------------- open play


def test_scripted_open_play_team_scores_with_its_goalie_home() -> None:
    e = parallel_env("open_play", n_blue=3, n_yellow=3, controlled=("yellow",), max_frames=400)
    e.reset(seed=0)
    goalie_x = []
    for _ in range(400):
        if not e.agents:
            break
        _, _, _, _, infos = e.step(_zeros(e))
        goalie_x.append(_truth(e).robots[0, 0])
    assert infos["yellow_0"]["outcome"] == "goal" and infos["yellow_0"]["goal"] == -1
    assert np.all(np.abs(np.asarray(goalie_x) + HL - 0.15) < 0.4)


def test_6v6_random_play_is_finite_and_warning_free() -> None:
    e = parallel_env("open_play", max_frames=300)
    e.reset(seed=0)
    rng = np.random.default_rng(0)
    steps = _run(
        e, lambda env_: {a: rng.uniform(-1, 1, 6).astype(np.float32) for a in env_.agents}, 300
    )
    assert len(steps) == 300 and all(steps[-1][3].values())  # truncated at max_frames
    for obs, rewards, _, _, _ in steps:
        assert all(np.all(np.isfinite(o)) for o in obs.values())
        assert all(math.isfinite(r) for r in rewards.values())
    assert e.core.warnings() == {}
    assert np.all(np.isfinite(e.core.qpos))


def test_residual_prior_drives_robots_to_the_ball() -> None:
    def distances(prior) -> tuple[np.ndarray, np.ndarray, dict]:
        e = parallel_env("open_play", n_blue=2, n_yellow=2, prior=prior)
        obs, _ = e.reset(seed=0)
        d0 = np.hypot(*(_truth(e).robots[:, :2] - _truth(e).ball[:2]).T)
        _run(e, _zeros, 60)
        return d0, np.hypot(*(_truth(e).robots[:, :2] - _truth(e).ball[:2]).T), obs

    d0, d1, obs = distances("go_to_ball")
    assert np.all(d0 - d1 > 1.0), (d0, d1)
    assert obs["blue_0"].shape == (ObservationSpec(1, 2, prior=True).size,)
    assert obs["blue_0"][-6] > 0.1  # the prior's forward velocity towards the ball
    d0, d1, _ = distances(None)
    assert np.all(np.abs(d0 - d1) < 0.05)


def test_robots_the_tracker_never_saw_are_invisible_rows() -> None:
    blind = dataclasses.replace(VisionConfig.rc2021(), robot_miss_probability=1.0)
    e = parallel_env("open_play", n_blue=2, n_yellow=2, sim_config=SimConfig(vision=blind))
    obs, _ = e.reset(seed=0)
    spec = ObservationSpec(1, 2)
    visible = [spec.slices()[f"{b}"].stop - 1 for b in ("teammate_0", "opponent_0", "opponent_1")]
    for a in e.agents:
        assert obs[a].shape == e.observation_space(a).shape
        assert np.all(obs[a][visible] == 0.0)
    steps = _run(e, _zeros, 5)
    assert all(np.all(np.isfinite(o)) for o in steps[-1][0].values())


# ---------------------------------------------------------------------------- render


def test_render() -> None:
    pytest.importorskip("envs.render")
    e = parallel_env("throw_in", n_blue=2, n_yellow=1, render_mode="rgb_array", render_width=320)
    e.reset(seed=0)
    image = e.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[1:] == (320, 3)
    quiet = parallel_env("throw_in", n_blue=2, n_yellow=1)
    quiet.reset(seed=0)
    assert quiet.render() is None
    e.close()
