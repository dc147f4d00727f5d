"""The Rserver tracker: Kalman filters for ball and robots."""

from __future__ import annotations

import math

import numpy as np
import pytest

from host.tracker import Tracker, TrackerConfig
from host.world_state import Detection, WorldState, wrap_angle

DT = 1.0 / 60.0
RC2021 = TrackerConfig()
BALL_SIGMA = 0.0010
ROBOT_SIGMA = 0.0013
YAW_SIGMA = 0.01


def robot_frame(
    t: float,
    xy: np.ndarray,
    yaw: float,
    rng: np.random.Generator | None,
    robot_id: int = 0,
    team: str = "blue",
    ball_xy: np.ndarray | None = None,
) -> Detection:
    """One frame with one robot (and optionally the ball), rc2021 noise if ``rng``."""
    xy = np.asarray(xy, dtype=float)
    if rng is not None:
        xy = xy + rng.normal(0.0, ROBOT_SIGMA, 2)
        yaw = wrap_angle(yaw + rng.normal(0.0, YAW_SIGMA))
        if ball_xy is not None:
            ball_xy = np.asarray(ball_xy) + rng.normal(0.0, BALL_SIGMA, 2)
    kw = {
        f"{team}_ids": np.array([robot_id]),
        f"{team}_xy": xy[None, :],
        f"{team}_yaw": np.array([yaw]),
    }
    return Detection(t_capture=t, t_sent=t + 0.01, ball_xy=ball_xy, **kw)


def ball_frame(t: float, xy: np.ndarray, rng: np.random.Generator | None) -> Detection:
    xy = np.asarray(xy, dtype=float)
    if rng is not None:
        xy = xy + rng.normal(0.0, BALL_SIGMA, 2)
    return Detection(t_capture=t, t_sent=t, ball_xy=xy)


# ----------------------------------------------------------------------------------------
# Ball
# ----------------------------------------------------------------------------------------


def test_ball_at_constant_velocity_converges_to_its_velocity() -> None:
    rng = np.random.default_rng(0)
    tracker = Tracker(TrackerConfig(ball_friction_m_s2=0.0))
    v = np.array([1.5, -0.8])
    p0 = np.array([-3.0, 1.0])
    errors = []
    for k in range(240):
        t = k * DT
        tracker.update(ball_frame(t, p0 + v * t, rng))
        if k >= 120:  # after two seconds
            errors.append(tracker.world(t).ball.vel - v)
    errors = np.array(errors)
    assert np.abs(errors.mean(axis=0)).max() < 0.01  # unbiased
    assert np.sqrt((errors**2).mean()) < 0.03  # within a few cm/s frame by frame
    assert np.abs(errors).max() < 0.08


def test_rolling_ball_with_friction_converges() -> None:
    rng = np.random.default_rng(1)
    tracker = Tracker()  # friction 0.35 m/s^2 in the model
    decel = RC2021.ball_friction_m_s2
    v0, p0 = 2.0, -4.0
    errors = []
    for k in range(180):
        t = k * DT
        x = p0 + v0 * t - 0.5 * decel * t * t
        tracker.update(ball_frame(t, [x, 0.0], rng))
        if k >= 90:
            errors.append(tracker.world(t).ball.vel[0] - (v0 - decel * t))
    assert abs(np.mean(errors)) < 0.01
    assert np.sqrt(np.mean(np.square(errors))) < 0.03


def test_ball_predicts_through_ten_missed_frames() -> None:
    rng = np.random.default_rng(2)
    tracker = Tracker()
    decel = RC2021.ball_friction_m_s2
    v0 = 3.0

    def x_true(t: float) -> float:
        return v0 * t - 0.5 * decel * t * t

    for k in range(90):
        tracker.update(ball_frame(k * DT, [x_true(k * DT), 0.5], rng))
    last = 89 * DT
    for missed in range(1, 11):
        t = last + missed * DT
        ball = tracker.world(t).ball
        assert ball.visible
        assert abs(ball.pos[0] - x_true(t)) < 0.02
        assert abs(ball.pos[1] - 0.5) < 0.02
    # Without prediction the last detection would be 10 frames (about 40 cm) behind.
    assert x_true(last + 10 * DT) - x_true(last) > 0.4


