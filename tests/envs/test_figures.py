"""The simulated world's figures, pinned by value (see tests/firmware_model/test_figures.py).

The field and the ball are the 2015 SSL rules' and TIGERs Mannheim's ball model
(classical/field.py gives the sources). Each figure is written here as a literal and, where
it is cheap, checked in the MuJoCo model the builder makes and in the ball's motion, so
that a change to the config, to the builder or to the ball model shows up here.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from envs.ball import BallPhysics
from envs.field_config import BallConfig, FieldConfig, PhysicsConfig, ball_preset
from envs.scene import World


def test_field_2015_rules() -> None:
    f = FieldConfig()
    assert (f.length_m, f.width_m) == pytest.approx((9.0, 6.0))  # 9 m x 6 m (rules 2015)
    assert f.goal_width_m == pytest.approx(1.0)  # 1 m goals (rules 2015)
    assert f.goal_depth_m == pytest.approx(0.18)  # 180 mm (rules 2015)
    assert f.defense_radius_m == pytest.approx(1.0)  # 1 m (rules 2015)
    assert f.center_circle_radius_m == pytest.approx(0.5)  # 500 mm (rules 2015)


def test_ball_tigers_model() -> None:
    b = BallConfig()
    assert 2.0 * b.radius_m == pytest.approx(0.043)  # 43 mm golf ball (rules 2015)
    assert b.mass_kg == pytest.approx(0.046)  # 46 g (rules 2015)
    assert b.slide_deceleration_m_s2 == pytest.approx(3.0)  # TIGERs: sliding -3.0 m/s^2
    assert b.roll_deceleration_m_s2 == pytest.approx(0.26)  # TIGERs: rolling -0.26 m/s^2
    assert b.switch_ratio == pytest.approx(0.64)  # TIGERs: switch at 0.64 of the kick
    er = ball_preset("erforce")  # ER-Force: -4.5 / -0.35 m/s^2
    assert (er.slide_deceleration_m_s2, er.roll_deceleration_m_s2) == pytest.approx((4.5, 0.35))


def test_physics_step() -> None:
    p = PhysicsConfig()
    assert p.timestep_s == pytest.approx(1.0 / 600.0)  # chosen: 10 steps per 1/60 s frame
    assert p.steps_per_frame == 10


def test_the_built_model_has_the_figures() -> None:
    w = World(1, 0)
    m = w.model
    assert m.opt.timestep == pytest.approx(1.0 / 600.0)
    assert m.body_mass[w.robot_body_id[0]] == pytest.approx(2.3)  # 2.3 kg robot
    assert m.body_mass[w.ball_body_id] == pytest.approx(0.046)  # 46 g ball
    assert m.geom_size[w.ball_geom_id][0] == pytest.approx(0.0215)  # 43 mm ball
    # the hull's vertices in the field frame, about the robot's centre: 178 mm across
    d = w.make_data()
    mujoco.mj_forward(m, d)
    geom = w.robot_geom_id[0]
    mesh = m.geom_dataid[geom]
    start, count = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]
    verts = (
        d.geom_xpos[geom] + m.mesh_vert[start : start + count] @ d.geom_xmat[geom].reshape(3, 3).T
    )
    rel = verts - d.xpos[w.robot_body_id[0]]
    assert np.hypot(rel[:, 0], rel[:, 1]).max() == pytest.approx(0.089, abs=1e-5)
    assert rel[:, 2].max() - rel[:, 2].min() == pytest.approx(0.125, abs=1e-5)  # 125 mm high
    # the goal mouths: inner faces of the posts at |y| = 0.5 m, goal line at |x| = 4.5 m
    for name in ("goal_pos_x_pos_y", "goal_neg_x_neg_y"):
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, name)
        x, y = m.geom_pos[g][:2]
        hx, hy = m.geom_size[g][:2]
        assert abs(x) - hx == pytest.approx(4.5)
        assert abs(y) - hy == pytest.approx(0.5)


def test_ball_decelerates_at_3_0_then_0_26_from_0_64_of_the_kick() -> None:
    """A 2 m/s kick in the simulator: sliding at 3.0 m/s^2 to 1.28 m/s, then rolling at
    0.26 m/s^2 (TIGERs), measured from the ball's motion, not read from the config."""
    w = World(0, 0, field=FieldConfig(length_m=20.0))
    d = w.make_data()
    ball = BallPhysics(w)
    w.set_ball(d, (-8.0, 0.0, 0.0215))
    ball.reset(d)
    ball.kick(d, (2.0, 0.0, 0.0))
    n = 600 * 3
    speed = np.empty(n)
    for i in range(n):
        ball.pre_step(d)
        mujoco.mj_step(w.model, d)
        speed[i] = math.hypot(*d.qvel[w.ball_qvel_adr : w.ball_qvel_adr + 2])
    t = np.arange(1, n + 1) / 600.0
    slide = (speed > 1.28 + 0.02) & (speed < 2.0 - 0.02)
    roll = (speed < 1.28 - 0.02) & (speed > 0.1)
    assert np.polyfit(t[slide], speed[slide], 1)[0] == pytest.approx(-3.0, rel=0.05)
    assert np.polyfit(t[roll], speed[roll], 1)[0] == pytest.approx(-0.26, rel=0.05)
    t_switch = (2.0 - 1.28) / 3.0
    assert speed[round(t_switch * 600.0)] == pytest.approx(1.28, abs=0.01)
