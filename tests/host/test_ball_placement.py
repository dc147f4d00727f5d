"""Ball placement through the host (issue 11's Soccer module), lock-step over loopback UDP
with the simulator in-process (:mod:`baselines.host_placement`): ours carries the ball to
the designated position within the rules' 0.15 m; under theirs our robots keep 0.5 m from
the segment ball -> designated position, at STOP's speed."""

from __future__ import annotations

import numpy as np
import pytest

from host.soccer import outside_segment, segment_distance, segment_obstacles


def test_segment_geometry():
    a, b = np.array([0.0, 0.0]), np.array([2.0, 0.0])
    assert segment_distance(np.array([1.0, 0.3]), a, b) == pytest.approx(0.3)
    assert segment_distance(np.array([-0.3, 0.4]), a, b) == pytest.approx(0.5)
    p = outside_segment(np.array([1.0, 0.2]), a, b, 0.6)
    np.testing.assert_allclose(p, [1.0, 0.6])
    p = outside_segment(np.array([2.1, 0.0]), a, b, 0.6)
    np.testing.assert_allclose(p, [2.6, 0.0])
    on = outside_segment(np.array([1.0, 0.0]), a, b, 0.6)
    assert segment_distance(on, a, b) == pytest.approx(0.6)
    far = np.array([1.0, 2.0])
    assert outside_segment(far, a, b, 0.6) is far
    circles = segment_obstacles(a, b, 0.6)
    xs = np.linspace(0.0, 2.0, 41)
    for x in xs:  # the circles cover the segment with at least 0.55 m on each side
        d = np.hypot(circles[:, 0] - x, circles[:, 1] - 0.55)
        assert (d < circles[:, 2]).any()


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_our_ball_placement_reaches_the_designated_position(seed):
    from baselines.host_placement import placement_episode

    r = placement_episode(seed, ours=True, max_s=15.0)
    assert r.placed, r
    assert r.ball_error_m < 0.15


def test_their_ball_placement_keeps_our_robots_off_the_line():
    from baselines.host_placement import placement_episode

    # robot 0 stands on the segment, robot 1 next to the ball, robot 2 beyond the position
    poses = np.array([[1.0, 0.05, 0.0], [0.25, -0.2, 2.0], [2.4, 0.1, 3.0]])
    start = (poses, np.array([0.0, 0.0]), np.array([2.0, 0.0]))
    r = placement_episode(0, ours=False, max_s=6.0, grace_s=2.0, start=start)
    assert r.min_line_m >= 0.5, r
    assert r.max_speed_m_s < 1.5, r
    r = placement_episode(3, ours=False, max_s=6.0, grace_s=2.0)
    assert r.min_line_m >= 0.5, r
    assert r.max_speed_m_s < 1.5, r
