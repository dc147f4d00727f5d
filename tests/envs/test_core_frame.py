"""The frame loop's behaviour on a one-field Core, both backends: delivery timing, the
watchdog, kicks, chips and the dribbler (what test_frame_loop.py checks of SimCore)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from envs.core import Core, SimConfig
from envs.vision import VisionConfig
from firmware_model.config import RadioConfig, radio_preset
from firmware_model.packet import KICK_ARM, KICK_CHIP, KICK_FORCED, RobotCommand
from host.action import command_to_row
from tests.envs.test_one_core import needs_c

BACKENDS = ["python", pytest.param("c", marks=needs_c)]


def scene(backend: str, radio: RadioConfig | None = None) -> Core:
    cfg = SimConfig(n_blue=1, vision=VisionConfig.noiseless(), radio=radio or radio_preset("ideal"))
    return Core(cfg, 1, backend=backend)


def reset(core: Core, ball: tuple[float, float]) -> None:
    core.reset([0], np.zeros((1, 1, 3)), np.array([ball]))


def step(core: Core, cmd: RobotCommand) -> None:
    core.step(np.array([[command_to_row(cmd)]], dtype=np.int32))


def at_the_kicker(core: Core) -> tuple[float, float]:
    cfg = core.config
    return (cfg.robot.geometry.front_distance_m + cfg.ball.radius_m + 1e-3, 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("latency_ms", [0.0, 2.0, 5.0, 9.9, 16.0, 17.0, 30.0])
def test_command_takes_effect_at_the_first_step_after_arrival(backend, latency_ms) -> None:
    """A forced kick fires in the first physics step at or after its command's arrival."""
    core = scene(backend, dataclasses.replace(radio_preset("ideal"), latency_ms=latency_ms))
    reset(core, at_the_kicker(core))
    t_send = float(core.t[0])
    step(core, RobotCommand(robot_id=0, kick_power=200, kick_mode=KICK_ARM | KICK_FORCED))
    events = list(core.kicks)
    for _ in range(3):
        if events:
            break
        step(core, RobotCommand(robot_id=0))
        events = list(core.kicks)
    assert len(events) == 1
    field, robot, t_kick, speed, chip = events[0]
    t_arrival = t_send + latency_ms / 1000.0
    assert field == 0 and robot == 0 and not chip and speed > 0
    assert t_arrival - 1e-12 <= t_kick < t_arrival + core.dt - 1e-12
    assert core.touches[0, 0]  # a kick that hits the ball is a touch


@pytest.mark.parametrize("backend", BACKENDS)
def test_frames_that_never_arrive_trip_the_watchdog(backend) -> None:
    core = scene(backend, dataclasses.replace(radio_preset("ideal"), loss_probability=1.0))
    reset(core, (1.0, 1.0))
    fw = core.fields[0].firmware
    assert fw.missed_frames[0] == 4  # the warm-up's frames, all lost
    for _ in range(8):
        step(core, RobotCommand(robot_id=0, speed=1000))
    assert fw.missed_frames[0] == 6  # the watchdog's length, pinned: 6 frames
    assert np.all(fw.commanded_wheel_speed == 0.0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_late_frames_keep_the_watchdog_quiet(backend) -> None:
    """With 25 ms latency each frame lands in the next one: nothing is missed."""
    core = scene(backend, dataclasses.replace(radio_preset("ideal"), latency_ms=25.0))
    reset(core, (1.0, 1.0))
    for _ in range(30):
        step(core, RobotCommand(robot_id=0, speed=1000))
        assert core.fields[0].firmware.missed_frames[0] == 0
    assert core.true_state().robots[0, 0, 3] == pytest.approx(1.0, rel=0.05)


@pytest.mark.parametrize("backend", BACKENDS)
def test_forced_kick_without_ball_fires_and_moves_nothing(backend) -> None:
    core = scene(backend)
    reset(core, (1.0, 1.0))
    step(core, RobotCommand(robot_id=0, kick_power=255, kick_mode=KICK_ARM | KICK_FORCED))
    assert core.kicks == [] and not core.kicked[0] and not core.touches.any()
    assert core.fields[0].firmware.capacitor_voltage[0] < 100.0
    assert np.hypot(*core.true_state().ball[0, 3:5]) < 1e-9


@pytest.mark.parametrize("backend", BACKENDS)
def test_chip_flies_bounces_and_rolls(backend) -> None:
    core = scene(backend)
    reset(core, at_the_kicker(core))
    ball = core.fields[0].ball
    step(
        core, RobotCommand(robot_id=0, kick_power=255, kick_mode=KICK_ARM | KICK_FORCED | KICK_CHIP)
    )
    assert len(core.kicks) == 1 and core.kicks[0][4] is True and core.kicked[0]
    assert ball.phase == "air"
    hops = []
    for _ in range(150):
        step(core, RobotCommand(robot_id=0))
        hops.append(ball.hops)
    assert max(hops) >= 1  # it bounced
    assert ball.phase in ("rolling", "rest") and ball.on_ground(core.fields[0].data)


@pytest.mark.parametrize("backend", BACKENDS)
def test_dribbler_keeps_the_ball_while_the_robot_turns(backend) -> None:
    core = scene(backend)
    reset(core, at_the_kicker(core))
    for _ in range(60):
        step(core, RobotCommand(robot_id=0, dribble=15, angular_speed=90))
        assert core.touches[0, 0]  # held: in contact every frame
    assert core.fields[0].ball.held_by == [0]
    s = core.true_state()
    yaw = s.robots[0, 0, 2]
    rel = s.ball[0, :2] - s.robots[0, 0, :2]
    along = math.cos(yaw) * rel[0] + math.sin(yaw) * rel[1]
    g, r = core.config.robot.geometry, core.config.ball.radius_m
    assert abs(yaw) > 0.5  # it turned
    assert g.front_distance_m <= along <= g.front_distance_m + r + 0.01
