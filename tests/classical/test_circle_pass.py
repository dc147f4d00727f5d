"""Circle-and-pass (paper, section 5) and the traditional throw-in.

Unit tests of the geometry (P, G, D, theta), the step-3 profile, the step-5 truncation, the
step-1 three-frame rule and the kick power; then closed-loop runs in the real simulator
(``RoboDragons/CirclePass-v0`` with the skill as its prior and zero actions).

About the angles: the paper's rotation angle theta is the arc PG the kicker travels
(Table 4: 130 and 160 degrees, 160 taking longer); ``CirclePassEnv``'s ``rotation_deg`` is
that arc. The pass must succeed at both and at the small arcs 50 and 20 degrees.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import envs  # noqa: F401  (registers the env ids)
from classical.circle_pass import (
    CIRCLE,
    CirclePass,
    arc_geometry,
    arc_profile,
    step_acceleration,
)
from classical.field import BallConfig
from classical.registry import SKILLS
from classical.set_piece import (
    APPROACH,
    LatencyCompensator,
    kick_power_for_speed,
    pass_kick_speed,
    to_robot_frame,
)
from classical.throw_in import GO, TraditionalThrowIn
from classical.world_state import WorldArrays
from firmware_model.config import FRAME_PERIOD_S, LimitsConfig, RobotConfig
from firmware_model.packet import RobotCommand
from firmware_model.params import straight_kick_speed

FP = FRAME_PERIOD_S
LIM = LimitsConfig()


def unit(a: float) -> np.ndarray:
    return np.array([math.cos(a), math.sin(a)])


def world(robot, yaw, vel=(0.0, 0.0), omega=0.0, ball=(0.0, 0.0), receiver=(2.5, 0.0)):
    """Kicker (row 0) and receiver (row 1)."""
    rows = np.array(
        [
            [robot[0], robot[1], yaw, vel[0], vel[1], omega],
            [receiver[0], receiver[1], math.pi, 0.0, 0.0, 0.0],
        ]
    )
    return WorldArrays(
        t=0.0,
        ball=np.array([ball[0], ball[1], 0.0215, 0.0, 0.0, 0.0]),
        ball_visible=True,
        robot_ids=np.array([0, 1]),
        robot_team=np.zeros(2, dtype=np.int8),
        robots=rows,
        robot_visible=np.ones(2, dtype=bool),
    )


# ----------------------------------------------------------------------------------------
# geometry
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("theta_deg", [130.0, 160.0, 20.0])
@pytest.mark.parametrize("sense", [1, -1])
def test_arc_geometry(theta_deg: float, sense: int) -> None:
    ball = np.array([1.0, -2.0])
    phi_r = 0.4
    receiver = ball + 2.5 * unit(phi_r)
    phi_g = phi_r + math.pi
    phi_k = phi_g - sense * math.radians(theta_deg)
    robot = ball + 0.2 * unit(phi_k)  # off the circle: P is its foot on C
    r = 0.149
    geo = arc_geometry(ball, robot, receiver, r)
    np.testing.assert_allclose(geo.P, ball + r * unit(phi_k), atol=1e-12)
    np.testing.assert_allclose(geo.G, ball + r * unit(phi_g), atol=1e-12)
    np.testing.assert_allclose(geo.pass_dir, unit(phi_r), atol=1e-12)
    assert geo.direction == sense
    assert geo.theta == pytest.approx(math.radians(theta_deg))
    assert geo.D == pytest.approx(r * math.radians(theta_deg))
    # the tangent is perpendicular to BP and turns towards G
    assert abs(np.dot(geo.tangent, geo.P - ball)) < 1e-12
    assert np.dot(geo.tangent, geo.G - geo.P) > 0.0
    # at G facing the ball means facing the receiver
    np.testing.assert_allclose(ball - geo.G, r * geo.pass_dir, atol=1e-12)


def test_arc_geometry_table4_lengths() -> None:
    """Table 4's best circle runs started 119 mm from the ball: D = r * theta."""
    for theta_deg, expected_mm in ((130.0, 270.0), (160.0, 332.3)):
        phi_k = math.pi - math.radians(theta_deg)
        geo = arc_geometry((0, 0), 0.119 * unit(phi_k), (3.0, 0.0), 0.119)
        assert 1000 * geo.D == pytest.approx(expected_mm, abs=0.1)


