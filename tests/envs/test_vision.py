"""The simulated SSL-Vision camera (:class:`envs.vision_batch.BatchVision`) on one field:
noise statistics, yaw wrap, exact delays, the 60 Hz cadence, misses, seeding, the
projection of a ball in the air, and the wire format into the host tracker.

Every check runs on both backends (C and NumPy); test_vision_batch.py checks K fields,
subsets, the ring buffer and C == NumPy bit for bit."""

from __future__ import annotations

import math

import numpy as np
import pytest

from envs.vision import VisionConfig
from envs.vision_batch import BatchVision, VisionFrames
from host.tracker import Tracker
from host.vision_io import detection_to_wrapper, wrapper_to_detection
from host.world_state import Detection

DT = 1.0 / 60.0
N_ROBOTS = 12
IDS = np.r_[np.arange(6), np.arange(6)]
TEAM = np.r_[np.zeros(6, dtype=np.int64), np.ones(6, dtype=np.int64)]
POS = np.column_stack((np.linspace(-4.0, 4.0, N_ROBOTS), np.linspace(-2.5, 2.5, N_ROBOTS)))
YAW = np.linspace(-3.0, 3.1, N_ROBOTS)
POSE = np.column_stack((POS, YAW))[None]  # (1, n, 3): one field
BALL = np.array([[0.4, -0.7, 0.0215]])


@pytest.fixture(params=["numpy", "c"])
def backend(request: pytest.FixtureRequest) -> str:
    return request.param


def camera(cfg: VisionConfig, seed: int, backend: str, n: int = N_ROBOTS) -> BatchVision:
    """One field's camera."""
    return BatchVision(cfg, 1, n, np.random.default_rng(seed), backend=backend)


def run(model: BatchVision, frames: int) -> list[VisionFrames]:
    """Observe the static scene for ``frames`` frames, poll after each; every frame (copies)."""
    out = []
    for k in range(frames):
        t = k * DT
        model.observe(t, BALL, POSE)
        out.extend(fr.copy() for fr in model.poll(t))
    out.extend(fr.copy() for fr in model.poll(1e9))
    assert all(fr.present[0] for fr in out)
    return out


def stack(frames: list[VisionFrames], name: str) -> np.ndarray:
    """Field 0's ``name`` over the frames, (frames, ...)."""
    return np.stack([getattr(fr, name)[0] for fr in frames])


def to_detection(fr: VisionFrames, row: int = 0) -> Detection:
    """The field's frame as the host's Detection (what SSL-Vision sends): seen robots by
    team, no ball when it was missed."""
    seen = fr.robot_seen[row]
    blue, yellow = seen & (TEAM == 0), seen & (TEAM == 1)
    return Detection(
        t_capture=float(fr.t_capture[row]),
        t_sent=float(fr.t_sent[row]),
        ball_xy=fr.ball_xy[row].copy() if fr.ball_seen[row] else None,
        blue_ids=IDS[blue],
        blue_xy=fr.robot_xy[row][blue],
        blue_yaw=fr.robot_yaw[row][blue],
        yellow_ids=IDS[yellow],
        yellow_xy=fr.robot_xy[row][yellow],
        yellow_yaw=fr.robot_yaw[row][yellow],
        frame_number=int(fr.frame_number[row]),
        t_received=float(fr.t_received[row]),
    )


def test_rc2021_is_the_default_preset() -> None:
    cfg = VisionConfig.rc2021()
    assert cfg == VisionConfig()
    assert (cfg.ball_sigma_m, cfg.robot_sigma_m, cfg.yaw_sigma_rad) == (0.001, 0.0013, 0.01)
    assert cfg.total_delay_s == pytest.approx(0.045)
    assert cfg.ball_miss_probability == 0.05 and cfg.robot_miss_probability == 0.0
    assert cfg.frame_period_s == pytest.approx(1.0 / 60.0)
    assert VisionConfig.rc2021(robot_miss_probability=0.02).robot_miss_probability == 0.02


