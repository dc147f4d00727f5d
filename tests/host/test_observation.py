"""Observation builder: layout, frames, mirroring, and the action <-> command path."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_model.packet import RobotCommand
from host.action import ACTION_LATERAL, ActionConfig, action_to_command, command_to_action
from host.observation import ObservationSpec, build_observations
from host.world_state import BLUE, YELLOW, WorldArrays


def random_world(rng: np.random.Generator, n_blue: int, n_yellow: int) -> WorldArrays:
    n = n_blue + n_yellow
    robots = np.column_stack(
        [
            rng.uniform(-4.5, 4.5, n),
            rng.uniform(-3, 3, n),
            rng.uniform(-math.pi, math.pi, n),
            rng.normal(0, 1, n),
            rng.normal(0, 1, n),
            rng.normal(0, 2, n),
        ]
    )
    ball = np.array([*rng.uniform(-4, 4, 2), 0.05, *rng.normal(0, 2, 2), 0.0])
    return WorldArrays(
        t=0.0,
        ball=ball,
        ball_visible=True,
        robot_ids=np.r_[np.arange(n_blue), np.arange(n_yellow)],
        robot_team=np.r_[np.full(n_blue, BLUE), np.full(n_yellow, YELLOW)].astype(np.int8),
        robots=robots,
        robot_visible=np.ones(n, bool),
    )


def mirror(world: WorldArrays) -> WorldArrays:
    """Reflect the field across its long axis: y -> -y, yaw -> -yaw."""
    r = world.robots.copy()
    r[:, 1] *= -1
    r[:, 2] *= -1
    r[:, 4] *= -1
    r[:, 5] *= -1
    b = world.ball.copy()
    b[1] *= -1
    b[4] *= -1
    return WorldArrays(
        world.t, b, world.ball_visible, world.robot_ids, world.robot_team, r, world.robot_visible
    )


@pytest.mark.parametrize("seed", range(5))
def test_mirroring_the_field_mirrors_the_observations(seed):
    rng = np.random.default_rng(seed)
    world = random_world(rng, 3, 3)
    spec = ObservationSpec(n_team=2, n_opp=3, prior=True)
    targets = rng.uniform(-3, 3, (6, 2))
    priors = rng.uniform(-1, 1, (6, 6))
    obs = build_observations(world, np.arange(6), spec, targets, priors)
    m_targets = targets * [1, -1]
    m_priors = np.where(ACTION_LATERAL, -priors, priors)
    m_obs = build_observations(mirror(world), np.arange(6), spec, m_targets, m_priors)
    expected = np.where(spec.lateral, -obs, obs)
    np.testing.assert_allclose(m_obs, expected, atol=1e-6)
    # and the mask is not trivially all-False or all-True
    assert 0 < spec.lateral.sum() < spec.size


def test_observation_is_the_same_on_either_side_of_the_field():
    """Swapping the teams and rotating the field by pi leaves every observation unchanged."""
    rng = np.random.default_rng(7)
    world = random_world(rng, 2, 2)
    spec = ObservationSpec(n_team=1, n_opp=2)
    obs = build_observations(world, np.arange(4), spec)
    r = world.robots.copy()
    r[:, [0, 1, 3, 4]] *= -1
    r[:, 2] = np.mod(r[:, 2] + 2 * math.pi, 2 * math.pi) - math.pi
    b = world.ball.copy()
    b[[0, 1, 3, 4]] *= -1
    swapped = WorldArrays(
        0.0,
        b,
        True,
        world.robot_ids,
        (1 - world.robot_team).astype(np.int8),
        r,
        world.robot_visible,
    )
    obs2 = build_observations(swapped, np.arange(4), spec)
    np.testing.assert_allclose(obs2, obs, atol=1e-6)


def test_blocks_sizes_and_ego_frame_values():
    world = WorldArrays(
        t=0.0,
        ball=np.array([1.0, 1.0, 0.0, 0.0, 2.0, 0.0]),
        ball_visible=True,
        robot_ids=np.array([0, 0]),
        robot_team=np.array([BLUE, YELLOW], np.int8),
        robots=np.array([[0.0, 0.0, math.pi / 2, 1.0, 0.0, 0.5], [2, 0, 0, 0, 0, 0]]),
        robot_visible=np.array([True, False]),
    )
    spec = ObservationSpec(n_team=0, n_opp=1)
    assert spec.size == 7 + 7 + 3 + 2 + 2 + 7
    obs = build_observations(world, np.array([0]), spec)[0]
    sl = spec.slices()
    # robot faces +y: the ball at (1, 1) is ahead-right -> ego (1, -1)
    np.testing.assert_allclose(obs[sl["ball"]][:2] * 4.5, [1.0, -1.0], atol=1e-6)
    # ball moving +y in the field is moving forward in the ego frame
    np.testing.assert_allclose(obs[sl["ball"]][3:5] * 4.0, [2.0, 0.0], atol=1e-6)
    # own velocity +x in the field is to the robot's right
    np.testing.assert_allclose(obs[sl["self"]][4:6] * 4.0, [0.0, -1.0], atol=1e-6)
    # an invisible opponent is all zeros
    np.testing.assert_array_equal(obs[sl["opponent_0"]], 0.0)


def test_wrong_team_size_and_prior_mismatch_raise():
    world = random_world(np.random.default_rng(0), 2, 1)
    with pytest.raises(ValueError, match="teammate"):
        build_observations(world, np.array([0]), ObservationSpec(n_team=3, n_opp=1))
    with pytest.raises(ValueError, match="prior"):
        build_observations(world, np.array([0]), ObservationSpec(n_team=1, n_opp=1, prior=True))


def test_action_to_command_quantises_and_clamps():
    cfg = ActionConfig()
    cmd = action_to_command(np.array([0.4, 0.0, 0.25, 0.5, -1.0, 1.0]), 3, cfg)
    assert cmd.robot_id == 3
    assert cmd.speed == 1638
    assert cmd.direction == 0
    assert cmd.angular_speed == round(math.degrees(0.25 * cfg.max_angular_speed_rad_s))
    assert cmd.kick_power == 128 and cmd.kick_armed and not cmd.kick_chip
    assert cmd.dribble == 15
    # out of range: the packet's clamp, keeping the direction
    big = action_to_command(np.array([3.0, 3.0, 10.0, 5.0, 1.0, -7.0]), 0, cfg)
    assert big.speed == 4095 and big.direction == 64
    assert big.angular_speed == 2047 and big.kick_power == 255 and big.kick_chip
    assert big.dribble == 0
    # no kick
    assert action_to_command(np.zeros(6), 0, cfg).kick_mode == 0


def test_non_finite_action_names_the_agent():
    with pytest.raises(ValueError, match="blue_2.*omega"):
        action_to_command(np.array([0, 0, np.nan, 0, 0, 0.0]), 2, ActionConfig(), "blue_2")
    with pytest.raises(ValueError, match="yellow_0"):
        action_to_command(np.array([np.inf, 0, 0, 0, 0, 0.0]), 0, ActionConfig(), "yellow_0")
    with pytest.raises(ValueError, match="shape"):
        action_to_command(np.zeros(5), 0, ActionConfig())


def test_command_to_action_round_trip():
    cfg = ActionConfig()
    rng = np.random.default_rng(1)
    for _ in range(200):
        cmd = RobotCommand(
            robot_id=1,
            speed=int(rng.integers(4096)),
            direction=int(rng.integers(512)),
            dribble=int(rng.integers(16)),
            rotate_cw=int(rng.integers(2)),
            angular_speed=int(rng.integers(1, 700)),
            kick_power=int(rng.integers(1, 256)),
            kick_mode=int(rng.choice([4, 6])),
        )
        back = action_to_command(command_to_action(cmd, cfg), 1, cfg)
        assert back.speed == cmd.speed and back.angular_speed == cmd.angular_speed
        assert back.rotate_cw == cmd.rotate_cw and back.kick_power == cmd.kick_power
        assert back.dribble == cmd.dribble and back.kick_mode == cmd.kick_mode
        if cmd.speed > 0:
            assert back.direction == cmd.direction
