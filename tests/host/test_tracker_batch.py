"""The tracker over K fields: field k of a K-field tracker equals the one-field Tracker fed
field k's frames as Detections, and the C backend equals the NumPy reference."""

from __future__ import annotations

import copy
import math
import pickle
import warnings
from dataclasses import dataclass

import numpy as np
import pytest

from host import _native
from host.tracker import Tracker, TrackerConfig
from host.tracker_batch import BatchTracker, py_hypot
from host.tracker_config import COUNTERS
from host.world_state import BLUE, YELLOW, BatchWorldArrays, Detection


def _c_available() -> bool:
    try:
        _native.load()
    except _native.TrackerBuildError:
        return False
    return True


C_OK = _c_available()
needs_c = pytest.mark.skipif(not C_OK, reason="no C build")
BACKENDS = ["numpy", pytest.param("c", marks=needs_c)]

DT = 1.0 / 60.0
LATENCY = 0.045
IDS = np.array([0, 3, 1, 2], dtype=np.int64)
TEAM = np.array([BLUE, BLUE, YELLOW, YELLOW], dtype=np.int8)
RTOL, ATOL = 0.0, 0.0  # field k equals the one-field tracker bit for bit


@dataclass
class Frame:
    """One frame for every field, in the batch tracker's form (NaN where unseen)."""

    t: np.ndarray  # (K,)
    present: np.ndarray  # (K,)
    ball_xy: np.ndarray  # (K, 2)
    ball_seen: np.ndarray  # (K,)
    robot_xy: np.ndarray  # (K, n, 2)
    robot_yaw: np.ndarray  # (K, n)
    robot_seen: np.ndarray  # (K, n)
    t_query: np.ndarray  # (K,) time to ask the world at

    def detection(self, k: int) -> Detection:
        """Field ``k``'s frame as the scalar tracker's :class:`Detection`."""
        kw = {}
        for name, code in (("blue", BLUE), ("yellow", YELLOW)):
            rows = np.flatnonzero((TEAM == code) & self.robot_seen[k])
            kw[f"{name}_ids"] = IDS[rows]
            kw[f"{name}_xy"] = self.robot_xy[k, rows]
            kw[f"{name}_yaw"] = self.robot_yaw[k, rows]
        ball = self.ball_xy[k] if self.ball_seen[k] else None
        return Detection(t_capture=float(self.t[k]), t_sent=float(self.t[k]), ball_xy=ball, **kw)

    def select(self, fields: np.ndarray) -> dict[str, np.ndarray]:
        """The update arguments of ``fields``."""
        return {
            "t_capture": self.t[fields],
            "present": self.present[fields],
            "ball_xy": self.ball_xy[fields],
            "ball_seen": self.ball_seen[fields],
            "robot_xy": self.robot_xy[fields],
            "robot_yaw": self.robot_yaw[fields],
            "robot_seen": self.robot_seen[fields],
        }


