"""The ball model: two-phase deceleration, kicks, chip bounces, dribbler hold, ball sensor."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from envs.ball import (
    BallPhysics,
    ball_sensor,
    chip_kick_velocity,
    chip_speed_for_distance,
    straight_kick_velocity,
)
from envs.field_config import BallConfig, FieldConfig, ball_preset
from envs.scene import World
from firmware_model.config import GeometryConfig

R = BallConfig().radius_m
LONG_FIELD = FieldConfig(length_m=40.0)  # room for a 5 m/s ball to roll out (22 m)


def _run(w: World, d: mujoco.MjData, ball: BallPhysics, steps: int) -> np.ndarray:
    """Step ``steps`` times; return the ball's (x, y, z, vx, vy, vz) after each step."""
    out = np.empty((steps, 6))
    for i in range(steps):
        ball.pre_step(d)
        mujoco.mj_step(w.model, d)
        out[i, :3] = d.qpos[w.ball_qpos_adr : w.ball_qpos_adr + 3]
        out[i, 3:] = d.qvel[w.ball_qvel_adr : w.ball_qvel_adr + 3]
    return out


@pytest.mark.parametrize("preset", ["tigers", "erforce"])
def test_two_phase_deceleration(preset) -> None:
    """A 5 m/s kick: sliding slope, switch at 0.64 * 5 m/s, rolling slope, clean stop."""
    cfg = ball_preset(preset)
    w = World(0, 0, field=LONG_FIELD, ball=cfg)
    d = w.make_data()
    ball = BallPhysics(w)
    w.set_ball(d, (-19.0, 0.3, R))
    ball.reset(d)
    v0 = 5.0
    direction = np.array([math.cos(0.05), math.sin(0.05)])
    ball.kick(d, (*(v0 * direction), 0.0))
    h = w.timestep_s
    t_stop = (1 - cfg.switch_ratio) * v0 / cfg.slide_deceleration_m_s2
    t_stop += cfg.switch_ratio * v0 / cfg.roll_deceleration_m_s2
    traj = _run(w, d, ball, int(t_stop / h) + 300)
    t = np.arange(1, len(traj) + 1) * h
    speed = np.hypot(traj[:, 3], traj[:, 4])
    v_switch = cfg.switch_ratio * v0
    slide = (speed > v_switch + 0.05) & (speed < v0 - 0.05)
    roll = (speed < v_switch - 0.05) & (speed > 0.1)
    slope_slide = np.polyfit(t[slide], speed[slide], 1)[0]
    slope_roll = np.polyfit(t[roll], speed[roll], 1)[0]
    assert slope_slide == pytest.approx(-cfg.slide_deceleration_m_s2, rel=0.1)
    assert slope_roll == pytest.approx(-cfg.roll_deceleration_m_s2, rel=0.1)
    # the switch happens at the configured fraction of the kick speed
    t_switch = (v0 - v_switch) / cfg.slide_deceleration_m_s2
    assert speed[int(round(t_switch / h))] == pytest.approx(v_switch, abs=0.01)
    # a clean stop: never reverses, ends exactly at rest, stays in a straight line
    assert (np.diff(speed) <= 1e-12).all()
    assert (traj[:, 3:5] @ direction >= -1e-12).all()
    assert speed[-1] < 1e-12  # the floor contact leaves round-off of ~1e-46
    along = traj[:, :2] - traj[0, :2]
    np.testing.assert_allclose(
        along[:, 0] * direction[1] - along[:, 1] * direction[0], 0, atol=1e-9
    )
    d_expected = (v0**2 - v_switch**2) / (2 * cfg.slide_deceleration_m_s2)
    d_expected += v_switch**2 / (2 * cfg.roll_deceleration_m_s2)
    assert np.linalg.norm(along[-1]) == pytest.approx(d_expected, rel=0.01)
    assert w.warnings(d) == {}


def test_ball_at_rest_stays_at_rest() -> None:
    w = World(1, 0)
    d = w.make_data()
    ball = BallPhysics(w)
    start = w.ball_qpos(d)[:3].copy()
    traj = _run(w, d, ball, 3000)
    assert np.abs(traj[:, :2] - start[:2]).max() < 1e-12
    assert np.abs(traj[:, 3:5]).max() < 1e-12
    assert abs(traj[-1, 2] - R) < 1e-4  # resting on the floor (soft contact: ~0.03 mm)
    assert ball.phase == "rest" and ball.on_ground(d)


