"""The core's loop against a short recorded reference that holds on every machine.

``tests/envs/data/core_reference.npz`` holds two seeded runs of :class:`envs.core.Core`
with the noiseless vision and the ideal radio (nothing random is drawn): a 1v0 field whose
robot drives at the ball, kicks and chips (``kick``), and three 2v2 fields whose robots
chase, dribble and kick with a mid-run reset of one field (``chase``). Per frame it keeps
the true robots and ball, the tracker's estimate, the kicks and the touches.

The bits of a run depend on libm and the CPU (glibc picks FMA variants of ``sin`` and
``cos`` per CPU), so the floats are compared with a tolerance stated per quantity (below),
wide enough for last-bit differences grown over the run's contacts and narrow enough that a
changed figure fails: the rolling deceleration 0.26 -> 0.27 m/s² moves the kicked ball by
centimetres within the run. The events (which robot kicked or touched at which frame) are
compared exactly. The ball model's figures are pinned by value in ``test_ball.py`` and
:func:`test_a_free_ball_rolls_at_the_pinned_deceleration` here.

Regenerate (only when a change of results is intended, and say so in the change):
``.venv/bin/python -m tests.envs.test_pipeline_equivalence --write``.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from envs.core import Core, SimConfig
from envs.vision import VisionConfig
from firmware_model.config import radio_preset
from host.action import ActionConfig, actions_to_command_rows

DATA = Path(__file__).parent / "data" / "core_reference.npz"
QUIET = dict(vision=VisionConfig.noiseless(), radio=radio_preset("ideal"))
FRAMES = {"kick": 240, "chase": 90}
"""Frames per scenario (the 2v2 robots collide: chaotic beyond about 100 frames)."""

TOLERANCE = {
    "robots": 1e-6,  # true (x, y, yaw, vx, vy, omega): m, rad, m/s, rad/s
    "ball": 1e-6,  # true (x, y, z, vx, vy, vz)
    "est_robots": 1e-6,  # the tracker's estimate, same units
    "est_ball": 1e-6,
    "kick_speed": 1e-9,  # m/s: a table value of the kicker, plus the robot's velocity
}
"""Absolute tolerance per recorded float quantity."""
EXACT = ("kicks", "touches", "visible")
"""Recorded integer quantities, compared exactly."""


def _actions(truth, rng: np.random.Generator, frame: int) -> np.ndarray:
    """Turn to the ball and drive at it with the kicker armed (straight, then chip from
    frame 120), random dribbling: contacts, kicks, chips and holds happen."""
    k, n, _ = truth.robots.shape
    d = truth.ball[:, None, :2] - truth.robots[..., :2]
    yaw = truth.robots[..., 2]
    c, s = np.cos(yaw), np.sin(yaw)
    along, across = c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]
    a = np.zeros((k, n, 6))
    a[..., 0] = np.clip(along, 0.0, 0.5)
    a[..., 1] = np.clip(2.0 * across, -0.3, 0.3)
    a[..., 2] = np.clip(np.arctan2(across, along), -0.3, 0.3)
    a[..., 3] = 0.4
    a[..., 4] = 1.0 if frame >= 120 else -1.0
    a[..., 5] = rng.uniform(-1.0, 1.0, (k, n))
    return a


def record(name: str, backend: str = "auto") -> dict[str, np.ndarray]:
    """One scenario's run, frame by frame."""
    n_blue, n_yellow, k = (1, 0, 1) if name == "kick" else (2, 2, 3)
    core = Core(SimConfig(n_blue=n_blue, n_yellow=n_yellow, **QUIET), k, backend=backend)
    rng = np.random.default_rng(7)
    n = core.n_robots

    def layout(m: int):
        poses = np.zeros((m, n, 3))
        poses[..., 0] = rng.uniform(-1.5, 1.5, (m, n))
        poses[..., 1] = rng.uniform(-1.0, 1.0, (m, n))
        poses[..., 2] = rng.uniform(-np.pi, np.pi, (m, n))
        return poses, rng.uniform(-0.5, 0.5, (m, 2))

    core.reset(range(k), *layout(k))
    out: dict[str, list] = {key: [] for key in (*TOLERANCE, *EXACT)}
    for frame in range(FRAMES[name]):
        acts = _actions(core.true_state(), rng, frame)
        core.step(actions_to_command_rows(acts, core.robot_ids, ActionConfig()))
        if name == "chase" and frame == 40:
            core.reset([1], *layout(1))
        truth, est = core.true_state(), core.world_state()
        out["robots"].append(truth.robots)
        out["ball"].append(truth.ball)
        out["est_robots"].append(np.where(est.robot_visible[..., None], est.robots, 0.0))
        out["est_ball"].append(np.where(est.ball_visible[:, None], est.ball, 0.0))
        out["visible"].append(np.c_[est.robot_visible, est.ball_visible])
        out["touches"].append(core.touches.copy())
        for f, r, t, speed, chip in core.kicks:
            out["kicks"].append((frame, f, r, round(t * 600.0), int(chip)))
            out["kick_speed"].append(speed)
    return {
        key: np.array(v, dtype=np.int64 if key == "kicks" else None).reshape(
            (len(v), 5) if key == "kicks" else np.shape(v)
        )
        for key, v in out.items()
    }