def make_stream(seed: int, n_fields: int, n_frames: int) -> list[Frame]:
    """Random detections of moving robots and a rolling, kicked ball on each field.

    The stream holds noise, missed ball and robot detections, detections without yaw,
    frames missing for a field (single and in long runs: timeouts), stale frames, kicks
    (two-outlier ball resets), single ball outliers, a robot teleport (reset distance), a
    robot and a ball unseen past their timeouts, and query times both ahead of and behind
    the last frame.
    """
    rng = np.random.default_rng(seed)
    k_all, n = n_fields, IDS.shape[0]
    decel = TrackerConfig().ball_friction_m_s2
    pos = rng.uniform(-3.0, 3.0, (k_all, n, 2))
    vel = rng.uniform(-1.5, 1.5, (k_all, n, 2))
    yaw = rng.uniform(-np.pi, np.pi, (k_all, n))
    omega = rng.uniform(-4.0, 4.0, (k_all, n))
    ball = rng.uniform(-2.0, 2.0, (k_all, 2))
    ball_v = rng.uniform(-2.0, 2.0, (k_all, 2))
    ball_v[-1] = 0.0  # the last field's ball starts at rest
    clock = rng.uniform(0.0, 5.0, k_all)  # each field its own clock
    last_t = np.full(k_all, np.nan)
    frames = []
    for i in range(n_frames):
        t = clock + i * DT
        # Truth.
        vel += rng.normal(0.0, 0.05, vel.shape)
        pos += vel * DT
        yaw = (yaw + omega * DT + np.pi) % (2 * np.pi) - np.pi
        speed = np.hypot(ball_v[:, 0], ball_v[:, 1])
        new_speed = np.maximum(speed - decel * DT, 0.0)
        ball_v *= np.where(speed > 0, new_speed / np.where(speed > 0, speed, 1.0), 0.0)[:, None]
        ball += ball_v * DT
        for k in range(k_all):
            if i in (40 + 7 * k, 150):  # a kick
                ang = rng.uniform(-np.pi, np.pi)
                ball_v[k] = rng.uniform(3.0, 6.0) * np.array([np.cos(ang), np.sin(ang)])
        if i == 120:  # a robot put down elsewhere
            pos[np.arange(k_all), np.arange(k_all) % n] += (1.0, 0.5)
        # Detections.
        present = rng.random(k_all) > 0.05
        for k in range(0, k_all, 2):
            if 60 + 10 * k <= i < 85 + 10 * k:  # a long gap for some fields
                present[k] = False
        ball_seen = rng.random(k_all) > 0.08
        if k_all > 3:
            ball_seen[3] &= not 100 <= i < 130
        robot_seen = rng.random((k_all, n)) > 0.08
        if k_all > 1:
            robot_seen[1, 1] &= not 30 <= i < 50
        ball_xy = ball + rng.normal(0.0, 0.001, ball.shape)
        if i in (90, 175):  # a single outlier
            ball_xy[:, 0] += 0.4
        if i == 99 and k_all > 3:  # a single outlier, then the ball is unseen for long
            ball_xy[3, 1] += 0.4
        robot_xy = pos + rng.normal(0.0, 0.0013, pos.shape)
        robot_yaw = (yaw + rng.normal(0.0, 0.01, yaw.shape) + np.pi) % (2 * np.pi) - np.pi
        robot_yaw[rng.random(yaw.shape) < 0.05] = np.nan  # no orientation
        t_cap = t.copy()
        stale = (rng.random(k_all) < 0.03) & ~np.isnan(last_t)
        t_cap[stale] = last_t[stale]
        last_t = np.where(present, t_cap, last_t)
        # Values that are not seen must not matter.
        ball_xy[~ball_seen] = np.nan
        robot_xy[~robot_seen] = np.nan
        robot_yaw[~robot_seen] = np.nan
        t_query = t + (LATENCY if i % 3 else -0.02)
        frames.append(
            Frame(
                t_cap,
                present,
                ball_xy,
                ball_seen,
                robot_xy,
                robot_yaw.copy(),
                robot_seen,
                t_query,
            )
        )
    return frames


def assert_field_matches(batch: BatchWorldArrays, k: int, tracker: Tracker, t: float) -> None:
    """Field ``k`` of ``batch`` equals the scalar tracker's world at ``t``."""
    ref = tracker.world_arrays(t)
    assert batch.t[k] == t
    np.testing.assert_allclose(batch.ball[k], ref.ball, rtol=RTOL, atol=ATOL)
    assert bool(batch.ball_visible[k]) == ref.ball_visible
    rows = {(int(team), int(rid)): j for j, (team, rid) in enumerate(zip(TEAM, IDS, strict=True))}
    seen = [
        rows[(int(team), int(rid))] for team, rid in zip(ref.robot_team, ref.robot_ids, strict=True)
    ]
    np.testing.assert_allclose(batch.robots[k, seen], ref.robots, rtol=RTOL, atol=ATOL)
    np.testing.assert_array_equal(batch.robot_visible[k, seen], ref.robot_visible)
    unseen = np.setdiff1d(np.arange(IDS.shape[0]), seen)
    assert not batch.robot_visible[k, unseen].any()
    assert not batch.robots[k, unseen].any()


def assert_counters_match(batch: BatchTracker, trackers: list[Tracker]) -> None:
    for name in COUNTERS:
        np.testing.assert_array_equal(
            getattr(batch, name), [getattr(tr, name) for tr in trackers], err_msg=name
        )


def feed_scalar(trackers: list[Tracker], frame: Frame, fields: np.ndarray) -> None:
    for k in fields:
        if frame.present[k]:
            trackers[k].update(frame.detection(k))