def test_noise_statistics_match_config(backend: str) -> None:
    cfg = VisionConfig.rc2021()
    frames = run(camera(cfg, 0, backend), 3000)
    assert len(frames) == 3000
    ball_seen = stack(frames, "ball_seen")
    balls = stack(frames, "ball_xy")[ball_seen]
    robots = stack(frames, "robot_xy")  # (frames, 12, 2)
    yaws = stack(frames, "robot_yaw")

    ball_err = balls - BALL[0, :2]
    robot_err = robots - POS
    yaw_err = np.mod(yaws - YAW + math.pi, 2 * math.pi) - math.pi
    for err, sigma in (
        (ball_err[:, 0], cfg.ball_sigma_m),
        (ball_err[:, 1], cfg.ball_sigma_m),
        (robot_err[..., 0], cfg.robot_sigma_m),
        (robot_err[..., 1], cfg.robot_sigma_m),
        (yaw_err, cfg.yaw_sigma_rad),
    ):
        assert np.std(err) == pytest.approx(sigma, rel=0.10)
        assert abs(np.mean(err)) < 0.1 * sigma  # unbiased
    # Noise is independent across robots and axes.
    flat = robot_err.reshape(len(frames), -1)
    corr = np.corrcoef(flat.T)
    assert np.abs(corr - np.eye(corr.shape[0])).max() < 0.1


def test_yaw_is_wrapped(backend: str) -> None:
    pose = POSE.copy()
    pose[..., 2] = math.pi - 0.001  # noise pushes half of them over +pi
    model = camera(VisionConfig.rc2021(), 1, backend)
    seen = []
    for k in range(200):
        model.observe(k * DT, BALL, pose)
        seen.extend(fr.robot_yaw[0].copy() for fr in model.poll(k * DT + 1.0))
    seen = np.concatenate(seen)
    assert seen.min() >= -math.pi and seen.max() < math.pi
    assert (seen < 0).mean() > 0.3  # the wrapped ones


def test_delays_are_exact(backend: str) -> None:
    cfg = VisionConfig.rc2021()
    model = camera(cfg, 2, backend)
    t_cap = 10.0
    model.observe(t_cap, BALL, POSE)
    assert model.poll(t_cap) == []
    assert model.poll(t_cap + cfg.total_delay_s - 1e-6) == []
    assert model.pending.tolist() == [1]
    (fr,) = model.poll(t_cap + cfg.total_delay_s)
    assert fr.present[0] and fr.frame_number[0] == 0
    assert fr.t_capture[0] == t_cap
    assert fr.t_sent[0] == t_cap + 0.010
    assert fr.t_received[0] == t_cap + 0.045
    assert model.pending.tolist() == [0] and model.poll(100.0) == []


def test_frames_arrive_in_order_on_the_60hz_grid(backend: str) -> None:
    model = camera(VisionConfig.rc2021(), 3, backend)
    arrivals = {}
    for k in range(120):
        t = k * DT
        assert model.due(t).tolist() == [True]
        model.observe(t, BALL, POSE)
        assert model.due(t + 0.5 * DT).tolist() == [False]
        for fr in model.poll(t):
            arrivals[int(fr.frame_number[0])] = (float(fr.t_capture[0]), t)
    # 45 ms = 2.7 frames: each frame is delivered at the third poll after its capture.
    assert sorted(arrivals) == list(range(len(arrivals)))
    for frame, (t_cap, t_poll) in arrivals.items():
        assert t_cap == pytest.approx(frame * DT)
        assert t_poll == pytest.approx(t_cap + 3 * DT)


def test_missed_ball_rate(backend: str) -> None:
    frames = run(camera(VisionConfig.rc2021(), 4, backend), 20000)
    seen = stack(frames, "ball_seen")
    # sigma of the estimate is sqrt(0.05 * 0.95 / 20000) = 0.0015
    assert (~seen).mean() == pytest.approx(0.05, abs=0.006)
    assert np.isnan(stack(frames, "ball_xy")[~seen]).all()  # nothing of the truth leaks
    assert stack(frames, "robot_seen").all()  # robots are never missed by default


def test_robot_miss_probability(backend: str) -> None:
    cfg = VisionConfig.rc2021(robot_miss_probability=0.1)
    frames = run(camera(cfg, 5, backend), 2000)
    seen = stack(frames, "robot_seen")
    assert seen.mean() == pytest.approx(0.9, abs=0.01)
    # Misses drop whole robots (NaN); the survivors are where they are.
    xy, yaw = stack(frames, "robot_xy"), stack(frames, "robot_yaw")
    assert np.isnan(xy[~seen]).all() and np.isnan(yaw[~seen]).all()
    for k in range(50):
        np.testing.assert_allclose(xy[k][seen[k]], POS[seen[k]], atol=0.01)


def test_same_seed_same_detections(backend: str) -> None:
    cfg = VisionConfig.rc2021(robot_miss_probability=0.05)

    def frames(seed: int) -> list[np.ndarray]:
        out = run(camera(cfg, seed, backend), 300)
        return [stack(out, name) for name in VisionFrames.__dataclass_fields__]

    a, b, c = frames(42), frames(42), frames(43)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a, c, strict=True))


