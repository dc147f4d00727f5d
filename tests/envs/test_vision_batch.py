"""The simulated SSL-Vision (envs.vision_batch) over K fields: frame timing and content by
the clock, per-field noise and miss statistics, subsets, resets, the ring buffer,
per-field parameters, seeding, input checks, and the C backend against the NumPy one (bit
for bit). One field's behaviour: test_vision.py."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs import _frame_native
from envs.vision import VisionConfig
from envs.vision_batch import BatchVision, VisionFrames

DT = 1.0 / 60.0
H0 = VisionConfig().ball_plane_height_m
NAMES = tuple(VisionFrames.__dataclass_fields__)


@pytest.fixture(params=["numpy", "c"])
def backend(request: pytest.FixtureRequest) -> str:
    return request.param


def _trajectories(rng: np.random.Generator, k: int, n: int, steps: int, dt: float):
    """Random ball (steps, k, 3) and robot (steps, k, n, 3) trajectories: robots wander and
    spin through +-pi (starting outside [-pi, pi)), the ball rolls, is chipped (z above the
    ball plane), and sometimes lies below the plane."""
    s = np.arange(steps)[:, None] * dt
    robot_xy = rng.uniform(-4.0, 4.0, (k, n, 2)) + np.cumsum(
        rng.normal(0.0, 0.02, (steps, k, n, 2)), axis=0
    )
    yaw0 = rng.uniform(-7.0, 7.0, (k, n))
    spin = rng.uniform(-12.0, 12.0, (k, n))
    yaw = yaw0 + spin * s[:, :, None]
    robots = np.concatenate((robot_xy, yaw[..., None]), axis=-1)
    ball_xy = rng.uniform(-3.0, 3.0, (k, 2)) + rng.uniform(-2.0, 2.0, (k, 2)) * s[:, :, None]
    phase = rng.uniform(0.0, 2 * math.pi, k)
    chip = 0.8 * np.sin(3.0 * s + phase)  # in the air half of the time
    z = np.where(chip > 0.0, H0 + chip, H0)
    z[::7] = 0.0  # below the plane: reported where it is
    balls = np.concatenate((ball_xy, z[..., None]), axis=-1)
    return balls, robots


def _expected(cfg: VisionConfig, t: float, delay: float, fnum: int, ball, robots) -> tuple:
    """The noiseless frame captured at ``t`` with total delay ``delay``, by the model's
    definition: times, the ball projected along the camera ray when above the ball plane,
    the robots where they are with the yaw wrapped to [-pi, pi)."""
    xy = ball[:2]
    if ball[2] > cfg.ball_plane_height_m:
        cam = np.asarray(cfg.camera_xy_m)
        depth = cfg.camera_height_m - cfg.ball_plane_height_m
        xy = cam + (xy - cam) * (depth / (cfg.camera_height_m - ball[2]))
    yaw = np.mod(robots[:, 2] + math.pi, 2 * math.pi) - math.pi
    sent = t + min(cfg.processing_delay_s, delay)
    return (t, sent, t + delay, fnum, xy, robots[:, :2], yaw)


def _check_round_order(frames: list[VisionFrames], want: list[list[tuple]], n: int) -> None:
    """The rounds of one poll hold, per field, exactly the expected frames in order."""
    for i, exp in enumerate(want):
        present = [bool(fr.present[i]) for fr in frames]
        assert present == [True] * len(exp) + [False] * (len(frames) - len(exp))
        for fr, (t, sent, recv, fnum, ball_xy, xy, yaw) in zip(frames, exp, strict=False):
            assert (fr.t_capture[i], fr.t_sent[i], fr.t_received[i]) == (t, sent, recv)
            assert fr.frame_number[i] == fnum
            assert fr.ball_seen[i] and fr.robot_seen[i].all() and fr.robot_xy[i].shape == (n, 2)
            np.testing.assert_allclose(fr.ball_xy[i], ball_xy, rtol=1e-12, atol=0.0)
            np.testing.assert_array_equal(fr.robot_xy[i], xy)
            np.testing.assert_allclose(fr.robot_yaw[i], yaw, rtol=0.0, atol=1e-12)


def test_noiseless_frames_arrive_by_the_clock_frame_by_frame(backend: str) -> None:
    """Four fields with delays that are not multiples of the frame period and clocks
    offset from each other, captured when due on a 240 Hz physics clock: every frame
    arrives at the first poll at or after ``t_capture + delay``, first in first out, as
    the rounds of one poll (several when polled every fifth step), with its exact times,
    frame number, projected ball and wrapped yaw."""
    k, n = 4, 6
    cfg = VisionConfig.noiseless(processing_delay_s=0.01)
    delays = np.array([0.01 + d for d in (0.0, 0.035, 0.02, 0.1)])
    batch = BatchVision(cfg, k, n, np.random.default_rng(9), backend=backend)
    batch.set_field_params(total_delay_s=delays)
    dt_phys = 1.0 / 240.0  # physics steps; the camera captures when due
    steps = 1200
    offsets = np.array([0.0, 0.003, 0.0071, 0.0123])
    balls, robots = _trajectories(np.random.default_rng(0), k, n, steps, dt_phys)
    assert (balls[..., 2] > H0).any() and (balls[..., 2] < H0).any()
    flight: list[list[tuple]] = [[] for _ in range(k)]
    last = np.full(k, -np.inf)
    captured = np.zeros(k, dtype=int)
    multi_round = 0

    def arrived(t_poll: np.ndarray) -> list[list[tuple]]:
        out = []
        for i in range(k):
            m = 0
            while m < len(flight[i]) and flight[i][m][2] <= t_poll[i] + 1e-9:
                m += 1
            out.append(flight[i][:m])
            del flight[i][:m]
        return out

    for s in range(steps):
        t = offsets + s * dt_phys
        due = t >= last + DT - 1e-9
        assert batch.due(t).tolist() == due.tolist()
        f = np.flatnonzero(due)
        for i in f.tolist():
            frame = _expected(cfg, t[i], delays[i], captured[i], balls[s, i], robots[s, i])
            flight[i].append(frame)
            captured[i] += 1
        last[f] = t[f]
        batch.observe(t[f], balls[s, f], robots[s, f], fields=f)
        if s % 240 < 120 or s % 5 == 0:  # polls every step, then every fifth (several rounds)
            frames = batch.poll(t)
            _check_round_order(frames, arrived(t), n)
            multi_round += len(frames) > 1
        assert batch.pending.tolist() == [len(q) for q in flight]
        assert batch.frame_number.tolist() == captured.tolist()
    assert multi_round > 10 and captured.min() > 250
    _check_round_order(batch.poll(1e9), arrived(np.full(k, 1e9)), n)
    assert batch.pending.tolist() == [0] * k


def test_noise_statistics_per_field(backend: str) -> None:
    k, n, frames = 6, 12, 5000
    ball_sigma = np.array([0.001, 0.002, 0.0005, 0.003, 0.001, 0.0015])
    robot_sigma = np.array([0.0013, 0.0005, 0.004, 0.001, 0.002, 0.0013])
    yaw_sigma = np.array([0.01, 0.03, 0.005, 0.02, 0.1, 0.01])
    p_ball, p_robot = 0.1, 0.05
    cfg = VisionConfig.rc2021(ball_miss_probability=p_ball, robot_miss_probability=p_robot)
    vision = BatchVision(cfg, k, n, np.random.default_rng(3), backend=backend)
    vision.set_field_params(None, ball_sigma, robot_sigma, yaw_sigma, [0.045, 0.0, 0.03] * 2)
    rng = np.random.default_rng(4)
    ball = np.column_stack((rng.uniform(-3, 3, (k, 2)), np.full(k, H0)))  # on the plane
    pose = np.concatenate((rng.uniform(-4, 4, (k, n, 2)), np.full((k, n, 1), math.pi - 1e-3)), -1)
    pose[:, ::2, 2] = -math.pi + 1e-3  # noise pushes many of them across +-pi

    out = []
    for f in range(frames):
        vision.observe(f * DT, ball, pose)
        out.extend(fr.copy() for fr in vision.poll(f * DT))  # the next poll overwrites them
    out.extend(vision.poll(1e9))

    # rounds mix fields (the delays differ): regroup each field's frames in arrival order
    def per_field(name: str) -> np.ndarray:
        rows = [[getattr(fr, name)[i] for fr in out if fr.present[i]] for i in range(k)]
        assert all(len(r) == frames for r in rows)
        return np.stack([np.stack(r) for r in rows], axis=1)  # (frames, k, ...)

    ball_xy = per_field("ball_xy")
    ball_seen = per_field("ball_seen")
    robot_xy = per_field("robot_xy")  # (frames, k, n, 2)
    robot_yaw = per_field("robot_yaw")
    robot_seen = per_field("robot_seen")
    numbers = per_field("frame_number")
    assert (numbers == np.arange(frames)[:, None]).all()

    # misses carry NaN, detections do not
    assert np.isnan(ball_xy[~ball_seen]).all() and not np.isnan(ball_xy[ball_seen]).any()
    assert np.isnan(robot_xy[~robot_seen]).all() and not np.isnan(robot_xy[robot_seen]).any()
    seen_yaw = robot_yaw[robot_seen]
    assert seen_yaw.min() >= -math.pi and seen_yaw.max() < math.pi
    assert (seen_yaw > 3.0).mean() > 0.2 and (seen_yaw < -3.0).mean() > 0.2

    for i in range(k):
        b = ball_xy[:, i][ball_seen[:, i]] - ball[i, :2]
        seen = robot_seen[:, i]
        r = (robot_xy[:, i] - pose[i, :, :2])[seen]
        y = (robot_yaw[:, i] - pose[i, :, 2])[seen]
        y = np.mod(y + math.pi, 2 * math.pi) - math.pi
        for err, sigma in ((b, ball_sigma[i]), (r, robot_sigma[i]), (y, yaw_sigma[i])):
            assert np.std(err) == pytest.approx(sigma, rel=0.05)
            assert abs(np.mean(err)) < 0.05 * sigma

        # miss rates within five binomial standard deviations
        tol = 5.0 * math.sqrt(p_ball * (1 - p_ball) / frames)
        assert abs((~ball_seen[:, i]).mean() - p_ball) < tol
        tol = 5.0 * math.sqrt(p_robot * (1 - p_robot) / (frames * n))
        assert abs((~robot_seen[:, i]).mean() - p_robot) < tol


def test_steady_state_poll_yields_at_most_one_round(backend: str) -> None:
    k, n = 5, 3
    vision = BatchVision(VisionConfig.rc2021(), k, n, np.random.default_rng(0), backend=backend)
    vision.set_field_params(total_delay_s=np.array([0.0, 0.01, 0.045, 0.05, 0.2]))
    ball = np.zeros((k, 3))
    pose = np.zeros((k, n, 3))
    cap = vision.capacity
    counts = []
    misses = 0
    for f in range(200):
        vision.observe(f * DT, ball, pose)
        frames = vision.poll(f * DT)
        assert len(frames) <= 1
        counts.append(len(frames))
        if frames:
            fr = frames[0]
            assert (fr.t_received <= f * DT + 1e-9)[fr.present].all()
            missed = fr.present & ~fr.ball_seen  # ball misses only (rc2021): NaN there
            assert np.isnan(fr.ball_xy[missed]).all() and fr.robot_seen[fr.present].all()
            assert not np.isnan(fr.ball_xy[fr.present & fr.ball_seen]).any()
            misses += int(missed.sum())
    assert sum(counts) >= 190 and misses > 10
    assert vision.capacity == cap  # the ring never had to grow


def test_absent_rows_are_blank(backend: str) -> None:
    vision = BatchVision(VisionConfig.noiseless(), 2, 2, np.random.default_rng(0), backend=backend)
    vision.set_field_params(total_delay_s=[0.0, 0.1])
    vision.observe(0.0, np.ones((2, 3)), np.ones((2, 2, 3)))
    (fr,) = vision.poll(0.0)
    assert fr.present.tolist() == [True, False]
    assert fr.frame_number.tolist() == [0, -1]
    assert not fr.ball_seen[1] and not fr.robot_seen[1].any()
    assert np.isnan(fr.t_capture[1]) and np.isnan(fr.ball_xy[1]).all()
    assert np.isnan(fr.robot_xy[1]).all() and np.isnan(fr.robot_yaw[1]).all()
    assert vision.pending.tolist() == [0, 1]


def test_subsets(backend: str) -> None:
    k, n = 4, 2
    vision = BatchVision(VisionConfig.noiseless(), k, n, np.random.default_rng(0), backend=backend)
    sub = np.array([3, 1])
    ball = np.array([[1.0, 2.0, H0], [3.0, 4.0, H0]])
    pose = np.arange(2 * n * 3, dtype=np.float64).reshape(2, n, 3) * 0.1
    vision.observe(np.array([0.5, 0.25]), ball, pose, fields=sub)
    assert vision.pending.tolist() == [0, 1, 0, 1]
    assert vision.frame_number.tolist() == [0, 1, 0, 1]
    assert vision.due(0.0).tolist() == [True, False, True, False]
    assert vision.poll(10.0, fields=np.array([0, 2])) == []
    (fr,) = vision.poll(np.array([0.5, 0.0]), fields=sub)  # field 1 not arrived at t = 0
    assert fr.present.tolist() == [True, False]
    np.testing.assert_array_equal(fr.ball_xy[0], ball[0, :2])
    np.testing.assert_array_equal(fr.robot_xy[0], pose[0, :, :2])
    assert fr.t_capture[0] == 0.5
    (fr,) = vision.poll(10.0)
    assert fr.present.tolist() == [False, True, False, False]
    np.testing.assert_array_equal(fr.ball_xy[1], ball[1, :2])
    assert vision.pending.tolist() == [0] * k
    # an empty selection is a no-op
    vision.observe(np.empty(0), np.empty((0, 3)), np.empty((0, n, 3)), fields=np.array([], int))
    assert vision.poll(10.0, fields=np.array([], dtype=np.intp)) == []


def test_reset_of_a_subset(backend: str) -> None:
    k, n = 3, 1
    vision = BatchVision(VisionConfig.rc2021(), k, n, np.random.default_rng(0), backend=backend)
    ball, pose = np.zeros((k, 3)), np.zeros((k, n, 3))
    for f in range(3):
        vision.observe(f * DT, ball, pose)
    vision.reset(np.array([0, 2]))
    assert vision.pending.tolist() == [0, 3, 0]
    assert vision.frame_number.tolist() == [0, 3, 0]
    assert vision.due(3 * DT - 0.005).tolist() == [True, False, True]
    vision.observe(3 * DT, ball, pose)
    frames = vision.poll(1e9)
    assert [fr.present.tolist() for fr in frames] == [
        [True, True, True],
        [False, True, False],
        [False, True, False],
        [False, True, False],
    ]
    assert frames[0].frame_number.tolist() == [0, 0, 0]
    assert frames[3].frame_number.tolist() == [-1, 3, -1]
    vision.reset()
    assert vision.pending.tolist() == [0] * k and vision.frame_number.tolist() == [0] * k


def test_ring_grows_and_keeps_order(backend: str) -> None:
    k, n = 2, 1
    vision = BatchVision(VisionConfig.noiseless(), k, n, np.random.default_rng(0), backend=backend)
    cap = vision.capacity
    ball, pose = np.zeros((k, 3)), np.zeros((k, n, 3))
    frames_in = 3 * cap + 1  # never polled: the ring must grow
    for f in range(frames_in):
        ball[:, 0] = f
        vision.observe(f * DT, ball, pose)
        if f == 2:  # wrap the head off slot 0 before growing
            vision.poll(np.array([f * DT, -1.0]))
    assert vision.capacity > cap
    frames = vision.poll(1e9)
    assert len(frames) == frames_in
    got1 = [fr.ball_xy[1, 0] for fr in frames]
    assert got1 == list(range(frames_in))
    got0 = [fr.ball_xy[0, 0] for fr in frames if fr.present[0]]
    assert got0 == list(range(3, frames_in))

    # a larger delay grows the ring; frames in flight keep their arrival times (FIFO)
    vision.reset()
    vision.observe(0.0, ball, pose)
    vision.set_field_params(total_delay_s=[2.0, 0.0])
    assert vision.capacity >= math.ceil(2.0 / DT)
    vision.observe(DT, ball, pose)
    frames = vision.poll(DT)
    assert [fr.present.tolist() for fr in frames] == [[True, True], [False, True]]
    assert vision.pending.tolist() == [1, 0]
    (fr,) = vision.poll(DT + 2.0)
    assert fr.t_received[0] == DT + 2.0


@pytest.mark.parametrize(
    "name", ["ball_sigma_m", "robot_sigma_m", "yaw_sigma_rad", "total_delay_s"]
)
def test_set_field_params_validation(name: str, backend: str) -> None:
    vision = BatchVision(VisionConfig.rc2021(), 3, 2, np.random.default_rng(0), backend=backend)
    before = vision.field_params()
    with pytest.raises(ValueError, match=name):
        vision.set_field_params(np.array([0, 2]), **{name: np.array([0.01, -0.001])})
    with pytest.raises(ValueError, match=name):
        vision.set_field_params(np.array([0, 2]), **{name: np.array([0.01, np.nan])})
    with pytest.raises(ValueError, match=name):
        vision.set_field_params(np.array([0, 2]), **{name: np.array([0.01, 0.02, 0.03])})
    after = vision.field_params()
    assert all((before[key] == after[key]).all() for key in before)  # nothing changed
    vision.set_field_params(np.array([2]), **{name: 0.5})
    assert vision.field_params()[name].tolist() == [before[name][0], before[name][1], 0.5]


def test_defaults_come_from_config(backend: str) -> None:
    cfg = VisionConfig.rc2021(ball_sigma_m=0.002, transport_delay_s=0.02)
    params = BatchVision(cfg, 2, 1, np.random.default_rng(0), backend=backend).field_params()
    assert params["ball_sigma_m"].tolist() == [0.002, 0.002]
    assert params["robot_sigma_m"].tolist() == [cfg.robot_sigma_m] * 2
    assert params["yaw_sigma_rad"].tolist() == [cfg.yaw_sigma_rad] * 2
    assert params["total_delay_s"].tolist() == [cfg.total_delay_s] * 2


def test_same_seed_same_frames(backend: str) -> None:
    k, n = 3, 4
    cfg = VisionConfig.rc2021(robot_miss_probability=0.1)
    balls, robots = _trajectories(np.random.default_rng(1), k, n, 100, DT)
    runs = []
    for _ in range(2):
        vision = BatchVision(cfg, k, n, np.random.default_rng(42), backend=backend)
        vision.set_field_params(ball_sigma_m=[0.001, 0.002, 0.003])
        out = []
        for s in range(100):
            f = np.array([0, 2]) if s % 3 else None
            sel = slice(None) if f is None else f
            vision.observe(s * DT, balls[s, sel], robots[s, sel], fields=f)
            out.extend(fr.copy() for fr in vision.poll(s * DT))
        runs.append(out)
    a, b = runs
    assert len(a) == len(b) > 0
    for fa, fb in zip(a, b, strict=True):
        for name in NAMES:
            np.testing.assert_array_equal(getattr(fa, name), getattr(fb, name))


def test_input_validation(backend: str) -> None:
    vision = BatchVision(VisionConfig.rc2021(), 2, 3, np.random.default_rng(0), backend=backend)
    with pytest.raises(ValueError, match="robot_pose"):
        vision.observe(0.0, np.zeros((2, 3)), np.zeros((2, 2, 3)))
    with pytest.raises(ValueError, match="fields"):
        vision.poll(0.0, fields=np.zeros((1, 1), dtype=np.intp))
    with pytest.raises(TypeError):
        BatchVision(VisionConfig.rc2021(), 2, 3, 0)  # type: ignore[arg-type]


# ---------------------------------------------------------------------- C == NumPy

SPECIAL_YAWS = np.array(
    [math.pi, -math.pi, 0.0, -0.0, 3 * math.pi, -3 * math.pi, 2 * math.pi, -2 * math.pi, 1e6]
    + [math.nextafter(math.pi, 0.0), math.nextafter(-math.pi, -4.0), -1e-300, 7.0, -7.0]
)


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit (NaN payloads and signed zeros included)."""
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def _state(v: BatchVision) -> list[np.ndarray]:
    return [
        v._head,
        v._count,
        v._frame_number,
        v._last_capture,
        v._times,
        v._fnum,
        v._meas,
        v._seen,
    ]