@pytest.mark.parametrize("backend", BACKENDS)
def test_field_k_equals_a_one_field_tracker_frame_by_frame(backend: str) -> None:
    k_all = 5
    frames = make_stream(0, k_all, 200)
    batch = BatchTracker(None, k_all, IDS, TEAM, backend=backend)
    trackers = [Tracker() for _ in range(k_all)]
    every = np.arange(k_all)
    for frame in frames:
        with np.errstate(all="raise"):
            batch.update(**frame.select(every))
            world = batch.world_arrays(frame.t_query)
        feed_scalar(trackers, frame, every)
        assert world.robot_ids is batch.robot_ids and world.robots.shape == (k_all, 4, 6)
        for k in range(k_all):
            assert_field_matches(world, k, trackers[k], float(frame.t_query[k]))
        assert_counters_match(batch, trackers)
    # The stream exercised every path.
    assert all(tr.stale_measurements == 0 for tr in trackers)
    for name in ("stale_frames", "robot_resets", "ball_outliers", "ball_resets"):
        assert getattr(batch, name).sum() > 0, name
    assert (batch.ball_outliers > batch.ball_resets).any()  # single outliers dropped
    assert (batch.frames < 200).all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_constant_velocity_ball_config_matches(backend: str) -> None:
    config = TrackerConfig(ball_friction_m_s2=0.0, robot_reset_distance_m=0.3)
    frames = make_stream(1, 3, 120)
    batch = BatchTracker(config, 3, IDS, TEAM, backend=backend)
    trackers = [Tracker(config) for _ in range(3)]
    every = np.arange(3)
    for frame in frames:
        batch.update(**frame.select(every))
        feed_scalar(trackers, frame, every)
        world = batch.world_arrays(frame.t_query)
        for k in range(3):
            assert_field_matches(world, k, trackers[k], float(frame.t_query[k]))
    assert_counters_match(batch, trackers)


@pytest.mark.parametrize("backend", BACKENDS)
def test_subset_updates_queries_and_reset(backend: str) -> None:
    k_all = 6
    frames = make_stream(2, k_all, 200)
    batch = BatchTracker(TrackerConfig(), k_all, IDS, TEAM, backend=backend)
    trackers = [Tracker() for _ in range(k_all)]
    rng = np.random.default_rng(3)
    for i, frame in enumerate(frames):
        fields = rng.permutation(k_all)[: rng.integers(0, k_all + 1)].astype(np.intp)
        batch.update(**frame.select(fields), fields=fields)
        feed_scalar(trackers, frame, fields)
        if i == 100:
            gone = np.array([4, 1], dtype=np.intp)
            batch.reset(gone)
            for k in gone:
                trackers[k].reset()
            assert (batch.frames[gone] == 0).all() and (batch.frames[[0, 2, 3, 5]] > 0).all()
            empty = batch.world_arrays(frame.t_query[gone], fields=gone)
            assert not empty.ball_visible.any() and not empty.robot_visible.any()
            assert not empty.robots.any() and not empty.ball.any()
        query = rng.permutation(k_all)[: rng.integers(1, k_all + 1)].astype(np.intp)
        world = batch.world_arrays(frame.t_query[query], fields=query)
        assert world.n_fields == query.shape[0]
        for j, k in enumerate(query):
            assert_field_matches(world, j, trackers[k], float(frame.t_query[k]))
        assert_counters_match(batch, trackers)
    batch.reset()
    assert all(not getattr(batch, name).any() for name in COUNTERS)
    world = batch.world_arrays(np.full(k_all, 1.0))
    assert not world.robots.any() and not world.robot_visible.any()


@pytest.mark.parametrize("backend", BACKENDS)
def test_field_view_and_never_seen_rows(backend: str) -> None:
    batch = BatchTracker(None, 2, IDS, TEAM, backend=backend)
    seen = np.array([[True, False, False, True], [False] * 4])
    batch.update(
        t_capture=np.array([1.0, 1.0]),
        present=np.array([True, True]),
        ball_xy=np.array([[0.5, -0.5], [np.nan, np.nan]]),
        ball_seen=np.array([True, False]),
        robot_xy=np.ones((2, 4, 2)),
        robot_yaw=np.full((2, 4), 0.3),
        robot_seen=seen,
    )
    world = batch.world_arrays(np.array([1.01, 1.01]))
    np.testing.assert_array_equal(world.robot_visible, seen)
    np.testing.assert_array_equal(world.ball_visible, [True, False])
    one = world.field(0)
    assert one.robots.shape == (4, 6) and one.ball_visible
    np.testing.assert_allclose(one.robots[0], [1.0, 1.0, 0.3, 0.0, 0.0, 0.0])
    assert not world.robots[0, 1:3].any() and not world.robots[1].any()
    assert (batch.frames == 1).all()
    with pytest.raises(ValueError):
        world.robot_ids[0] = 5  # shared, read-only


