"""The MuJoCo world: scenes compile, step cleanly, and the wheel transmission is exact."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from envs import constants as C
from envs.ball import BallPhysics, chip_kick_velocity, straight_kick_velocity
from envs.field_config import (
    BallConfig,
    FieldConfig,
    PhysicsConfig,
    ball_preset,
    default_config,
)
from envs.scene import World, build_world, home_poses
from firmware_model import kinematics
from firmware_model.config import GRAVITY_M_S2, RobotConfig

SCENES = [(1, 0), (3, 3), (6, 6)]
R_BALL = BallConfig().radius_m


@pytest.fixture(scope="module")
def worlds() -> dict[tuple[int, int], World]:
    return {scene: World(*scene) for scene in SCENES}


@pytest.mark.parametrize("scene", SCENES)
def test_scene_compiles_with_expected_layout(worlds, scene) -> None:
    n_blue, n_yellow = scene
    w = worlds[scene]
    n = n_blue + n_yellow
    m = w.model
    assert (m.nq, m.nv, m.nu) == (3 * n + 7, 3 * n + 6, 4 * n)
    assert w.robot_names[:n_blue] == tuple(f"blue_{i}" for i in range(n_blue))
    assert w.robot_names[n_blue:] == tuple(f"yellow_{i}" for i in range(n_yellow))
    np.testing.assert_array_equal(w.actuator_id, np.arange(4 * n).reshape(n, 4))
    for k, name in enumerate(w.robot_names):
        act = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_ACTUATOR, int(w.actuator_id[k, 1]))
        assert act == f"{name}/wheel_1"
        assert m.actuator_trntype[w.actuator_id[k, 1]] == mujoco.mjtTrn.mjTRN_SITE
    assert not w.ctrl_limited.any()
    assert m.body_mass[w.ball_body_id] == pytest.approx(BallConfig().mass_kg)
    assert m.body_mass[w.robot_body_id] == pytest.approx([RobotConfig().geometry.mass_kg] * n)
    # the home keyframe puts robot k at its kick-off pose, the ball on the centre spot
    d = w.make_data()
    np.testing.assert_allclose(w.robot_qpos(d), home_poses(n_blue, n_yellow))
    np.testing.assert_allclose(w.ball_qpos(d)[:3], [0.0, 0.0, R_BALL])
    np.testing.assert_allclose(d.xpos[w.robot_body_id][:, :2], home_poses(n_blue, n_yellow)[:, :2])


def test_zero_robots_and_bounds() -> None:
    w = World(0, 0)
    assert (w.model.nq, w.model.nu) == (7, 0)
    with pytest.raises(ValueError):
        build_world(7, 0)
    with pytest.raises(ValueError):
        build_world(0, -1)
    with pytest.raises(ValueError):
        C.robot_prefix("red", 0)


def test_config_defaults_and_presets() -> None:
    cfg = default_config()
    assert cfg.physics.timestep_s == pytest.approx(1.0 / 600.0)
    assert cfg.physics.steps_per_frame == 10
    assert (cfg.field.length_m, cfg.field.width_m, cfg.field.goal_width_m) == (9.0, 6.0, 1.0)
    assert cfg.ball.radius_m * 2 == pytest.approx(0.043)
    er = ball_preset("erforce")
    assert (er.slide_deceleration_m_s2, er.roll_deceleration_m_s2) == (4.5, 0.35)
    with pytest.raises(ValueError):
        ball_preset("grsim")
    with pytest.raises(ValueError):
        PhysicsConfig(timestep_s=1.0 / 700.0).steps_per_frame  # noqa: B018
    with pytest.raises(ValueError):
        PhysicsConfig(integrator="verlet")
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.ball.radius_m = 0.03  # type: ignore[misc]
    w = World(1, 0, physics=PhysicsConfig(timestep_s=1.0 / 1200.0))
    assert w.model.opt.timestep == pytest.approx(1.0 / 1200.0)
    assert w.steps_per_frame == 20


def _contact_kind(w: World, geom: int) -> str:
    if geom in w.robot_geom_id:
        return "robot"
    if geom in w.wall_geom_id:
        return "wall"
    return "ball" if geom == w.ball_geom_id else "floor"


@pytest.mark.parametrize("scene", SCENES)
def test_random_wheel_forces_no_warnings_nothing_leaves(worlds, scene) -> None:
    """Every scene under random wheel forces, dribbling and kicks for 3000 steps: no MuJoCo
    warning, no NaN, every body inside the outer walls."""
    w = worlds[scene]
    m = w.model
    d = w.make_data()
    ball = BallPhysics(w)
    rng = np.random.default_rng(7)
    f = w.field_config
    ix, iy = f.wall_inner_x_m, f.wall_inner_y_m
    force = 25.0  # N per wheel, well beyond the ~4.5 N traction limit
    kicks = 0
    kinds: set[str] = set()
    for frame in range(300):
        d.ctrl[:] = rng.uniform(-force, force, m.nu)
        if frame % 15 == 0 and ball.on_ground(d):
            yaw, speed = rng.uniform(-math.pi, math.pi), rng.uniform(1.0, 8.0)
            chip = kicks % 4 == 3
            kicks += 1
            ball.kick(d, (chip_kick_velocity if chip else straight_kick_velocity)(yaw, speed))
        for _ in range(10):
            ball.pre_step(d)
            for k in range(w.n_robots):
                ball.dribble(d, k, 1.0)
            mujoco.mj_step(m, d)
            for c in d.contact[: d.ncon]:
                pair = sorted((_contact_kind(w, int(c.geom1)), _contact_kind(w, int(c.geom2))))
                kinds.add("-".join(pair))
        assert np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()
        q = w.robot_qpos(d)
        assert (np.abs(q[:, 0]) < ix).all() and (np.abs(q[:, 1]) < iy).all()
        b = w.ball_qpos(d)
        assert abs(b[0]) < ix and abs(b[1]) < iy and 0.0 < b[2] < f.wall_collision_height_m
    assert w.warnings(d) == {}
    assert all(int(d.warning[i].number) == 0 for i in range(len(d.warning)))
    assert {"ball-floor", "ball-wall", "robot-wall"} <= kinds
    if scene == (6, 6):
        assert {"robot-robot", "ball-robot"} <= kinds


def test_actuator_velocity_is_wheel_surface_speed(worlds) -> None:
    """``actuator_velocity`` equals ``J @ (vx, vy, omega)`` in the robot frame, for any pose."""
    w = worlds[(3, 3)]
    d = w.make_data()
    rng = np.random.default_rng(3)
    j = kinematics.wheel_matrix(w.robot_config.geometry)
    for _ in range(5):
        q, v = w.robot_qpos(d), w.robot_qvel(d)
        q[:, 2] = rng.uniform(-math.pi, math.pi, w.n_robots)
        v[:] = rng.normal(0.0, 2.0, (w.n_robots, 3))
        mujoco.mj_forward(w.model, d)
        yaw = q[:, 2]
        c, s = np.cos(yaw), np.sin(yaw)
        body = np.column_stack((c * v[:, 0] + s * v[:, 1], -s * v[:, 0] + c * v[:, 1], v[:, 2]))
        np.testing.assert_allclose(w.wheel_speed(d), body @ j.T, atol=1e-12)
        np.testing.assert_allclose(
            w.wheel_speed(d), kinematics.wheel_speeds(*body.T, w.robot_config.geometry)
        )


def test_wheel_force_acts_along_its_tangent(worlds) -> None:
    """``ctrl`` is the wheel force along ``t_j``: generalised force ``R(yaw) J^T F`` at rest."""
    w = worlds[(3, 3)]
    d = w.make_data()
    rng = np.random.default_rng(4)
    j = kinematics.wheel_matrix(w.robot_config.geometry)
    w.robot_qpos(d)[:, 2] = rng.uniform(-math.pi, math.pi, w.n_robots)
    forces = rng.normal(0.0, 3.0, (w.n_robots, 4))
    w.wheel_ctrl(d)[:] = forces
    mujoco.mj_forward(w.model, d)
    body = forces @ j  # (Fx, Fy, Tz) in the robot frame
    yaw = w.robot_qpos(d)[:, 2]
    c, s = np.cos(yaw), np.sin(yaw)
    world = np.column_stack((c * body[:, 0] - s * body[:, 1], s * body[:, 0] + c * body[:, 1]))
    gen = d.qfrc_actuator[: 3 * w.n_robots].reshape(w.n_robots, 3)
    np.testing.assert_allclose(gen[:, :2], world, atol=1e-12)
    np.testing.assert_allclose(gen[:, 2], body[:, 2], atol=1e-12)


def test_viscous_wheel_loss_and_rotor_inertia() -> None:
    cfg = RobotConfig()
    w = World(1, 0)
    d = w.make_data()
    w.set_robot(d, 0, (0.0, 0.0, 0.4), (1.0, -0.5, 2.0))
    mujoco.mj_forward(w.model, d)
    np.testing.assert_allclose(
        d.actuator_force, -cfg.traction.viscous_loss_n_s_m * d.actuator_velocity, atol=1e-12
    )
    bare = World(1, 0, physics=PhysicsConfig(reflected_rotor_inertia=False))
    assert w.model.dof_armature[0] > 0.1 and bare.model.dof_armature[0] == 0.0
    # the slide armature is the average reflected rotor mass over directions: trace / 2
    j = kinematics.wheel_matrix(cfg.geometry)
    m_r = cfg.motor.rotor_inertia_kg_m2 * cfg.motor.gear_ratio**2 / cfg.geometry.wheel_radius_m**2
    assert w.model.dof_armature[0] == pytest.approx(m_r * (j[:, :2] ** 2).sum() / 2)
    assert w.model.dof_armature[2] == pytest.approx(m_r * (j[:, 2] ** 2).sum())


def test_robot_never_touches_floor_and_is_planar(worlds) -> None:
    w = worlds[(6, 6)]
    d = w.make_data()
    d.ctrl[:] = 3.0
    for _ in range(600):
        mujoco.mj_step(w.model, d)
    robot_geoms = set(w.robot_geom_id.tolist())
    for c in d.contact[: d.ncon]:
        pair = {int(c.geom1), int(c.geom2)}
        assert not (w.floor_geom_id in pair and pair & robot_geoms)
    np.testing.assert_allclose(d.xpos[w.robot_body_id][:, 2], 0.0, atol=1e-12)


def test_ball_rests_against_flat_front() -> None:
    """A ball pushed onto the front stops at ``front_distance + radius``, not at the hull's
    radius: the collision geometry has the flat front."""
    w = World(1, 0)
    d = w.make_data()
    g = w.robot_config.geometry
    w.set_robot(d, 0, (0.0, 0.0, 0.0))
    w.set_ball(d, (0.2, 0.02, R_BALL), (-0.5, 0.0, 0.0))
    bid = w.ball_body_id
    for _ in range(1200):
        w.set_robot(d, 0, (0.0, 0.0, 0.0))
        d.xfrc_applied[bid, 0] = -0.2  # a steady push towards the robot
        mujoco.mj_step(w.model, d)
    assert d.qpos[3] == pytest.approx(g.front_distance_m + R_BALL, abs=2e-4)
    assert g.front_distance_m + R_BALL < g.radius_m + R_BALL - 0.005


@pytest.mark.parametrize("speed", [2.0, 5.0, 8.0])
def test_contact_restitution(speed) -> None:
    """Ball against a wall and a robot: the configured restitution of the relative normal
    velocity."""
    w = World(1, 0)
    d = w.make_data()
    ball = BallPhysics(w)
    cases = [
        ((4.9, 1.0, R_BALL), (speed, 0.0, 0.0), w.ball_config.wall_restitution),
        ((0.7, 0.0, R_BALL), (-speed, 0.0, 0.0), w.physics_config.robot_restitution),
    ]
    for pos, vel, e in cases:
        w.reset(d)
        w.set_robot(d, 0, (0.0, 0.0, 0.0))
        w.set_ball(d, pos, vel)
        ball.reset(d)
        v_in = None
        for _ in range(600):
            before = d.qvel[3]
            w.set_robot(d, 0, (0.0, 0.0, 0.0))  # at rest before the impact step
            ball.pre_step(d)
            mujoco.mj_step(w.model, d)
            if d.qvel[3] * vel[0] < 0.0:
                v_in, v_out = before, d.qvel[3] - d.qvel[0]  # relative to the robot
                break
        assert v_in is not None
        assert -v_out / v_in == pytest.approx(e, rel=0.06)


def test_field_geometry_walls_and_goal() -> None:
    """A ball rolled into the goal stops at the goal's back wall; one rolled beside the goal
    reaches the outer wall; the goal is 1 m wide and 0.18 m deep."""
    f = FieldConfig()
    w = World(0, 0)
    d = w.make_data()
    ball = BallPhysics(w)
    m = w.model
    back = m.geom(C.GOAL_NAMES[0] + "_back")
    side = m.geom(C.GOAL_NAMES[0] + "_pos_y")
    assert back.pos[0] - back.size[0] == pytest.approx(f.half_length_m + f.goal_depth_m)
    assert side.pos[1] - side.size[1] == pytest.approx(0.5 * f.goal_width_m)
    wall = m.geom(C.WALL_NAMES[2])
    assert wall.pos[1] - wall.size[1] == pytest.approx(f.wall_inner_y_m)
    for y, stop in ((0.3, f.half_length_m + f.goal_depth_m), (0.8, f.wall_inner_x_m)):
        w.set_ball(d, (3.5, y, R_BALL))
        ball.reset(d)
        ball.kick(d, (2.5, 0.0, 0.0))
        x_max = 0.0
        for _ in range(1200):
            ball.pre_step(d)
            mujoco.mj_step(m, d)
            x_max = max(x_max, d.qpos[0])
        assert x_max == pytest.approx(stop - R_BALL, abs=5e-3)
        assert d.qvel[0] < 0.0 or d.qvel[0] == 0.0  # bounced back
    assert w.warnings(d) == {}


def test_discard_visual_keeps_physics() -> None:
    full = World(3, 3)
    lean = World(3, 3, physics=PhysicsConfig(discard_visual=True))
    assert lean.model.ngeom < full.model.ngeom
    final = []
    for w in (full, lean):
        d = w.make_data()
        d.ctrl[:] = np.linspace(-2.0, 2.0, w.model.nu)
        for _ in range(300):
            mujoco.mj_step(w.model, d)
        final.append(d.qpos.copy())
    np.testing.assert_allclose(final[0], final[1], atol=1e-9)


def test_gravity_from_robot_config() -> None:
    w = World(0, 0)
    assert w.model.opt.gravity[2] == pytest.approx(-GRAVITY_M_S2)
