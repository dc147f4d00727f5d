"""Tests of envs.render (top-down drawing), envs.camera (MuJoCo camera), envs.video (video
files) and `dragons render`."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import imageio.v2 as iio
import numpy as np
import pytest

from envs.core import Core, SimConfig
from envs.render import COLORS, render_topdown, topdown_projection
from envs.video import write_video

POSES = np.array(
    [
        [-1.0, 1.0, 0.0],  # blue 0, facing +x
        [-2.0, -1.0, math.pi / 2],  # blue 1, facing +y
        [1.5, 0.5, math.pi],  # yellow 0
        [2.0, -1.5, -math.pi / 2],  # yellow 1
    ]
)
BALL = (0.5, -0.8)
REPO = Path(__file__).resolve().parents[2]


def one_field(config: SimConfig | None = None) -> Core:
    """A one-field core (rc2021 noise unless ``config``) reset to POSES and BALL."""
    c = Core(config or SimConfig(n_blue=2, n_yellow=2), 1, np.random.default_rng(0))
    c.reset([0], POSES[None], np.array([BALL]))
    return c


@pytest.fixture
def core() -> Core:
    return one_field()


def truth(core: Core):
    """Field 0's ground truth (WorldArrays)."""
    return core.true_state().field(0)


def estimate(core: Core):
    """Field 0's tracker estimate (WorldArrays)."""
    return core.world_state().field(0)


def pixel(img: np.ndarray, core: Core, x: float, y: float, width: int = 640) -> tuple:
    row, col = topdown_projection(core, width, img.shape[0]).to_pixel(x, y)
    return tuple(int(v) for v in img[int(row), int(col)])


def count(img: np.ndarray, name: str) -> int:
    return int(np.all(img == np.array(COLORS[name], dtype=np.uint8), axis=-1).sum())


# ---------------------------------------------------------------------------- top-down


def test_shape_dtype_and_aspect(core):
    img = render_topdown(core)
    f = core.fields[0].world.field_config
    ex, ey = f.wall_inner_x_m + f.wall_thickness_m, f.wall_inner_y_m + f.wall_thickness_m
    assert img.dtype == np.uint8 and img.shape[1:] == (640, 3)
    assert img.shape[0] % 2 == 0 and abs(img.shape[0] - 640 * ey / ex) <= 1.0
    assert render_topdown(core, width=320, height=320).shape == (320, 320, 3)
    # a new array every call: drawing into it leaves the cached field alone
    img[:] = 0
    assert render_topdown(core).any()


def test_robots_in_team_colours_at_their_centres(core):
    img = render_topdown(core)
    robots = truth(core).robots
    for k, team in enumerate(["blue", "blue", "yellow", "yellow"]):
        assert pixel(img, core, robots[k, 0], robots[k, 1]) == COLORS[team], k
    # and not beside them
    assert pixel(img, core, robots[0, 0], robots[0, 1] + 0.3) == COLORS["field"]


def test_flat_front_and_heading_mark(core):
    width = 1280
    img = render_topdown(core, width)
    g = core.config.robot.geometry
    x, y, yaw = truth(core).robots[1, :3]  # blue 1 faces +y
    ux, uy = math.cos(yaw), math.sin(yaw)

    def at(d: float) -> tuple:
        return pixel(img, core, x + d * ux, y + d * uy, width)

    assert at(-0.85 * g.radius_m) == COLORS["blue"]  # round back reaches the radius
    assert at(0.5 * (g.front_distance_m + g.radius_m)) != COLORS["blue"]  # cut off in front
    assert at(0.7 * g.front_distance_m) == COLORS["heading"]


def test_ball_orange_and_larger_in_the_air(core):
    img = render_topdown(core)
    bx, by, _ = truth(core).ball[:3]
    assert pixel(img, core, bx, by) == COLORS["ball"]
    on_ground = count(img, "ball")
    f = core.fields[0]
    f.world.ball_qpos(f.data)[2] = 0.4
    in_air = render_topdown(core)
    assert count(in_air, "ball") > 2 * on_ground
    assert count(in_air, "ball_outline") > 0