@pytest.mark.parametrize(
    ("ids", "team"),
    [
        ([0, 16], [BLUE, BLUE]),  # id above max_robot_id
        ([-1, 0], [BLUE, BLUE]),
        ([0, 0], [BLUE, BLUE]),  # repeated
        ([1, 0], [BLUE, BLUE]),  # not by id
        ([0, 1], [YELLOW, BLUE]),  # yellow before blue
        ([0, 1], [BLUE, 2]),  # unknown team
        ([0, 1], [BLUE]),  # shapes disagree
        ([[0, 1]], [[BLUE, BLUE]]),
        ([0.0, 1.0], [BLUE, BLUE]),  # not integers
    ],
)
def test_rejects_bad_robot_rows(ids: list, team: list) -> None:
    with pytest.raises(ValueError):
        BatchTracker(None, 2, np.array(ids), np.array(team))


@pytest.mark.parametrize("backend", BACKENDS)
def test_rejects_bad_fields_and_shapes(backend: str) -> None:
    with pytest.raises(ValueError):
        BatchTracker(None, 0, IDS, TEAM)
    batch = BatchTracker(None, 3, IDS, TEAM, backend=backend)
    good = {
        "t_capture": np.zeros(2),
        "present": np.ones(2, bool),
        "ball_xy": np.zeros((2, 2)),
        "ball_seen": np.ones(2, bool),
        "robot_xy": np.zeros((2, 4, 2)),
        "robot_yaw": np.zeros((2, 4)),
        "robot_seen": np.ones((2, 4), bool),
    }
    for fields in ([0, 3], [-1, 0], [1, 1], [[0, 1]], [0.0, 1.0], [True, False]):
        with pytest.raises(ValueError):
            batch.update(**good, fields=np.array(fields))
        with pytest.raises(ValueError):
            batch.world_arrays(np.zeros(2), fields=np.array(fields))
        with pytest.raises(ValueError):
            batch.reset(np.array(fields))
    with pytest.raises(ValueError):  # leading axis K=3 meant, 2 given
        batch.update(**good)
    for name, value in good.items():
        bad = dict(good, **{name: np.zeros((3,) + value.shape[1:], value.dtype)})
        with pytest.raises(ValueError, match=name):
            batch.update(**bad, fields=np.array([0, 2]))
    with pytest.raises(ValueError):
        batch.world_arrays(np.zeros(2))
    assert not batch.frames.any()
    batch.update(**good, fields=np.array([0, 2]))
    np.testing.assert_array_equal(batch.frames, [1, 0, 1])
    empty = np.zeros(0, dtype=np.intp)
    batch.update(
        np.zeros(0),
        np.zeros(0, bool),
        np.zeros((0, 2)),
        np.zeros(0, bool),
        np.zeros((0, 4, 2)),
        np.zeros((0, 4)),
        np.zeros((0, 4), bool),
        fields=empty,
    )
    assert batch.world_arrays(np.zeros(0), fields=empty).robots.shape == (0, 4, 6)


# ---------------------------------------------------------------------- C against NumPy

ROWS_IDS = np.array([0, 1, 2, 3, 4, 5, 0, 1, 2, 3, 4, 5], dtype=np.int64)
ROWS_TEAM = np.array([BLUE] * 6 + [YELLOW] * 6, dtype=np.int8)
# State compared bit for bit, and the ball's mean (the one place np.hypot enters), compared
# to rounding: equal here where NumPy and the C library share libm's hypot.
EXACT_STATE = (
    "_robot",
    "_robot_t",
    "_robot_seen",
    "_ba",
    "_bb",
    "_bc",
    "_bt",
    "_btm",
    "_pend_x",
    "_pend_y",
    "_pend_t",
    "_bseen",
    "_pend_valid",
    "_camera_t",
    "_t_last",
    "_jump_t",
    *COUNTERS,
)
BALL_MEAN = ("_bx", "_by", "_bvx", "_bvy")
BALL_RTOL, BALL_ATOL = 0.0, 0.0  # bit for bit: the ball's speed is py_hypot in both