def test_noiseless_is_exact_and_immediate(backend: str) -> None:
    model = camera(VisionConfig.noiseless(), 6, backend)
    model.observe(1.5, BALL, POSE)
    (fr,) = model.poll(1.5)
    assert fr.t_capture[0] == fr.t_sent[0] == fr.t_received[0] == 1.5
    np.testing.assert_array_equal(fr.ball_xy[0], BALL[0, :2])
    np.testing.assert_array_equal(fr.robot_xy[0], POS)
    np.testing.assert_allclose(fr.robot_yaw[0], YAW, rtol=0, atol=1e-15)
    assert fr.ball_seen[0] and fr.robot_seen[0].all() and fr.frame_number[0] == 0
    empty = camera(VisionConfig.noiseless(), 6, backend, n=0)  # no robots in view
    empty.observe(1.5, BALL, np.zeros((1, 0, 3)))
    empty.observe(1.5 + DT, BALL, np.zeros((1, 0, 3)))
    frames = empty.poll(2.0)
    assert [int(f.frame_number[0]) for f in frames] == [0, 1]
    assert frames[1].robot_xy.shape == (1, 0, 2) and frames[1].ball_seen[0]


def test_chipped_ball_is_seen_projected_along_the_camera_ray(backend: str) -> None:
    cfg = VisionConfig.noiseless(camera_height_m=4.0, camera_xy_m=(0.0, 0.0))
    model = camera(cfg, 7, backend, n=0)
    h0 = cfg.ball_plane_height_m
    none = np.zeros((1, 0, 3))
    for ball, expected in (
        (np.array([2.0, 1.0, 1.0]), np.array([2.0, 1.0]) * (4.0 - h0) / 3.0),
        (np.array([2.0, 1.0, h0]), np.array([2.0, 1.0])),  # resting ball: no shift
        (np.array([2.0, 1.0, 0.0]), np.array([2.0, 1.0])),  # below the plane: no shift
        (np.array([0.0, 0.0, 2.0]), np.array([0.0, 0.0])),  # straight under the camera
    ):
        model.observe(0.0, ball[None], none)
        (fr,) = model.poll(0.0)
        np.testing.assert_allclose(fr.ball_xy[0], expected, rtol=1e-12)
        model.reset()
    # An off-centre camera: the detection lies on the ray from the camera through the ball.
    cfg = VisionConfig.noiseless(camera_height_m=5.0, camera_xy_m=(-2.0, 1.0))
    model = camera(cfg, 8, backend, n=0)
    ball = np.array([1.0, -1.0, 0.8])
    model.observe(0.0, ball[None], none)
    (fr,) = model.poll(0.0)
    cam = np.array([-2.0, 1.0, 5.0])
    ground = np.r_[fr.ball_xy[0], cfg.ball_plane_height_m]
    ray = ball - cam
    assert np.linalg.norm(np.cross(ray, ground - cam)) < 1e-12
    assert np.linalg.norm(ground[:2] - cam[:2]) > np.linalg.norm(ball[:2] - cam[:2])


def test_config_validation_and_generator_required() -> None:
    with pytest.raises(ValueError, match="ball_miss_probability"):
        VisionConfig(ball_miss_probability=1.5)
    with pytest.raises(ValueError, match="camera_height_m"):
        VisionConfig(camera_height_m=0.01)
    with pytest.raises(TypeError, match="Generator"):
        BatchVision(VisionConfig(), 1, 1, 0)  # type: ignore[arg-type]


def test_vision_wire_tracker_pipeline_compensates_latency(backend: str) -> None:
    """Sim vision, through the SSL-Vision wire format, into the host tracker."""
    model = camera(VisionConfig.rc2021(), 9, backend)
    tracker = Tracker()
    vel = np.tile([[1.5, 0.0]], (N_ROBOTS, 1))
    errs = []
    for k in range(240):
        t = k * DT
        pos = POS * 0.5 + vel * t
        ball = np.r_[pos[0] + [0.1, 0.0], 0.0215]
        model.observe(t, ball[None], np.column_stack((pos, YAW))[None])
        for fr in model.poll(t):
            det = to_detection(fr)
            wire = wrapper_to_detection(detection_to_wrapper(det))
            assert wire.frame_number == det.frame_number and wire.n_robots == N_ROBOTS
            tracker.update(wire)
        if k > 60:
            world = tracker.world(t)
            errs.append(np.abs(world.arrays.robots[:, :2] - pos).max(axis=0))
            assert world.arrays.robots.shape == (N_ROBOTS, 6)
            assert world.arrays.robot_visible.all()
    # Frames arrive 50 ms after capture (polled on the frame grid): 7.5 cm at 1.5 m/s.
    assert np.mean(errs) < 0.01
