"""Issue 12: bad input to the tracker is dropped where it enters, counted by kind, and
leaves the state as a run that never saw it."""

from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

from host import _native
from host.tracker import Tracker, TrackerConfig
from host.world_state import Detection


def _c_available() -> bool:
    try:
        _native.load()
    except _native.HostBuildError:
        return False
    return True


BACKENDS = ["numpy", pytest.param("c", marks=pytest.mark.skipif(not _c_available(), reason="no C"))]
DT = 1.0 / 60.0


def frame(k: int, yaw: float | None = None, t: float | None = None, xy=None, ball=None, camera=0):
    """Frame ``k`` of a robot driving at 1 m/s and turning at 1 rad/s, with the ball."""
    tk = k * DT if t is None else t
    p = np.array([-2.0 + tk, 0.5]) if xy is None else np.asarray(xy, dtype=float)
    w = math.remainder(0.3 + tk, 2 * math.pi) if yaw is None else yaw
    b = np.array([1.0, -0.5 + 0.2 * tk]) if ball is None else np.asarray(ball, dtype=float)
    return Detection(
        t_capture=tk,
        t_sent=tk,
        ball_xy=b,
        blue_ids=np.array([3]),
        blue_xy=p[None],
        blue_yaw=np.array([w]),
        camera_id=camera,
    )


def run(bad: dict[int, Detection], n: int, backend: str) -> Tracker:
    tracker = Tracker(backend=backend)
    for k in range(n):
        tracker.update(frame(k))
        if k in bad:
            tracker.update(bad[k])
    return tracker


def same_state(a: Tracker, b: Tracker, t: float) -> None:
    wa, wb = a.world_arrays(t), b.world_arrays(t)
    assert np.array_equal(wa.robots, wb.robots)
    assert np.array_equal(wa.ball, wb.ball)
    assert np.array_equal(wa.robot_visible, wb.robot_visible)
    assert np.array_equal(a.robot_covariance("blue", 3), b.robot_covariance("blue", 3))
    assert np.array_equal(a.ball_covariance(), b.ball_covariance())


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("yaw", [math.inf, -math.inf])
def test_infinite_orientation_is_dropped_and_600_good_frames_give_a_finite_yaw(backend, yaw):
    bad = {50: frame(50, yaw=yaw, t=50 * DT + DT / 2)}
    tracker = run(bad, 650, backend)
    clean = run({}, 650, backend)
    world = tracker.world_arrays(649 * DT)
    assert np.isfinite(world.robots).all()
    assert tracker.bad_orientations == 1
    assert tracker.frames == 651  # the frame itself (and its ball) was applied
    # the robot's track is the clean run's: the ball saw one more measurement
    assert np.array_equal(world.robots, clean.world_arrays(649 * DT).robots)


@pytest.mark.parametrize("backend", BACKENDS)
def test_nan_orientation_updates_the_position_only(backend):
    tracker = run({}, 30, backend)
    yaw_before = tracker.world_arrays(29 * DT).robots[0, 2]
    tracker.update(frame(30, yaw=math.nan))
    w = tracker.world_arrays(30 * DT)
    assert np.isfinite(w.robots).all()
    assert tracker.bad_orientations == 0
    assert w.robots[0, 2] != yaw_before  # predicted on, not measured


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize(
    "xy", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, 1.0), (1e6, 0.0), (0.0, -10.5)]
)
def test_bad_positions_are_dropped_and_change_nothing(backend, xy):
    t = 40 * DT + DT / 2
    bad = {40: frame(40, t=t, xy=xy, ball=xy)}
    tracker = run(bad, 80, backend)
    assert tracker.bad_positions == 2  # the robot and the ball
    # the frame's clock did advance (it was a good frame of bad detections); a clean run
    # with an empty frame at that time has the same state
    empty = Detection(t_capture=t, t_sent=t)
    same_state(tracker, run({40: empty}, 80, backend), 79 * DT)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("t_bad", [math.nan, math.inf, -math.inf])
