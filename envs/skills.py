"""Gymnasium single-skill envs: a thin facade over :class:`~envs.core.SimCore`.

Registered ids (see :data:`envs.ENV_IDS`): ``RoboDragons/DynamicKick-v0`` and
``RoboDragons/CirclePass-v0``. Both control one blue robot (``blue_0``) through the real
packet, radio and firmware model, and observe through the vision model and the host's tracker.

Common to both (see each class for the rest):

Action, ``Box(-1, 1, (6,), float32)``, the normalised robot-frame command of
:mod:`host.action`: ``vx, vy, omega, kick, chip, dribble``. Out-of-range values follow the
packet's documented clamp; NaN or infinite values raise ``ValueError`` naming the agent.
With a ``prior`` the action is a residual on the prior's command (:mod:`envs.common`).

Observation, ``Box(-inf, inf, (n,), float32)``: :func:`host.observation.build_observations`
for ``blue_0`` (blocks ``self, ball, target, opponent_goal, own_goal, teammate_i, prior``),
from the tracker's estimate, never the simulator's ground truth.

Reward: a weighted sum of named terms, each returned in ``info`` as ``reward_<name>``; the
weights are keyword arguments. Rewards and metrics use the simulator's ground truth.

Version history: v0 (this version) — first release.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from envs.common import Controller, Prior, reset_prior, resolve_prior, sample_range, stand_still
from envs.core import SimConfig, SimCore
from envs.field_config import FieldConfig
from firmware_model.config import FRAME_RATE_HZ
from host.action import ACTION_SIZE, ActionConfig
from host.observation import ObservationSpec, build_observations
from host.world import WorldArrays

Range = float | tuple[float, float]


def _unit(angle: float) -> np.ndarray:
    return np.array([math.cos(angle), math.sin(angle)])


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


class _SkillEnv(gym.Env):
    """Shared machinery; subclasses define the layout, target, rewards and metrics."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": FRAME_RATE_HZ}
    n_teammates = 0

    def __init__(
        self,
        *,
        prior: str | Prior | None,
        residual_scale: float,
        max_episode_seconds: float,
        sim_config: SimConfig | None,
        action_config: ActionConfig | None,
        render_mode: str | None,
        camera_view: bool = False,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        if not max_episode_seconds > 0:
            raise ValueError(f"max_episode_seconds must be > 0, got {max_episode_seconds!r}")
        self.render_mode = render_mode
        base = sim_config if sim_config is not None else SimConfig()
        self.sim_config = SimConfig(
            **{
                **{f: getattr(base, f) for f in base.__dataclass_fields__},
                "n_blue": 1 + self.n_teammates,
                "n_yellow": 0,
            }
        )
        self.core = SimCore(self.sim_config)
        self.field = self.sim_config.field
        self.max_frames = int(round(max_episode_seconds * FRAME_RATE_HZ))
        self.controller = Controller(
            rows=np.array([0]),
            names=["blue_0"],
            action=action_config if action_config is not None else ActionConfig(),
            prior=resolve_prior(prior),
            residual_scale=float(residual_scale),
        )
        self.obs_spec = ObservationSpec(
            n_team=self.n_teammates,
            n_opp=0,
            prior=self.controller.prior is not None,
            half_length_m=self.field.half_length_m,
            half_width_m=self.field.half_width_m,
        )
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_SIZE,), np.float32)
        self.observation_space = spaces.Box(-np.inf, np.inf, (self.obs_spec.size,), np.float32)
        self._drivers: list[Prior] = [stand_still] * self.n_teammates
        self._camera = None
        self._world: WorldArrays | None = None

    # --------------------------------------------------------------- subclass hooks

    def _layout(self, rng: np.random.Generator) -> dict[str, Any]:
        raise NotImplementedError

    def _target(self) -> np.ndarray:
        raise NotImplementedError

    def _evaluate(self) -> tuple[dict[str, float], bool, dict[str, Any]]:
        raise NotImplementedError

    # --------------------------------------------------------------- gym API

    def _observe(self) -> np.ndarray:
        world = self._world
        priors = self.controller.update_priors(world)
        obs = build_observations(
            world, self.controller.rows, self.obs_spec, self._target()[None, :], priors
        )
        return obs[0]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        layout = self._layout(self.np_random)
        self._world = self.core.reset(
            self.np_random,
            layout["robot_poses"],
            layout["ball_pos"],
            layout.get("ball_vel", (0.0, 0.0, 0.0)),
        )
        self._frames = 0
        reset_prior(self.controller.prior, self._target())
        self._start_episode()
        return self._observe(), self._info({}, {})

    def _start_episode(self) -> None:
        """Per-episode bookkeeping after the core reset (subclasses extend)."""

    def step(self, action):
        commands = self.controller.commands(np.asarray(action)[None, :], self.core.robot_ids)
        world = self._world
        for i in range(self.n_teammates):
            commands.append(self._drivers[i](world, 1 + i))
        self._world = self.core.step(commands)
        self._frames += 1
        terms, terminated, metrics = self._evaluate()
        truncated = (not terminated) and self._frames >= self.max_frames
        reward = float(sum(terms.values()))
        obs = self._observe()
        return obs, reward, terminated, truncated, self._info(terms, metrics)

    def _info(self, terms: dict[str, float], metrics: dict[str, Any]) -> dict[str, Any]:
        info = {f"reward_{k}": v for k, v in terms.items()}
        info.update(metrics)
        return info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from envs.render import render_topdown

        return render_topdown(self.core, world=self._world)

    def close(self) -> None:
        self._camera = None


