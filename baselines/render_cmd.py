"""``dragons render``: a video of an env driven by a simple policy.

The env is built by id (:data:`envs.ENV_IDS`), reset with
``--seed`` and stepped for ``--seconds`` of simulated time; every 1/60 s frame is drawn from
field 0 of the env's :class:`~envs.core.Core` (``env.unwrapped.core``) with
:func:`envs.render.render_topdown` or a MuJoCo camera, and written with
:func:`envs.video.write_video` (``.mp4`` or ``.gif``).

Policies:

* ``random``: the env's action space sampled (seeded); for a bare core, random velocity
  commands held for half a second.
* ``zero``: the all-zero action (clipped into the action space); for a bare core, stand still.
* any named prior or classical skill (``go_to_ball``, ``dynamic_kick``, ``circle_pass``,
  ``traditional_throw_in``; see :func:`envs.priors.known_priors`): the env is built with it as
  its residual prior and stepped with a zero residual, so the robots under control execute
  exactly the skill's commands (for a bare core: every robot runs it).

An episode that ends (terminated or truncated, or every PettingZoo agent done) is reset and
the video goes on.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import platform
import re
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

# Env ids come from the one table, :data:`envs.ENV_IDS`; besides those, ``core-NvM``
# (``core-3v3``) renders a bare one-field :class:`~envs.core.Core` with N blue and M
# yellow robots at their kick-off poses.

_CORE_ID = re.compile(r"^core-([0-6])v([0-6])$")
SPECIAL_POLICIES = ("random", "zero")
VIEWS = ("topdown", "camera")
_RANDOM_HOLD_FRAMES = 30


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from envs import ENV_IDS

    ids = ", ".join([*ENV_IDS, "core-NvM"])
    parser.add_argument("--env", required=True, help=f"env id: {ids}")
    parser.add_argument("--out", required=True, type=Path, help="output video (.mp4 or .gif)")
    parser.add_argument("--seconds", type=float, default=5.0, help="simulated time (default 5)")
    parser.add_argument("--seed", type=int, default=0, help="reset and policy seed")
    parser.add_argument("--view", choices=VIEWS, default="topdown", help="default topdown")
    parser.add_argument(
        "--policy", default="random", help="random, zero, or a named prior/skill (go_to_ball, ...)"
    )
    parser.add_argument("--width", type=int, default=640, help="image width in px (640)")
    parser.add_argument(
        "--overlay",
        action="store_true",
        help="top-down only: overlay the tracker's estimate as rings",
    )


# ----------------------------------------------------------------------------------------
# drivers: one per env API
# ----------------------------------------------------------------------------------------


class EnvIdError(Exception):
    """The env id is unknown or its module cannot be imported (exit code 2)."""


def _zero_action(space: Any) -> Any:
    """The all-zero action of a Gymnasium space, clipped into it."""
    from gymnasium import spaces

    if isinstance(space, spaces.Box):
        return np.clip(np.zeros(space.shape, dtype=space.dtype), space.low, space.high)
    if isinstance(space, spaces.Discrete):
        return int(space.start)
    if isinstance(space, spaces.MultiDiscrete):
        return np.asarray(space.start, dtype=space.dtype).copy()
    if isinstance(space, spaces.MultiBinary):
        return np.zeros(space.shape, dtype=space.dtype)
    if isinstance(space, spaces.Dict):
        return {key: _zero_action(sub) for key, sub in space.spaces.items()}
    if isinstance(space, spaces.Tuple):
        return tuple(_zero_action(sub) for sub in space.spaces)
    raise ValueError(f"no zero action for the space {space}")


class _Driver:
    """Steps one env (or a bare core) under one policy; ``core`` is the core to draw."""

    policy: str

    @property
    def core(self) -> Any:
        raise NotImplementedError

    def step(self) -> None:
        self._env_step()

    def _env_step(self) -> None:
        raise NotImplementedError

    def close(self) -> None:
        pass


class _GymDriver(_Driver):
    def __init__(self, env: Any, policy: str, seed: int) -> None:
        self.env, self.policy = env, policy
        env.reset(seed=seed)
        env.action_space.seed(seed)
        _check_core(env.unwrapped)

    @property
    def core(self) -> Any:
        return self.env.unwrapped.core

    def _env_step(self) -> None:
        space = self.env.action_space
        action = space.sample() if self.policy == "random" else _zero_action(space)
        # a named prior: the env was built with it; a zero residual executes it exactly
        _, _, terminated, truncated, _ = self.env.step(action)
        if terminated or truncated:
            self.env.reset()

    def close(self) -> None:
        self.env.close()


class _ParallelDriver(_Driver):
    def __init__(self, env: Any, policy: str, seed: int) -> None:
        self.env, self.policy = env, policy
        env.reset(seed=seed)
        for i, agent in enumerate(env.possible_agents):
            env.action_space(agent).seed(seed + i)
        _check_core(getattr(env, "unwrapped", env))

    @property
    def core(self) -> Any:
        return getattr(self.env, "unwrapped", self.env).core

    def _env_step(self) -> None:
        env = self.env
        if self.policy == "random":
            actions = {a: env.action_space(a).sample() for a in env.agents}
        else:
            actions = {a: _zero_action(env.action_space(a)) for a in env.agents}
        env.step(actions)
        if not env.agents:
            env.reset()

    def close(self) -> None:
        self.env.close()


class _CoreDriver(_Driver):
    def __init__(self, n_blue: int, n_yellow: int, policy: str, seed: int) -> None:
        from envs.core import Core, SimConfig
        from envs.priors import resolve_prior
        from envs.scene import home_poses

        self.policy = policy
        self._prior = None if policy in SPECIAL_POLICIES else resolve_prior(policy)
        self._rng = np.random.default_rng(seed)
        cfg = SimConfig(n_blue=n_blue, n_yellow=n_yellow)
        self._core = core = Core(cfg, n_fields=1, rng=np.random.default_rng(seed))
        poses = home_poses(n_blue, n_yellow, cfg.field)
        core.reset([0], poses[None], np.zeros((1, 2)))
        self._held: list[Any] = []

    @property
    def core(self) -> Any:
        return self._core

    def _env_step(self) -> None:
        from firmware_model.packet import RobotCommand
        from host.action import command_to_row

        core = self._core
        if self._prior is not None:
            world = core.world_state().field(0)
            rows = {(int(t), int(i)): k for k, (t, i) in enumerate(
                zip(world.robot_team, world.robot_ids, strict=True))}  # fmt: skip
            commands = [
                self._prior(world, rows[(int(t), int(i))])
                if (int(t), int(i)) in rows
                else RobotCommand(robot_id=int(i))
                for t, i in zip(core.robot_team, core.robot_ids, strict=True)
            ]
        elif self.policy == "zero":
            commands = [RobotCommand(robot_id=int(i)) for i in core.robot_ids]
        else:
            if int(core.frame[0]) % _RANDOM_HOLD_FRAMES == 0 or not self._held:
                vmax = core.config.robot.limits.max_speed_m_s
                v = self._rng.uniform(-0.5 * vmax, 0.5 * vmax, size=(core.n_robots, 2))
                w = self._rng.uniform(-3.0, 3.0, size=core.n_robots)
                self._held = [
                    RobotCommand.from_si(int(i), float(a), float(b), float(c))
                    for i, (a, b), c in zip(core.robot_ids, v, w, strict=True)
                ]
            commands = self._held
        core.step(np.array([[command_to_row(c) for c in commands]], dtype=np.int32))


def _check_core(env: Any) -> None:
    if not hasattr(env, "core"):
        raise EnvIdError(f"{type(env).__name__} has no `.core` to render")


def make_driver(env_id: str, policy: str, seed: int) -> _Driver:
    """Build the env ``env_id`` (see :data:`ENV_IDS`), reset it with ``seed``.

    Raises:
        EnvIdError: unknown id, or its module cannot be imported.
    """
    match = _CORE_ID.match(env_id)
    if match:
        n_blue, n_yellow = int(match.group(1)), int(match.group(2))
        if n_blue + n_yellow == 0:
            raise EnvIdError("core-0v0 has no robots")
        return _CoreDriver(n_blue, n_yellow, policy, seed)
    from envs import ENV_IDS

    if env_id not in ENV_IDS:
        known = ", ".join([*ENV_IDS, "core-NvM (N, M in 0..6)"])
        raise EnvIdError(f"unknown env id {env_id!r}; known: {known}")
    kwargs: dict[str, Any] = {}
    if policy not in SPECIAL_POLICIES:
        from envs.priors import known_priors

        if policy not in known_priors():
            known = ", ".join([*SPECIAL_POLICIES, *sorted(known_priors())])
            raise EnvIdError(f"unknown policy {policy!r}; known: {known}")
        kwargs["prior"] = known_priors()[policy]()
    if env_id.startswith("RoboDragons/"):
        import gymnasium

        return _GymDriver(gymnasium.make(env_id, **kwargs), policy, seed)
    module_name, _, attr = ENV_IDS[env_id].partition(":")
    return _ParallelDriver(
        getattr(importlib.import_module(module_name), attr)(**kwargs), policy, seed
    )


# ----------------------------------------------------------------------------------------
# the command
# ----------------------------------------------------------------------------------------


def _default_gl() -> None:
    """Headless Linux: pick EGL for MuJoCo's renderer unless the user chose a backend.

    Only effective before ``mujoco`` is first imported, which is why this module imports
    the simulator inside :func:`run`.
    """
    headless = not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if platform.system() == "Linux" and headless and "mujoco" not in sys.modules:
        os.environ.setdefault("MUJOCO_GL", "egl")


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    out: Path = args.out
    if out.suffix.lower() not in (".mp4", ".gif"):
        print(f"dragons render: --out must end in .mp4 or .gif, got {out}", file=sys.stderr)
        return 2
    if not (math.isfinite(args.seconds) and args.seconds >= 0.0):
        print(f"dragons render: --seconds must be >= 0, got {args.seconds}", file=sys.stderr)
        return 2
    if args.width < 16:
        print(f"dragons render: --width must be >= 16, got {args.width}", file=sys.stderr)
        return 2
    if args.view == "camera":
        _default_gl()
    from envs.camera import CameraRenderer
    from envs.render import render_topdown
    from envs.video import write_video

    try:
        driver = make_driver(args.env, args.policy, args.seed)
    except EnvIdError as err:
        print(f"dragons render: {err}", file=sys.stderr)
        return 2
    camera = None
    try:
        if args.view == "camera":
            try:
                camera = CameraRenderer(driver.core, args.width, 2 * round(0.375 * args.width))
            except RuntimeError as err:
                print(f"dragons render: {err}", file=sys.stderr)
                return 1
            draw: Callable[[], np.ndarray] = camera.render
        else:
            overlay = args.overlay

            def draw() -> np.ndarray:
                core = driver.core
                world = core.world_state() if overlay else None
                return render_topdown(core, args.width, world=world)

        frame_dt = float(driver.core.frame_dt)
        steps = round(args.seconds / frame_dt)
        bar = tqdm(total=steps + 1, unit="frame", desc=f"render {args.env}", leave=False)

        def frames() -> Iterator[np.ndarray]:
            yield draw()
            bar.update()
            for _ in range(steps):
                driver.step()
                yield draw()
                bar.update()

        try:
            count = write_video(frames(), out, fps=1.0 / frame_dt)
        finally:
            bar.close()
    finally:
        if camera is not None:
            camera.close()
        driver.close()
    print(f"wrote {out}: {count} frames, {steps * frame_dt:.2f} s simulated ({args.view})")
    return 0