def test_arc_geometry_latched_direction() -> None:
    # 179 degrees to go counter-clockwise; a latched clockwise sense goes the long way
    phi_k = math.pi - math.radians(179.0)
    geo = arc_geometry((0, 0), 0.15 * unit(phi_k), (3.0, 0.0), 0.15)
    assert geo.direction == 1 and geo.theta == pytest.approx(math.radians(179.0))
    geo = arc_geometry((0, 0), 0.15 * unit(phi_k), (3.0, 0.0), 0.15, direction=-1)
    assert geo.theta == pytest.approx(math.radians(181.0))
    # a small overshoot past G reads as negative: go back
    geo = arc_geometry((0, 0), 0.15 * unit(math.pi + 0.05), (3.0, 0.0), 0.15, direction=1)
    assert geo.theta == pytest.approx(-0.05) and geo.D < 0.0


# ----------------------------------------------------------------------------------------
# step 3: the profile
# ----------------------------------------------------------------------------------------


def run_profile(v0: float, distance: float, a: float, d: float, vmax: float):
    v, left, speeds, frames = v0, distance, [v0], 0
    while left > 1e-12 and frames < 10_000:
        step = arc_profile(v, left, acceleration=a, deceleration=d, max_speed=vmax)
        assert 0.0 <= step.d <= left + 1e-15
        left -= step.d
        v = step.v_end
        speeds.append(v)
        frames += 1
    return left, v, np.array(speeds), frames


@pytest.mark.parametrize(
    ("v0", "distance", "case"),
    [
        (0.0, 0.05, "accel-decel"),  # Fig. 11: no room to reach the cruise speed
        (0.0, 0.40, "accel-cruise-decel"),  # Fig. 12
        (0.3, 0.27, "accel-cruise-decel"),
        (1.0, 0.40, "accel-cruise-decel"),  # starts above the cruise speed
        (1.0, 0.05, "decel"),  # too fast to stop at D: brakes harder
    ],
)
def test_profile_cases_and_stop_at_g(v0: float, distance: float, case: str) -> None:
    a, d, vmax = 3.0, 2.5, 0.6
    assert arc_profile(v0, distance, acceleration=a, deceleration=d, max_speed=vmax).case == case
    left, v_end, speeds, frames = run_profile(v0, distance, a, d, vmax)
    assert left == pytest.approx(0.0, abs=1e-12)  # it arrives at G ...
    assert v_end == 0.0  # ... at rest
    assert frames < 10_000
    if v0 <= vmax:
        assert speeds.max() <= vmax + 1e-12
    dv = np.diff(speeds)
    if case != "decel":
        assert dv.max() <= a * FP + 1e-12
        assert dv.min() >= -max(d, v0**2 / (2 * distance)) * FP - 1e-12


def test_profile_first_frame_is_exact() -> None:
    step = arc_profile(0.0, 1.0, acceleration=3.0, deceleration=2.5, max_speed=0.6)
    assert step.d == pytest.approx(0.5 * 3.0 * FP**2)
    assert step.v_end == pytest.approx(3.0 * FP)
    step = arc_profile(0.6, 1.0, acceleration=3.0, deceleration=2.5, max_speed=0.6)
    assert step.d == pytest.approx(0.6 * FP) and step.v_end == pytest.approx(0.6)
    assert arc_profile(0.5, 0.0, acceleration=3, deceleration=3, max_speed=1).case == "stopped"


# ----------------------------------------------------------------------------------------
# steps 4-6: the acceleration and its truncation
# ----------------------------------------------------------------------------------------


def test_step_acceleration_formula_and_truncation() -> None:
    # in range: a = 2 (D'/FP^2 - v'0/FP)
    a = step_acceleration(0.005, 0.28, LIM)
    assert a == pytest.approx(2 * (0.005 / FP**2 - 0.28 / FP))
    assert -LIM.max_deceleration_m_s2 < a < LIM.max_acceleration_m_s2
    assert step_acceleration(0.05, 0.0, LIM) == LIM.max_acceleration_m_s2
    assert step_acceleration(0.0, 1.0, LIM) == -LIM.max_deceleration_m_s2
    T = 3 * FP
    assert step_acceleration(0.002, 0.0, LIM, T) == pytest.approx(2 * 0.002 / T**2)