def test_kicked_ball_resets_velocity_after_two_consistent_outliers() -> None:
    rng = np.random.default_rng(3)
    tracker = Tracker()
    for k in range(60):  # ball at rest
        tracker.update(ball_frame(k * DT, [1.0, 1.0], rng))
    assert np.abs(tracker.world(59 * DT).ball.vel).max() < 0.08
    t_kick = 59.5 * DT
    v = np.array([0.0, 6.0])
    resets_at = None
    for k in range(60, 90):
        t = k * DT
        tracker.update(ball_frame(t, np.array([1.0, 1.0]) + v * (t - t_kick), rng))
        if tracker.ball_resets and resets_at is None:
            resets_at = k
    assert tracker.ball_resets == 1
    assert resets_at is not None and resets_at <= 62  # within two frames of the kick
    ball = tracker.world(89 * DT).ball
    np.testing.assert_allclose(ball.vel, v, atol=0.1)
    np.testing.assert_allclose(ball.pos, [1.0, 1.0 + 6.0 * (89 * DT - t_kick)], atol=0.01)


def test_single_ball_outlier_is_rejected() -> None:
    rng = np.random.default_rng(4)
    tracker = Tracker(TrackerConfig(ball_friction_m_s2=0.0))
    v = np.array([1.0, 0.0])
    for k in range(120):
        t = k * DT
        xy = v * t
        if k == 80:
            xy = xy + np.array([0.7, -0.4])  # a false blob for one frame
        tracker.update(ball_frame(t, xy, rng))
    assert tracker.ball_outliers == 1 and tracker.ball_resets == 0
    ball = tracker.world(119 * DT).ball
    np.testing.assert_allclose(ball.pos, v * 119 * DT, atol=0.005)
    np.testing.assert_allclose(ball.vel, v, atol=0.08)


