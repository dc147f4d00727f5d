"""The simulation core: the loop of ``DESIGN.md`` over K >= 1 fields (:class:`Core`).

:class:`Core` owns ``n_fields`` fields of the same robots (K = 1 is what a Gymnasium or
PettingZoo env uses, K > 1 what training uses) and runs, every 1/60 s command frame and for
every field, the whole loop: the host's command rows are packed, per team, into a 71-byte
SECDED broadcast frame that crosses that field and team's radio channel
(:mod:`envs.radio_queue`: loss, bit errors, latency; a corrupted frame is decoded by the
robots' :class:`~firmware_model.frame.FrameDecoder`); the firmware turns the commands into
wheel forces, kicks and dribbling for every physics step while MuJoCo integrates and the
ball model applies its decelerations, chip bounces and the dribbler's hold
(:mod:`envs.physics`, the frame loop in C or Python); the vision model
(:class:`~envs.vision_batch.BatchVision`) captures the frame and the host's tracker
(:class:`~host.tracker_batch.BatchTracker`) turns what has arrived into the world state.
The frame loop records every ball-robot contact of every physics step
(:attr:`Core.touches`, :attr:`Core.touch_order`).

:class:`SimCore` below is the legacy one-field core that today's scalar envs still use
(the same loop, one field, a scalar vision model and tracker, per-episode generators); it
goes when those envs become views of :class:`Core`. The rest of this docstring is its
spec, which :class:`Core` follows field by field.

One :class:`SimCore` owns one MuJoCo world and runs, every 1/60 s command frame, the whole
loop of ``DESIGN.md``:

1. the host's :class:`~firmware_model.packet.RobotCommand` per robot is packed, per team,
   into a 71-byte SECDED broadcast frame (:func:`~firmware_model.frame.encode_frame`);
2. each team's frame crosses that team's seeded :class:`~firmware_model.radio.RadioChannel`
   (loss, bit errors, latency) and is decoded by the robots' communication module
   (:class:`~firmware_model.frame.FrameDecoder`): a frame that fails ECC or a command that
   fails its CRC is dropped and the robot keeps its last command;
3. the firmware (:class:`~firmware_model.firmware.Firmware`, C hot path) turns commands into
   wheel forces through the wheel-speed PID at its own rate, fires the kicker, spins the
   dribbler, for every physics step of the frame; MuJoCo integrates; the ball model applies
   its two-phase deceleration, chip bounces and the dribbler's hold;
4. the vision model (:class:`~envs.vision.VisionModel`) captures the frame with noise,
   latency and missed detections, and the host's tracker (:class:`~host.tracker.Tracker`)
   turns what has arrived into the world state that observations and skills read.

Timing: a frame is ``steps_per_frame`` physics steps (default 10 x 1/600 s). The radio's
frame is delivered to the firmware at the first physics step at or after its arrival time;
a frame that has not arrived by the end of the frame counts as missed for the watchdog, and a
late one is delivered with the next frame's. All robots of a team receive the same
broadcast bytes (one channel realisation per team and frame): loss and bit errors are
correlated across a team's robots, as for a single access point's broadcast. At most one
delivery happens per frame: the first physics step at or after the earliest arrival takes
every frame (of either team) that has arrived by then; a robot whose team's frame is not
among them misses that frame, and what arrives later in the frame waits for the next one.

Backends: every physics step of a frame runs, in this order, the delivery (the firmware's
communication and command modules, at the delivery step), ``mj_step1``, the ball sensors
(while some kicker is armed; the sensor matters to nothing else), the firmware's
motor-control and kicker tick loop, the kicks (a kicker that fires moves the ball only when
its sensor sees the ball, :meth:`~envs.ball.BallPhysics.kick_from_robot`), the ball model's
pre-step, the dribblers and ``mj_step2``. ``backend="c"`` runs the whole loop in one C call
(``envs/csrc/frame.c``, :mod:`envs._frame_native`); ``"python"`` is the reference, the same
arithmetic from Python; ``"auto"`` takes C when it compiles and warns otherwise. The radio
frames that arrive during a frame are decoded in Python before the loop and handed to the
firmware's command buffer (:meth:`~firmware_model.firmware.Firmware.stage_commands`), so
both backends deliver at the same step. ``mj_step1`` / ``mj_step2`` integrate with the
model's integrator, except that MuJoCo runs RK4 models with Euler there (the ball model of
:mod:`envs.ball` assumes Euler, the default).

Randomness: everything random (radio, vision, domain randomisation) draws from generators
spawned from the one passed to :meth:`SimCore.reset`; one seed gives the same episode.
"""

from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Sequence

import mujoco
import numpy as np

from envs import _frame_native
from envs.ball import BallPhysics
from envs.physics import FieldPhysics, randomized_config, world_for
from envs.radio_queue import RadioQueue
from envs.sim_config import RandomizationConfig, SimConfig
from envs.vision import VisionModel
from envs.vision_batch import BatchVision
from envs.world import World
from firmware_model._native import data_address, select_backend
from firmware_model.firmware import CMD_FIELDS, Firmware
from firmware_model.frame import FrameDecoder, encode_frame
from firmware_model.packet import RobotCommand
from firmware_model.radio import RadioChannel
from host.tracker import Tracker
from host.tracker_batch import BatchTracker
from host.world import BLUE, YELLOW, BatchWorldArrays, WorldArrays

__all__ = [
    "BACKENDS",
    "CORE_BACKENDS",
    "Core",
    "RandomizationConfig",
    "SimConfig",
    "SimCore",
    "field_generators",
]

TEAMS = ("blue", "yellow")
BACKENDS = ("auto", "c", "python")
"""Frame-loop backends of :class:`SimCore`."""

_TWO_PI = 2.0 * math.pi
_SENT_MEMO = 32  # frames per team remembered for the decode memo (see SimCore._send)