def dynamic_kick_layout(
    rng: np.random.Generator, starts: dict[str, Range], field: FieldConfig
) -> tuple[dict[str, Any], np.ndarray]:
    """One DynamicKick-v0 start (see :class:`DynamicKickEnv`) drawn from ``rng``.

    Args:
        rng: the episode's generator.
        starts: the start-condition keywords (``ball_speed`` ...), values or ranges.
        field: the field.

    Returns:
        The core's reset layout (``robot_poses``, ``ball_pos``, ``ball_vel``) and the
        target G, (2,).
    """
    s = {k: sample_range(rng, v, k) for k, v in starts.items()}
    hl, hw = field.half_length_m, field.half_width_m
    margin = 0.5
    for _ in range(100):
        robot = np.array([rng.uniform(-hl + 1.0, hl - 1.0), rng.uniform(-hw + 1.0, hw - 1.0)])
        heading = rng.uniform(-math.pi, math.pi)
        target = robot + s["target_distance_m"] * _unit(heading)
        if abs(target[0]) < hl - margin and abs(target[1]) < hw - margin:
            break
    else:  # no fit in 100 draws (a long target_distance_m): aim at the field's centre
        heading = math.atan2(-robot[1], -robot[0])
        target = robot + s["target_distance_m"] * _unit(heading)
    ball = robot + s["ball_distance_m"] * _unit(heading + math.radians(s["ball_offset_deg"]))
    ball_vel = s["ball_speed"] * _unit(heading + math.radians(s["ball_angle_deg"]))
    yaw = heading + math.radians(s["robot_yaw_deg"])
    layout = {
        "robot_poses": np.array([[robot[0], robot[1], yaw]]),
        "ball_pos": (ball[0], ball[1]),
        "ball_vel": (ball_vel[0], ball_vel[1], 0.0),
    }
    return layout, target