def random_frames(rng: np.random.Generator, k_all: int, n_frames: int) -> list[dict]:
    """A long stream of update arguments for ``k_all`` fields of 12 robots, events at
    random: kicks, balls stopping dead, single outliers, teleports, missed and stale frames,
    clock jumps past the timeouts, missed detections, NaN yaw; unseen values are NaN.

    Each frame also carries ``t_query`` and, as ``views``, the same arguments as strided
    views into packed arrays (the batched vision model's layout).
    """
    n = ROWS_IDS.shape[0]
    pos = rng.uniform(-3.0, 3.0, (k_all, n, 2))
    vel = rng.uniform(-1.5, 1.5, (k_all, n, 2))
    yaw = rng.uniform(-np.pi, np.pi, (k_all, n))
    omega = rng.uniform(-6.0, 6.0, (k_all, n))
    ball = rng.uniform(-2.0, 2.0, (k_all, 2))
    ball_v = rng.uniform(-2.0, 2.0, (k_all, 2))
    clock = rng.uniform(0.0, 5.0, k_all)
    last_t = np.full(k_all, np.nan)
    frames = []
    for _ in range(n_frames):
        clock += DT + np.where(rng.random(k_all) < 0.01, rng.uniform(0.1, 0.6, k_all), 0.0)
        vel += rng.normal(0.0, 0.05, vel.shape)
        pos += vel * DT
        yaw = (yaw + omega * DT + np.pi) % (2 * np.pi) - np.pi
        ball_v *= 0.995
        ball_v[rng.random(k_all) < 0.01] = 0.0  # stops dead: a resting ball's prediction
        kick = rng.random(k_all) < 0.02
        ang = rng.uniform(-np.pi, np.pi, k_all)
        ball_v[kick] = (rng.uniform(2.0, 8.0, k_all) * [np.cos(ang), np.sin(ang)]).T[kick]
        ball += ball_v * DT
        pos[rng.random((k_all, n)) < 0.003] += rng.uniform(-2.0, 2.0, 2)  # teleports
        present = rng.random(k_all) > 0.1
        ball_seen = rng.random(k_all) > 0.1
        robot_seen = rng.random((k_all, n)) > 0.1
        ball_xy = ball + rng.normal(0.0, 0.001, ball.shape)
        ball_xy[rng.random(k_all) < 0.03] += rng.uniform(-0.6, 0.6, 2)  # outliers
        robot_xy = pos + rng.normal(0.0, 0.0013, pos.shape)
        robot_yaw = (yaw + rng.normal(0.0, 0.01, yaw.shape) + np.pi) % (2 * np.pi) - np.pi
        robot_yaw[rng.random(yaw.shape) < 0.05] = np.nan
        t_cap = clock.copy()
        stale = (rng.random(k_all) < 0.03) & ~np.isnan(last_t)
        t_cap[stale] = last_t[stale] - np.where(rng.random(k_all) < 0.5, 0.0, DT)[stale]
        last_t = np.where(present & ~stale, t_cap, last_t)
        ball_xy[~ball_seen] = np.nan
        robot_xy[~robot_seen] = np.nan
        robot_yaw[~robot_seen] = np.nan
        # Packed as envs.vision_batch does: times (K, 3), meas (K, 1+n, 3), seen (K, 1+n).
        times = np.stack([t_cap, t_cap, t_cap], axis=1)
        meas = np.concatenate(
            [
                np.concatenate([ball_xy, np.zeros((k_all, 1))], axis=1)[:, None],
                np.concatenate([robot_xy, robot_yaw[..., None]], axis=2),
            ],
            axis=1,
        )
        seen = np.concatenate([ball_seen[:, None], robot_seen], axis=1)
        args = {
            "t_capture": t_cap,
            "present": present,
            "ball_xy": ball_xy,
            "ball_seen": ball_seen,
            "robot_xy": robot_xy,
            "robot_yaw": robot_yaw,
            "robot_seen": robot_seen,
        }
        views = {
            "t_capture": times[:, 0],
            "present": present,
            "ball_xy": meas[:, 0, :2],
            "ball_seen": seen[:, 0],
            "robot_xy": meas[:, 1:, :2],
            "robot_yaw": meas[:, 1:, 2],
            "robot_seen": seen[:, 1:],
        }
        t_query = clock + rng.choice([LATENCY, -0.02, 0.0, 0.4], k_all)
        frames.append({"args": args, "views": views, "t_query": t_query})
    return frames


def assert_same_state(c: BatchTracker, ref: BatchTracker) -> None:
    for name in EXACT_STATE:
        np.testing.assert_array_equal(getattr(c, name), getattr(ref, name), err_msg=name)
    for name in BALL_MEAN:
        np.testing.assert_allclose(
            getattr(c, name), getattr(ref, name), rtol=BALL_RTOL, atol=BALL_ATOL, err_msg=name
        )