def test_circle_velocity_from_rest_follows_the_arc() -> None:
    r, theta = 0.149, math.radians(130.0)
    robot = r * unit(math.pi - theta)
    skill = CirclePass(compensator=False)
    skill.reset((2.5, 0.0))
    w = world(robot, yaw=-theta)  # facing the ball
    cmd = skill(w, 0)
    assert skill.phase == CIRCLE and not cmd.kick_armed
    v = skill.previous
    # from rest the robot may speed up by at most one frame of A_R ...
    assert np.hypot(*v) <= LIM.max_acceleration_m_s2 * FP + 1e-12
    # ... and moves along the arc towards G (clockwise here: G is at bearing pi)
    geo = skill.last_geometry
    assert geo is not None and geo.direction == 1
    assert np.dot(v, geo.tangent) > 0.99 * np.hypot(*v)
    # the command reaches the robot in its own frame: forward is towards the ball
    vx, vy, omega = cmd.to_si()
    fx, fy = to_robot_frame(v, -theta + 0.5 * skill.omega * FP)
    assert (vx, vy) == pytest.approx((fx, fy), abs=2e-3)
    assert omega > 0.0  # turning with the bearing, counter-clockwise


def test_circle_velocity_truncates_to_the_limits() -> None:
    r = 0.149
    skill = CirclePass(r=r, compensator=False)
    skill.reset((2.5, 0.0))
    # 5 cm outside C at rest: reaching P' in T would need far more than A_R
    robot = (r + 0.05) * unit(1.0)
    skill(world(robot, yaw=1.0 + math.pi), 0)
    assert np.hypot(*skill.previous) == pytest.approx(LIM.max_acceleration_m_s2 * FP)
    # rushing along the arc at 2 m/s, 2 cm before G: brake at D_R
    skill = CirclePass(r=r, compensator=False)
    skill.reset((2.5, 0.0))
    phi = math.pi - 0.02 / r
    robot = r * unit(phi)
    vel = 2.0 * np.array([-math.sin(phi), math.cos(phi)])
    skill(world(robot, yaw=phi + math.pi, vel=vel), 0)
    speed = np.hypot(*skill.previous)
    e = skill.previous / speed
    v0p = max(float(np.dot(vel, e)), 2.0 - LIM.max_deceleration_m_s2 * FP)
    assert speed == pytest.approx(v0p - LIM.max_deceleration_m_s2 * FP, abs=1e-9)


def test_paper_horizon_is_dead_beat() -> None:
    """With horizon_frames=1 step 6 is v1 = 2 D'/FP - v'0 (when not truncated)."""
    r = 0.149
    skill = CirclePass(r=r, compensator=False, horizon_frames=1)
    skill.reset((2.5, 0.0))
    phi = math.pi - 1.0
    robot = r * unit(phi)
    tangent = np.array([-math.sin(phi), math.cos(phi)])
    vel = 0.3 * tangent
    w = world(robot, yaw=phi + math.pi, vel=vel)
    geo = arc_geometry((0, 0), robot, (2.5, 0.0), r)
    v_new = skill.circle_velocity(w, 0, geo)
    step = arc_profile(
        0.3, geo.D, acceleration=3.0, deceleration=2.5, max_speed=skill.arc_speed, fp=FP
    )
    p_prime = r * unit(phi + step.d / r)
    D_prime = np.hypot(*(p_prime - robot))
    e = (p_prime - robot) / D_prime
    v0p = max(float(np.dot(vel, e)), 0.3 - LIM.max_deceleration_m_s2 * FP)
    np.testing.assert_allclose(v_new, (2 * D_prime / FP - v0p) * e, atol=1e-12)


# ----------------------------------------------------------------------------------------
# step 1: the three-frame rule
# ----------------------------------------------------------------------------------------


def at_g(r: float = 0.149, yaw_error: float = 0.0, offset: float = 0.0) -> WorldArrays:
    """The kicker at G (ball at the origin, receiver on +x), facing the ball."""
    g = np.array([-r - offset, 0.0])
    return world(g, yaw=yaw_error)


def test_kicks_after_three_aligned_frames() -> None:
    skill = CirclePass(r=0.149, compensator=False)
    skill.reset((2.5, 0.0))
    cmds = [skill(at_g(), 0) for _ in range(3)]
    assert [c.kick_armed for c in cmds] == [False, False, True]
    assert skill.phase == APPROACH
    kick = cmds[-1]
    assert not kick.kick_chip and not kick.kick_forced  # straight, normal mode
    assert kick.kick_power > 0
    vx, vy, _ = kick.to_si()
    assert vx > 0.0 and abs(vy) < 1e-3  # towards the ball, along the pass line


