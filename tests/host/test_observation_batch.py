"""The observation builder over K fields: field f of a K-field call equals the one-field
call (build_observations) on field f, with either backend (C and the NumPy reference agree
bit for bit)."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from host import _native, observation
from host.action import ACTION_LATERAL
from host.observation import (
    BACKENDS,
    ObservationSpec,
    batch_backend,
    bind_observations_batch,
    build_observations,
    build_observations_batch,
)
from host.world_state import BLUE, YELLOW, BatchWorldArrays

K = 7


def _c_available() -> bool:
    try:
        return batch_backend("c") == "c"
    except _native.NativeBuildError:
        return False


needs_c = pytest.mark.skipif(not _c_available(), reason="the C hot path cannot be built here")


@pytest.fixture(params=["c", "numpy"])
def backend(request):
    if request.param == "c" and not _c_available():
        pytest.skip("the C hot path cannot be built here")
    return request.param


def random_batch(
    rng: np.random.Generator, n_blue: int, n_yellow: int, k: int = K
) -> BatchWorldArrays:
    """k random fields; some robots invisible (zero rows or stale ones), some balls too."""
    K = k  # noqa: N806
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
def test_field_f_of_k_equals_the_one_field_call(layout, prior, with_targets, backend):
    n_blue, n_yellow, (n_team, n_opp), agents = layout
    rng = np.random.default_rng(n_blue * 100 + n_yellow * 10 + len(agents))
    spec = ObservationSpec(n_team=n_team, n_opp=n_opp, prior=prior)
    agents = np.array(agents)
    k = len(agents)
    for _ in range(5):
        world = random_batch(rng, n_blue, n_yellow)
        targets = rng.uniform(-4, 4, (K, k, 2)) if with_targets else None
        priors = rng.uniform(-1.2, 1.2, (K, k, 6)) if prior else None
        got = build_observations_batch(world, agents, spec, targets, priors, backend=backend)
        expected = scalar(world, agents, spec, targets, priors)
        assert got.dtype == np.float32 and got.shape == (K, k, spec.size)
        np.testing.assert_array_equal(got, expected)
        # bit for bit, signed zeros included
        np.testing.assert_array_equal(got.view(np.uint32), expected.view(np.uint32))


def test_mirroring_the_fields_mirrors_the_batch(backend):
    rng = np.random.default_rng(11)
    world = random_batch(rng, 3, 3)
    spec = ObservationSpec(n_team=2, n_opp=3, prior=True)
    agents = np.arange(6)
    targets = rng.uniform(-3, 3, (K, 6, 2))
    priors = rng.uniform(-1, 1, (K, 6, 6))
    obs = build_observations_batch(world, agents, spec, targets, priors, backend=backend)
    r = world.robots.copy()
    r[..., [1, 2, 4, 5]] *= -1  # y, yaw, vy, omega
    b = world.ball.copy()
    b[:, [1, 4]] *= -1
    mirrored = BatchWorldArrays(
        world.t, b, world.ball_visible, world.robot_ids, world.robot_team, r, world.robot_visible
    )
    m_obs = build_observations_batch(
        mirrored,
        agents,
        spec,
        targets * [1, -1],
        np.where(ACTION_LATERAL, -priors, priors),
        backend=backend,
    )
    np.testing.assert_allclose(m_obs, np.where(spec.lateral, -obs, obs), atol=1e-6)
    assert 0 < spec.lateral.sum() < spec.size


def test_errors_match_build_observations(backend):
    world = random_batch(np.random.default_rng(0), 2, 1)

    def build(*args, **kwargs):
        return build_observations_batch(*args, **kwargs, backend=backend)

    for _ in range(2):  # nothing of a failed call is cached
        with pytest.raises(ValueError, match="teammate"):
            build(world, np.array([0]), ObservationSpec(n_team=3, n_opp=1))
        with pytest.raises(ValueError, match="0 teammate slots"):
            build(world, np.array([0]), ObservationSpec(n_team=0, n_opp=1))
        with pytest.raises(ValueError, match="pass priors"):
            build(world, [0], ObservationSpec(n_team=1, n_opp=1, prior=True))
        with pytest.raises(ValueError, match="no prior block"):
            build(world, [0], ObservationSpec(n_team=1, n_opp=1), priors=np.zeros((K, 1, 6)))
        with pytest.raises(IndexError):
            build(world, np.array([3]), ObservationSpec(n_team=0, n_opp=2))
        with pytest.raises(IndexError):
            build(world, np.array([-4]), ObservationSpec(n_team=0, n_opp=2))
        with pytest.raises(ValueError, match="cannot reshape"):
            build(world, [0], ObservationSpec(n_team=1, n_opp=1), targets=np.zeros((K, 2, 2)))


def test_unknown_backend_is_an_error():
    world = random_batch(np.random.default_rng(0), 1, 0)
    with pytest.raises(ValueError, match="backend"):
        build_observations_batch(world, [0], ObservationSpec(0, 0), backend="fortran")
    with pytest.raises(ValueError, match="backend"):
        batch_backend("fortran")
    assert BACKENDS == ("auto", "c", "numpy")


def test_repeated_calls_reuse_the_cached_index_and_do_not_alias(backend):
    rng = np.random.default_rng(2)
    world = random_batch(rng, 6, 6)
    spec = ObservationSpec(n_team=5, n_opp=6)
    first = build_observations_batch(world, np.arange(12), spec, backend=backend)
    again = build_observations_batch(world, np.arange(12), spec, backend=backend)
    np.testing.assert_array_equal(first, again)
    assert first is not again
    world.robots[:, 0, 0] += 1.0
    np.testing.assert_array_equal(
        build_observations_batch(world, np.arange(12), spec, backend=backend),
        scalar(world, np.arange(12), spec, None, None),
    )


# ------------------------------------------------------------------ C against NumPy

# (n_blue, n_yellow, (n_team, n_opp), agents): 1v0, 3v2 with blue and with yellow agents
# (an empty opponent slot among them), 6v6
C_LAYOUTS = [
    (1, 0, (0, 0), [0]),
    (3, 2, (2, 2), [0, 1, 2]),
    (3, 2, (2, 3), [1]),
    (3, 2, (1, 3), [3, 4]),
    (1, 0, (0, 0), [-1]),  # a negative row, as NumPy indexing takes it
    (6, 6, (5, 6), list(range(12))),
    (6, 6, (5, 6), [9, 2]),
]


def awkward_batch(rng: np.random.Generator, n_blue: int, n_yellow: int, k: int):
    """:func:`random_batch` with values that exercise signed zeros and argument reduction:
    robots on the axes (y = +-0), at yaw 0 and +-pi and far beyond, at the ball."""
    world = random_batch(rng, n_blue, n_yellow, k)
    r, n = world.robots, world.robots.shape[1]
    pick = rng.random((k, n)) < 0.1
    r[pick, 1] = 0.0
    r[rng.random((k, n)) < 0.05, 1] = -0.0
    r[rng.random((k, n)) < 0.05, 2] = 0.0
    r[rng.random((k, n)) < 0.05, 2] = math.pi
    r[rng.random((k, n)) < 0.05, 2] = -math.pi
    far = rng.random((k, n)) < 0.05
    r[far, 2] = rng.uniform(-1e6, 1e6, far.sum())
    at_ball = rng.random((k, n)) < 0.05
    r[at_ball, :2] = np.broadcast_to(world.ball[:, None, :2], (k, n, 2))[at_ball]
    return world


@needs_c
@pytest.mark.parametrize("layout", C_LAYOUTS)
@pytest.mark.parametrize("prior", [False, True])
@pytest.mark.parametrize("with_targets", [False, True])
def test_c_equals_numpy_over_many_random_worlds(layout, prior, with_targets):
    """Bit for bit (float32 output, signed zeros included): no ulp tolerance is needed, since
    NumPy's float64 cos, sin and hypot are libm's, which the C backend calls."""
    n_blue, n_yellow, (n_team, n_opp), agents = layout
    rng = np.random.default_rng([n_blue, n_yellow, n_team, n_opp, len(agents), prior])
    spec = ObservationSpec(
        n_team=n_team, n_opp=n_opp, prior=prior, half_length_m=6.0, half_width_m=4.5
    )
    k = len(agents)
    for _ in range(20):
        world = awkward_batch(rng, n_blue, n_yellow, 64)
        targets = rng.uniform(-5, 5, (64, k, 2)) if with_targets else None
        priors = rng.uniform(-1.2, 1.2, (64, k, 6)) if prior else None
        got = build_observations_batch(world, agents, spec, targets, priors, backend="c")
        ref = build_observations_batch(world, agents, spec, targets, priors, backend="numpy")
        assert got.dtype == np.float32 and got.shape == ref.shape == (64, k, spec.size)
        np.testing.assert_array_equal(got.view(np.uint32), ref.view(np.uint32))
    # and one batch against the scalar builder
    np.testing.assert_array_equal(
        got.view(np.uint32), scalar(world, agents, spec, targets, priors).view(np.uint32)
    )


@needs_c
def test_c_takes_strided_read_only_and_converted_inputs():
    rng = np.random.default_rng(5)
    world = random_batch(rng, 3, 3, 16)
    spec = ObservationSpec(n_team=2, n_opp=3, prior=True)
    agents = [0, 4]
    big_targets = rng.uniform(-4, 4, (16, 2, 3))
    targets = big_targets[..., :2]  # strided
    priors = rng.uniform(-1, 1, (16, 2, 6)).tolist()  # nested lists
    ref = build_observations_batch(world, agents, spec, targets, priors, backend="numpy")
    got = build_observations_batch(world, agents, spec, targets, priors, backend="c")
    np.testing.assert_array_equal(got.view(np.uint32), ref.view(np.uint32))
    for name in ("robots", "ball", "robot_visible", "ball_visible"):
        getattr(world, name).setflags(write=False)
    strided = BatchWorldArrays(
        world.t,
        np.asfortranarray(world.ball),
        world.ball_visible,
        world.robot_ids,
        world.robot_team,
        np.asfortranarray(world.robots),
        world.robot_visible,
    )
    for w in (world, strided):
        got = build_observations_batch(w, np.array(agents), spec, targets, priors, backend="c")
        np.testing.assert_array_equal(got.view(np.uint32), ref.view(np.uint32))


@needs_c
def test_c_hands_undocumented_kinds_to_numpy():
    """Visibility not boolean: the NumPy reference answers whatever the backend; a team
    column that does not match the robots is an error."""
    rng = np.random.default_rng(6)
    world = random_batch(rng, 2, 2)
    spec = ObservationSpec(n_team=1, n_opp=2)
    odd = BatchWorldArrays(
        world.t,
        world.ball,
        world.ball_visible.astype(np.float64),
        world.robot_ids,
        world.robot_team,
        world.robots,
        world.robot_visible.astype(np.float64) * 0.5,
    )
    np.testing.assert_array_equal(
        build_observations_batch(odd, [0, 2], spec, backend="c"),
        build_observations_batch(odd, [0, 2], spec, backend="numpy"),
    )
    short = BatchWorldArrays(
        world.t,
        world.ball,
        world.ball_visible,
        np.arange(5),
        np.r_[world.robot_team, YELLOW].astype(np.int8),
        world.robots,
        world.robot_visible,
    )
    with pytest.raises(ValueError, match="5 team codes for 4 robot rows"):
        build_observations_batch(short, [0], ObservationSpec(n_team=1, n_opp=3), backend="c")


def test_auto_falls_back_to_numpy_with_one_warning(monkeypatch):
    def fail(*args):
        raise _native.HostBuildError("no C compiler (test)")

    monkeypatch.setattr(_native, "load", fail)
    monkeypatch.setattr(observation._kernel, "_state", None)
    monkeypatch.setattr(observation._kernel, "_warned", False)
    rng = np.random.default_rng(7)
    world = random_batch(rng, 3, 2)
    spec = ObservationSpec(n_team=2, n_opp=2)
    agents = [0, 1, 2]
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        got = build_observations_batch(world, agents, spec)
    np.testing.assert_array_equal(got, scalar(world, agents, spec, None, None))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once per process
        again = build_observations_batch(world, agents, spec)
        assert batch_backend() == "numpy"
    np.testing.assert_array_equal(again, got)
    with pytest.raises(_native.NativeBuildError, match="no C compiler"):
        build_observations_batch(world, agents, spec, backend="c")
    with pytest.raises(_native.NativeBuildError):
        batch_backend("c")
    np.testing.assert_array_equal(
        build_observations_batch(world, agents, spec, backend="numpy"), got
    )


@needs_c
def test_auto_uses_c_when_it_builds():
    assert batch_backend() == "c"
    assert _native.library_path().is_file()


@pytest.mark.parametrize("prior", [False, True])
def test_bound_observations_follow_the_arrays_in_place(prior, backend):
    """bind_observations_batch: the observations of what the fixed arrays hold at call
    time, bit for bit those of build_observations_batch."""
    rng = np.random.default_rng(21)
    spec = ObservationSpec(n_team=1, n_opp=2, prior=prior)
    agents = np.array([0, 1])
    world = random_batch(rng, 2, 2)
    targets = rng.uniform(-4, 4, (K, 2, 2))
    priors = rng.uniform(-1, 1, (K, 2, 6)) if prior else None
    out = np.zeros((K, 2, spec.size), dtype=np.float32)
    call = bind_observations_batch(world, agents, spec, out, targets, priors, backend)
    for _ in range(3):
        fresh = random_batch(rng, 2, 2)
        for name in ("ball", "ball_visible", "robots", "robot_visible"):
            getattr(world, name)[...] = getattr(fresh, name)
        targets[...] = rng.uniform(-4, 4, targets.shape)
        call()
        want = build_observations_batch(world, agents, spec, targets, priors, backend="numpy")
        np.testing.assert_array_equal(out.view(np.uint32), want.view(np.uint32))
    with pytest.raises(ValueError, match="out must be"):
        bind_observations_batch(world, agents, spec, out[:, :1], targets, priors, backend)
    with pytest.raises(ValueError, match="bound array 4"):
        bind_observations_batch(world, agents, spec, out, targets[:, ::-1], priors, backend)
