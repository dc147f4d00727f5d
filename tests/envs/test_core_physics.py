"""Core (one field): the whole loop (packet, radio, firmware, MuJoCo, vision, tracker) in
physics facts: speeds, turn rates, kicks, chips, the ball's deceleration, the tracker under
noise, seeding, command loss, domain randomisation and config errors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from envs.core import Core, RandomizationConfig, SimConfig
from envs.vision import VisionConfig
from firmware_model.config import radio_preset
from firmware_model.packet import KICK_ARM, KICK_CHIP, KICK_FORCED, RobotCommand
from host.action import command_to_row

CLEAN = dict(vision=VisionConfig.noiseless(), radio=radio_preset("ideal"))


class OneField:
    """A one-field :class:`Core` driven by RobotCommands (reset with an episode
    generator, step with RobotCommands returning the field's world), for these checks."""

    def __init__(self, config: SimConfig) -> None:
        self.core = Core(config, 1)
        self.robot_ids = self.core.robot_ids

    def reset(self, rng, poses, ball, vel=(0.0, 0.0, 0.0)) -> None:
        self.core.seed(int(rng.integers(2**63)))  # the episode's noise from its generator
        rngs = [rng] if self.core.config.randomization.active else None
        self.core.reset([0], np.asarray(poses)[None], np.array([ball]), np.array([vel]), rngs=rngs)

    def step(self, commands):
        if len(commands) != self.core.n_robots:
            raise ValueError(f"expected {self.core.n_robots} commands, got {len(commands)}")
        self.core.step(np.array([[command_to_row(c) for c in commands]], dtype=np.int32))
        return self.core.world_state().field(0)

    def true_state(self):
        return self.core.true_state().field(0)

    @property
    def kicks(self):
        return [(r, t, s, c) for _, r, t, s, c in self.core.kicks]

    def __getattr__(self, name):  # firmware, ball, model, world, config: field 0's
        return getattr(self.core.fields[0], name)


def core_with(n_blue=1, n_yellow=0, **kw) -> OneField:
    return OneField(SimConfig(n_blue=n_blue, n_yellow=n_yellow, **{**CLEAN, **kw}))


def still(core):
    return [RobotCommand(robot_id=int(i)) for i in core.robot_ids]


def test_robot_reaches_2_m_s_through_the_firmware_pid():
    core = core_with()
    core.reset(np.random.default_rng(0), np.array([[-3.0, 0.0, 0.0]]), (3.0, 2.0))
    cmd = [RobotCommand(robot_id=0, speed=2000, direction=0)]
    speeds = []
    for _ in range(90):  # 1.5 s
        core.step(cmd)
        speeds.append(core.true_state().robots[0, 3])
    speeds = np.array(speeds)
    t90 = np.argmax(speeds >= 0.9 * 2.0) / 60.0
    assert 0.0 < t90 < 0.6
    assert np.mean(speeds[-20:]) == pytest.approx(2.0, rel=0.03)
    assert abs(core.true_state().robots[0, 4]) < 0.1  # no sideways drift


def test_robot_turns_at_the_commanded_rate():
    core = core_with()
    core.reset(np.random.default_rng(0), np.array([[0.0, 0.0, 0.0]]), (3.0, 2.0))
    cmd = [RobotCommand(robot_id=0, angular_speed=180, rotate_cw=1)]  # pi rad/s clockwise
    for _ in range(60):
        core.step(cmd)
    assert core.true_state().robots[0, 5] == pytest.approx(-math.pi, rel=0.05)


def kick_ball(mode: int, power: int = 255):
    core = core_with()
    g = core.config.robot.geometry
    r_ball = core.config.ball.radius_m
    core.reset(
        np.random.default_rng(0),
        np.array([[0.0, 0.0, 0.0]]),
        (g.front_distance_m + r_ball + 0.001, 0.0),
    )
    core.step([RobotCommand(robot_id=0, kick_power=power, kick_mode=mode)])
    return core


def test_full_power_straight_kick_is_near_8_m_s():
    core = kick_ball(KICK_ARM | KICK_FORCED)
    assert len(core.kicks) == 1
    v = core.true_state().ball[3:6]
    assert v[0] == pytest.approx(8.0, rel=0.05)
    assert abs(v[1]) < 0.05 and abs(v[2]) < 0.05


def test_normal_kick_waits_for_the_ball_and_fires_when_it_arrives():
    core = core_with()
    core.reset(np.random.default_rng(0), np.array([[0.0, 0.0, 0.0]]), (1.0, 0.0), (-1.5, 0.0))
    cmd = [RobotCommand(robot_id=0, kick_power=128, kick_mode=KICK_ARM)]
    kicked_at = None
    for k in range(60):
        core.step(cmd)
        if core.kicks:
            kicked_at = k
            break
    assert kicked_at is not None and kicked_at > 5  # it waited for the rolling ball
    assert core.true_state().ball[3] > 2.0  # and sent it back


def test_forced_kick_without_ball_moves_nothing():
    core = core_with()
    core.reset(np.random.default_rng(0), np.array([[0.0, 0.0, 0.0]]), (1.0, 1.0))
    core.step([RobotCommand(robot_id=0, kick_power=255, kick_mode=KICK_ARM | KICK_FORCED)])
    assert core.kicks == []
    assert np.hypot(*core.true_state().ball[3:5]) < 1e-6
    assert core.firmware.capacitor_voltage[0] < 100.0  # the solenoid still fired


def test_full_power_chip_lands_within_4_m():
    core = kick_ball(KICK_ARM | KICK_FORCED | KICK_CHIP)
    x0 = core.true_state().ball[0]
    r = core.config.ball.radius_m
    landed = None
    prev = core.true_state().ball.copy()
    for _ in range(120):
        core.step(still(core))
        ball = core.true_state().ball
        if prev[5] < 0 and ball[5] > 0:  # bounced during this frame
            # ballistic from the previous frame's state down to the floor
            z, vz, g = prev[2] - r, prev[5], 9.81
            t = (vz + math.sqrt(vz * vz + 2 * g * z)) / g
            landed = prev[0] + prev[3] * t - x0
            break
        prev = ball.copy()
    assert landed is not None
    assert 3.6 < landed <= 4.4  # the paper's 4 m, within 10 %


def test_ball_deceleration_phases_within_10_percent():
    core = core_with()
    # from x = -4 the ball slides 2.5 m and rolls 5 m in 2.5 s: it never reaches a wall
    core.reset(np.random.default_rng(0), np.array([[-4.0, -2.5, 0.0]]), (-4.0, 0.0), (5.0, 0.0))
    v = []
    for _ in range(150):
        core.step(still(core))
        v.append(np.hypot(*core.true_state().ball[3:5]))
    v = np.array(v)
    t = np.arange(len(v)) / 60.0
    b = core.config.ball
    slide = (v > 0.64 * 5.0 * 1.02) & (v < 4.9)
    roll = (v < 0.64 * 5.0 * 0.95) & (v > 0.3)
    a_slide = -np.polyfit(t[slide], v[slide], 1)[0]
    a_roll = -np.polyfit(t[roll], v[roll], 1)[0]
    assert a_slide == pytest.approx(b.slide_deceleration_m_s2, rel=0.1)
    assert a_roll == pytest.approx(b.roll_deceleration_m_s2, rel=0.1)


def test_tracker_world_follows_the_truth_under_rc2021_noise():
    core = OneField(SimConfig(n_blue=2, n_yellow=1))
    poses = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 1.0], [1.0, -1.0, 2.0]])
    core.reset(np.random.default_rng(3), poses, (0.5, 0.5), (1.0, 0.0))
    cmds = [
        RobotCommand(robot_id=0, speed=1500, direction=0),
        RobotCommand(robot_id=1, speed=800, direction=128, angular_speed=60),
        RobotCommand(robot_id=0),
    ]
    errs = []
    for _ in range(60):
        world = core.step(cmds)
        truth = core.true_state()
        errs.append(np.hypot(*(world.robots[:, :2] - truth.robots[:, :2]).T))
    assert np.median(np.array(errs)[20:]) < 0.02