def test_straight_kick_speed_and_direction() -> None:
    """An 8 m/s straight kick from a robot at rest leaves at 8 m/s along its heading."""
    w = World(1, 0)
    d = w.make_data()
    ball = BallPhysics(w)
    g = w.robot_config.geometry
    yaw = 0.7
    w.set_robot(d, 0, (-1.0, -1.0, yaw))
    front = np.array([math.cos(yaw), math.sin(yaw)]) * (g.front_distance_m + R)
    w.set_ball(d, (-1.0 + front[0], -1.0 + front[1], R))
    mujoco.mj_forward(w.model, d)
    ball.reset(d)
    assert ball.sensor(d)[0] == 1
    ball.kick_from_robot(d, 0, 8.0)
    traj = _run(w, d, ball, 60)  # 0.1 s
    speed = np.hypot(traj[:, 3], traj[:, 4])
    assert speed[0] == pytest.approx(8.0, rel=0.01)
    travelled = np.linalg.norm(traj[-1, :2] - traj[0, :2]) / (59 * w.timestep_s)
    assert travelled == pytest.approx(8.0, rel=0.03)
    heading = math.atan2(traj[-1, 4], traj[-1, 3])
    assert heading == pytest.approx(yaw, abs=1e-9)
    np.testing.assert_allclose(traj[:, 5], 0.0, atol=0.02)  # stays on the floor
    np.testing.assert_allclose(
        straight_kick_velocity(yaw, 8.0), [8.0 * math.cos(yaw), 8.0 * math.sin(yaw), 0.0]
    )


