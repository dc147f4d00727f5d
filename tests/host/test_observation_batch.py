"""Batched observation builder: equal to build_observations field by field."""

from __future__ import annotations

import math

import numpy as np
import pytest

from host.action import ACTION_LATERAL
from host.observation import ObservationSpec, build_observations, build_observations_batch
from host.world import BLUE, YELLOW, BatchWorldArrays

K = 7


def random_batch(rng: np.random.Generator, n_blue: int, n_yellow: int) -> BatchWorldArrays:
    """K random fields; some robots invisible (zero rows or stale ones), some balls too."""
    n = n_blue + n_yellow
    robots = np.stack(
        [
            rng.uniform(-4.5, 4.5, (K, n)),
            rng.uniform(-3, 3, (K, n)),
            rng.uniform(-math.pi, math.pi, (K, n)),
            rng.normal(0, 1, (K, n)),
            rng.normal(0, 1, (K, n)),
            rng.normal(0, 2, (K, n)),
        ],
        axis=-1,
    )
    visible = rng.random((K, n)) > 0.25
    robots[~visible & (rng.random((K, n)) < 0.5)] = 0.0  # never seen: zeros
    ball = np.column_stack(
        [
            rng.uniform(-4, 4, (K, 2)),
            rng.uniform(0, 0.3, K),
            rng.normal(0, 2, (K, 2)),
            np.zeros(K),
        ]
    )
    return BatchWorldArrays(
        t=rng.uniform(0, 10, K),
        ball=ball,
        ball_visible=rng.random(K) > 0.3,
        robot_ids=np.r_[np.arange(n_blue), np.arange(n_yellow)].astype(np.int64),
        robot_team=np.r_[np.full(n_blue, BLUE), np.full(n_yellow, YELLOW)].astype(np.int8),
        robots=robots,
        robot_visible=visible,
    )


def scalar(world, agents, spec, targets, priors):
    return np.stack(
        [
            build_observations(
                world.field(f),
                agents,
                spec,
                None if targets is None else targets[f],
                None if priors is None else priors[f],
            )
            for f in range(world.n_fields)
        ]
    )


# (n_blue, n_yellow, spec slots (n_team, n_opp), agents)
LAYOUTS = [
    (1, 0, (0, 0), [0]),
    (1, 1, (0, 1), [1, 0]),
    (3, 2, (2, 2), [0, 1, 2]),
    (3, 2, (2, 3), [2, 0]),  # an empty opponent slot
    (3, 2, (1, 3), [3, 4]),  # yellow: three opponents
    (3, 2, (1, 1), [4]),  # extra opponents left out
    (6, 6, (5, 6), list(range(12))),
    (6, 6, (5, 6), [11, 0, 6, 5]),
    (6, 6, (5, 3), [7]),
]


@pytest.mark.parametrize("layout", LAYOUTS)
@pytest.mark.parametrize("prior", [False, True])
@pytest.mark.parametrize("with_targets", [False, True])
def test_batch_equals_build_observations_field_by_field(layout, prior, with_targets):
    n_blue, n_yellow, (n_team, n_opp), agents = layout
    rng = np.random.default_rng(n_blue * 100 + n_yellow * 10 + len(agents))
    spec = ObservationSpec(n_team=n_team, n_opp=n_opp, prior=prior)
    agents = np.array(agents)
    k = len(agents)
    for _ in range(5):
        world = random_batch(rng, n_blue, n_yellow)
        targets = rng.uniform(-4, 4, (K, k, 2)) if with_targets else None
        priors = rng.uniform(-1.2, 1.2, (K, k, 6)) if prior else None
        got = build_observations_batch(world, agents, spec, targets, priors)
        expected = scalar(world, agents, spec, targets, priors)
        assert got.dtype == np.float32 and got.shape == (K, k, spec.size)
        np.testing.assert_array_equal(got, expected)
        # bit for bit, signed zeros included
        np.testing.assert_array_equal(got.view(np.uint32), expected.view(np.uint32))


def test_mirroring_the_fields_mirrors_the_batch():
    rng = np.random.default_rng(11)
    world = random_batch(rng, 3, 3)
    spec = ObservationSpec(n_team=2, n_opp=3, prior=True)
    agents = np.arange(6)
    targets = rng.uniform(-3, 3, (K, 6, 2))
    priors = rng.uniform(-1, 1, (K, 6, 6))
    obs = build_observations_batch(world, agents, spec, targets, priors)
    r = world.robots.copy()
    r[..., [1, 2, 4, 5]] *= -1  # y, yaw, vy, omega
    b = world.ball.copy()
    b[:, [1, 4]] *= -1
    mirrored = BatchWorldArrays(
        world.t, b, world.ball_visible, world.robot_ids, world.robot_team, r, world.robot_visible
    )
    m_obs = build_observations_batch(
        mirrored, agents, spec, targets * [1, -1], np.where(ACTION_LATERAL, -priors, priors)
    )
    np.testing.assert_allclose(m_obs, np.where(spec.lateral, -obs, obs), atol=1e-6)
    assert 0 < spec.lateral.sum() < spec.size


def test_errors_match_build_observations():
    world = random_batch(np.random.default_rng(0), 2, 1)
    with pytest.raises(ValueError, match="teammate"):
        build_observations_batch(world, np.array([0]), ObservationSpec(n_team=3, n_opp=1))
    with pytest.raises(ValueError, match="0 teammate slots"):
        build_observations_batch(world, np.array([0]), ObservationSpec(n_team=0, n_opp=1))
    with pytest.raises(ValueError, match="pass priors"):
        build_observations_batch(world, [0], ObservationSpec(n_team=1, n_opp=1, prior=True))
    with pytest.raises(ValueError, match="no prior block"):
        build_observations_batch(
            world, [0], ObservationSpec(n_team=1, n_opp=1), priors=np.zeros((K, 1, 6))
        )
    with pytest.raises(IndexError):
        build_observations_batch(world, np.array([3]), ObservationSpec(n_team=0, n_opp=2))


def test_repeated_calls_reuse_the_cached_index_and_do_not_alias():
    rng = np.random.default_rng(2)
    world = random_batch(rng, 6, 6)
    spec = ObservationSpec(n_team=5, n_opp=6)
    first = build_observations_batch(world, np.arange(12), spec)
    again = build_observations_batch(world, np.arange(12), spec)
    np.testing.assert_array_equal(first, again)
    assert first is not again
    world.robots[:, 0, 0] += 1.0
    np.testing.assert_array_equal(
        build_observations_batch(world, np.arange(12), spec),
        scalar(world, np.arange(12), spec, None, None),
    )