def test_field_lines_white_at_known_pixels(core):
    img = render_topdown(core)
    f = core.fields[0].world.field_config
    hl, hw, c = f.half_length_m, f.half_width_m, 0.5 * f.line_width_m
    r, s = f.defense_radius_m - c, 0.5 * f.defense_stretch_m
    white = {
        "touch line": (2.0, hw - c),
        "other touch line": (-3.0, -hw + c),
        "goal line": (hl - c, 2.0),
        "halfway line": (0.0, 2.0),
        "centre circle": (0.0, f.center_circle_radius_m - c),
        "centre circle, diagonal": ((f.center_circle_radius_m - c) * np.array([0.6, 0.8])),
        "defense line": (-hl + r, 0.0),
        "defense arc": (hl - r * math.cos(0.7), s + r * math.sin(0.7)),
    }
    for name, (x, y) in white.items():
        assert pixel(img, core, x, y) == COLORS["line"], name
    assert pixel(img, core, 1.0, 2.0) == COLORS["field"]
    assert pixel(img, core, hl + 0.3, 2.0) == COLORS["field"]  # boundary floor
    assert (
        pixel(img, core, hl + f.goal_depth_m + 0.5 * f.goal_wall_thickness_m, 0.0)
        == (COLORS["goal"])
    )
    assert pixel(img, core, f.wall_inner_x_m + 0.02, 0.0) == COLORS["wall"]
    # the defense arc does not continue behind the goal line
    assert pixel(img, core, hl + 0.3, s + 0.3) == COLORS["field"]


def test_image_follows_a_moving_robot(core):
    before = render_topdown(core)
    f = core.fields[0]
    q = f.world.robot_qpos(f.data)
    x, y = q[0, 0], q[0, 1]
    q[0, :2] = (x + 0.8, y - 0.4)
    after = render_topdown(core)
    assert not np.array_equal(before, after)
    assert pixel(after, core, x, y) == COLORS["field"]
    assert pixel(after, core, x + 0.8, y - 0.4) == COLORS["blue"]
    # stepping the core changes nothing but what moved: the rest of the field is identical
    changed = np.any(before != after, axis=-1)
    rows, cols = np.nonzero(changed)
    p = topdown_projection(core)
    r0, c0 = p.to_pixel(x, y)
    r1, c1 = p.to_pixel(x + 0.8, y - 0.4)
    near = lambda r, c: (abs(rows - r) <= 14) & (abs(cols - c) <= 14)  # noqa: E731
    assert np.all(near(r0, c0) | near(r1, c1))


def test_robot_ids_drawn(core):
    img = render_topdown(core)
    p = topdown_projection(core)
    assert count(img, "label") > 0
    for x, y, _ in POSES:
        r, c = p.to_pixel(x, y)
        window = img[r - 14 : r + 1, c : c + 14]  # above right of the robot
        assert count(window, "label") >= 5
    # different ids, different glyphs
    a, b = (p.to_pixel(x, y) for x, y, _ in POSES[:2])
    glyph = lambda r, c: np.all(img[r - 14 : r, c : c + 14] == 255, axis=-1)  # noqa: E731
    assert not np.array_equal(glyph(*a), glyph(*b))


def test_tracker_overlay_rings(core):
    world = estimate(core)
    plain = render_topdown(core)
    assert count(plain, "estimate_blue") == count(plain, "estimate_ball") == 0
    shifted = dataclasses.replace(world, robots=world.robots.copy(), ball=world.ball.copy())
    shifted.robots[0, :2] += (0.0, 0.5)
    shifted.ball[:2] += (0.0, 0.4)
    img = render_topdown(core, world=shifted)
    g = core.config.robot.geometry
    x, y = shifted.robots[0, :2]
    assert pixel(img, core, x - g.radius_m, y) == COLORS["estimate_blue"]  # ring, left side
    assert pixel(img, core, x, y) == COLORS["field"]  # hollow
    assert count(img, "estimate_yellow") > 0 and count(img, "estimate_ball") > 0
    assert pixel(img, core, *truth(core).robots[0, :2]) == COLORS["blue"]  # truth kept


def test_tracker_estimate_drawn_filled(core):
    img = render_topdown(core, ground_truth=False)
    est = estimate(core)
    for k, team in enumerate(["blue", "blue", "yellow", "yellow"]):
        assert pixel(img, core, *est.robots[k, :2]) == COLORS[team]


def test_static_field_cached(core):
    from envs.render import _layout

    render_topdown(core, 400)
    hits = _layout.cache_info().hits
    render_topdown(core, 400)
    render_topdown(core, 400, world=core.world_state())
    assert _layout.cache_info().hits == hits + 2