def _write() -> None:
    arrays = {f"{name}/{key}": v for name in ("kick", "chase") for key, v in record(name).items()}
    DATA.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA, **arrays)
    print(f"wrote {DATA} ({DATA.stat().st_size / 1024:.0f} KiB)")


@pytest.fixture(scope="module")
def reference() -> dict[str, np.ndarray]:
    with np.load(DATA) as f:
        return {k: f[k] for k in f.files}


@pytest.mark.parametrize("name", ["kick", "chase"])
def test_runs_match_the_reference_within_tolerance(name, reference):
    got = record(name)
    assert len(got["kicks"]) >= 2 and got["touches"].any()  # the run does what it is for
    for key in EXACT:
        np.testing.assert_array_equal(got[key], reference[f"{name}/{key}"], err_msg=key)
    for key, tol in TOLERANCE.items():
        ref = reference[f"{name}/{key}"]
        assert got[key].shape == ref.shape, key
        np.testing.assert_allclose(got[key], ref, rtol=0.0, atol=tol, err_msg=key)


def test_a_free_ball_rolls_at_the_pinned_deceleration():
    """A ball given 2 m/s on an empty part of the field slides at 3.0 m/s² down to 0.64 of
    its speed, then rolls at 0.26 m/s² (TIGERs' figures, pinned here by value)."""
    core = Core(SimConfig(**QUIET), 1)
    core.reset([0], np.array([[[-4.0, -2.5, 0.0]]]), np.array([[0.0, 0.0]]), np.array([[2.0, 0.0]]))
    rows = np.zeros((1, 1, 8), dtype=np.int32)
    rows[..., 0] = 1
    speeds = []
    for _ in range(60):
        core.step(rows)
        speeds.append(float(np.hypot(*core.qvel[0, core._ball_v : core._ball_v + 2])))
    dv = -np.diff(speeds) / core.frame_dt
    v0 = 2.0 - 3.0 * core.frame_dt * core.config.warmup_frames  # sliding through the warm-up
    sliding = np.array(speeds[:-1]) > 0.64 * 2.0 + 3.0 * core.frame_dt
    rolling = np.array(speeds[:-1]) < 0.64 * 2.0 - 0.26 * core.frame_dt
    assert speeds[0] == pytest.approx(v0 - 3.0 * core.frame_dt, abs=1e-3)
    np.testing.assert_allclose(dv[sliding], 3.0, atol=1e-3)
    np.testing.assert_allclose(dv[rolling], 0.26, atol=1e-3)
    assert sliding.sum() > 5 and rolling.sum() > 20


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        _write()
    else:
        print(__doc__)