def test_non_finite_capture_time_is_dropped(backend, t_bad):
    tracker = run({20: frame(20, t=t_bad, yaw=0.0)}, 60, backend)
    assert tracker.bad_times == 1
    assert tracker.frames == 60
    same_state(tracker, run({}, 60, backend), 59 * DT)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_capture_time_of_1e15_does_not_make_later_frames_stale(backend):
    tracker = run({}, 30, backend)
    assert not tracker.update(frame(30, t=1e15))
    applied = sum(tracker.update(frame(k)) for k in range(30, 150))
    assert applied == 120
    assert tracker.clock_outliers == 1 and tracker.stale_frames == 0
    same_state(tracker, run({}, 150, backend), 149 * DT)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_first_frame_at_1e15_is_forgotten_after_two_good_frames(backend):
    tracker = Tracker(backend=backend)
    assert tracker.update(frame(0, t=1e15))  # nothing to judge it by
    assert not tracker.update(frame(1))  # held: a jump back
    assert tracker.update(frame(2))  # confirmed: the tracks restart from it
    assert tracker.clock_jumps == 1
    w = tracker.world_arrays(2 * DT)
    assert np.isfinite(w.robots).all() and w.robot_visible.all()
    clean = Tracker(backend=backend)
    clean.update(frame(2))
    same_state(tracker, clean, 2 * DT)


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_real_gap_in_the_frames_is_confirmed_by_the_second_frame(backend):
    tracker = run({}, 10, backend)
    gap = 10 * DT + 5.0  # vision was away for five seconds
    assert not tracker.update(frame(0, t=gap))
    assert tracker.update(frame(0, t=gap + DT))
    assert (tracker.clock_outliers, tracker.clock_jumps) == (1, 1)
    assert tracker.world_arrays(gap + DT).robot_visible.all()


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_lagging_camera_gives_stale_measurements_not_stale_frames(backend):
    tracker = Tracker(backend=backend)
    tracker.update(frame(10, camera=0))
    assert tracker.update(frame(9, camera=1))  # another camera's clock: applied ...
    assert tracker.stale_measurements == 2  # ... but its robot and ball are older
    assert tracker.stale_frames == 0
    assert not tracker.update(frame(9, camera=1))
    assert tracker.stale_frames == 1


def test_cameras_beyond_max_cameras_are_counted_and_ignored():
    tracker = Tracker(TrackerConfig(max_cameras=2))
    assert tracker.update(frame(1, camera=7))
    assert tracker.update(frame(2, camera=3))
    assert not tracker.update(frame(3, camera=5))
    assert tracker.unknown_cameras == 1 and tracker.frames == 2


@pytest.mark.parametrize("backend", BACKENDS)
def test_random_garbage_never_puts_nan_into_the_state(backend):
    rng = np.random.default_rng(12)
    tracker = Tracker(backend=backend)
    specials = [math.nan, math.inf, -math.inf, 1e300, -1e15, 0.0]
    for k in range(400):
        det = frame(k)
        if rng.random() < 0.3:
            t = det.t_capture if rng.random() < 0.5 else rng.choice(specials)
            xy = rng.normal(0, 3, 2)
            xy[rng.integers(2)] = rng.choice(specials) if rng.random() < 0.5 else xy[0]
            yaw = rng.choice(specials) if rng.random() < 0.5 else 0.1
            det = frame(k, t=t, xy=xy, ball=xy[::-1], yaw=yaw)
        tracker.update(det)
        w = tracker.world_arrays(k * DT)
        assert np.isfinite(w.robots).all() and np.isfinite(w.ball).all()
    st = pickle.loads(pickle.dumps(tracker))
    assert np.array_equal(st.world_arrays(1.0).robots, tracker.world_arrays(1.0).robots)


def test_config_bounds_are_checked():
    for kw in ({"max_abs_position_m": 0.0}, {"max_clock_jump_s": -1.0}, {"max_cameras": 0}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            TrackerConfig(**kw)
    with pytest.raises(ValueError, match="finite"):
        TrackerConfig(robot_timeout_s=math.inf)