# ---------------------------------------------------------------------------- camera

_CAMERA_SCRIPT = textwrap.dedent(
    """
    import mujoco
    import numpy as np
    from envs.core import Core, SimConfig
    from envs.camera import CameraRenderer

    core = Core(SimConfig(n_blue=2, n_yellow=2), 1, np.random.default_rng(0))
    core.reset([0], np.array([{poses}]), np.array([{ball}]))
    f = core.fields[0]
    for camera in ("overview", "top"):
        with CameraRenderer(core, 160, 120, camera=camera) as cam:
            a = cam.render()
            f.world.robot_qpos(f.data)[0, :2] += (1.0, 0.5)
            mujoco.mj_forward(f.model, f.data)  # the scene reads xpos, not qpos
            b = cam.render()
        assert a.shape == (120, 160, 3) and a.dtype == np.uint8, a.shape
        assert a.std() > 5.0, a.std()
        assert not np.array_equal(a, b)
    try:
        cam.render()
    except RuntimeError:
        pass
    else:
        raise AssertionError("render after close")
    try:
        CameraRenderer(core, camera="nope")
    except ValueError:
        pass
    else:
        raise AssertionError("unknown camera accepted")
    print("CAMERA OK")
    """
).format(poses=POSES.tolist(), ball=BALL)


def _python(script: str, **env: str) -> subprocess.CompletedProcess:
    environ = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    environ.update(env)
    return subprocess.run(
        [sys.executable, "-c", script],
        cwd=REPO,
        env=environ,
        capture_output=True,
        text=True,
        timeout=120,
    )


def test_camera_renders_the_scene():
    # MUJOCO_GL is read when mujoco is first imported, so the view is checked in a fresh
    # interpreter with EGL (this one imported mujoco during collection)
    result = _python(_CAMERA_SCRIPT, MUJOCO_GL="egl")
    if "CAMERA OK" not in result.stdout:
        if "MUJOCO_GL=egl" in result.stderr:  # our RuntimeError: no EGL context here
            pytest.skip("no EGL OpenGL context on this machine: " + result.stderr[-300:])
        pytest.fail(result.stderr)


def test_camera_without_gl_context_says_set_mujoco_gl_egl():
    script = textwrap.dedent(
        """
        from envs.core import Core
        from envs.camera import CameraRenderer
        try:
            CameraRenderer(Core())
        except RuntimeError as err:
            print("RAISED", err)
        else:
            print("CREATED")
        """
    )
    result = _python(script, MUJOCO_GL="glfw")
    if "CREATED" in result.stdout:
        pytest.skip("glfw created a context without a display")
    assert "RAISED" in result.stdout, result.stderr
    assert "MUJOCO_GL=egl" in result.stdout


# ---------------------------------------------------------------------------- video