class DynamicKickEnv(_SkillEnv):
    """Dynamic ball kicking (paper, section 4 and Fig. 7): run after a moving ball while
    turning the front to the target G, and kick it there.

    Start conditions, each a value or a ``(low, high)`` range sampled per episode:

    - ``ball_speed`` (m/s): the ball's initial speed |V_B|.
    - ``ball_angle_deg``: the angle of V_B against the robot-to-target line (0: the ball
      rolls straight towards the target).
    - ``ball_distance_m``: distance from the robot to the ball at the start.
    - ``ball_offset_deg``: bearing of the ball from the robot, against the robot-to-target
      line.
    - ``target_distance_m``: distance from the robot to the target G.
    - ``robot_yaw_deg``: the robot's heading against the robot-to-target line.

    The robot starts at a random spot of the own half region; the target G is placed
    ``target_distance_m`` away in a random direction (kept inside the field).

    Success: the robot's kicker fires with the ball leaving within ``success_angle_rad`` of
    the direction from the ball to G, at ≥ ``min_kick_speed`` m/s. The episode terminates at
    the first kick (success or not) and when the ball leaves the field; it is truncated
    after ``max_episode_seconds``.

    Reward terms (weights are keyword arguments): ``approach`` (decrease of the robot-ball
    distance, per m), ``face`` (increase of cos of the angle between the robot's front and
    the direction to G), ``kick`` (at the kick: ``cos(kick direction error)``), ``success``
    (once), ``time`` (per frame).

    ``info`` metrics: ``success``, ``kicked``, ``time_s`` (start to kick),
    ``kick_direction_error_rad`` (None until the kick), ``kick_speed_m_s``,
    ``robot_distance_m`` (distance the robot travelled).
    """

    def __init__(
        self,
        *,
        ball_speed: Range = (0.5, 2.0),
        ball_angle_deg: Range = (-30.0, 30.0),
        ball_distance_m: Range = (0.4, 1.0),
        ball_offset_deg: Range = (-30.0, 30.0),
        target_distance_m: Range = (2.5, 4.0),
        robot_yaw_deg: Range = (-90.0, 90.0),
        success_angle_rad: float = 0.1,
        min_kick_speed: float = 1.0,
        reward_approach_weight: float = 1.0,
        reward_face_weight: float = 0.5,
        reward_kick_weight: float = 2.0,
        reward_success_weight: float = 10.0,
        reward_time_weight: float = -0.01,
        prior: str | Prior | None = None,
        residual_scale: float = 0.5,
        max_episode_seconds: float = 4.0,
        sim_config: SimConfig | None = None,
        action_config: ActionConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(
            prior=prior,
            residual_scale=residual_scale,
            max_episode_seconds=max_episode_seconds,
            sim_config=sim_config,
            action_config=action_config,
            render_mode=render_mode,
        )
        self.starts = {
            "ball_speed": ball_speed,
            "ball_angle_deg": ball_angle_deg,
            "ball_distance_m": ball_distance_m,
            "ball_offset_deg": ball_offset_deg,
            "target_distance_m": target_distance_m,
            "robot_yaw_deg": robot_yaw_deg,
        }
        rng = np.random.default_rng(0)
        for name, value in self.starts.items():  # validate now, not at the first reset
            sample_range(rng, value, name)
        self.success_angle_rad = float(success_angle_rad)
        self.min_kick_speed = float(min_kick_speed)
        self.weights = {
            "approach": reward_approach_weight,
            "face": reward_face_weight,
            "kick": reward_kick_weight,
            "success": reward_success_weight,
            "time": reward_time_weight,
        }

    def _layout(self, rng: np.random.Generator) -> dict[str, Any]:
        layout, self._target_xy = dynamic_kick_layout(rng, self.starts, self.field)
        return layout

    def _target(self) -> np.ndarray:
        return self._target_xy

    def _start_episode(self) -> None:
        truth = self.core.true_state()
        self._prev_dist = self._ball_distance(truth)
        self._prev_face = self._facing(truth)
        self._travel = 0.0
        # the robot's last position and the target as Python floats, for _evaluate
        self._prev_x, self._prev_y = truth.robots[0, :2].tolist()
        self._target_x, self._target_y = self._target_xy.tolist()

    def _ball_distance(self, truth: WorldArrays) -> float:
        return float(np.hypot(*(truth.ball[:2] - truth.robots[0, :2])))

    def _facing(self, truth: WorldArrays) -> float:
        d = self._target_xy - truth.robots[0, :2]
        return math.cos(_wrap(math.atan2(d[1], d[0]) - truth.robots[0, 2]))

    def _evaluate(self):
        # core.true_state() as Python floats; _ball_distance, _facing and the step's travel
        # with one np.hypot
        robots, ball = self.core._true_values()
        x, y, yaw = robots[0][:3]
        bx, by = ball[0], ball[1]
        px, py = self._prev_x, self._prev_y
        tx, ty = self._target_x, self._target_y
        dist, step = np.hypot((bx - x, x - px), (by - y, y - py)).tolist()
        face = math.cos(_wrap(math.atan2(ty - y, tx - x) - yaw))
        self._travel += step
        self._prev_x, self._prev_y = x, y
        w = self.weights
        terms = {
            "approach": w["approach"] * (self._prev_dist - dist),
            "face": w["face"] * (face - self._prev_face),
            "kick": 0.0,
            "success": 0.0,
            "time": w["time"],
        }
        self._prev_dist, self._prev_face = dist, face
        kicked = bool(self.core.kicks)
        metrics: dict[str, Any] = {
            "success": False,
            "kicked": kicked,
            "time_s": self._frames / FRAME_RATE_HZ,
            "kick_direction_error_rad": None,
            "kick_speed_m_s": 0.0,
            "robot_distance_m": self._travel,
        }
        terminated = False
        if kicked:
            vx, vy = ball[3], ball[4]
            err = abs(_wrap(math.atan2(vy, vx) - math.atan2(ty - by, tx - bx)))
            speed = float(np.hypot(vx, vy))
            success = err < self.success_angle_rad and speed >= self.min_kick_speed
            terms["kick"] = w["kick"] * math.cos(err)
            terms["success"] = w["success"] * float(success)
            metrics.update(success=success, kick_direction_error_rad=err, kick_speed_m_s=speed)
            terminated = True
        if abs(bx) > self.field.half_length_m or abs(by) > self.field.half_width_m:  # ball out
            terminated = True
        return terms, terminated, metrics


class CirclePassEnv(_SkillEnv):
    """The throw-in of section 5: circle around the ball and pass to the receiver R*.

    Layout (Fig. 10): the ball B lies ``ball_inset_m`` inside a touch line (the SSL rules
    place a throw-in ball 100 mm inside the line); the kicker R starts
    ``start_distance_mm`` from B (centre to centre; 119-189 mm in Table 4), facing the ball;
    the receiver R* (``blue_1``, driven by a scripted policy that holds its place facing the
    ball) stands ``receiver_distance_m`` from B inside the field. ``rotation_deg`` is the
    paper's rotation angle θ (130° and 160° in Table 4): the arc the kicker must travel
    around the ball, from its start to the point G behind the ball on the line R*-B, where
    its front faces the receiver; the angle R-B-R* is therefore 180° − θ. (The paper says G
    lies on the segment BR*; a robot there facing the ball would kick it away from R*, and
    its Table 4, where 160° takes longer than 130°, fits the arc reading.) Kicker start and
    receiver lie symmetrically about the touch line's inward normal.

    Start conditions, each a value or a ``(low, high)`` range sampled per episode:
    ``rotation_deg``, ``start_distance_mm``, ``receiver_distance_m``, ``ball_x_m`` (where
    along the touch line).

    Success: the pass reaches the receiver: the ball comes within ``receive_radius_m`` of the
    receiver's centre. The episode terminates on success, when the ball leaves the field,
    or when a kicked ball has stopped; it is truncated after ``max_episode_seconds``.

    Reward terms: ``success`` (once), ``pass_error`` (at the kick: ``-error_rad``),
    ``distance`` (per frame, minus the kicker's distance from the ball beyond
    ``start_distance_mm``, per m: the paper's "maximum distance from ball"), ``time`` (per
    frame until the kick).

    ``info`` metrics (Table 4): ``time_s`` (start to pass), ``moving_distance_mm`` (the
    kicker's path length until the kick), ``max_distance_mm`` (its largest distance from the
    ball's resting place until the kick; the frame of the kick, when the ball already
    leaves, is not counted), ``pass_error_rad`` (angle between the ball's direction after the
    kick and the ball-to-receiver direction; None until the kick), ``success``, ``kicked``.
    """

    n_teammates = 1

    def __init__(
        self,
        *,
        rotation_deg: Range = (130.0, 160.0),
        start_distance_mm: Range = (119.0, 189.0),
        receiver_distance_m: Range = (2.0, 3.0),
        ball_x_m: Range = (-3.0, 3.0),
        receive_radius_m: float = 0.15,
        ball_inset_m: float = 0.1,
        reward_success_weight: float = 10.0,
        reward_pass_error_weight: float = 5.0,
        reward_distance_weight: float = 0.5,
        reward_time_weight: float = -0.01,
        prior: str | Prior | None = None,
        residual_scale: float = 0.5,
        max_episode_seconds: float = 6.0,
        sim_config: SimConfig | None = None,
        action_config: ActionConfig | None = None,
        render_mode: str | None = None,
    ) -> None:
        super().__init__(
            prior=prior,
            residual_scale=residual_scale,
            max_episode_seconds=max_episode_seconds,
            sim_config=sim_config,
            action_config=action_config,
            render_mode=render_mode,
        )
        self.starts = {
            "rotation_deg": rotation_deg,
            "start_distance_mm": start_distance_mm,
            "receiver_distance_m": receiver_distance_m,
            "ball_x_m": ball_x_m,
        }
        rng = np.random.default_rng(0)
        for name, value in self.starts.items():
            sample_range(rng, value, name)
        self.receive_radius_m = float(receive_radius_m)
        self.ball_inset_m = float(ball_inset_m)
        self.weights = {
            "success": reward_success_weight,
            "pass_error": reward_pass_error_weight,
            "distance": reward_distance_weight,
            "time": reward_time_weight,
        }
        self._drivers = [self._receiver]

    @staticmethod
    def _receiver(world: WorldArrays, row: int):
        """The receiver holds its place and turns its front to the ball."""
        from firmware_model.packet import RobotCommand

        x, y, yaw = world.robots[row, :3]
        bearing = math.atan2(world.ball[1] - y, world.ball[0] - x)
        return RobotCommand.from_si(
            int(world.robot_ids[row]), 0.0, 0.0, 3.0 * _wrap(bearing - yaw), dribble=8
        )

    def _layout(self, rng: np.random.Generator) -> dict[str, Any]:
        s = {k: sample_range(rng, v, k) for k, v in self.starts.items()}
        hw = self.field.half_width_m
        side = 1.0 if rng.random() < 0.5 else -1.0  # which touch line
        ball = np.array([s["ball_x_m"], side * (hw - self.ball_inset_m)])
        inward = -side * math.pi / 2  # direction into the field from the touch line
        # The paper's theta is the arc PG the kicker travels around B, from its start bearing
        # to G, the point of the circle behind the ball as seen from R* (the front at G faces
        # R* through B). So the receiver sits at the bearing of G plus pi, and the angle
        # R-B-R* is pi - theta. The receiver and the kicker's start are placed symmetrically
        # about the inward normal: both inside the field, G beyond the ball's outer side.
        theta = math.radians(s["rotation_deg"])
        # circle the way that keeps the receiver towards the field's centre (inside it)
        draw = 1.0 if rng.random() < 0.5 else -1.0  # only when the ball is at x = 0
        turn = side * (math.copysign(1.0, ball[0]) if ball[0] != 0.0 else draw)
        phi_r = inward - turn * (math.pi - theta) * 0.5
        phi_k = phi_r + math.pi - turn * theta
        r = s["start_distance_mm"] / 1000.0
        kicker = ball + r * _unit(phi_k)
        receiver = ball + s["receiver_distance_m"] * _unit(phi_r)
        self._receiver_xy = receiver
        self._theta = theta
        self._r = r
        kicker_yaw = phi_k + math.pi  # facing the ball
        receiver_yaw = phi_r + math.pi
        return {
            "robot_poses": np.array(
                [[kicker[0], kicker[1], kicker_yaw], [receiver[0], receiver[1], receiver_yaw]]
            ),
            "ball_pos": (ball[0], ball[1]),
        }

    def _target(self) -> np.ndarray:
        return self._receiver_xy

    def _start_episode(self) -> None:
        truth = self.core.true_state()
        self._prev_xy = truth.robots[0, :2].copy()
        self._ball0 = truth.ball[:2].copy()
        self._ball0_xy = tuple(self._ball0.tolist())
        self._moving = 0.0
        self._max_dist = float(np.hypot(*(truth.robots[0, :2] - self._ball0)))
        self._kick_frame: int | None = None
        self._pass_error: float | None = None

    def _evaluate(self):
        robots, ball = self.core._true_values()  # core.true_state() as Python floats
        w = self.weights
        x, y = robots[0][:2]
        bx, by = ball[0], ball[1]
        terms = {"success": 0.0, "pass_error": 0.0, "distance": 0.0, "time": 0.0}
        kicked_now = any(k[0] == 0 for k in self.core.kicks)
        if self._kick_frame is None:
            px, py = self._prev_xy.tolist()
            b0x, b0y = self._ball0_xy  # the ball rests until the kick
            step, dist = np.hypot((x - px, x - b0x), (y - py, y - b0y)).tolist()
            self._moving += step
            if not kicked_now:
                self._max_dist = max(self._max_dist, dist)
            terms["distance"] = -w["distance"] * max(0.0, dist - self._r)
            terms["time"] = w["time"]
        self._prev_xy = np.array((x, y))
        rx, ry = self._receiver_xy.tolist()
        bvx, bvy = ball[3], ball[4]
        if kicked_now and self._kick_frame is None:
            self._kick_frame = self._frames
            self._pass_error = abs(_wrap(math.atan2(bvy, bvx) - math.atan2(ry - by, rx - bx)))
            terms["pass_error"] = -w["pass_error"] * self._pass_error
        to_receiver, ball_speed = np.hypot((bx - rx, bvx), (by - ry, bvy)).tolist()
        success = to_receiver < self.receive_radius_m
        terms["success"] = w["success"] * float(success)
        ball_out = bool(
            abs(bx) > self.field.half_length_m or abs(by) > self.field.half_width_m + 0.05
        )
        stopped = self._kick_frame is not None and ball_speed < 0.05
        terminated = success or stopped or (ball_out and self._kick_frame is not None)
        kick_t = self._kick_frame if self._kick_frame is not None else self._frames
        metrics = {
            "success": success,
            "kicked": self._kick_frame is not None,
            "time_s": kick_t / FRAME_RATE_HZ,
            "moving_distance_mm": 1000.0 * self._moving,
            "max_distance_mm": 1000.0 * self._max_dist,
            "pass_error_rad": self._pass_error,
        }
        return terms, terminated, metrics