def test_broken_alignment_restarts_the_count() -> None:
    skill = CirclePass(r=0.149, compensator=False)
    skill.reset((2.5, 0.0))
    frames = [0.0, 0.0, 0.1, 0.0, 0.0, 0.0]  # yaw errors; 0.1 rad is not aligned
    armed = [skill(at_g(yaw_error=e), 0).kick_armed for e in frames]
    assert armed == [False, False, False, False, False, True]


def test_no_kick_far_from_g() -> None:
    skill = CirclePass(r=0.149, goal_tolerance_m=0.02, compensator=False)
    skill.reset((2.5, 0.0))
    g = np.array([-0.149, 0.0])
    phi = math.pi + 0.03 / 0.149  # 3 cm along the arc from G, facing the receiver
    robot = 0.149 * unit(phi)
    assert np.hypot(*(robot - g)) > 0.02
    for _ in range(6):
        assert not skill(world(robot, yaw=0.0), 0).kick_armed
    assert skill.phase == CIRCLE


def test_no_kick_while_swinging_through_g() -> None:
    skill = CirclePass(r=0.149, compensator=False)
    skill.reset((2.5, 0.0))
    w = world((-0.149, 0.0), yaw=0.0, vel=(0.0, 0.4))
    assert not any(skill(w, 0).kick_armed for _ in range(5))
    off = CirclePass(r=0.149, compensator=False, settle_speed_m_s=None)  # the paper's test
    off.reset((2.5, 0.0))
    assert [off(w, 0).kick_armed for _ in range(3)] == [False, False, True]


def test_radius_is_the_start_distance() -> None:
    skill = CirclePass(compensator=False)
    skill.reset((2.5, 0.0))
    skill(world((-0.169, 0.0), yaw=0.0), 0)
    assert skill.r == pytest.approx(0.169)
    with pytest.raises(RuntimeError):
        CirclePass()(world((-0.169, 0.0), yaw=0.0), 0)


# ----------------------------------------------------------------------------------------
# kick power, frames, compensation, registry
# ----------------------------------------------------------------------------------------


@pytest.mark.parametrize(("distance", "arrival"), [(2.4, 1.5), (2.9, 1.0), (0.3, 2.5)])
def test_pass_kick_speed_arrives_at_the_planned_speed(distance: float, arrival: float) -> None:
    ball = BallConfig()
    v0 = pass_kick_speed(distance, arrival, ball)
    v, x, dt = v0, 0.0, 1e-5
    while x < distance:
        slide = v > ball.switch_ratio * v0
        v -= (ball.slide_deceleration_m_s2 if slide else ball.roll_deceleration_m_s2) * dt
        x += v * dt
    assert v == pytest.approx(arrival, abs=0.01)


def test_kick_power_for_speed() -> None:
    cfg = RobotConfig()
    p = kick_power_for_speed(3.0, 0.5, cfg)
    assert float(straight_kick_speed(p, cfg)) + 0.5 == pytest.approx(3.0, abs=0.02)
    assert kick_power_for_speed(50.0) == 255
    assert kick_power_for_speed(0.0) == cfg.kicker.min_kick_power


def test_to_robot_frame_matches_the_packet_direction() -> None:
    yaw = 0.7
    v_field = 0.5 * unit(yaw + 0.5)  # 0.5 rad left of the front
    vx, vy = to_robot_frame(v_field, yaw)
    cmd = RobotCommand.from_si(0, vx, vy, 0.0)
    assert cmd.speed == 500
    assert cmd.direction == round(0.5 / (2 * math.pi / 512))


def test_latency_compensator_replaces_the_extrapolation() -> None:
    comp = LatencyCompensator()
    w0 = world((0.0, 0.0), yaw=0.0)
    est = comp.estimate(w0, 0)
    np.testing.assert_array_equal(est.robots, w0.robots)  # nothing commanded yet
    for _ in range(5):  # command 1 m/s along x; the stale tracker still sees rest
        comp.record((1.0, 0.0), 0.0)
        est = comp.estimate(w0, 0)
    model = comp._model
    expected = sum(0.5 * (model[j][0] + model[j + 1][0]) * FP for j in range(-4, -1))
    assert est.robots[0, 0] == pytest.approx(expected)
    assert est.robots[0, 3] == pytest.approx(model[-1][0])
    assert 0.3 < est.robots[0, 3] <= 1.0  # the model's velocity, not the tracker's 0
    np.testing.assert_array_equal(est.robots[1], w0.robots[1])  # other robots untouched
    comp.reset()
    np.testing.assert_array_equal(comp.estimate(w0, 0).robots, w0.robots)