def assert_same_world(c: BatchWorldArrays, ref: BatchWorldArrays) -> None:
    for name in ("t", "ball_visible", "robots", "robot_visible"):
        got, want = getattr(c, name), getattr(ref, name)
        assert got.dtype == want.dtype and got.shape == want.shape, name
        np.testing.assert_array_equal(got, want, err_msg=name)
    assert c.ball.shape == ref.ball.shape and c.ball.dtype == ref.ball.dtype
    np.testing.assert_allclose(c.ball, ref.ball, rtol=BALL_RTOL, atol=BALL_ATOL)
    assert not c.ball[:, [2, 5]].any()
    assert c.robot_ids is ref.robot_ids or (c.robot_ids == ref.robot_ids).all()


def take(args: dict[str, np.ndarray], fields: np.ndarray | None) -> dict[str, np.ndarray]:
    return args if fields is None else {k: v[fields] for k, v in args.items()}


@needs_c
@pytest.mark.parametrize(
    "config",
    [
        TrackerConfig(),
        TrackerConfig(
            ball_friction_m_s2=0.0,
            ball_gate_chi2=6.0,
            ball_reset_window_s=0.2,
            robot_timeout_s=0.05,
            robot_reset_distance_m=0.2,
            ball_max_extrapolation_s=0.1,
        ),
    ],
    ids=["default", "odd"],
)
def test_c_matches_numpy_on_long_random_streams(config: TrackerConfig) -> None:
    k_all, n_frames = 9, 1500
    rng = np.random.default_rng(7)
    frames = random_frames(rng, k_all, n_frames)
    c = BatchTracker(config, k_all, ROWS_IDS, ROWS_TEAM, backend="c")
    ref = BatchTracker(config, k_all, ROWS_IDS, ROWS_TEAM, backend="numpy")
    assert (c.backend, ref.backend) == ("c", "numpy")
    state_ids = {name: id(getattr(c, name)) for name in EXACT_STATE + BALL_MEAN}
    for frame in frames:
        u = rng.random()
        fields = None if u < 0.6 else rng.permutation(k_all)[: rng.integers(0, k_all + 1)]
        # The C tracker reads strided views half the time; the reference gets copies.
        source = frame["views"] if rng.random() < 0.5 else frame["args"]
        c.update(**take(source, fields), fields=fields)
        ref.update(**take(frame["args"], fields), fields=fields)
        assert_same_state(c, ref)
        query = None if rng.random() < 0.6 else rng.permutation(k_all)[: rng.integers(0, k_all)]
        t_query = frame["t_query"] if query is None else frame["t_query"][query]
        assert_same_world(c.world_arrays(t_query, query), ref.world_arrays(t_query, query))
        if rng.random() < 0.01:
            gone = rng.permutation(k_all)[: rng.integers(1, 3)]
            c.reset(gone)
            ref.reset(gone)
    assert_same_state(c, ref)
    # The C backend works on the arrays it was built with; the stream hit every path.
    assert state_ids == {name: id(getattr(c, name)) for name in EXACT_STATE + BALL_MEAN}
    for name in ("stale_frames", "robot_resets", "ball_outliers", "ball_resets"):
        assert getattr(ref, name).sum() > 0, name
    assert (ref.ball_outliers > ref.ball_resets).any()


