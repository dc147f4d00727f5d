"""The MuJoCo world of the SSL simulator, built with ``MjSpec``.

:func:`build_world` returns the spec: the 2015 field (floor, visual markings, goals, outer
walls), up to six robots per team and the ball. :class:`World` compiles it and resolves
every id and address once, so that nothing is looked up by name while stepping.

Robots. One robot spec is built per :func:`build_world` call (:func:`build_robot_spec`) and a
copy of it is attached per robot under the prefix ``"blue_0/"`` … (MuJoCo 4 refuses to attach
one spec twice). Each robot body has three planar joints at ground height: slide along world
x, slide along world y, hinge about z, so ``qpos`` of a robot is its world ``(x, y, yaw)``
and ``qvel`` its world ``(vx, vy, omega)``. Planar joints rather than a free joint: the
robot never tips in the SSL, and a free joint needs floor contacts to stand on (about four
per robot every step) and three more degrees of freedom, for nothing the firmware model can
use: measured, a 6v6 step costs about 75 µs with free joints standing on the floor against
19 µs planar. The robot body does not collide with the floor at all.

Wheels. Four sites at ``(d cos a_j, d sin a_j, wheel_radius)`` carry motor actuators with SITE
transmission and gear ``(-sin a_j, cos a_j, 0, 0, 0, 0)`` in the robot frame: ``ctrl[4k + j]``
is wheel ``j``'s drive force in N along its counter-clockwise tangent ``t_j``, and
``data.actuator_velocity[4k + j]`` is exactly its surface speed
``s_j = -sin a_j vx + cos a_j vy + d omega`` (robot frame), the quantity the firmware
model's encoders measure (:mod:`firmware_model.kinematics`). Robot ``k`` (blue first, then
yellow, by index) owns ``ctrl[4k:4k + 4]``; ctrl is not limited. With
``PhysicsConfig.wheel_viscous_loss`` the actuators carry the wheels' viscous loss as an
affine velocity bias, so ``actuator_force = ctrl - c * s_j`` (exact, no Python work). The
Coulomb part of the wheel losses (``TractionConfig.rolling_resistance``) is not applied
here.

Reflected rotor inertia. The motor rotors add ``m_r J^T J`` to the robot's body-frame mass
matrix (``m_r = rotor_inertia * gear**2 / wheel_radius**2``, as in
:class:`firmware_model.plant.RigidBodyPlant`). MuJoCo can put armature only on joints and
tendons, and the wheel directions turn with the robot, so the world-frame joints carry the
rotation-invariant part: ``m_r * trace(J_xy^T J_xy) / 2`` on each slide and
``m_r * sum(d**2)`` on the hinge. For the default wheel angles this is exact on average and
off by +-2.6 % of the robot's effective mass along the body axes; the small
translation-rotation coupling of the asymmetric wheel layout is left out.

Collision geometry. The robot's collision geom is a convex mesh: the 178 mm cylinder cut by
the chord of the flat front at ``front_distance_m`` (a ball rests against a flat face, as on
the real robot). Visual geoms (the same hull and a team-coloured dot) are in their own
default class, never collide, and can be dropped with ``PhysicsConfig.discard_visual``.

Contacts (bit filters in :mod:`envs.constants`): the robot collides with robots, walls and
the ball, not with the floor; the ball with floor, walls and robots. All contacts are
frictionless (condim 1): the ball's deceleration is the two-phase model of :mod:`envs.ball`,
which a floor friction or rolling friction would fight, and ball spin is not modelled.
Restitution comes from the contact damping: with a stiff impedance and a small position
stiffness, a contact damping of ``(1 + e) / timestep`` turns the approach velocity ``v`` into
``-e v`` within one step (:func:`restitution_solref`), whatever the impact speed. Geom
priorities pick the parameters: floor (3, critically damped, bounces are the ball
model's) > robot (2, ``PhysicsConfig.robot_restitution``) > ball (1,
``BallConfig.wall_restitution``) > walls (0).

Time: the default step is 1/600 s (:class:`~envs.field_config.PhysicsConfig`), 10 steps per
1/60 s frame.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import NDArray

from envs import constants as C
from envs.field_config import BallConfig, FieldConfig, PhysicsConfig
from envs.scene_geometry import HIDDEN_RGBA, add_field, hull_vertices
from firmware_model import kinematics
from firmware_model.config import GRAVITY_M_S2, RobotConfig
from firmware_model.plant import reflected_rotor_mass

__all__ = [
    "CONTACT_SOLIMP",
    "TEAM_RGBA",
    "World",
    "build_robot_spec",
    "build_world",
    "home_poses",
    "restitution_solref",
]

CONTACT_SOLIMP = (0.995, 0.995, 0.001, 0.5, 2.0)
"""A stiff, constant impedance for ball and robot contacts, so that the solver applies the
reference acceleration almost fully (:func:`restitution_solref`)."""

TEAM_RGBA = {"blue": (0.15, 0.35, 1.0, 1.0), "yellow": (1.0, 0.85, 0.1, 1.0)}
_TEAM_DOT_RADIUS_M = 0.025  # SSL-Vision standard pattern: 50 mm centre dot
_ROBOT_RGBA = (0.12, 0.12, 0.12, 1.0)
_BALL_RGBA = (1.0, 0.45, 0.0, 1.0)
_OFFSCREEN = (1920, 1080)

_INTEGRATOR = {
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
_SOLVER = {
    "newton": mujoco.mjtSolver.mjSOL_NEWTON,
    "cg": mujoco.mjtSolver.mjSOL_CG,
    "pgs": mujoco.mjtSolver.mjSOL_PGS,
}


def restitution_solref(
    restitution: float, stiffness: float, timestep_s: float
) -> tuple[float, float]:
    """Direct-format ``solref`` (``(-stiffness, -damping)``) giving restitution ``e``.

    With the impedance :data:`CONTACT_SOLIMP` (``d`` close to 1) the solver makes the
    normal velocity after a step ``v + h * a_ref`` with ``a_ref = -damping * v - k * r``;
    ``damping = (1 + e) / h`` gives ``-e * v`` in one step, whatever the impact speed. The
    small ``stiffness`` only pushes a resting body out of a slight penetration; it adds
    1 % to 3 % to ``e`` (measured: 0.50 at 2 m/s to 0.51 at 8 m/s against a wall for
    ``e = 0.5``).
    """
    if not 0.0 <= restitution <= 1.0:
        raise ValueError(f"restitution must be in [0, 1], got {restitution}")
    return (-float(stiffness), -(1.0 + restitution) / timestep_s)


# ----------------------------------------------------------------------------------------
# robot
# ----------------------------------------------------------------------------------------


def _robot_defaults(
    spec: mujoco.MjSpec, physics: PhysicsConfig
) -> tuple[mujoco.MjsDefault, mujoco.MjsDefault]:
    """The robot spec's default classes: visual geoms (no contacts, no mass) and collision
    geoms (robot-robot and robot-wall contacts with the robots' restitution)."""
    visual = spec.add_default(C.CLASS_VISUAL, spec.default)
    visual.geom.contype = 0
    visual.geom.conaffinity = 0
    visual.geom.group = C.GROUP_VISUAL
    visual.geom.density = 0.0
    collision = spec.add_default(C.CLASS_COLLISION, spec.default)
    collision.geom.contype = C.BIT_ROBOT
    collision.geom.conaffinity = C.BIT_ROBOT | C.BIT_WALL
    collision.geom.condim = 1
    collision.geom.priority = 2
    collision.geom.group = C.GROUP_COLLISION
    collision.geom.solref = restitution_solref(
        physics.robot_restitution, physics.contact_stiffness, physics.timestep_s
    )
    collision.geom.solimp = CONTACT_SOLIMP
    collision.geom.rgba = HIDDEN_RGBA
    return visual, collision


def _add_wheels(
    spec: mujoco.MjSpec,
    body: mujoco.MjsBody,
    robot: RobotConfig,
    physics: PhysicsConfig,
    j: NDArray[np.float64],
) -> None:
    """The four wheel sites and their motor actuators (force along each wheel's tangent,
    ``j`` the wheel matrix), with the wheels' viscous loss as an affine bias."""
    g = robot.geometry
    viscous = robot.traction.viscous_loss_n_s_m if physics.wheel_viscous_loss else 0.0
    bias = np.zeros(10)
    bias[2] = -viscous
    d = g.wheel_distance_m
    for k, alpha_deg in enumerate(g.wheel_angles_deg):
        a = math.radians(alpha_deg)
        body.add_site(
            name=C.wheel_site(k), pos=[d * math.cos(a), d * math.sin(a), g.wheel_radius_m]
        )
        spec.add_actuator(
            name=C.wheel_actuator(k),
            trntype=mujoco.mjtTrn.mjTRN_SITE,
            target=C.wheel_site(k),
            gear=[j[k, 0], j[k, 1], 0.0, 0.0, 0.0, 0.0],
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            gainprm=[1.0] + [0.0] * 9,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE if viscous else mujoco.mjtBias.mjBIAS_NONE,
            biasprm=bias.tolist(),
            ctrllimited=mujoco.mjtLimited.mjLIMITED_FALSE,
            forcelimited=mujoco.mjtLimited.mjLIMITED_FALSE,
        )


def build_robot_spec(
    robot: RobotConfig | None = None,
    ball: BallConfig | None = None,
    physics: PhysicsConfig | None = None,
) -> mujoco.MjSpec:
    """One robot as its own spec, with local names (:mod:`envs.constants`).

    Args:
        robot: robot figures (geometry, motor, traction); the default robot when ``None``.
        ball: only its radius is used, for the height of the front site.
        physics: contact and actuator options.

    Returns:
        A spec whose world body holds the robot body at the origin, facing +x.
    """
    robot = RobotConfig() if robot is None else robot
    ball = BallConfig() if ball is None else ball
    physics = PhysicsConfig() if physics is None else physics
    g = robot.geometry
    spec = mujoco.MjSpec()

    visual, collision = _robot_defaults(spec, physics)

    spec.add_mesh(name=C.HULL_MESH, uservert=hull_vertices(robot))

    j = kinematics.wheel_matrix(g)
    rotor = reflected_rotor_mass(robot) if physics.reflected_rotor_inertia else 0.0
    jtj = j.T @ j
    slide_armature = rotor * 0.5 * (jtj[0, 0] + jtj[1, 1])
    hinge_armature = rotor * jtj[2, 2]

    r, h, m = g.radius_m, g.height_m, g.mass_kg
    i_xy = m * (3.0 * r * r + h * h) / 12.0
    body = spec.worldbody.add_body(
        name=C.ROBOT_BODY,
        mass=m,
        ipos=[0.0, 0.0, 0.5 * h],
        inertia=[i_xy, i_xy, g.inertia_zz],
        explicitinertial=True,
    )
    slide, hinge = mujoco.mjtJoint.mjJNT_SLIDE, mujoco.mjtJoint.mjJNT_HINGE
    for name, jtype, axis, armature in zip(
        C.ROBOT_JOINTS,
        (slide, slide, hinge),
        ([1, 0, 0], [0, 1, 0], [0, 0, 1]),
        (slide_armature, slide_armature, hinge_armature),
        strict=True,
    ):
        body.add_joint(name=name, type=jtype, axis=axis, armature=armature)

    mesh_geom = mujoco.mjtGeom.mjGEOM_MESH
    body.add_geom(
        default=collision, name=C.ROBOT_COLLISION_GEOM, type=mesh_geom, meshname=C.HULL_MESH
    )
    body.add_geom(
        default=visual,
        name=C.ROBOT_VISUAL_GEOM,
        type=mesh_geom,
        meshname=C.HULL_MESH,
        rgba=_ROBOT_RGBA,
    )
    body.add_geom(
        default=visual,
        name=C.ROBOT_TEAM_GEOM,
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[_TEAM_DOT_RADIUS_M, 0.0005, 0.0],
        pos=[0.0, 0.0, h + 0.0005],
        rgba=TEAM_RGBA["blue"],
    )
    body.add_site(name=C.FRONT_SITE, pos=[g.front_distance_m, 0.0, ball.radius_m])

    _add_wheels(spec, body, robot, physics, j)
    return spec


# ----------------------------------------------------------------------------------------
# world
# ----------------------------------------------------------------------------------------


def home_poses(n_blue: int, n_yellow: int, field: FieldConfig | None = None) -> NDArray:
    """Kick-off poses ``(n, 3)`` of ``(x, y, yaw)``: blue in the -x half facing +x, yellow
    point-mirrored, all outside the centre circle."""
    f = FieldConfig() if field is None else field
    hl, hw = f.half_length_m, f.half_width_m
    slots = [(-0.9, 0.0), (-0.5, -0.33), (-0.5, 0.33), (-0.25, -0.67), (-0.25, 0.67)]
    slots.append((-0.15, 0.0))
    poses = [(fx * hl, fy * hw, 0.0) for fx, fy in slots[:n_blue]]
    poses += [(-fx * hl, -fy * hw, math.pi) for fx, fy in slots[:n_yellow]]
    return np.array(poses, dtype=np.float64).reshape(n_blue + n_yellow, 3)


def _check_counts(n_blue: int, n_yellow: int) -> None:
    for team, n in (("blue", n_blue), ("yellow", n_yellow)):
        if int(n) != n or not 0 <= n <= C.MAX_ROBOTS_PER_TEAM:
            raise ValueError(f"n_{team} must be an integer in [0, {C.MAX_ROBOTS_PER_TEAM}]")


def _world_spec(field: FieldConfig, physics: PhysicsConfig) -> mujoco.MjSpec:
    """An empty world spec with the solver options, the camera statistics and the light."""
    spec = mujoco.MjSpec()
    spec.modelname = "ssl_world"
    opt = spec.option
    opt.timestep = physics.timestep_s
    opt.integrator = _INTEGRATOR[physics.integrator]
    opt.solver = _SOLVER[physics.solver]
    opt.iterations = physics.iterations
    opt.ls_iterations = physics.ls_iterations
    opt.tolerance = physics.tolerance
    opt.gravity = [0.0, 0.0, -GRAVITY_M_S2]
    opt.cone = mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.compiler.discardvisual = physics.discard_visual
    spec.stat.center = [0.0, 0.0, 0.0]
    spec.stat.extent = field.length_m
    spec.visual.global_.offwidth = _OFFSCREEN[0]  # room for a 1080p offscreen renderer
    spec.visual.global_.offheight = _OFFSCREEN[1]
    spec.visual.global_.elevation = -60.0
    world = spec.worldbody
    world.add_light(
        name="sun",
        type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
        pos=[0.0, 0.0, 6.0],
        dir=[0.0, 0.0, -1.0],
        diffuse=[0.6, 0.6, 0.6],
        castshadow=False,
    )
    spec.visual.headlight.ambient = [0.3, 0.3, 0.3]
    return spec


def _add_ball(world: mujoco.MjsBody, ball: BallConfig, physics: PhysicsConfig) -> None:
    """The ball: a sphere on a free joint (last in ``qpos``)."""
    ball_body = world.add_body(name=C.BALL_BODY, pos=[0.0, 0.0, ball.radius_m])
    ball_body.add_freejoint(name=C.BALL_JOINT)
    ball_body.add_geom(
        name=C.BALL_GEOM,
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[ball.radius_m, 0.0, 0.0],
        mass=ball.mass_kg,
        contype=C.BIT_BALL,
        conaffinity=C.BIT_FLOOR | C.BIT_WALL | C.BIT_ROBOT,
        condim=1,
        priority=1,
        solref=restitution_solref(
            ball.wall_restitution, physics.contact_stiffness, physics.timestep_s
        ),
        solimp=CONTACT_SOLIMP,
        rgba=_BALL_RGBA,
    )


def build_world(
    n_blue: int,
    n_yellow: int,
    robot: RobotConfig | None = None,
    field: FieldConfig | None = None,
    ball: BallConfig | None = None,
    physics: PhysicsConfig | None = None,
) -> mujoco.MjSpec:
    """The world spec: field, ``n_blue`` + ``n_yellow`` robots and the ball.

    Robots are attached blue first, then yellow, by index; the ball body comes last, so
    ``qpos`` is ``[x, y, yaw] * n_robots + [ball xyz, ball quat]`` and ``ctrl`` is four wheel
    forces per robot in the same order. A keyframe :data:`~envs.constants.HOME_KEY` holds the
    kick-off poses (:func:`home_poses`) with the ball at the centre spot.

    Args:
        n_blue, n_yellow: robots per team, 0 to 6 each.
        robot, field, ball, physics: configuration; defaults when ``None``.
    """
    _check_counts(n_blue, n_yellow)
    robot = RobotConfig() if robot is None else robot
    field = FieldConfig() if field is None else field
    ball = BallConfig() if ball is None else ball
    physics = PhysicsConfig() if physics is None else physics

    spec = _world_spec(field, physics)
    world = spec.worldbody
    add_field(spec, field, physics)

    # robots: one spec, a copy attached per robot
    robot_spec = build_robot_spec(robot, ball, physics)
    for team, count in zip(C.TEAMS, (n_blue, n_yellow), strict=True):
        for i in range(count):
            copy = robot_spec.copy()
            copy.geom(C.ROBOT_TEAM_GEOM).rgba = TEAM_RGBA[team]
            spec.attach(copy, prefix=C.robot_prefix(team, i), frame=world.add_frame())

    _add_ball(world, ball, physics)

    poses = home_poses(n_blue, n_yellow, field)
    qpos = np.concatenate([poses.ravel(), [0.0, 0.0, ball.radius_m, 1.0, 0.0, 0.0, 0.0]])
    spec.add_key(name=C.HOME_KEY, qpos=qpos.tolist())
    return spec


_JOINT, _BODY, _GEOM, _ACTUATOR = (
    mujoco.mjtObj.mjOBJ_JOINT,
    mujoco.mjtObj.mjOBJ_BODY,
    mujoco.mjtObj.mjOBJ_GEOM,
    mujoco.mjtObj.mjOBJ_ACTUATOR,
)


def _ident(m: mujoco.MjModel, obj: mujoco.mjtObj, name: str) -> int:
    """The id of ``name`` in the compiled world (raises if it is missing)."""
    i = mujoco.mj_name2id(m, obj, name)
    if i < 0:
        raise RuntimeError(f"{name!r} missing from the compiled world")
    return i


class World:
    """The compiled world with every id and address resolved once.

    Layout (asserted at construction): robot ``k`` (blue first, then yellow, by index) has
    ``qpos[3k:3k + 3] = (x, y, yaw)`` in the world frame, ``qvel[3k:3k + 3] = (vx, vy,
    omega)`` in the world frame and ``ctrl[4k:4k + 4]`` = its wheel forces; the ball follows
    the robots (``qpos`` xyz + quaternion, ``qvel`` linear + angular).

    Attributes:
        model: the compiled ``MjModel``.
        spec: the ``MjSpec`` it was compiled from.
        n_blue, n_yellow, n_robots: robot counts.
        robot_names: ``("blue_0", …, "yellow_0", …)`` in robot order.
        robot_team: team name per robot.
        robot_qpos_adr, robot_qvel_adr: ``(n,)`` address of each robot's x joint (y and yaw
            follow).
        robot_body_id, robot_geom_id: ``(n,)`` body and collision-geom ids.
        actuator_id: ``(n, 4)`` wheel actuator ids (equal to ``4k + j``).
        ctrl_range: ``(nu, 2)`` control ranges; ``ctrl_limited`` says which apply (none by
            default).
        ball_body_id, ball_geom_id, ball_joint_id: ids.
        ball_qpos_adr, ball_qvel_adr: first ``qpos`` / ``qvel`` address of the ball.
        floor_geom_id: the floor plane.
        wall_geom_id: ids of the outer walls and goal walls (collision geoms).
        home_key_id: the kick-off keyframe.
        timestep_s, steps_per_frame: the physics step and steps per 1/60 s frame.
    """

    def __init__(
        self,
        n_blue: int = 1,
        n_yellow: int = 0,
        robot: RobotConfig | None = None,
        field: FieldConfig | None = None,
        ball: BallConfig | None = None,
        physics: PhysicsConfig | None = None,
    ) -> None:
        self.robot_config = RobotConfig() if robot is None else robot
        self.field_config = FieldConfig() if field is None else field
        self.ball_config = BallConfig() if ball is None else ball
        self.physics_config = PhysicsConfig() if physics is None else physics
        self.spec = build_world(
            n_blue,
            n_yellow,
            self.robot_config,
            self.field_config,
            self.ball_config,
            self.physics_config,
        )
        self.model = self.spec.compile()
        m = self.model
        self.n_blue, self.n_yellow = int(n_blue), int(n_yellow)
        self.n_robots = self.n_blue + self.n_yellow
        self.timestep_s = float(m.opt.timestep)
        self.steps_per_frame = self.physics_config.steps_per_frame

        teams = [(t, i) for t, c in zip(C.TEAMS, (n_blue, n_yellow), strict=True) for i in range(c)]
        self.robot_team = tuple(t for t, _ in teams)
        self.robot_names = tuple(f"{t}_{i}" for t, i in teams)
        self._resolve_robots(teams)
        self._resolve_ball_and_field()
        self._robot_slice = slice(0, 3 * self.n_robots)

    def _resolve_robots(self, teams: list[tuple[str, int]]) -> None:
        """The robots' joint addresses, body, geom and actuator ids (checked to be the
        leading ``qpos``/``qvel`` block and the actuators in robot order)."""
        m, n = self.model, self.n_robots
        ident = functools.partial(_ident, m)
        jnt, body, geom, act = _JOINT, _BODY, _GEOM, _ACTUATOR
        joint_ids = np.array(
            [[ident(jnt, C.robot_name(t, i, jn)) for jn in C.ROBOT_JOINTS] for t, i in teams],
            dtype=np.int64,
        ).reshape(n, 3)
        qpos_adr = m.jnt_qposadr[joint_ids]
        qvel_adr = m.jnt_dofadr[joint_ids]
        expected = np.arange(3 * n).reshape(n, 3)
        if not (np.array_equal(qpos_adr, expected) and np.array_equal(qvel_adr, expected)):
            raise RuntimeError("robot joints are not the leading qpos/qvel block")
        self.robot_qpos_adr = qpos_adr[:, 0].copy()
        self.robot_qvel_adr = qvel_adr[:, 0].copy()
        self.robot_body_id = np.array(
            [ident(body, C.robot_name(t, i, C.ROBOT_BODY)) for t, i in teams], dtype=np.int64
        )
        self.robot_geom_id = np.array(
            [ident(geom, C.robot_name(t, i, C.ROBOT_COLLISION_GEOM)) for t, i in teams],
            dtype=np.int64,
        )
        self.actuator_id = np.array(
            [
                [ident(act, C.robot_name(t, i, C.wheel_actuator(j))) for j in range(C.WHEELS)]
                for t, i in teams
            ],
            dtype=np.int64,
        ).reshape(n, C.WHEELS)
        if not np.array_equal(self.actuator_id.ravel(), np.arange(m.nu)):
            raise RuntimeError("wheel actuators are not in robot order")
        self.ctrl_range = m.actuator_ctrlrange.copy()
        self.ctrl_limited = m.actuator_ctrllimited.astype(bool)

    def _resolve_ball_and_field(self) -> None:
        """The ball's ids and addresses (checked to follow the robots), the floor's, the
        walls' and goals' geom ids and the home keyframe."""
        m, n = self.model, self.n_robots
        ident = functools.partial(_ident, m)
        body, geom, jnt = _BODY, _GEOM, _JOINT
        self.ball_body_id = ident(body, C.BALL_BODY)
        self.ball_geom_id = ident(geom, C.BALL_GEOM)
        self.ball_joint_id = ident(jnt, C.BALL_JOINT)
        self.ball_qpos_adr = int(m.jnt_qposadr[self.ball_joint_id])
        self.ball_qvel_adr = int(m.jnt_dofadr[self.ball_joint_id])
        if self.ball_qpos_adr != 3 * n or m.nq != 3 * n + 7 or m.nv != 3 * n + 6:
            raise RuntimeError("unexpected qpos layout")
        self.floor_geom_id = ident(geom, C.FLOOR_GEOM)
        wall_names = list(C.WALL_NAMES)
        wall_names += [f"{g}_{s}" for g in C.GOAL_NAMES for s in ("back", "pos_y", "neg_y")]
        self.wall_geom_id = np.array([ident(geom, w) for w in wall_names], dtype=np.int64)
        self.home_key_id = ident(mujoco.mjtObj.mjOBJ_KEY, C.HOME_KEY)

    # ------------------------------------------------------------------ data and views

    def make_data(self) -> mujoco.MjData:
        """A new ``MjData`` at the kick-off keyframe, forward-computed."""
        data = mujoco.MjData(self.model)
        self.reset(data)
        return data

    def reset(self, data: mujoco.MjData) -> None:
        """Reset ``data`` to the kick-off keyframe and run ``mj_forward``."""
        mujoco.mj_resetDataKeyframe(self.model, data, self.home_key_id)
        mujoco.mj_forward(self.model, data)

    def robot_qpos(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """``(n, 3)`` writable view of every robot's world ``(x, y, yaw)``."""
        return data.qpos[self._robot_slice].reshape(self.n_robots, 3)

    def robot_qvel(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """``(n, 3)`` writable view of every robot's world ``(vx, vy, omega)``."""
        return data.qvel[self._robot_slice].reshape(self.n_robots, 3)

    def ball_qpos(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """``(7,)`` view: ball position and quaternion."""
        a = self.ball_qpos_adr
        return data.qpos[a : a + 7]

    def ball_qvel(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """``(6,)`` view: ball linear (world) and angular velocity."""
        a = self.ball_qvel_adr
        return data.qvel[a : a + 6]

    def wheel_ctrl(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """``(n, 4)`` writable view of the wheel forces (N along each ``t_j``)."""
        return data.ctrl.reshape(self.n_robots, C.WHEELS)

    def wheel_speed(self, data: mujoco.MjData) -> NDArray[np.float64]:
        """``(n, 4)`` view of the wheel surface speeds (m/s), valid after a step/forward."""
        return data.actuator_velocity.reshape(self.n_robots, C.WHEELS)

    def robot_index(self, team: str, index: int) -> int:
        """Robot order index of ``team``'s robot ``index``."""
        name = f"{team}_{index}"
        if name not in self.robot_names:
            raise ValueError(f"no robot {name!r} in this world ({self.robot_names})")
        return self.robot_names.index(name)

    def set_robot(
        self,
        data: mujoco.MjData,
        k: int,
        pose: Sequence[float],
        velocity: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Place robot ``k`` at world ``(x, y, yaw)`` with world ``(vx, vy, omega)``."""
        a = 3 * k
        data.qpos[a : a + 3] = pose
        data.qvel[a : a + 3] = velocity

    def set_ball(
        self,
        data: mujoco.MjData,
        position: Sequence[float],
        velocity: Sequence[float] = (0.0, 0.0, 0.0),
    ) -> None:
        """Place the ball (centre) and set its linear velocity; spin and orientation zero."""
        a, v = self.ball_qpos_adr, self.ball_qvel_adr
        data.qpos[a : a + 3] = position
        data.qpos[a + 3 : a + 7] = (1.0, 0.0, 0.0, 0.0)
        data.qvel[v : v + 3] = velocity
        data.qvel[v + 3 : v + 6] = 0.0

    def warnings(self, data: mujoco.MjData) -> dict[str, int]:
        """MuJoCo warnings raised so far (name -> count), empty when there were none."""
        out = {}
        for i in range(mujoco.mjtWarning.mjNWARNING.value):
            count = int(data.warning[i].number)
            if count:
                out[mujoco.mjtWarning(i).name] = count
        return out