def test_kick_adds_robot_velocity() -> None:
    w = World(1, 0)
    d = w.make_data()
    ball = BallPhysics(w)
    g = w.robot_config.geometry
    w.set_robot(d, 0, (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
    w.set_ball(d, (g.front_distance_m + R, 1.0, R))
    ball.kick_from_robot(d, 0, 4.0)
    assert d.qvel[3] == pytest.approx(5.0)
    ball.kick_from_robot(d, 0, 4.0, add_robot_velocity=False)
    assert d.qvel[3] == pytest.approx(4.0)


def test_chip_lands_at_setting_and_bounces_with_damping() -> None:
    """A chip at the 4 m setting: first bounce 4 m from the launch point (+-10 %), then
    bounces with the configured vertical and horizontal damping, then rolls."""
    w = World(1, 0)
    d = w.make_data()
    ball = BallPhysics(w)
    cfg = w.ball_config
    g = w.robot_config.geometry
    w.set_robot(d, 0, (-4.0, 0.5, 0.0))
    w.set_ball(d, (-4.0 + g.front_distance_m + R, 0.5, R))
    mujoco.mj_forward(w.model, d)
    ball.reset(d)
    launch = w.ball_qpos(d)[:2].copy()
    speed = chip_speed_for_distance(4.0, w.robot_config.kicker.chip_angle_deg)
    ball.kick_from_robot(d, 0, speed, chip=True)
    assert ball.phase == "air"
    v0 = d.qvel[w.ball_qvel_adr : w.ball_qvel_adr + 3].copy()
    assert math.degrees(math.atan2(v0[2], v0[0])) == pytest.approx(45.0)
    traj = _run(w, d, ball, 3000)
    vz = traj[:, 5]
    bounces = np.flatnonzero((vz[:-1] < -0.1) & (vz[1:] > 0.1)) + 1
    assert len(bounces) >= 2
    first = bounces[0]
    assert traj[first, 0] - launch[0] == pytest.approx(4.0, rel=0.1)
    # vertical damping: each rebound leaves at chip_damping_z of the impact speed
    for b in bounces[:2]:
        assert -traj[b, 5] / traj[b - 1, 5] == pytest.approx(cfg.chip_damping_z, rel=0.02)
    # horizontal retention: first hop, then the others
    assert traj[first, 3] / traj[first - 1, 3] == pytest.approx(cfg.chip_damping_xy_first_hop)
    second = bounces[1]
    assert traj[second, 3] / traj[second - 1, 3] == pytest.approx(cfg.chip_damping_xy_other_hops)
    # the hops get lower: apex heights fall with chip_damping_z squared
    apex1 = traj[:first, 2].max()
    apex2 = traj[first:second, 2].max()
    assert apex1 == pytest.approx(1.0 + R, rel=0.02)
    assert (apex2 - R) / (apex1 - R) == pytest.approx(cfg.chip_damping_z**2, rel=0.05)
    # ... until the ball rolls on the floor, decelerating at the rolling rate
    assert ball.on_ground(d)
    assert ball.phase in ("rolling", "rest")
    assert np.abs(traj[-200:, 2] - R).max() < 1e-3


def test_impact_and_kick_restart_the_sliding_phase() -> None:
    w = World(1, 0)
    d = w.make_data()
    ball = BallPhysics(w)
    w.set_ball(d, (3.0, 2.0, R))
    ball.reset(d)
    ball.kick(d, (2.0, 0.0, 0.0))
    _run(w, d, ball, 300)  # 0.5 s: 2 -> 1.28 m/s (slide) and then rolling
    assert ball.phase == "rolling"
    ball.kick(d, (2.0, 0.0, 0.0))
    _run(w, d, ball, 1)
    assert ball.phase == "sliding"
    _run(w, d, ball, 300)
    assert ball.phase == "rolling"
    # it rolls into the +x wall; the rebound is an impact and it slides again
    traj = _run(w, d, ball, 600)
    hit = np.flatnonzero(traj[:, 3] < 0.0)[0]
    after = np.hypot(traj[hit + 1 :, 3], traj[hit + 1 :, 4])
    decel = (after[0] - after[30]) / (30 * w.timestep_s)
    assert decel == pytest.approx(w.ball_config.slide_deceleration_m_s2, rel=0.05)


def test_ball_sensor_truth_table() -> None:
    g, b = GeometryConfig(), BallConfig()
    fd, w = g.front_distance_m, g.front_half_width_m
    yaw = 0.9
    c, s = math.cos(yaw), math.sin(yaw)
    robot = np.array([1.0, -2.0])

    def at(along: float, across: float, z: float = R) -> np.ndarray:
        p = robot + along * np.array([c, s]) + across * np.array([-s, c])
        return np.array([p[0], p[1], z])

    cases = [
        (at(fd + R, 0.0), 1),  # touching the front, centred
        (at(fd + R - 0.001, 0.0), 1),  # pressed slightly into the front
        (at(fd + R, w - 0.001), 1),  # touching near the edge of the front
        (at(fd + R + b.sensor_margin_m - 0.001, 0.0), 1),  # just within the margin
        (at(fd + R + b.sensor_margin_m + 0.002, 0.0), 0),  # in front, not touching
        (at(-(fd + R), 0.0), 0),  # behind
        (at(0.0, g.radius_m + R), 0),  # beside
        (at(fd + R, w + 0.002), 0),  # beside the front
        (at(fd + R, 0.0, z=0.08), 0),  # in the air above the front
    ]
    for ball_xyz, expected in cases:
        assert ball_sensor(robot[None], [yaw], ball_xyz)[0] == expected, ball_xyz
    # vectorised: several robots at once, one of them sees the ball
    xy = np.array([robot, robot + 1.0, robot - 1.0])
    out = ball_sensor(xy, [yaw, yaw, yaw], at(fd + R, 0.0))
    assert out.dtype == np.uint8 and out.tolist() == [1, 0, 0]


def test_sensor_sees_a_ball_resting_on_the_front_in_the_scene() -> None:
    w = World(2, 0)
    d = w.make_data()
    ball = BallPhysics(w)
    g = w.robot_config.geometry
    w.set_robot(d, 0, (0.0, 0.0, math.pi / 2))
    w.set_robot(d, 1, (1.0, 0.0, 0.0))
    w.set_ball(d, (0.0, 0.25, R), (0.0, -1.0, 0.0))
    ball.reset(d)
    for _ in range(600):
        ball.pre_step(d)
        ball.dribble(d, 0, 1.0)
        mujoco.mj_step(w.model, d)
    assert w.ball_qpos(d)[1] - w.robot_qpos(d)[0, 1] == pytest.approx(
        g.front_distance_m + R, abs=1e-3
    )
    assert ball.sensor(d).tolist() == [1, 0]


def _drive(w: World, d: mujoco.MjData, ball: BallPhysics, profile, fraction: float) -> int:
    """Drive robot 0 kinematically through ``profile`` (robot-frame vx, vy, omega per step)
    with its dribbler at ``fraction``; return the steps its sensor saw the ball."""
    held = 0
    for vx, vy, om in profile:
        yaw = d.qpos[2]
        c, s = math.cos(yaw), math.sin(yaw)
        d.qvel[0:3] = (c * vx - s * vy, s * vx + c * vy, om)
        ball.pre_step(d)
        if fraction:
            ball.dribble(d, 0, fraction)
        mujoco.mj_step(w.model, d)
        held += int(ball.sensor(d)[0])
    return held


def _ramp(accel: float, top: float, seconds: float, h: float) -> list[float]:
    n = int(round(seconds / h))
    return [math.copysign(min(top, abs(accel) * (i + 1) * h), accel) for i in range(n)]


@pytest.mark.parametrize("manoeuvre", ["back", "brake", "strafe", "turn"])
def test_dribbler_holds_ball_through_moderate_motion(manoeuvre) -> None:
    """With the dribbler on the ball stays on the front through backing off at 3 m/s², a
    5 m/s² stop, strafing at 1 m/s and a 3 rad/s turn; with it off the ball is lost."""
    w = World(1, 0)
    d = w.make_data()
    ball = BallPhysics(w)
    h = w.timestep_s
    g = w.robot_config.geometry
    if manoeuvre == "back":
        profile = [(v, 0.0, 0.0) for v in _ramp(-3.0, 1.0, 1.5, h)]
    elif manoeuvre == "brake":
        fwd = _ramp(3.0, 1.5, 0.8, h)
        profile = [(v, 0.0, 0.0) for v in fwd]
        profile += [(max(0.0, 1.5 - 5.0 * i * h), 0.0, 0.0) for i in range(int(0.5 / h))]
    elif manoeuvre == "strafe":
        profile = [(0.0, v, 0.0) for v in _ramp(2.0, 1.0, 1.5, h)]
    else:
        profile = [(0.5, 0.0, w_) for w_ in _ramp(6.0, 3.0, 2.0, h)]
    results = {}
    for fraction in (1.0, 0.0):
        w.reset(d)
        w.set_robot(d, 0, (0.0, 0.0, 0.0))
        w.set_ball(d, (g.front_distance_m + R, 0.0, R))
        mujoco.mj_forward(w.model, d)
        ball.reset(d)
        results[fraction] = _drive(w, d, ball, profile, fraction)
    assert results[1.0] == len(profile)
    assert results[0.0] < 0.8 * len(profile)


def test_dribble_reaction_conserves_momentum() -> None:
    w = World(1, 0)
    d = w.make_data()
    ball = BallPhysics(w)
    g = w.robot_config.geometry
    w.set_robot(d, 0, (0.0, 0.0, 0.3), (0.2, 0.1, 0.5))
    w.set_ball(d, (0.0, 0.0, R))
    w.ball_qpos(d)[:2] = (g.front_distance_m + R) * np.array([math.cos(0.3), math.sin(0.3)])
    mujoco.mj_forward(w.model, d)
    ball.reset(d)
    ball.pre_step(d)
    decel = d.xfrc_applied[w.ball_body_id, :2].copy()
    assert ball.dribble(d, 0, 0.5)
    on_ball = d.xfrc_applied[w.ball_body_id, :2] - decel
    on_robot = d.xfrc_applied[w.robot_body_id[0], :2]
    np.testing.assert_allclose(on_robot, -on_ball)
    heading = np.array([math.cos(0.3), math.sin(0.3)])
    assert on_ball @ heading < 0.0  # pulled towards the robot
    # the reaction is cleared on the next step unless the hold is renewed
    mujoco.mj_step(w.model, d)
    ball.pre_step(d)
    np.testing.assert_array_equal(d.xfrc_applied[w.robot_body_id[0]], 0.0)
    # a ball away from the front is not held
    w.set_ball(d, (1.0, 1.0, R))
    assert not ball.dribble(d, 0, 1.0)


def test_kick_velocity_helpers() -> None:
    v = chip_kick_velocity(math.pi / 2, 2.0, 30.0)
    np.testing.assert_allclose(v, [0.0, 2.0 * math.cos(math.radians(30)), 1.0], atol=1e-12)
    speed = chip_speed_for_distance(4.0)
    assert speed**2 / 9.81 == pytest.approx(4.0, rel=1e-3)
