"""The referee's ``blue_team_on_positive_half``: a field turned by pi with the sides swapped
gives the Soccer module's same commands (robot frame), for the classical skills' goals and
for a residual policy's observation."""

from __future__ import annotations

import numpy as np
import pytest

from host.referee import Command as RC
from host.referee import RefereeState, Stage, Strategy, TeamInfo
from host.soccer import Soccer, rotated_world
from host.world_state import WorldArrays


def _referee(blue_positive: bool | None) -> RefereeState:
    team = TeamInfo(name="", score=0, goalkeeper=5, red_cards=0, yellow_cards=0,
                    yellow_card_times_s=(), timeouts=4, timeout_time_s=300.0)  # fmt: skip
    return RefereeState(
        packet_timestamp_s=0.0, stage=Stage.NORMAL_FIRST_HALF, command=RC.FORCE_START,
        command_counter=1, command_timestamp_s=0.0, blue=team, yellow=team,
        blue_team_on_positive_half=blue_positive,
    )  # fmt: skip


def _world(t: float = 1.0) -> WorldArrays:
    robots = np.array([
        [-0.8, 0.55, 0.4, 0.3, -0.1, 0.2],   # blue 0: next to the ball
        [-2.3, -1.2, 1.1, 0.0, 0.0, 0.0],    # blue 1
        [1.5, 0.9, -2.0, 0.0, 0.0, 0.0],     # yellow 0
    ])  # fmt: skip
    return WorldArrays(t=t, ball=np.array([-0.6, 0.5, 0.0215, 0.2, 0.1, 0.0]), ball_visible=True,
                       robot_ids=np.array([0, 1, 0]), robot_team=np.array([0, 0, 1], np.int8),
                       robots=robots, robot_visible=np.ones(3, dtype=bool))  # fmt: skip


class _Policy:
    """A fixed smooth function of the observation (residual scale and layout CirclePass's),
    recording what it observed."""

    residual_scale = (0.3, 0.3, 0.3, 2.0, 0.0, 0.0)
    path = "test"

    def __init__(self) -> None:
        self.seen: list[np.ndarray] = []
        self._w = np.random.default_rng(0).normal(0.0, 0.5, (6, 64))

    def check(self, *args, **kwargs) -> None:
        pass

    def act(self, obs: np.ndarray) -> np.ndarray:
        self.seen.append(np.asarray(obs, dtype=np.float64).copy())
        o = np.resize(np.asarray(obs, dtype=np.float64), 64)
        return np.tanh(self._w @ o)


def _speeds(commands) -> list[tuple]:
    from dataclasses import astuple

    return [astuple(c) for c in commands]


def _same(a: list, b: list) -> bool:
    """Frame by frame the same commands, to one wire unit of speed, direction (mod 512) and
    angular speed (a turned field's floats round differently in the last bit)."""
    if len(a) != len(b):
        return False
    for fa, fb in zip(a, b, strict=True):
        if len(fa) != len(fb):
            return False
        for ca, cb in zip(fa, fb, strict=True):
            d = np.abs(np.subtract(ca, cb))
            d[2] = min(d[2], 512 - d[2])
            if d[[0, 3, 4, 6, 7]].any() or d[[1, 2, 5]].max() > 1:
                return False
    return True


def _play(strategy: Strategy, world: WorldArrays, referee: RefereeState, policy=None, frames=3):
    soccer = Soccer(policy=policy)
    out = []
    for k in range(frames):
        w = WorldArrays(world.t + k / 60.0, world.ball, world.ball_visible, world.robot_ids,
                        world.robot_team, world.robots, world.robot_visible)  # fmt: skip
        out.append(_speeds(soccer.step(w, strategy, referee)))
    return out, soccer


def test_rotated_world_turns_positions_velocities_and_yaws():
    w = _world()
    r = rotated_world(w)
    np.testing.assert_allclose(r.robots[:, [0, 1, 3, 4]], -w.robots[:, [0, 1, 3, 4]])
    np.testing.assert_allclose(np.cos(r.robots[:, 2]), -np.cos(w.robots[:, 2]), atol=1e-12)
    np.testing.assert_allclose(r.robots[:, 5], w.robots[:, 5])
    np.testing.assert_allclose(r.ball[[0, 1, 3, 4]], -w.ball[[0, 1, 3, 4]])
    assert r.ball[2] == w.ball[2]
    np.testing.assert_allclose(rotated_world(r).robots, w.robots, atol=1e-12)


@pytest.mark.parametrize("strategy", [Strategy.NORMAL_PLAY, Strategy.KICKOFF_OURS,
                                      Strategy.STOP])  # fmt: skip
def test_swapped_sides_on_a_turned_field_give_the_same_commands(strategy):
    w = _world()
    plain, s1 = _play(strategy, w, _referee(False))
    swapped, s2 = _play(strategy, rotated_world(w), _referee(True))
    assert s1.attack_sign(_referee(False)) == -s2.attack_sign(_referee(True)) == 1.0
    assert _same(plain, swapped), (plain, swapped)
    # the flag matters: the turned field without it attacks the other goal
    if strategy is not Strategy.STOP:
        unflipped, _ = _play(strategy, rotated_world(w), _referee(None))
        assert not _same(unflipped, plain)


def test_the_residual_policy_observes_its_training_frame_on_swapped_sides():
    w = _world()
    p1, p2, p3 = _Policy(), _Policy(), _Policy()
    plain, _ = _play(Strategy.FREE_KICK_OURS, w, _referee(False), p1)
    swapped, _ = _play(Strategy.FREE_KICK_OURS, rotated_world(w), _referee(True), p2)
    assert p1.seen and len(p1.seen) == len(p2.seen)
    for a, b in zip(p1.seen, p2.seen, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-6)
    assert _same(plain, swapped), (plain, swapped)
    # without the flip the policy would observe the field the other way round
    _play(Strategy.FREE_KICK_OURS, rotated_world(w), _referee(None), p3)
    assert not np.allclose(p1.seen[0], p3.seen[0], atol=1e-3)