class SimCore:
    """N robots, one ball, one field; stepped one 1/60 s command frame at a time.

    Attributes:
        config: the configuration.
        world: the compiled :class:`~envs.world.World` (ids resolved once).
        data: its ``MjData``.
        firmware: the robots' firmware, bound to ``data.actuator_velocity`` / ``data.ctrl``.
        n_robots: robots, blue first (``robot_names``: ``blue_0 .. yellow_k``).
        robot_team: (n,) int8 team code per robot; ``robot_ids`` (n,) wire ids.
        t: simulated time of the current state, s.
        frame: frames stepped since reset (warm-up excluded).
        kicks: (robot, t, speed, chip) events of the last :meth:`step`: kicks that hit the
            ball (a kicker that fires while the ball is not at its front moves nothing);
            ``t`` is the start of the physics step in which the kicker fired.
        backend: ``"c"`` or ``"python"``, the frame loop in use.

    Args:
        config: the configuration (defaults when ``None``).
        backend: ``"c"`` (the C frame loop; raises
            :class:`~envs._frame_native.FrameBuildError` when it cannot be built),
            ``"python"`` (the reference loop) or ``"auto"`` (C when it builds, else Python
            with a :class:`RuntimeWarning`). Both give the same trajectories.
        world: a compiled :class:`~envs.world.World` of this config to share (its
            ``MjModel`` is read-only while stepping; this core gets its own ``MjData``).
            Built here when ``None``.
    """

    def __init__(
        self, config: SimConfig | None = None, backend: str = "auto", world: World | None = None
    ) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.config = cfg = SimConfig() if config is None else config
        self._base = cfg
        self._lib = None
        if backend != "python":
            self._lib = select_backend(
                backend, _frame_native.load, "C frame loop", fallback="the Python loop"
            )
        self.backend = "python" if self._lib is None else "c"
        self._build(cfg, world)

    # ------------------------------------------------------------------ construction

    def _build(self, cfg: SimConfig, world: World | None = None) -> None:
        """(Re)build the MuJoCo world (unless ``world`` is given) and the firmware for
        ``cfg`` (randomised figures)."""
        if world is None:
            world = World(cfg.n_blue, cfg.n_yellow, cfg.robot, cfg.field, cfg.ball, cfg.physics)
        self.world = world
        self.model = self.world.model
        self.data = mujoco.MjData(self.model)
        self.world.reset(self.data)
        self.n_robots = n = self.world.n_robots
        self.robot_names = self.world.robot_names
        self.robot_team = np.array([BLUE] * cfg.n_blue + [YELLOW] * cfg.n_yellow, dtype=np.int8)
        self.robot_ids = np.r_[np.arange(cfg.n_blue), np.arange(cfg.n_yellow)].astype(np.int64)
        self.dt = self.world.timestep_s
        self.steps_per_frame = self.world.steps_per_frame
        self.frame_dt = self.dt * self.steps_per_frame
        self.ball = BallPhysics(self.world)
        self.ball.bind(self.data)
        self.firmware = Firmware(n, cfg.robot, physics_dt=self.dt)
        self.firmware.bind(wheel_speed=self.data.actuator_velocity, wheel_force=self.data.ctrl)
        self._team_rows = [np.flatnonzero(self.robot_team == c) for c in (BLUE, YELLOW)]
        # (robot index, wire id) per team as Python ints, for the per-frame radio work
        self._team_slots = [
            [(int(i), int(self.robot_ids[i])) for i in rows] for rows in self._team_rows
        ]
        self._teams = [c for c in (BLUE, YELLOW) if self._team_rows[c].size]
        self._qpos_robots = self.world.robot_qpos(self.data)
        self._qvel_robots = self.world.robot_qvel(self.data)
        self._ball_qpos = self.world.ball_qpos(self.data)
        self._ball_qvel = self.world.ball_qvel(self.data)
        self._ball_pos3 = self._ball_qpos[:3]  # views of the ball's position and velocity
        self._ball_vel3 = self._ball_qvel[:3]
        self._fw_kick = self.firmware.kick_speed
        self._fw_chip = self.firmware.kick_chip
        self._fw_dribble = self.firmware.dribbler_speed
        self._dribble_full = cfg.robot.dribbler.max_roller_speed_rad_s
        self._sensor = self.firmware.ball_sensor
        self._none_commands: list[RobotCommand | None] = [None] * n
        # the ids and team codes as Python ints, for the vision model every frame
        self._ids_list = self.robot_ids.tolist()
        self._team_list = self.robot_team.tolist()
        self._all_visible = np.ones(n, dtype=bool)
        # the Python loop reads the firmware's outputs through memoryviews (no NumPy calls)
        self._mv_armed = memoryview(self.firmware.kicker_armed)
        self._mv_kick = memoryview(self._fw_kick)
        self._mv_chip = memoryview(self._fw_chip)
        self._mv_dribble = memoryview(self._fw_dribble)
        self._mv_sensor = memoryview(self._sensor)
        if self._lib is not None:
            self._frame_params = self.ball.frame_params()
            self._kick_buffer = (_frame_native.SimKick * (n * self.steps_per_frame))()
            ctx = self._context = _frame_native.SimContext()
            ctx.m = self.model._address
            ctx.d = self.data._address
            ctx.p = ctypes.addressof(self._frame_params)
            ctx.ball = ctypes.addressof(self.ball.state)
            ctx.fw_p, ctx.fw_b = self.firmware.native_structs
            ctx.ball_sensor = self._sensor.ctypes.data
            ctx.kicks = ctypes.addressof(self._kick_buffer)
            ctx.max_kicks = len(self._kick_buffer)
            # the touch record of the C loop (SimCore does not expose it)
            self._touch_buffers = (
                np.full(self.model.ngeom, -1, dtype=np.int32),
                np.zeros(n, dtype=np.uint8),
                np.zeros(n, dtype=np.int32),
                np.zeros(1, dtype=np.int32),
                np.zeros(1, dtype=np.int32),
            )
            ctx.ball_geom = int(self.world.ball_geom_id)
            ctx.geom_robot, ctx.touched, ctx.touch_order, ctx.n_touch, ctx.last_touch = (
                a.ctypes.data for a in self._touch_buffers
            )
            self._c_frame = functools.partial(self._lib.sim_frame, ctypes.addressof(ctx))
        self._built_for = cfg
        self.t = 0.0
        self.frame = 0
        self.kicks: list[tuple[int, float, float, bool]] = []

    def _randomized(self, rng: np.random.Generator) -> SimConfig:
        return randomized_config(self._base, rng)

    # ------------------------------------------------------------------ episode

    def reset(
        self,
        rng: np.random.Generator,
        robot_poses: np.ndarray,
        ball_pos: Sequence[float],
        ball_vel: Sequence[float] = (0.0, 0.0, 0.0),
        robot_vels: np.ndarray | None = None,
    ) -> WorldArrays:
        """Start an episode.

        Args:
            rng: the episode's generator (the env's ``np_random``); every random draw of the
                episode comes from generators spawned from it.
            robot_poses: (n, 3) world ``(x, y, yaw)`` per robot, blue first.
            ball_pos: ball centre ``(x, y)`` or ``(x, y, z)``; z defaults to resting.
            ball_vel: ball velocity ``(vx, vy)`` or ``(vx, vy, vz)``.
            robot_vels: (n, 3) world ``(vx, vy, omega)``; zeros by default.

        Returns:
            The tracker's world after the warm-up frames.
        """
        cfg = self._randomized(rng) if self._base.randomization.active else self._base
        if cfg is not self._built_for:
            self._build(cfg)
        self.config = cfg
        radio_rng, vision_rng = rng.spawn(2)
        self.radio = [RadioChannel(cfg.radio, r) for r in radio_rng.spawn(2)]
        self.decoders = [FrameDecoder(), FrameDecoder()]
        self.vision = VisionModel(cfg.vision, vision_rng)
        self.tracker = Tracker(cfg.tracker)
        self._sequence = [0, 0]
        # per team: the frames sent and not yet received, bytes -> the commands encoded
        self._sent: list[dict[bytes, list[RobotCommand]]] = [{}, {}]
        self._reset_physics(robot_poses, ball_pos, ball_vel, robot_vels)
        still = [RobotCommand(robot_id=int(i), speed=0, direction=0) for i in self.robot_ids]
        self._observe()
        for _ in range(self.config.warmup_frames):
            self._step_frame(still)
        self.frame = 0
        return self.world_state()

    def _reset_physics(
        self,
        robot_poses: np.ndarray,
        ball_pos: Sequence[float],
        ball_vel: Sequence[float],
        robot_vels: np.ndarray | None,
    ) -> None:
        """The physics part of :meth:`reset`: world, firmware and ball model at the start
        state, ``t`` and ``frame`` at 0 (no randomness is drawn)."""
        poses = np.asarray(robot_poses, dtype=np.float64).reshape(self.n_robots, 3)
        if not np.all(np.isfinite(poses)):
            raise ValueError("robot_poses must be finite")
        bp = [float(v) for v in ball_pos] + [self.config.ball.radius_m] * (3 - len(ball_pos))
        bv = [float(v) for v in ball_vel] + [0.0] * (3 - len(ball_vel))
        if len(bp) != 3 or len(bv) != 3 or not all(map(math.isfinite, bp + bv)):
            raise ValueError(f"ball_pos and ball_vel must be 2 or 3 finite values, got {bp}, {bv}")
        vels = 0.0 if robot_vels is None else np.asarray(robot_vels, dtype=np.float64)
        if not np.all(np.isfinite(vels)):
            raise ValueError("robot_vels must be finite")
        self.world.reset(self.data)
        self._qpos_robots[:] = poses
        self._qvel_robots[:] = vels
        self.world.set_ball(self.data, bp, bv)
        mujoco.mj_forward(self.model, self.data)
        self.firmware.reset()
        self.ball.reset(self.data)
        self.t = 0.0
        self.frame = 0

    # ------------------------------------------------------------------ stepping

    def step(self, commands: Sequence[RobotCommand]) -> WorldArrays:
        """Advance one command frame (1/60 s) with one host command per robot.

        Args:
            commands: one :class:`RobotCommand` per robot in robot order (blue first); its
                ``robot_id`` must be the robot's wire id.

        Returns:
            The tracker's world at the end of the frame.
        """
        if len(commands) != self.n_robots:
            raise ValueError(f"expected {self.n_robots} commands, got {len(commands)}")
        self._step_frame(commands)
        self.frame += 1
        return self.world_state()

    def _send(self, commands: Sequence[RobotCommand]) -> None:
        """Encode each team's frame and put it on that team's radio.

        Each frame's bytes are remembered with the commands they encode, for the decode
        memo of :meth:`_stage_arrivals`.
        """
        t = self.t
        t_ms = int(t * 1000.0) & 0xFFFFFFFF
        for team in self._teams:
            cmds = [commands[i] for i, _ in self._team_slots[team]]
            sequence = self._sequence[team]
            frame = encode_frame(cmds, sequence=sequence, timestamp_ms=t_ms, team=team)
            self._sequence[team] = (sequence + 1) & 0xFFFF
            sent = self._sent[team]
            sent[frame] = cmds
            if len(sent) > _SENT_MEMO:  # lost and corrupted frames never come back as sent
                del sent[next(iter(sent))]
            self.radio[team].transmit(frame, t)

    def _stage_arrivals(self, t_now: float) -> bool:
        """Decode the frames that have arrived by ``t_now`` and stage their commands in the
        firmware's command buffer (:meth:`~firmware_model.firmware.Firmware.stage_commands`).

        Decode memo: :meth:`FrameDecoder.decode <firmware_model.frame.FrameDecoder.decode>`
        is a pure function of the bytes (plus its counters). For bytes equal to a frame
        :meth:`_send` encoded, its result is known without running it: every frame
        :func:`~firmware_model.frame.encode_frame` builds passes the ECC (syndrome 0) and the
        frame checks, and its used slots decode, CRC and all, to exactly the commands
        encoded (``try_decode_command(encode_command(c)) == c``; the ids are distinct); so
        ``decode`` would return those commands with nothing corrected and no bad slot, and
        count the frame in ``accepted`` only. The memo hands the robots those commands
        (the same values) and counts ``accepted``; any other bytes (bit errors) take the
        real decode.

        Returns whether anything arrived (the firmware's watchdog counts the rest).
        """
        received: list[RobotCommand | None] = [None] * self.n_robots
        arrived = False
        for team in self._teams:
            radio = self.radio[team]
            t_next = radio.next_arrival_s
            if t_next is None or t_next > t_now:
                continue
            slots = self._team_slots[team]
            sent = self._sent[team]
            for data in radio.receive(t_now):
                arrived = True
                cmds = sent.pop(data, None)
                if cmds is not None:  # the memo of decoders[team].decode(data)
                    self.decoders[team].accepted += 1
                    for (i, robot_id), cmd in zip(slots, cmds, strict=True):
                        if cmd.robot_id != robot_id:  # what command_for(robot_id) finds
                            cmd = next((c for c in cmds if c.robot_id == robot_id), None)
                            if cmd is None:
                                continue
                        received[i] = cmd
                    continue
                decoded = self.decoders[team].decode(data)
                if decoded is None:
                    continue
                for i, robot_id in slots:
                    cmd = decoded.command_for(robot_id)
                    if cmd is not None:
                        received[i] = cmd
        if arrived:
            self.firmware.stage_commands(received)
        return arrived

    def _stage_delivery(self, t0: float) -> int:
        """Stage the commands that reach the robots during the frame starting at ``t0``.

        Returns:
            The physics step at which the firmware receives them: the first step ``k`` with
            ``t0 + k * dt`` at or after the earliest arrival; -1 when nothing arrives before
            the frame's last step starts.
        """
        t_next = math.inf
        for team in self._teams:
            t = self.radio[team].next_arrival_s
            if t is not None and t < t_next:
                t_next = t
        if t_next == math.inf:
            return -1
        dt = self.dt
        for k in range(self.steps_per_frame):
            t_k = t0 + k * dt
            if t_next <= t_k:
                self._stage_arrivals(t_k)
                return k
        return -1

    def _step_frame(self, commands: Sequence[RobotCommand]) -> None:
        self._send(commands)
        t0 = self.t
        dt = self.dt
        deliver_step = self._stage_delivery(t0)
        if self._lib is not None:
            events = self._frame_c(deliver_step)
        else:
            events = self._frame_python(deliver_step)
        self.kicks = [(i, t0 + k * dt, speed, chip) for i, k, speed, chip in events]
        self.t = t0 + self.steps_per_frame * dt
        if deliver_step < 0:
            if self._stage_arrivals(self.t):
                self.firmware.receive_staged()
            else:
                self.firmware.receive(self._none_commands)
        self._observe()

    def _frame_c(self, deliver_step: int) -> list[tuple[int, int, float, bool]]:
        """The frame's physics steps in one C call; returns (robot, step, speed, chip)."""
        n = self._c_frame(deliver_step)
        if not n:
            return []
        return [(e.robot, e.step, e.speed, bool(e.chip)) for e in self._kick_buffer[:n]]

    def _frame_python(self, deliver_step: int) -> list[tuple[int, int, float, bool]]:
        """The reference loop (what ``envs/csrc/frame.c`` does); returns the kicks that hit
        the ball as (robot, step, speed, chip)."""
        m, d = self.model, self.data
        fw, ball = self.firmware, self.ball
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        armed, kick, chip = self._mv_armed, self._mv_kick, self._mv_chip
        dribble, sensor, sensor_out = self._mv_dribble, self._mv_sensor, self._sensor
        robots = range(self.n_robots)
        full = self._dribble_full
        events: list[tuple[int, int, float, bool]] = []
        for k in range(self.steps_per_frame):
            if k == deliver_step:
                fw.receive_staged()
            step1(m, d)
            if any(armed):  # the sensor only matters to an armed kicker
                ball.sensor(d, sensor_out)
            fw.step()
            if any(kick):
                # the kicker fired; it moves the ball only if the ball is at the kick bar (a
                # kick fires only from an armed kicker, so the sensor is this step's)
                for i in robots:
                    speed = kick[i]
                    if speed > 0.0 and sensor[i]:
                        is_chip = bool(chip[i])
                        ball.kick_from_robot(d, i, speed, chip=is_chip)
                        events.append((i, k, speed, is_chip))
            ball.pre_step(d)
            if any(dribble):
                for i in robots:
                    if dribble[i] > 0.0:
                        ball.dribble(d, i, dribble[i] / full)
            step2(m, d)
        return events

    def _observe(self) -> None:
        # vision.observe(t, ball_qpos[:3], qpos[:, :2], qpos[:, 2], robot_ids, robot_team)
        self.vision._observe_fields(
            self.t,
            self._ball_pos3.tolist(),
            self._qpos_robots.tolist(),
            self._ids_list,
            self._team_list,
        )
        # vision.poll() then tracker.update() of each Detection, without building them
        tracker = self.tracker
        for frame in self.vision._poll_frames(self.t):
            if isinstance(frame, tuple):
                t, _, ball_xy, blue, yellow, camera_id, _, _ = frame
                tracker._update_fields(t, camera_id, ball_xy, blue, yellow)
            else:
                tracker.update(frame)

    # ------------------------------------------------------------------ state

    def world_state(self) -> WorldArrays:
        """The host's view: the tracker's estimate at the current time."""
        return self.tracker.world_arrays(self.t)

    def true_state(self) -> WorldArrays:
        """The simulator's ground truth, in the same array form (for rewards and metrics;
        never for observations)."""
        pi, two_pi = math.pi, _TWO_PI
        flat: list[float] = []
        qpos, qvel = self._qpos_robots.tolist(), self._qvel_robots.tolist()
        for (x, y, yaw), v in zip(qpos, qvel, strict=True):
            flat += (x, y, (yaw + pi) % two_pi - pi, *v)  # np.mod(yaw + pi, 2 pi) - pi
        robots = np.array(flat, dtype=np.float64).reshape(self.n_robots, 6)
        ball = np.concatenate((self._ball_qpos[:3], self._ball_qvel[:3]))
        return WorldArrays(
            t=self.t,
            ball=ball,
            ball_visible=True,
            robot_ids=self.robot_ids,
            robot_team=self.robot_team,
            robots=robots,
            robot_visible=self._all_visible.copy(),
        )

    def _true_values(self) -> tuple[list[list[float]], list[float]]:
        """:meth:`true_state`'s ``robots`` rows and ``ball`` as lists of Python floats (the
        same values), for per-frame rewards that read a few entries."""
        pi, two_pi = math.pi, _TWO_PI
        qpos, qvel = self._qpos_robots.tolist(), self._qvel_robots.tolist()
        robots = [
            [x, y, (yaw + pi) % two_pi - pi, *v] for (x, y, yaw), v in zip(qpos, qvel, strict=True)
        ]
        return robots, self._ball_pos3.tolist() + self._ball_vel3.tolist()

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised since the last reset."""
        return self.world.warnings(self.data)


CORE_BACKENDS = ("auto", "c", "python", "numpy")
"""Backends of :class:`Core` (``"numpy"``: the old name of the reference, ``"python"``)."""


class Core:
    """``n_fields`` >= 1 fields of the same robots, stepped one 1/60 s frame at a time.

    Every frame runs, for every field, the loop of this module's docstring: the command
    rows go through the radio (:class:`~envs.radio_queue.RadioQueue`), the firmware,
    ``steps_per_frame`` physics steps (:class:`~envs.physics.FieldPhysics`), the vision
    (:class:`~envs.vision_batch.BatchVision`) and the host's tracker
    (:class:`~host.tracker_batch.BatchTracker`). With the noiseless vision and the ideal
    radio nothing is random and field ``i`` gives :class:`SimCore`'s episode bit for bit.

    Backends: ``"c"`` runs every field's frame in one C call (``sim_frame_batch`` in
    ``envs/csrc/frame.c``) and the radio queue and vision in C (``envs/csrc/pipeline.c``);
    ``"python"`` is the reference (:meth:`FieldPhysics.frame_python
    <envs.physics.FieldPhysics.frame_python>` per field, the NumPy radio queue, vision and
    tracker) and runs without a compiler; ``"auto"`` takes C when the frame library
    builds, else Python with a :class:`RuntimeWarning`. Both give the same run bit for bit.

    Randomness: the generator passed to the constructor (or :meth:`seed`) draws the radio
    and vision noise of every field; :meth:`reset` takes a generator per field for its
    domain randomisation. One seed and the same calls give the same run.

    Attributes:
        config: the base configuration (each field's randomised one: ``fields[i].config``).
        n_fields: K.
        fields: per field its :class:`~envs.physics.FieldPhysics` (``data``, ``world``,
            ``firmware``, ``ball``, ``config``).
        n_robots, robot_names, robot_team, robot_ids: the robots (blue first), as
            :class:`SimCore`'s.
        dt, steps_per_frame, frame_dt: the physics step, steps per frame, frame length.
        t: (K,) simulated time of each field since its reset.
        frame: (K,) frames stepped since each field's reset (warm-up excluded).
        kicked: (K,) bool, some kick hit the ball in the last :meth:`step`.
        last_touch: (K,) int32, the robot of the last frame's last touch (its last
            ball-robot contact, or the last robot that kicked without a contact), -1: none
            (what ``BallTouches.frame(...)[-1]`` of :mod:`envs.ssl_soccer_v0` gives).
        kicks: the last step's kicks, ``(field, robot, t, speed, chip)``; ``t`` is the
            start of the physics step in which the kicker fired.
        qpos, qvel: (K, nq) / (K, nv) every field's state after the last frame (read only).
        commands: (K, n, 8) int32, the command rows the firmware read last.
        backend: ``"c"`` or ``"python"``.

    Args:
        config: the configuration of every field (defaults when ``None``).
        n_fields: fields (>= 1).
        rng: the generator of the radio and vision noise (``default_rng()`` when None).
        backend: ``"auto"``, ``"c"`` or ``"python"`` (``"numpy"`` is taken as
            ``"python"``).

    Raises:
        envs._frame_native.FrameBuildError: ``backend="c"`` and the frame library cannot
            be built.
    """

    def __init__(
        self,
        config: SimConfig | None = None,
        n_fields: int = 1,
        rng: np.random.Generator | None = None,
        backend: str = "auto",
    ) -> None:
        if int(n_fields) != n_fields or n_fields < 1:
            raise ValueError(f"n_fields must be a positive integer, got {n_fields!r}")
        if backend not in CORE_BACKENDS:
            raise ValueError(f"backend must be one of {CORE_BACKENDS}, got {backend!r}")
        self.config = cfg = SimConfig() if config is None else config
        self.n_fields = k = int(n_fields)
        self._lib = lib = None
        if backend in ("auto", "c"):
            self._lib = lib = select_backend(
                backend, _frame_native.load, "C frame loop", fallback="the Python loop"
            )
        self.backend = "python" if lib is None else "c"
        world = world_for(cfg)
        self._setup_robots(cfg, world)
        n = self.n_robots
        self.commands = np.zeros((k, n, CMD_FIELDS), dtype=np.int32)
        self.qpos = np.zeros((k, self.nq))
        self.qvel = np.zeros((k, self.nv))
        self._touched = np.zeros((k, n), dtype=np.uint8)
        self._order = np.zeros((k, n), dtype=np.int32)
        self._n_touch = np.zeros(k, dtype=np.int32)
        self.last_touch = np.full(k, -1, dtype=np.int32)
        self.fields = [
            FieldPhysics(
                cfg,
                world,
                self.commands[i],
                (
                    self._touched[i],
                    self._order[i],
                    self._n_touch[i : i + 1],
                    self.last_touch[i : i + 1],
                ),
                lib is not None,
            )
            for i in range(k)
        ]
        self._ctx = np.zeros(k, dtype=np.uintp)
        for i in range(k):
            self._attach(i)
        self._rng = np.random.default_rng() if rng is None else rng
        self.t = np.zeros(k)
        self.frame = np.zeros(k, dtype=np.int64)
        self.kicked = np.zeros(k, dtype=bool)
        self.kicks: list[tuple[int, int, float, float, bool]] = []
        self._n_kicks = np.zeros(k, dtype=np.int32)
        self._all = np.arange(k)
        self._started = np.zeros(k, dtype=bool)
        self.radio_queue = RadioQueue(
            cfg.radio, k, self.robot_team, self.robot_ids, self.steps_per_frame, self.dt,
            self.commands, self.t, self._rng, lib,
        )  # fmt: skip
        self.radio = self.radio_queue.radio
        native = "c" if lib is not None else "numpy"
        self.vision = BatchVision(cfg.vision, k, n, self._rng, native)
        self.tracker = BatchTracker(
            cfg.tracker, k, self.robot_ids, self.robot_team, "auto" if lib else "numpy"
        )
        self._init_fast()

    def _setup_robots(self, cfg: SimConfig, world: World) -> None:
        self.n_robots = world.n_robots
        self.robot_names = world.robot_names
        self.robot_team = np.array([BLUE] * cfg.n_blue + [YELLOW] * cfg.n_yellow, dtype=np.int8)
        self.robot_ids = np.r_[np.arange(cfg.n_blue), np.arange(cfg.n_yellow)].astype(np.int64)
        self.dt = world.timestep_s
        self.steps_per_frame = world.steps_per_frame
        self.frame_dt = self.dt * self.steps_per_frame
        self.nq, self.nv = world.model.nq, world.model.nv
        self._ball_q, self._ball_v = world.ball_qpos_adr, world.ball_qvel_adr

    def seed(self, seed: int | None) -> None:
        """Reseed the core's noise generator in place (the radio and vision share it)."""
        self._rng.bit_generator.state = np.random.default_rng(seed).bit_generator.state

    # ------------------------------------------------------------------ fields

    def _attach(self, i: int) -> None:
        """Record field ``i``'s C context (after a build)."""
        ctx = self.fields[i].context
        self._ctx[i] = 0 if ctx is None else ctypes.addressof(ctx)

    def field_config(self, i: int) -> SimConfig:
        """Field ``i``'s configuration this episode (randomised when that is on)."""
        return self.fields[i].config

    @property
    def decoders(self) -> list[list[FrameDecoder]]:
        """Per field and team code, the decoder of corrupted frames."""
        return self.radio_queue.decoders

    @property
    def accepted(self) -> np.ndarray:
        """(K, 2) frames accepted per field and team code."""
        return self.radio_queue.accepted

    @property
    def touches(self) -> np.ndarray:
        """(K, n) bool: the robots that touched the ball in the last frame: a ball-robot
        contact at some physics step (after ``mj_step1``), or a kick that hit the ball.
        A view, overwritten by the next frame (cleared by :meth:`reset`)."""
        return self._touched.view(bool)

    @property
    def touch_order(self) -> list[list[int]]:
        """Per field, the robot rows of :attr:`touches` in order of first contact in the
        frame, then the robots that kicked without a contact, in kick order."""
        order = self._order
        return [order[i, :c].tolist() for i, c in enumerate(self._n_touch.tolist())]

    # ------------------------------------------------------------------ episodes

    def reset(
        self,
        fields: Sequence[int],
        robot_poses: np.ndarray,
        ball_pos: np.ndarray,
        ball_vel: np.ndarray | None = None,
        robot_vels: np.ndarray | None = None,
        rngs: Sequence[np.random.Generator] | None = None,
    ) -> None:
        """Start an episode on some fields (the others are untouched).

        Args:
            fields: the field indices (distinct).
            robot_poses: (m, n, 3) world ``(x, y, yaw)`` per field and robot, blue first.
            ball_pos: (m, 2) or (m, 3) ball centres.
            ball_vel: (m, 2) or (m, 3) ball velocities; zeros when None.
            robot_vels: (m, n, 3) world ``(vx, vy, omega)``; zeros when None.
            rngs: one generator per field for its domain randomisation; required when the
                config randomises.

        Each reset field runs the config's warm-up frames (robots commanded to stand
        still), as :meth:`SimCore.reset` does.
        """
        idx = np.asarray(fields, dtype=np.intp).reshape(-1)
        m = idx.size
        if m == 0:
            return
        if np.unique(idx).size != m or idx.min() < 0 or idx.max() >= self.n_fields:
            raise ValueError(f"fields must be distinct indices in 0..{self.n_fields - 1}")
        poses = np.asarray(robot_poses, dtype=np.float64).reshape(m, self.n_robots, 3)
        ball_pos = np.asarray(ball_pos, dtype=np.float64).reshape(m, -1)
        ball_vel = (
            np.zeros((m, 3)) if ball_vel is None else np.asarray(ball_vel, dtype=np.float64)
        ).reshape(m, -1)
        randomized = self.config.randomization.active
        if randomized and (rngs is None or len(rngs) != m):
            raise ValueError("this config randomises: pass one generator per field in rngs")
        for j, i in enumerate(idx.tolist()):
            f = self.fields[i]
            if randomized:
                cfg = randomized_config(self.config, rngs[j])
                if cfg is not f.built_for:
                    f.build(cfg)
                    self._attach(i)
                f.config = cfg
            f.reset(
                poses[j], ball_pos[j], ball_vel[j], None if robot_vels is None else robot_vels[j]
            )
            self.qpos[i] = f.data.qpos
            self.qvel[i] = f.data.qvel
        if randomized:
            self._randomize_pipeline(idx)
        self.radio_queue.reset(idx)
        self.vision.reset(idx)
        self.tracker.reset(idx)
        self.t[idx] = 0.0
        self.kicked[idx] = False
        sub = None if m == self.n_fields and np.array_equal(idx, self._all) else idx
        self._observe(sub)
        still = np.zeros((m, self.n_robots, CMD_FIELDS), dtype=np.int32)
        still[..., 0] = 1
        for _ in range(self.config.warmup_frames):
            self._step_frame(sub, still)
        self.frame[idx] = 0
        self._touched[idx] = 0
        self._n_touch[idx] = 0
        self.last_touch[idx] = -1
        self._started[idx] = True

    def _randomize_pipeline(self, idx: np.ndarray) -> None:
        """The selected fields' randomised vision and radio figures."""
        vis = [self.fields[i].config.vision for i in idx.tolist()]
        self.vision.set_field_params(
            idx,
            np.array([v.ball_sigma_m for v in vis]),
            np.array([v.robot_sigma_m for v in vis]),
            np.array([v.yaw_sigma_rad for v in vis]),
            np.array([v.total_delay_s for v in vis]),
        )
        latency = [self.fields[i].config.radio.latency_ms for i in idx.tolist()]
        self.radio_queue.set_latency(idx, latency)

    def place(
        self,
        field: int,
        ball: Sequence[float] | None = None,
        ball_vel: Sequence[float] = (0.0, 0.0, 0.0),
        robots: dict[int, Sequence[float]] | None = None,
    ) -> None:
        """Move things on one field between frames, as a referee's restart does: the ball to
        ``ball`` (``(x, y)`` resting or ``(x, y, z)``) with ``ball_vel``, and robot rows to
        world poses ``robots[row] = (x, y, yaw)`` at rest; then ``mj_forward`` and, when the
        ball moved, the ball model's reset. The tracker sees the change in later frames."""
        f = self.fields[int(field)]
        f.place(ball, ball_vel, robots)
        self.qpos[field] = f.data.qpos
        self.qvel[field] = f.data.qvel

    # ------------------------------------------------------------------ stepping

    def step(self, command_rows: np.ndarray) -> None:
        """Advance every field one command frame.

        Args:
            command_rows: (K, n, 8) int32 firmware command rows, one per field and robot
                (:func:`host.action.actions_to_command_rows`); ``valid`` must be 1.
        """
        rows = np.asarray(command_rows)
        if rows.shape != self.commands.shape:
            raise ValueError(
                f"expected command rows of shape {self.commands.shape}, got {rows.shape}"
            )
        if not self._all_started:
            if not self._started.all():
                raise RuntimeError(
                    f"fields {np.flatnonzero(~self._started).tolist()} were never reset"
                )
            self._all_started = True
        if self._fast is not None:
            self._fast(rows)
        else:
            self._step_frame(None, rows)
        self.frame += 1

    def _sel(self, arr: np.ndarray, fields: np.ndarray | None) -> np.ndarray:
        return arr if fields is None else arr[fields]

    def _step_frame(self, fields: np.ndarray | None, rows: np.ndarray) -> None:
        self.radio_queue.send(fields, rows)
        deliver, post = self.radio_queue.stage(fields)
        idx = self._all if fields is None else fields
        m = idx.size
        n_kicks = self._n_kicks[:m]
        if self._lib is not None:
            self._frame_c(fields, idx, deliver, post, n_kicks)
        else:
            for r, i in enumerate(idx.tolist()):
                f = self.fields[i]
                n_kicks[r] = f.frame_python(int(deliver[r]), bool(post[r]))
                self.qpos[i] = f.data.qpos
                self.qvel[i] = f.data.qvel
        t0 = self._sel(self.t, fields)
        self._record_kicks(fields, idx, n_kicks, t0)
        self.t[idx] = t0 + self.steps_per_frame * self.dt
        self._observe(fields)

    def _frame_c(self, fields, idx, deliver, post, n_kicks) -> None:
        """Every selected field's frame in one ``sim_frame_batch`` call."""
        m = idx.size
        if fields is None:  # every field: the core's own arrays, no copies
            ctx, qpos, qvel = self._ctx, self.qpos, self.qvel
        else:
            ctx = np.ascontiguousarray(self._ctx[idx])
            qpos, qvel = np.empty((m, self.nq)), np.empty((m, self.nv))
        self._lib.sim_frame_batch(
            data_address(ctx),
            m,
            data_address(np.ascontiguousarray(deliver, dtype=np.int32)),
            data_address(np.ascontiguousarray(post, dtype=np.uint8)),
            data_address(n_kicks),
            data_address(qpos),
            data_address(qvel),
        )
        if fields is not None:
            self.qpos[idx] = qpos
            self.qvel[idx] = qvel

    def _record_kicks(self, fields, idx, n_kicks, t0) -> None:
        kicked = n_kicks > 0
        if fields is None:
            self.kicked[:] = kicked
            self.kicks = []
        else:
            self.kicked[idx] = kicked
        if kicked.any():
            dt = self.dt
            for r in np.flatnonzero(kicked).tolist():
                i = int(idx[r])
                t_start = float(t0[r])
                self.kicks += [
                    (i, robot, t_start + k * dt, speed, chip)
                    for robot, k, speed, chip in self.fields[i].kick_events(int(n_kicks[r]))
                ]

    def _observe(self, fields: np.ndarray | None) -> None:
        qpos = self._sel(self.qpos, fields)
        t = self._sel(self.t, fields)
        b = self._ball_q
        self.vision.observe(
            t, qpos[:, b : b + 3], qpos[:, :b].reshape(-1, self.n_robots, 3), fields
        )
        for frame in self.vision.poll(t, fields):
            self.tracker.update(
                frame.t_capture,
                frame.present,
                frame.ball_xy,
                frame.ball_seen,
                frame.robot_xy,
                frame.robot_yaw,
                frame.robot_seen,
                fields,
            )

    # ------------------------------------------------------------------ state

    def world_state(self) -> BatchWorldArrays:
        """The host's view of every field: the tracker's estimate at each field's time."""
        return self.tracker.world_arrays(self.t)

    def true_state(self) -> BatchWorldArrays:
        """Every field's ground truth (for rewards and metrics; never for observations)."""
        k, n = self.n_fields, self.n_robots
        robots = np.empty((k, n, 6))
        b, bv = self._ball_q, self._ball_v
        robots[..., :3] = self.qpos[:, :b].reshape(k, n, 3)
        robots[..., 3:] = self.qvel[:, :bv].reshape(k, n, 3)
        robots[..., 2] = np.mod(robots[..., 2] + math.pi, _TWO_PI) - math.pi
        ball = np.concatenate((self.qpos[:, b : b + 3], self.qvel[:, bv : bv + 3]), axis=1)
        return BatchWorldArrays(
            t=self.t.copy(),
            ball=ball,
            ball_visible=np.ones(k, dtype=bool),
            robot_ids=self.robot_ids,
            robot_team=self.robot_team,
            robots=robots,
            robot_visible=np.ones((k, n), dtype=bool),
        )

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings of every field since their last reset, summed."""
        total: dict[str, int] = {}
        for f in self.fields:
            for key, value in f.warnings().items():
                total[key] = total.get(key, 0) + value
        return total

    # ------------------------------------------------------------------ one-call frame

    def _init_fast(self) -> None:
        """The frame of every field in one C call (``pl_core_step``) where it applies: the
        C backend and a radio without bit errors (a corrupted frame needs the decoder
        between the stage and the physics). The same work as :meth:`_step_frame`, in the
        same order, with the same random draws."""
        self._all_started = False
        self._fast = None
        q = self.radio_queue
        if self._lib is None or q.radio._chains:
            return
        k, n_teams = self.n_fields, len(q._teams)
        self._t_arr = np.zeros(k * n_teams)
        self._t0 = np.zeros(k)
        self._fast_out = np.zeros(2, dtype=np.int32)
        st = self._core_state = _frame_native.PipelineCore()
        st.radio = ctypes.addressof(q._queue)
        st.vision = self.vision.native_state
        st.ctx = self._ctx.ctypes.data
        st.n_fields, st.nq, st.nv, st.ball_q = k, self.nq, self.nv, self._ball_q
        st.frame_time = self.steps_per_frame * self.dt
        st.t_arr, st.t, st.t0 = (a.ctypes.data for a in (self._t_arr, self.t, self._t0))
        st.slot_out = q._slot_out.ctypes.data
        st.deliver, st.post, st.t_del, st.rare = q._stage_out
        st.n_kicks, st.kicked = self._n_kicks.ctypes.data, self.kicked.ctypes.data
        st.qpos, st.qvel = self.qpos.ctypes.data, self.qvel.ctypes.data
        st.out = self._fast_out.ctypes.data
        self._c_core_step = functools.partial(self._lib.pl_core_step, ctypes.addressof(st))
        self._transmit = functools.partial(q.radio.transmit_all, self.t, n_teams, self._t_arr)
        self._fast = self._step_fast

    def _step_fast(self, rows: np.ndarray) -> None:
        """:meth:`_step_frame` of every field: the radio's and the vision's draws, one C
        call, the kicks (when there were any) and the tracker's update."""
        if rows.dtype != np.int32 or not rows.flags.c_contiguous:
            rows = np.ascontiguousarray(rows, dtype=np.int32)
        q = self.radio_queue
        self._transmit()
        q._sends += 1
        self.vision.draw_all()
        st = self._core_state
        st.rows = data_address(rows)
        st.send_no = q._sends
        rc = self._c_core_step()
        while rc > 0:  # a ring is full (nothing done): grow it and run the frame again
            if rc & 4:
                self.vision.grow()
            for team in (0, 1):
                if rc >> team & 1:
                    q._grow(team)
            rc = self._c_core_step()
        if rc:
            raise RuntimeError(f"pl_core_step failed ({rc})")
        n_kicks, rounds = self._fast_out.tolist()
        if n_kicks or self.kicks:
            self.kicks = []
            if n_kicks:
                self._record_kicks(None, self._all, self._n_kicks, self._t0)
        tracker = self.tracker
        for frame in self.vision.round_views(rounds) if rounds else ():
            tracker.update(
                frame.t_capture,
                frame.present,
                frame.ball_xy,
                frame.ball_seen,
                frame.robot_xy,
                frame.robot_yaw,
                frame.robot_seen,
            )


def field_generators(
    core: Core, seed: int | Sequence[int], n_fields: int
) -> list[np.random.Generator]:
    """The seeding of the batched facades' ``reset(seed=...)``: field ``i``'s episode
    generator is Gymnasium's ``np_random(seed + i)`` (or ``np_random(seed[i])`` for a
    sequence), as the scalar env's ``reset(seed=seed + i)`` would make it, and the core's
    noise generator is reseeded with the first field's seed.

    Raises:
        ValueError: a sequence of the wrong length.
    """
    from gymnasium.utils import seeding

    if isinstance(seed, (list, tuple, np.ndarray)):
        seeds = [int(s) for s in seed]
    else:
        seeds = [int(seed) + i for i in range(n_fields)]
    if len(seeds) != n_fields:
        raise ValueError(f"expected {n_fields} seeds, got {len(seeds)}")
    core.seed(seeds[0])
    return [seeding.np_random(s)[0] for s in seeds]