def test_same_seed_same_episode_different_seed_differs():
    def run(seed):
        core = OneField(SimConfig(n_blue=2, n_yellow=2, radio=radio_preset("noisy")))
        rng = np.random.default_rng(seed)
        poses = np.array([[-1, 0, 0], [-2, 1, 0], [1, 0, math.pi], [2, -1, math.pi]], float)
        core.reset(rng, poses, (0.0, 0.0), (0.5, 0.2))
        cmd_rng = np.random.default_rng(99)
        out = []
        for _ in range(40):
            cmds = [
                RobotCommand.from_si(int(i), *cmd_rng.uniform(-1.5, 1.5, 3)) for i in core.robot_ids
            ]
            w = core.step(cmds)
            out.append(np.r_[w.robots.ravel(), w.ball, core.true_state().robots.ravel()])
        return np.array(out)

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


def test_command_loss_is_survived_by_keeping_the_last_command():
    """Under 30 % frame loss the robot still runs at its commanded speed."""
    lossy = dataclasses.replace(radio_preset("ideal"), loss_probability=0.3)
    core = core_with(radio=lossy)
    core.reset(np.random.default_rng(0), np.array([[-3.0, 0.0, 0.0]]), (3.0, 2.0))
    cmd = [RobotCommand(robot_id=0, speed=1000, direction=0)]
    for _ in range(90):
        core.step(cmd)
    assert core.true_state().robots[0, 3] == pytest.approx(1.0, rel=0.05)
    radio = core.core.radio
    assert 0.2 < radio.lost[0] / radio.sent[0] < 0.4


def test_domain_randomisation_is_sampled_per_episode_and_seeded():
    cfg = SimConfig(n_blue=1, randomization=RandomizationConfig.typical())
    core = OneField(cfg)
    pose = np.array([[0.0, 0.0, 0.0]])
    core.reset(np.random.default_rng(5), pose, (1.0, 0.0))
    first = core.config
    core.reset(np.random.default_rng(6), pose, (1.0, 0.0))
    second = core.config
    core.reset(np.random.default_rng(5), pose, (1.0, 0.0))
    again = core.config
    assert first != second
    assert first == again
    assert first.robot.geometry.mass_kg != cfg.robot.geometry.mass_kg
    # the randomised figures reach the MuJoCo model and the ball model
    assert core.model.body_mass[core.world.robot_body_id[0]] == pytest.approx(
        again.robot.geometry.mass_kg, rel=1e-9
    )
    assert core.ball.config.slide_deceleration_m_s2 == again.ball.slide_deceleration_m_s2
    assert again.ball.slide_deceleration_m_s2 != cfg.ball.slide_deceleration_m_s2


def test_bad_config_raises():
    with pytest.raises(TypeError):
        SimConfig(n_bleu=2)  # unknown key
    with pytest.raises(ValueError, match="n_blue"):
        SimConfig(n_blue=7)
    with pytest.raises(ValueError, match="randomization|low <= high"):
        RandomizationConfig(robot_mass=(1.2, 0.8))
    core = core_with()
    with pytest.raises(ValueError, match="commands"):
        core.reset(np.random.default_rng(0), np.zeros((1, 3)), (1.0, 0.0))
        core.step([])