@pytest.mark.parametrize(
    "cfg",
    [
        VisionConfig.rc2021(robot_miss_probability=0.1, yaw_sigma_rad=0.3),
        VisionConfig.rc2021(),  # ball misses only
        VisionConfig.noiseless(processing_delay_s=0.005),
        VisionConfig.rc2021(ball_miss_probability=0.0, camera_xy_m=(1.0, -0.5)),
    ],
    ids=["misses", "ball-misses", "noiseless", "no-misses"],
)
@pytest.mark.parametrize("n", [3, 0])
def test_c_backend_equals_numpy_bit_for_bit(cfg: VisionConfig, n: int) -> None:
    """Random field subsets (negative indices too), scalar and per-field times, skipped and
    partial polls (several rounds), delay changes and ring growth, resets, special yaws
    (+-pi, +-0, multiples of 2 pi, huge, NaN, inf), balls in the air: the same frames and
    the same state, bit for bit."""
    k, steps = 5, 400
    vis = [BatchVision(cfg, k, n, np.random.default_rng(7), backend=b) for b in ("numpy", "c")]
    assert [v.backend for v in vis] == ["numpy", "c"]
    balls, robots = _trajectories(np.random.default_rng(8), k, max(n, 1), steps, DT)
    robots = robots[:, :, :n]
    rng = np.random.default_rng(9)
    if n:
        hit = rng.random((steps, k, n)) < 0.1
        robots[..., 2][hit] = rng.choice(SPECIAL_YAWS, int(hit.sum()))
        robots[50, 1, 0, 2] = np.nan
        robots[60, 2, n - 1, 2] = np.inf
    balls[70, 3] = [np.nan, 0.0, np.nan]  # NaN height: not projected
    delays = np.array([0.0, 0.02, 0.045, 0.1, 0.03])
    for v in vis:
        v.set_field_params(
            ball_sigma_m=[0.001, 0.0, 0.002, 0.001, 0.003],
            yaw_sigma_rad=[0.3, 0.0, 0.01, 0.2, 0.05],
            total_delay_s=delays,
        )
    grown = multi = 0
    for s in range(steps):
        mode = rng.integers(5)
        f = None if mode < 2 else rng.permutation(k)[: rng.integers(0, k + 1)]
        if f is not None and f.size and mode == 4:
            f[0] -= k  # a negative index counts from the end
        sel = slice(None) if f is None else f
        t = s * DT + (rng.uniform(0.0, 0.004, k) if mode != 1 else 0.0)
        t_obs = t if np.ndim(t) == 0 else t[sel]
        for v in vis:
            v.observe(t_obs, balls[s, sel], robots[s, sel], fields=f)
        if s == 150:  # longer delays: the ring grows with frames in flight
            for v in vis:
                v.set_field_params(np.array([3, 0]), total_delay_s=[0.5, 0.25])
        if s == 250:
            for v in vis:
                v.reset(np.array([1, 4]))
                v.set_field_params(None, robot_sigma_m=0.0, ball_sigma_m=0.0, yaw_sigma_rad=0.0)
        if s == 300:
            for v in vis:
                v.set_field_params(None, yaw_sigma_rad=0.1)
        if rng.random() < 0.3:
            continue  # frames pile up: several rounds in a later poll
        g = None if rng.random() < 0.7 else rng.permutation(k)[: rng.integers(1, k + 1)]
        t_poll = s * DT if rng.random() < 0.5 else (t if np.ndim(t) else np.full(k, t))
        if g is not None and np.ndim(t_poll):
            t_poll = t_poll[g]
        out = [v.poll(t_poll, fields=g) for v in vis]
        assert len(out[0]) == len(out[1])
        multi += len(out[0]) > 1
        for fa, fb in zip(*out, strict=True):
            for name in NAMES:
                assert _same(getattr(fa, name), getattr(fb, name)), (s, name)
        for a, b in zip(*map(_state, vis), strict=True):
            assert _same(a, b), s
        grown = max(grown, vis[1].capacity)
    assert vis[0].capacity == vis[1].capacity == grown > 5 and multi > 10