def test_ball_filter_equals_textbook_kalman_filter() -> None:
    cfg = TrackerConfig(ball_friction_m_s2=0.0, ball_gate_chi2=1e12)
    tracker = Tracker(cfg)
    rng = np.random.default_rng(5)
    q, r = cfg.ball_accel_psd, cfg.ball_pos_sigma_m**2
    x = P = None
    t_prev = 0.0
    times = np.cumsum(rng.integers(1, 4, 40)) * DT  # irregular: missed frames
    for t in times:
        z = np.array([0.3 + 1.2 * t, -0.2 + 0.4 * t]) + rng.normal(0, 0.001, 2)
        tracker.update(ball_frame(t, z, None))
        if x is None:
            x = np.r_[z, 0.0, 0.0]
            v0 = cfg.ball_init_speed_sigma_m_s**2
            P = np.diag([r, r, v0, v0])
        else:
            dt = t - t_prev
            F = np.eye(4)
            F[0, 2] = F[1, 3] = dt
            Q1 = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
            Q = np.zeros((4, 4))
            Q[np.ix_([0, 2], [0, 2])] = Q1
            Q[np.ix_([1, 3], [1, 3])] = Q1
            x = F @ x
            P = F @ P @ F.T + Q
            H = np.eye(2, 4)
            S = H @ P @ H.T + r * np.eye(2)
            K = P @ H.T @ np.linalg.inv(S)
            x = x + K @ (z - H @ x)
            P = (np.eye(4) - K @ H) @ P
        t_prev = t
        arrays = tracker.world_arrays(t)
        np.testing.assert_allclose(arrays.ball[[0, 1, 3, 4]], x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(tracker.ball_covariance(), P, rtol=1e-9, atol=1e-15)


def test_ball_not_seen_becomes_invisible_and_extrapolation_is_capped() -> None:
    tracker = Tracker(TrackerConfig(ball_friction_m_s2=0.0))
    for k in range(30):
        tracker.update(ball_frame(k * DT, [2.0 * k * DT, 0.0], None))
    last = 29 * DT
    assert tracker.world(last + 0.2).ball.visible
    late = tracker.world(last + 5.0).ball
    assert not late.visible
    cap = RC2021.ball_max_extrapolation_s
    assert late.pos[0] == pytest.approx(2.0 * (last + cap), abs=1e-6)


# ----------------------------------------------------------------------------------------
# Robots
# ----------------------------------------------------------------------------------------


def test_latency_compensation_for_a_robot_at_two_metres_per_second() -> None:
    rng = np.random.default_rng(6)
    tracker = Tracker()
    delay = 0.045
    speed = 2.0
    est_err, raw_err = [], []
    for k in range(360):
        t_cap = k * DT
        det = robot_frame(t_cap, [-3.5 + speed * t_cap, 1.0], 0.3, rng)
        t_now = t_cap + delay  # the frame reaches the host 45 ms after capture
        tracker.update(det)
        true_now = np.array([-3.5 + speed * t_now, 1.0])
        if k >= 60:
            est_err.append(np.linalg.norm(tracker.world(t_now).blue[0].pos - true_now))
            raw_err.append(np.linalg.norm(det.blue_xy[0] - true_now))
    assert np.mean(raw_err) == pytest.approx(speed * delay, abs=0.002)  # 9 cm
    assert np.mean(est_err) < 0.006
    assert np.percentile(est_err, 99) < 0.015


def test_robot_predicts_through_ten_missed_frames() -> None:
    errs = []
    for seed in range(10):
        rng = np.random.default_rng(100 + seed)
        tracker = Tracker()
        v = np.array([1.2, -1.6])  # 2 m/s
        for k in range(120):
            t = k * DT
            tracker.update(robot_frame(t, v * t, 0.0, rng, robot_id=4, team="yellow"))
        t_late = 119 * DT + 10 * DT + 0.045  # ten frames missed, plus the latency
        robot = tracker.world(t_late).robot("yellow", 4)
        assert robot is not None and robot.visible
        errs.append(np.linalg.norm(robot.pos - v * t_late))
    assert np.mean(errs) < 0.03  # vs 42 cm travelled since the last frame
    assert max(errs) < 0.06


def test_yaw_wraps_across_pi() -> None:
    rng = np.random.default_rng(7)
    tracker = Tracker()
    omega = 4.0  # crosses +-pi about every 1.6 s
    crossings = 0
    omega_err = []
    for k in range(600):
        t = k * DT
        yaw_true = wrap_angle(2.5 + omega * t)
        tracker.update(robot_frame(t, [0.0, 0.0], yaw_true, rng))
        robot = tracker.world(t).blue[0]
        assert -math.pi <= robot.yaw < math.pi
        if k > 30:
            assert abs(wrap_angle(robot.yaw - yaw_true)) < 0.05
            omega_err.append(robot.omega - omega)
        if k and abs(yaw_true - wrap_angle(2.5 + omega * (t - DT))) > math.pi:
            crossings += 1
    assert crossings >= 5
    assert abs(np.mean(omega_err)) < 0.05 and np.sqrt(np.mean(np.square(omega_err))) < 0.4
    # Predicting 0.2 s ahead across the seam wraps too (error: omega noise * 0.2 s).
    state = tracker.world(599 * DT + 0.2).blue[0]
    assert -math.pi <= state.yaw < math.pi
    assert abs(wrap_angle(state.yaw - (2.5 + omega * (599 * DT + 0.2)))) < 0.3


def test_robot_filter_equals_textbook_kalman_filter() -> None:
    cfg = TrackerConfig()
    tracker = Tracker(cfg)
    rng = np.random.default_rng(8)
    qv = np.array([cfg.robot_accel_psd, cfg.robot_accel_psd, cfg.robot_angular_accel_psd])
    rv = np.array([cfg.robot_pos_sigma_m, cfg.robot_pos_sigma_m, cfg.robot_yaw_sigma_rad]) ** 2
    x = P = None
    t_prev = 0.0
    times = np.cumsum(rng.integers(1, 4, 40)) * DT
    for t in times:
        z = np.array([1.0 + 0.8 * t, -0.5 * t, 0.2 + 0.3 * t]) + rng.normal(0, 0.002, 3)
        tracker.update(robot_frame(t, z[:2], z[2], None, robot_id=9))
        if x is None:
            x = np.r_[z, np.zeros(3)]
            P = np.diag(
                np.r_[
                    rv,
                    cfg.robot_init_speed_sigma_m_s**2,
                    cfg.robot_init_speed_sigma_m_s**2,
                    cfg.robot_init_omega_sigma_rad_s**2,
                ]
            )
        else:
            dt = t - t_prev
            F = np.block([[np.eye(3), dt * np.eye(3)], [np.zeros((3, 3)), np.eye(3)]])
            Q = np.block(
                [
                    [np.diag(qv * dt**3 / 3), np.diag(qv * dt**2 / 2)],
                    [np.diag(qv * dt**2 / 2), np.diag(qv * dt)],
                ]
            )
            x = F @ x
            P = F @ P @ F.T + Q
            H = np.eye(3, 6)
            S = H @ P @ H.T + np.diag(rv)
            K = P @ H.T @ np.linalg.inv(S)
            x = x + K @ (z - H @ x)
            P = (np.eye(6) - K @ H) @ P
        t_prev = t
        robot = tracker.world(t).robot("blue", 9)
        got = np.r_[robot.pos, robot.yaw, robot.vel, robot.omega]
        np.testing.assert_allclose(got, x, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(tracker.robot_covariance("blue", 9), P, rtol=1e-8, atol=1e-15)


def test_stale_and_out_of_order_frames_are_ignored_and_counted() -> None:
    tracker = Tracker()
    assert tracker.update(robot_frame(1.0, [0.0, 0.0], 0.0, None))
    assert tracker.update(robot_frame(1.0 + DT, [0.02, 0.0], 0.0, None))
    before = tracker.world(2.0)
    assert not tracker.update(robot_frame(1.0, [5.0, 5.0], 1.0, None))  # out of order
    assert not tracker.update(robot_frame(1.0 + DT, [5.0, 5.0], 1.0, None))  # duplicate
    assert tracker.stale_frames == 2 and tracker.frames == 2
    after = tracker.world(2.0)
    np.testing.assert_array_equal(after.arrays.robots, before.arrays.robots)
    # Another camera has its own frame clock; a measurement older than the track is
    # dropped, the rest of the frame is used.
    lagging = Detection(
        t_capture=1.0 + 0.5 * DT,
        t_sent=1.0,
        ball_xy=np.array([0.5, 0.5]),
        blue_ids=np.array([0]),
        blue_xy=np.array([[5.0, 5.0]]),
        blue_yaw=np.array([1.0]),
        camera_id=1,
    )
    assert tracker.update(lagging)
    assert tracker.stale_measurements == 1
    np.testing.assert_array_equal(tracker.world(2.0).arrays.robots, before.arrays.robots)
    assert tracker.world(2.0).ball.visible is False  # seen at 1.008 s, 0.99 s ago
    assert tracker.world(1.1).ball.visible


def test_update_all_sorts_by_capture_time() -> None:
    frames = [robot_frame(k * DT, [0.01 * k, 0.0], 0.0, None) for k in range(5)]
    tracker = Tracker()
    assert tracker.update_all(reversed(frames)) == 5
    assert tracker.stale_frames == 0


def test_robot_timeout_marks_invisible_and_restarts_track() -> None:
    tracker = Tracker()
    for k in range(60):
        tracker.update(robot_frame(k * DT, [1.0 * k * DT, 0.0], 0.0, None, robot_id=2))
    last = 59 * DT
    assert tracker.world(last + 0.2).blue[0].visible
    gone = tracker.world(last + 1.0).blue[0]
    assert not gone.visible
    cap = RC2021.robot_max_extrapolation_s
    assert gone.pos[0] == pytest.approx(last + cap, abs=1e-3)  # capped at 1 m/s * cap
    # Reappearing elsewhere after the timeout starts afresh at rest.
    tracker.update(robot_frame(last + 1.0, [-2.0, 2.0], 1.0, None, robot_id=2))
    back = tracker.world(last + 1.0).blue[0]
    assert back.visible
    np.testing.assert_allclose(back.pos, [-2.0, 2.0])
    np.testing.assert_allclose(back.vel, [0.0, 0.0])


def test_robot_jump_restarts_track() -> None:
    tracker = Tracker()
    for k in range(30):
        tracker.update(robot_frame(k * DT, [0.0, 0.0], 0.0, None))
    tracker.update(robot_frame(30 * DT, [3.0, 0.0], 0.0, None))  # put down elsewhere
    assert tracker.robot_resets == 1
    robot = tracker.world(30 * DT).blue[0]
    np.testing.assert_allclose(robot.pos, [3.0, 0.0])
    np.testing.assert_allclose(robot.vel, [0.0, 0.0])


def test_teams_ids_missing_yaw_unknown_and_duplicate_ids() -> None:
    tracker = Tracker()
    det = Detection(
        t_capture=0.0,
        t_sent=0.0,
        blue_ids=np.array([3, 1, 3, 99]),
        blue_xy=np.array([[0.3, 0.0], [0.1, 0.0], [9.0, 9.0], [1.0, 1.0]]),
        blue_yaw=np.array([0.3, 0.1, 0.0, 0.0]),
        yellow_ids=np.array([1]),
        yellow_xy=np.array([[-0.1, 0.0]]),
        yellow_yaw=np.array([-0.1]),
    )
    tracker.update(det)
    assert tracker.unknown_ids == 1 and tracker.duplicate_ids == 1
    world = tracker.world(0.0)
    assert [r.id for r in world.blue] == [1, 3] and [r.id for r in world.yellow] == [1]
    assert world.robot("blue", 3).pos[0] == pytest.approx(0.3)  # the first of the two 3s
    assert world.robot("yellow", 1).team == "yellow"
    np.testing.assert_array_equal(world.arrays.robot_team, [0, 0, 1])
    np.testing.assert_array_equal(world.arrays.robot_ids, [1, 3, 1])
    # A frame without orientation updates the position only.
    no_yaw = Detection(
        t_capture=DT,
        t_sent=DT,
        blue_ids=np.array([1]),
        blue_xy=np.array([[0.2, 0.0]]),
        blue_yaw=np.array([np.nan]),
    )
    tracker.update(no_yaw)
    robot = tracker.world(DT).robot("blue", 1)
    assert robot.pos[0] > 0.15
    assert robot.yaw == pytest.approx(0.1, abs=1e-9)
    assert math.isfinite(robot.omega)


def test_world_state_arrays_round_trip() -> None:
    tracker = Tracker()
    rng = np.random.default_rng(9)
    for k in range(10):
        tracker.update(robot_frame(k * DT, [0.1 * k, 0.0], 0.2, rng, ball_xy=[1.0, 2.0]))
    world = tracker.world(10 * DT)
    rebuilt = WorldState(t=world.t, ball=world.ball, blue=world.blue, yellow=world.yellow)
    assert rebuilt.arrays == world.arrays
    assert world.arrays.ball.shape == (6,) and world.arrays.robots.shape == (1, 6)
    assert WorldState.from_arrays(world.arrays).arrays == world.arrays


def test_empty_tracker_world() -> None:
    world = Tracker().world(3.0)
    assert world.t == 3.0 and world.blue == [] and world.yellow == []
    assert not world.ball.visible
    assert world.arrays.robots.shape == (0, 6)


def test_tracker_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="robot_pos_sigma_m"):
        TrackerConfig(robot_pos_sigma_m=0.0)
    with pytest.raises(ValueError, match="ball_timeout_s"):
        TrackerConfig(ball_timeout_s=-1.0)