def _frames(n: int, shape: tuple[int, int] = (46, 64)) -> list[np.ndarray]:
    frames = []
    for k in range(n):
        f = np.zeros((*shape, 3), dtype=np.uint8)
        f[:, : (k + 1) * shape[1] // (n + 1)] = (255, 115, 0)  # a growing bar, all distinct
        frames.append(f)
    return frames


def test_write_gif_readable(tmp_path):
    path = tmp_path / "sub" / "a.gif"
    assert write_video(iter(_frames(6)), path, fps=25) == 6
    back = iio.mimread(path)
    assert len(back) == 6 and back[0].shape[:2] == (46, 64)
    # above 50 fps every k-th frame is kept (GIF delays are whole centiseconds)
    assert write_video(_frames(6), tmp_path / "b.gif", fps=60) == 3
    assert len(iio.mimread(tmp_path / "b.gif")) == 3


def test_write_mp4_readable(tmp_path):
    path = tmp_path / "a.mp4"
    assert write_video(_frames(12, (45, 63)), path, fps=60) == 12
    with iio.get_reader(path, format="FFMPEG") as reader:
        back = list(reader.iter_data())
        fps = reader.get_meta_data()["fps"]
    assert len(back) == 12 and back[0].shape == (46, 64, 3)  # padded to even
    assert fps == pytest.approx(60.0)
    # the bar is still there after compression
    assert back[-1][20, 10, 0] > 200 and back[0][20, 60, 0] < 50


def test_write_video_rejects_bad_input(tmp_path):
    with pytest.raises(ValueError, match="suffix"):
        write_video(_frames(2), tmp_path / "a.avi")
    with pytest.raises(ValueError, match="at least one frame"):
        write_video([], tmp_path / "a.gif")
    with pytest.raises(ValueError, match="one shape"):
        write_video([*_frames(1), *_frames(1, (40, 40))], tmp_path / "b.gif")
    with pytest.raises(ValueError, match="uint8"):
        write_video([np.zeros((8, 8, 3), dtype=np.float32)], tmp_path / "c.gif")


# ---------------------------------------------------------------------------- dragons render


def test_cli_render_bare_core(tmp_path, capsys):
    from baselines.cli import main

    out = tmp_path / "r.gif"
    argv = ["render", "--env", "core-2v1", "--out", str(out), "--seconds", "0.2"]
    assert main([*argv, "--policy", "go_to_ball", "--overlay", "--width", "320"]) == 0
    # 12 steps + the reset frame at 60 fps; the GIF keeps every 2nd frame
    assert "7 frames, 0.20 s" in capsys.readouterr().out
    frames = iio.mimread(out)
    assert 1 <= len(frames) <= 7 and frames[0].shape[1:] == (320, 3)
    assert main(["render", "--env", "nope", "--out", str(out)]) == 2
    assert "unknown env id" in capsys.readouterr().err
    assert main(["render", "--env", "core-1v0", "--out", str(tmp_path / "x.avi")]) == 2


def test_cli_go_to_ball_drives_robots_to_the_ball():
    from baselines.render_cmd import make_driver

    driver = make_driver("core-1v1", "go_to_ball", seed=0)
    core = driver.core  # a one-field Core
    assert core.n_fields == 1
    ball = core.true_state().ball[0, :2]
    start = np.linalg.norm(core.true_state().robots[0, :, :2] - ball, axis=1)
    for _ in range(120):
        driver.step()
    end = np.linalg.norm(core.true_state().robots[0, :, :2] - ball, axis=1)
    assert np.all(end < 0.5 * start)


def _env_available(env_id: str) -> bool:
    from envs import ENV_IDS

    return importlib.util.find_spec(ENV_IDS[env_id].partition(":")[0]) is not None


@pytest.mark.parametrize(
    "env_id", ["RoboDragons/DynamicKick-v0", "RoboDragons/CirclePass-v0", "ssl_soccer_v0"]
)
@pytest.mark.parametrize("policy", ["random", "go_to_ball"])
def test_cli_render_registered_env(env_id, policy, tmp_path, capsys):
    if not _env_available(env_id):
        pytest.skip(f"the module behind {env_id} is not there yet")
    from baselines.cli import main

    out = tmp_path / "k.mp4"
    argv = ["render", "--env", env_id, "--out", str(out), "--seconds", "0.1"]
    assert main([*argv, "--policy", policy, "--width", "160"]) == 0
    assert "7 frames" in capsys.readouterr().out
    with iio.get_reader(out, format="FFMPEG") as reader:
        assert sum(1 for _ in reader.iter_data()) == 7


# ---------------------------------------------------------------------------- Core fields


def test_field_i_of_a_core_draws_as_a_one_field_core():
    """Field 1 of a two-field Core draws as a one-field Core in the same (noiseless)
    episode, with its own estimate overlaid (the batched world_state is cut to the field)."""
    from envs.vision import VisionConfig
    from firmware_model.config import radio_preset

    cfg = SimConfig(
        n_blue=2, n_yellow=2, vision=VisionConfig.noiseless(), radio=radio_preset("ideal")
    )
    batch = Core(cfg, n_fields=2, rng=np.random.default_rng(0))
    other = POSES.copy()
    other[:, 0] *= -1.0
    batch.reset([0, 1], np.stack([other, POSES]), np.array([[0.0, 0.0], BALL]))
    single = one_field(cfg)
    img = render_topdown(batch, field=1, world=batch.world_state())
    ref = render_topdown(single, world=single.world_state())
    np.testing.assert_array_equal(img, ref)
    assert not np.array_equal(render_topdown(batch, field=0), img)
    est = render_topdown(batch, ground_truth=False, field=1)
    np.testing.assert_array_equal(est, render_topdown(single, ground_truth=False))
    with pytest.raises(ValueError, match="field"):
        render_topdown(batch, field=2)
    assert topdown_projection(batch, 640, field=1) == topdown_projection(single, 640)