def test_c_poll_reuses_its_buffers() -> None:
    """The C backend's frames are overwritten by the next poll; copy() keeps one."""
    vision = BatchVision(VisionConfig.noiseless(), 2, 1, np.random.default_rng(0), backend="c")
    vision.observe(0.0, np.ones((2, 2)), np.ones((2, 1, 3)))
    (first,) = vision.poll(0.0)
    kept = first.copy()
    vision.observe(DT, 2 * np.ones((2, 2)), np.ones((2, 1, 3)))
    (second,) = vision.poll(DT)
    assert second.ball_xy is first.ball_xy and (first.ball_xy == 2.0).all()
    assert (kept.ball_xy == 1.0).all() and kept.frame_number.tolist() == [0, 0]
    assert not np.shares_memory(kept.ball_xy, second.ball_xy)


def test_c_backend_checks_field_indices() -> None:
    for b in ("numpy", "c"):
        vision = BatchVision(VisionConfig.rc2021(), 3, 1, np.random.default_rng(0), backend=b)
        with pytest.raises(IndexError):
            vision.observe(0.0, np.zeros((1, 3)), np.zeros((1, 1, 3)), fields=np.array([3]))
        with pytest.raises(IndexError):
            vision.poll(0.0, fields=np.array([-4]))


def test_auto_backend_falls_back_to_numpy(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail() -> None:
        raise _frame_native.FrameBuildError("no compiler")

    monkeypatch.setattr(_frame_native, "load", fail)
    with pytest.warns(RuntimeWarning, match="NumPy"):
        vision = BatchVision(VisionConfig.rc2021(), 2, 1, np.random.default_rng(0))
    assert vision.backend == "numpy"
    with pytest.raises(_frame_native.FrameBuildError):
        BatchVision(VisionConfig.rc2021(), 2, 1, np.random.default_rng(0), backend="c")
    with pytest.raises(ValueError, match="backend"):
        BatchVision(VisionConfig.rc2021(), 2, 1, np.random.default_rng(0), backend="cuda")


def test_c_mod_is_numpys() -> None:
    """pl_mod (the C yaw wrap) is np.mod, signed zeros and specials included."""
    lib = _frame_native.load()
    two_pi = 2.0 * math.pi
    values = np.r_[
        SPECIAL_YAWS,
        SPECIAL_YAWS + math.pi,
        -SPECIAL_YAWS,
        [np.nan, np.inf, -np.inf, 5e-324, -5e-324, 1e300, -1e300, two_pi, -two_pi],
        np.random.default_rng(0).uniform(-50.0, 50.0, 200),
    ]
    for b in (two_pi, -two_pi, 1.0, -1.0):
        want = np.mod(values, b)
        got = np.array([lib.pl_mod(float(a), b) for a in values])
        assert _same(got, want), b
    assert math.copysign(1.0, lib.pl_mod(-0.0, two_pi)) == 1.0
    assert math.copysign(1.0, lib.pl_mod(-two_pi, two_pi)) == 1.0
    assert math.copysign(1.0, lib.pl_mod(0.0, -two_pi)) == -1.0


def test_c_backend_takes_any_input_layout() -> None:
    """Strided, Fortran-ordered, read-only, broadcast and unaligned inputs: the frames of
    contiguous ones (the C backend reads strides or copies)."""
    k, n = 3, 2
    rng = np.random.default_rng(0)
    ball = np.c_[rng.uniform(-1, 1, (k, 2)), [H0, 0.4, 0.0]]
    pose = rng.uniform(-4.0, 4.0, (k, n, 3))
    raw = np.zeros(ball.nbytes + 1, np.uint8)[1:].view(np.float64).reshape(k, 3)
    raw[:] = ball
    frozen = pose.copy()
    frozen.flags.writeable = False
    wide = np.zeros((k, 7))
    wide[:, 2:5] = ball
    layouts = [
        (ball, pose),
        (np.asfortranarray(ball), np.asfortranarray(pose)),
        (raw, frozen),
        (wide[:, 2:5], np.repeat(pose, 2, axis=1)[:, ::2]),
        (np.broadcast_to(ball[:1], (k, 3)), np.broadcast_to(pose[:1], (k, n, 3))),
    ]
    ref = None
    for i, (b, p) in enumerate(layouts):
        frames = []
        for backend in ("numpy", "c"):
            vision = BatchVision(VisionConfig.rc2021(), k, n, np.random.default_rng(1), backend)
            vision.observe(np.zeros(k)[::-1], b, p)
            frames.append(vision.poll(1.0)[0])
        for name in NAMES:
            assert _same(getattr(frames[0], name), getattr(frames[1], name)), (i, name)
        if i < 4:
            ref = ref or frames[1].copy()
            for name in NAMES:
                assert _same(getattr(ref, name), getattr(frames[1], name)), (i, name)
