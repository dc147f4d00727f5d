"""Kick-offs and penalties through the host (issue 11's Soccer module), lock-step over
loopback UDP with the simulator in-process (:mod:`baselines.host_restarts`)."""

from __future__ import annotations

import numpy as np
import pytest

from classical.field import FieldConfig
from firmware_model.config import RobotConfig

F = FieldConfig()
R = RobotConfig().geometry.radius_m


@pytest.mark.parametrize("seed", [0, 1])
def test_our_penalty_waits_for_normal_start_and_scores(seed):
    from baselines.host_restarts import penalty_ours

    r = penalty_ours(seed, seconds=5.0)
    assert r["still_before_start"], r  # no kick before NORMAL_START
    assert r["behind_m"] >= 0.4, r
    assert r["scored"], r  # past a goalie standing on its line, into the far side


def test_their_penalty_goalie_on_the_line_the_others_behind_the_ball():
    from baselines.host_restarts import positions_under
    from host.referee import Command

    ball = np.array([-F.half_length_m + 1.0, 0.2])
    r = positions_under(Command.PREPARE_PENALTY_YELLOW, ball, seed=0, seconds=8.0)
    goalie, others = r["robots"][0], r["robots"][1:]
    assert goalie[0] - R <= -F.half_length_m + 0.005, goalie  # touching our goal line
    assert abs(goalie[1]) <= F.goal_width_m / 2
    assert (others[:, 0] - ball[0] >= 0.4).all(), others  # 0.4 m behind the ball


def test_their_kickoff_keeps_our_robots_in_our_half_outside_the_circle():
    from baselines.host_restarts import positions_under
    from host.referee import Command

    r = positions_under(Command.PREPARE_KICKOFF_YELLOW, np.zeros(2), seed=1, seconds=6.0)
    robots = r["robots"]
    assert (robots[:, 0] <= -R + 0.01).all(), robots  # in our half
    assert (np.hypot(robots[:, 0], robots[:, 1]) >= F.center_circle_radius_m + R).all(), robots


def _world(ball_xy, t):
    from host.world_state import WorldArrays

    robots = np.array([[-0.3, 0.0, 0.0, 0, 0, 0], [-1.0, 1.0, 0.0, 0, 0, 0]], dtype=float)
    return WorldArrays(t=t, ball=np.array([*ball_xy, 0.0215, 0, 0, 0]), ball_visible=True,
                       robot_ids=np.array([0, 1]), robot_team=np.zeros(2, np.int8),
                       robots=robots, robot_visible=np.ones(2, bool))  # fmt: skip


@pytest.mark.parametrize(
    "strategy", ["penalty_ours", "penalty_theirs", "kickoff_theirs", "free_kick_theirs"]
)
def test_a_restart_whose_ball_moved_is_normal_play(strategy):
    """The referee's command stays after the kick: the Soccer module plays on once the ball
    is in play (moved 0.05 m; after NORMAL_START for kick-offs and penalties; our kick-off
    and free kick receive the pass first: ``test_our_kickoff_passes_...``)."""
    from dataclasses import replace

    from host.referee import Command, Strategy
    from host.soccer import Soccer
    from tests.host.test_soccer_sides import _referee

    s, play = Soccer(), Strategy(strategy)
    prepare = replace(_referee(False), command=Command.STOP)
    start = replace(prepare, command=Command.NORMAL_START)
    needs_start = play is not Strategy.FREE_KICK_THEIRS
    s.step(_world((0.0, 0.0), 0.0), play, prepare if needs_start else start)
    s.step(_world((0.2, 0.0), 0.1), play, prepare if needs_start else start)
    if needs_start:  # moved before NORMAL_START: not yet in play
        assert s.strategy is play
        s.step(_world((0.2, 0.0), 0.2), play, start)
        assert s.strategy is play
        s.step(_world((0.3, 0.0), 0.3), play, start)
    assert s.strategy is Strategy.NORMAL_PLAY


def test_a_restart_before_the_ball_is_seen_waits_for_it():
    """A first world without the ball (a camera frame that missed it: the tracker reports
    it at the origin, not visible) neither assigns the set piece's roles from the origin nor
    counts the ball's appearance as the kick (lock-step seed 2 played normal play before)."""
    from dataclasses import replace

    from host.referee import Strategy
    from host.soccer import Role, Soccer

    s = Soccer()
    near, far = (-2.5, -2.8), (-1.4, -0.3)  # robot 0 at the ball, robot 1 nearer the origin
    blind = _world((0.0, 0.0), 0.0)
    rows = np.array([[*near, 0, 0, 0, 0], [*far, 0, 0, 0, 0]], dtype=float)
    blind = replace(blind, ball_visible=False, robots=rows)
    cmds = s.step(blind, Strategy.FREE_KICK_OURS)
    assert s.roles == {} and all(c.speed == 0 for c in cmds)
    seen = replace(blind, t=0.1, ball_visible=True, ball=np.array([-2.45, -2.9, 0.0215, 0, 0, 0]))
    for k in range(40):
        s.step(replace(seen, t=0.1 + k / 60.0), Strategy.FREE_KICK_OURS)
    assert s.roles == {0: Role.KICKER, 1: Role.RECEIVER}
    assert s.strategy is Strategy.FREE_KICK_OURS


def test_our_kickoff_passes_to_the_receiver_without_a_double_touch():
    """PREPARE_KICKOFF_BLUE (formation), NORMAL_START after 3 s: the kicker passes to the
    receiver's point and, once it has kicked, does not come back to the ball before another
    robot has touched it."""
    from baselines.host_restarts import kickoff_ours

    seen = kickoff_ours()
    assert seen["kicked_by"] is not None, seen
    assert seen["received"] and not seen["double"], seen


def test_a_barred_robot_is_not_the_kicker_while_another_can_be():
    from host.referee import Strategy
    from host.soccer import Role, assign_roles

    w = _world((-0.25, 0.0), 0.0)  # robot 0 at the ball, robot 1 farther
    own = np.array([-4.5, 0.0])
    roles = assign_roles(w, [0, 1], Strategy.NORMAL_PLAY, None, own, 2, kicker=0, barred=0)
    assert roles[1] is Role.KICKER and roles[0] is not Role.KICKER
    alone = assign_roles(w, [0], Strategy.NORMAL_PLAY, None, own, 2, barred=0)
    assert alone[0] is Role.KICKER  # the only robot plays on