def spoil(rng: np.random.Generator, args: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """``args`` with bad input sprinkled in: non-finite and implausible positions, infinite
    yaw, non-finite capture times, clock jumps both ways."""
    out = {k: np.array(v, copy=True) for k, v in args.items()}
    k_all, n = out["robot_seen"].shape
    bad = (math.nan, math.inf, -math.inf, 1e6, -12.0)
    pick = rng.random((k_all, n, 2)) < 0.01
    out["robot_xy"][pick] = rng.choice(bad, pick.sum())
    pick = rng.random((k_all, 2)) < 0.01
    out["ball_xy"][pick] = rng.choice(bad, pick.sum())
    pick = rng.random((k_all, n)) < 0.01
    out["robot_yaw"][pick] = rng.choice((math.inf, -math.inf), pick.sum())
    pick = rng.random(k_all) < 0.01
    out["t_capture"][pick] = rng.choice((math.nan, math.inf, -math.inf), pick.sum())
    pick = rng.random(k_all) < 0.01
    out["t_capture"][pick] += rng.choice((1e15, -50.0, 3.0), pick.sum())
    return out


@needs_c
@pytest.mark.parametrize("n_cameras", [1, 3])
def test_c_matches_numpy_on_bad_input_and_several_cameras(n_cameras: int) -> None:
    k_all = 6
    rng = np.random.default_rng(21 + n_cameras)
    frames = random_frames(rng, k_all, 900)
    c = BatchTracker(None, k_all, ROWS_IDS, ROWS_TEAM, backend="c", n_cameras=n_cameras)
    ref = BatchTracker(None, k_all, ROWS_IDS, ROWS_TEAM, backend="numpy", n_cameras=n_cameras)
    for frame in frames:
        args = spoil(rng, frame["args"])
        camera = rng.integers(0, n_cameras, k_all)
        if n_cameras > 1:  # a lagging camera's frames: older than the other's
            args["t_capture"] = args["t_capture"] - np.where(camera == 1, 0.01, 0.0)
        fields = None if rng.random() < 0.7 else rng.permutation(k_all)[: rng.integers(1, k_all)]
        cam = camera if fields is None else camera[fields]
        with np.errstate(all="ignore"):
            c.update(**take(args, fields), fields=fields, camera=cam)
        ref.update(**take(args, fields), fields=fields, camera=cam)
        assert_same_state(c, ref)
        w = c.world_arrays(frame["t_query"])
        assert_same_world(w, ref.world_arrays(frame["t_query"]))
        assert np.isfinite(w.robots).all() and np.isfinite(w.ball).all()
    for name in ("bad_times", "bad_positions", "bad_orientations", "clock_outliers"):
        assert ref.__dict__[name].sum() > 0, name
    assert (ref.stale_measurements.sum() > 0) == (n_cameras > 1)
    with pytest.raises(ValueError, match="camera"):
        c.update(**frames[0]["args"], camera=np.full(k_all, n_cameras))


@needs_c
def test_c_reads_strided_and_converted_inputs() -> None:
    """Views, negative strides, broadcast rows and non-float64 inputs give what contiguous
    float64 copies give."""
    rng = np.random.default_rng(11)
    k_all = 4
    frames = random_frames(rng, k_all, 60)
    c = BatchTracker(None, k_all, ROWS_IDS, ROWS_TEAM, backend="c")
    ref = BatchTracker(None, k_all, ROWS_IDS, ROWS_TEAM, backend="numpy")
    rev = np.arange(k_all)[::-1].copy()
    for i, frame in enumerate(frames):
        args = frame["args"]
        if i % 3 == 0:  # reversed fields through negative strides, a strided index
            odd = {k: v[::-1] for k, v in args.items()}
            c.update(**odd, fields=np.repeat(rev, 2)[::2])
            ref.update(**{k: np.ascontiguousarray(v) for k, v in odd.items()}, fields=rev)
        elif i % 3 == 1:  # lists, float32 times, int flags, a broadcast flag
            odd = dict(args)
            odd["present"] = args["present"].astype(np.int64)
            odd["robot_seen"] = np.broadcast_to(args["robot_seen"][:1], args["robot_seen"].shape)
            odd["ball_xy"] = args["ball_xy"].tolist()
            c.update(**odd)
            ref.update(**{k: np.array(v) for k, v in odd.items()})
        else:
            c.update(**frame["views"])
            ref.update(**args)
        assert_same_state(c, ref)
        t_query = frame["t_query"]
        assert_same_world(c.world_arrays(t_query), ref.world_arrays(t_query))
        assert_same_world(  # field rev[j] = K - 1 - j at t_query[::-1][j]
            c.world_arrays(t_query[::-1], fields=np.repeat(rev, 2)[::2]),
            ref.world_arrays(t_query[::-1].copy(), fields=rev),
        )


def test_backend_selection_and_fallback(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ValueError, match="backend"):
        BatchTracker(None, 2, IDS, TEAM, backend="fortran")

    def broken() -> None:
        raise _native.TrackerBuildError("no compiler here")

    monkeypatch.setattr(_native, "load", broken)
    with pytest.warns(RuntimeWarning, match="NumPy backend"):
        fallback = BatchTracker(None, 3, IDS, TEAM, backend="auto")
    assert fallback.backend == "numpy"
    with pytest.raises(_native.TrackerBuildError):
        BatchTracker(None, 3, IDS, TEAM, backend="c")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ref = BatchTracker(None, 3, IDS, TEAM, backend="numpy")
    # The fallback is the NumPy backend: the same numbers as the scalar trackers.
    trackers = [Tracker() for _ in range(3)]
    every = np.arange(3)
    for frame in make_stream(4, 3, 120):
        fallback.update(**frame.select(every))
        ref.update(**frame.select(every))
        feed_scalar(trackers, frame, every)
        world = fallback.world_arrays(frame.t_query)
        for k in range(3):
            assert_field_matches(world, k, trackers[k], float(frame.t_query[k]))
        np.testing.assert_array_equal(world.robots, ref.world_arrays(frame.t_query).robots)
    assert_counters_match(fallback, trackers)


@needs_c
def test_auto_picks_c_and_the_build_is_cached() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert BatchTracker(None, 2, IDS, TEAM).backend == "c"
    path = _native.library_path()
    assert path.is_file() and path.name == f"host_{_native.HOST.digest()}.so"
    assert _native.load() is _native.load()


@pytest.mark.parametrize("backend", BACKENDS)
def test_copies_and_pickles_run_on_their_own(backend: str) -> None:
    k_all = 3
    frames = random_frames(np.random.default_rng(5), k_all, 80)
    batch = BatchTracker(None, k_all, ROWS_IDS, ROWS_TEAM, backend=backend)
    for frame in frames[:40]:
        batch.update(**frame["args"])
    twins = [copy.deepcopy(batch), pickle.loads(pickle.dumps(batch))]
    for twin in twins:
        assert twin.backend == backend and not np.shares_memory(twin._robot, batch._robot)
    for frame in frames[40:]:
        for tracker in (batch, *twins):
            tracker.update(**frame["args"])
        world = batch.world_arrays(frame["t_query"])
        for twin in twins:
            assert_same_world(twin.world_arrays(frame["t_query"]), world)
            assert_same_state(twin, batch)
    batch.reset()
    assert twins[0].frames.all()  # the copies have their own state


@needs_c
def test_unpickling_where_c_does_not_build(monkeypatch: pytest.MonkeyPatch) -> None:
    frames = random_frames(np.random.default_rng(6), 2, 60)
    auto = BatchTracker(None, 2, ROWS_IDS, ROWS_TEAM)
    forced = BatchTracker(None, 2, ROWS_IDS, ROWS_TEAM, backend="c")
    for frame in frames[:30]:
        auto.update(**frame["args"])
    blobs = pickle.dumps(auto), pickle.dumps(forced)

    def broken() -> None:
        raise _native.TrackerBuildError("no compiler here")

    monkeypatch.setattr(_native, "load", broken)
    with pytest.raises(_native.TrackerBuildError):
        pickle.loads(blobs[1])
    with pytest.warns(RuntimeWarning, match="NumPy backend"):
        moved = pickle.loads(blobs[0])
    assert moved.backend == "numpy"  # the shared state layout: NumPy goes on from C's state
    for frame in frames[30:]:
        auto.update(**frame["args"])
        moved.update(**frame["args"])
        assert_same_world(moved.world_arrays(frame["t_query"]), auto.world_arrays(frame["t_query"]))
    assert_same_state(moved, auto)


def test_py_hypot_is_math_hypot_bit_for_bit() -> None:
    """The ball's speed: CPython's math.hypot in NumPy and in C, over normal, huge,
    subnormal and special inputs (the platform's hypot differs in the last bit at times)."""
    rng = np.random.default_rng(31)
    specials = [0.0, -0.0, math.inf, -math.inf, math.nan, 5e-324, 1.0, 1e-310, 1e300]
    x = np.concatenate([rng.normal(0, s, 20000) for s in (1e-3, 1.0, 20.0, 1e-300, 1e-310)])
    y = x[::-1] * rng.choice([1.0, 0.5, 1e-8, 0.0], x.shape)
    x = np.concatenate([x, np.repeat(specials, len(specials))])
    y = np.concatenate([y, np.tile(specials, len(specials))])
    ref = np.array([math.hypot(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
    np.testing.assert_array_equal(py_hypot(x, y).view(np.uint64), ref.view(np.uint64))
    if C_OK:
        lib = _native.load()
        got = np.array([lib.tb_py_hypot(a, b) for a, b in zip(x.tolist(), y.tolist(), strict=True)])
        np.testing.assert_array_equal(got.view(np.uint64), ref.view(np.uint64))