def test_registry_builds_the_skills() -> None:
    assert isinstance(SKILLS["circle_pass"](r=0.15), CirclePass)
    trad = SKILLS["traditional_throw_in"](standoff_m=0.2)
    assert isinstance(trad, TraditionalThrowIn) and trad.standoff_m == 0.2
    with pytest.raises(ValueError):
        TraditionalThrowIn(standoff_m=0.1)  # the hull would touch the ball


def test_traditional_plans_around_the_ball() -> None:
    trad = TraditionalThrowIn(compensator=False)
    trad.reset((2.5, 0.0))
    robot = 0.149 * unit(math.radians(60.0))  # on the receiver's side of the ball
    trad(world(robot, yaw=math.radians(60.0) + math.pi), 0)
    assert trad.phase == GO and trad.plan is not None and trad.plan.success
    np.testing.assert_allclose(trad.plan.waypoints[-1], (-trad.standoff_m, 0.0))
    # every segment keeps the hull clear of the ball (beyond the start's own distance)
    pts = trad.plan.waypoints
    for a, b in zip(pts[:-1], pts[1:], strict=True):
        s = np.linspace(0, 1, 200)[:, None]
        d = np.hypot(*(a + s * (b - a)).T)
        assert d.min() >= min(0.149, 0.089 + 0.0215 + trad.ball_clearance_m) - 2e-3


# ----------------------------------------------------------------------------------------
# closed loop in the simulator
# ----------------------------------------------------------------------------------------

PAPER_THETA = (130.0, 160.0)  # Table 4's rotation angles (the env's rotation_deg)
SMALL_ARCS = (50.0, 20.0)
SEEDS = (0, 1)
START_MM = (119.0, 139.0, 164.0, 189.0)


def episode(skill, rotation_deg: float, start_mm: float, seed: int) -> dict:
    env = gym.make(
        "RoboDragons/CirclePass-v0",
        prior=skill,
        rotation_deg=rotation_deg,
        start_distance_mm=start_mm,
    )
    env.reset(seed=seed)
    core = env.unwrapped.core
    ball0 = core.true_state().field(0).ball[:2].copy()
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    info: dict = {}
    # largest distance from the resting ball, up to the frame before the kick
    stray = float(np.hypot(*(core.true_state().field(0).robots[0, :2] - ball0)))
    for _ in range(env.unwrapped.max_frames):
        _, _, terminated, truncated, info = env.step(zero)
        if not info["kicked"]:
            stray = max(stray, float(np.hypot(*(core.true_state().field(0).robots[0, :2] - ball0))))
        if terminated or truncated:
            break
    env.close()
    return {**info, "stray_mm": 1000.0 * stray}


@pytest.fixture(scope="module")
def runs() -> dict:
    out: dict = {}
    for name, make in (("circle", CirclePass), ("traditional", TraditionalThrowIn)):
        for rot in PAPER_THETA + SMALL_ARCS:
            out[name, rot] = [episode(make(), rot, d, s) for d in START_MM for s in SEEDS]
    return out


def metric(infos: list[dict], key: str) -> float:
    return float(np.mean([i[key] for i in infos if i[key] is not None]))


@pytest.mark.parametrize("rotation_deg", PAPER_THETA + SMALL_ARCS)
def test_circle_pass_succeeds(runs, rotation_deg: float) -> None:
    infos = runs["circle", rotation_deg]
    assert np.mean([i["success"] for i in infos]) >= 0.9
    assert all(i["kicked"] for i in infos)
    assert metric(infos, "pass_error_rad") < 0.05


@pytest.mark.parametrize("rotation_deg", PAPER_THETA + SMALL_ARCS)
def test_traditional_succeeds(runs, rotation_deg: float) -> None:
    infos = runs["traditional", rotation_deg]
    assert np.mean([i["success"] for i in infos]) >= 0.9
    assert metric(infos, "pass_error_rad") < 0.05


@pytest.mark.parametrize("theta", PAPER_THETA)
def test_circle_beats_traditional_as_in_table_4(runs, theta: float) -> None:
    circle, trad = runs["circle", theta], runs["traditional", theta]
    for key in ("time_s", "moving_distance_mm", "max_distance_mm"):
        assert metric(circle, key) < metric(trad, key), key
    # the circle never strays much beyond its radius (Table 4: 126 mm from 119 mm)
    for info, start in zip(circle, [d for d in START_MM for _ in SEEDS], strict=True):
        assert info["stray_mm"] < start + 15.0
