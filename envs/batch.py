"""The batched core: K fields of :class:`~envs.core.SimCore`'s loop, stepped together.

:class:`BatchCore` runs the loop of :mod:`envs.core` (packet, radio, firmware, physics,
vision, tracker) on ``n_fields`` independent fields with the same robots, so that the
per-frame Python cost is paid once for all of them:

* physics: each field is a :class:`~envs.core.SimCore`'s physics (its ``MjData``,
  firmware, ball model and C frame context; fields share one ``MjModel`` unless domain
  randomisation rebuilt theirs); every field's frame runs in one C call
  (``sim_frame_batch`` in ``envs/csrc/frame.c``), which also copies every field's
  ``qpos`` / ``qvel`` into two ``(K, nq)`` / ``(K, nv)`` arrays;
* commands: one ``(K, n, 8)`` int32 array of the firmware's command rows (``valid, speed,
  direction, dribble, rotate_cw, angular, power, mode``, see
  :func:`host.action.actions_to_command_rows`); every field's firmware reads its rows in
  place (:meth:`~firmware_model.firmware.Firmware.bind`);
* radio: one channel per field and team (:class:`~firmware_model.radio.BatchRadio`),
  frames in flight in a ring per channel. A frame that arrives without bit errors carries
  exactly the commands sent (the decode memo of :meth:`SimCore._stage_arrivals
  <envs.core.SimCore._stage_arrivals>`); a corrupted one is encoded, its bits flipped and
  decoded by that channel's :class:`~firmware_model.frame.FrameDecoder`, as in SimCore;
* vision and tracker: :class:`~envs.vision_batch.BatchVision` and
  :class:`~host.tracker_batch.BatchTracker`, the array forms of
  :class:`~envs.vision.VisionModel` and :class:`~host.tracker.Tracker`.

Timing and delivery follow :class:`~envs.core.SimCore` field by field: the same delivery
step rule, one firmware ``receive`` per frame, the same warm-up at reset. What differs:
the random draws (one generator for the batch, drawn array-wise, instead of per-episode
generators spawned per channel); the tracker's rows are fixed (a robot never seen is a
zero row, not visible, where SimCore's world leaves it out). With the noiseless vision and
the ideal radio nothing is random, and a field gives SimCore's episode (a test checks it).

Randomness: the generator passed to the constructor (or :meth:`seed`) draws the radio and
vision noise of every field; :meth:`reset` takes a generator per field for its domain
randomisation. One seed and the same calls give the same run.

Backends of the host-side pipeline (``backend``): with ``"c"`` the vision capture and poll
(:class:`~envs.vision_batch.BatchVision`'s C backend) and the radio queue (the frames in
flight: ``pl_radio_send`` / ``pl_radio_stage`` in ``envs/csrc/pipeline.c``) run in C; with
``"numpy"`` both run the NumPy reference implementation (``_send_numpy`` /
``_stage_numpy`` here). The random draws are NumPy's either way (the radio's in
:meth:`BatchRadio.transmit <firmware_model.radio.BatchRadio.transmit>`), and the rare
corrupted frame takes the same Python path (:meth:`BatchCore._stage_decoded`, the
channel's :class:`~firmware_model.frame.FrameDecoder`): C reports which field and team
need it. Both backends give the same run bit for bit (a test checks it). The physics is C
whatever the backend.
"""

from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Sequence

import numpy as np

from envs import _frame_native
from envs.core import SimConfig, SimCore
from envs.vision_batch import BACKENDS, BatchVision
from envs.world import World
from firmware_model._native import data_address
from firmware_model.firmware import CMD_FIELDS
from firmware_model.frame import FRAME_BITS, FrameDecoder, encode_frame
from firmware_model.radio import BatchRadio, flip_bits
from host.action import command_rows_to_commands, command_to_row
from host.tracker_batch import BatchTracker
from host.world import BLUE, YELLOW, BatchWorldArrays

__all__ = ["BatchCore", "field_generators"]

_TWO_PI = 2.0 * math.pi
_QUEUE = 4  # initial frames in flight per channel (grows when needed)


def field_generators(
    core: BatchCore, seed: int | Sequence[int], n_fields: int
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


class BatchCore:
    """``n_fields`` fields of the same robots, stepped one 1/60 s frame at a time.

    Attributes:
        config: the base configuration (each field's randomised one: ``field_config(k)``).
        n_fields: K.
        n_robots, robot_names, robot_team, robot_ids: as :class:`~envs.core.SimCore`'s.
        t: (K,) simulated time of each field since its reset.
        frame: (K,) frames stepped since each field's reset (warm-up excluded).
        kicked: (K,) bool, some kick hit the ball in the last :meth:`step`.
        kicks: the last step's kicks, ``(field, robot, t, speed, chip)``.
        qpos, qvel: (K, nq) / (K, nv) every field's state after the last frame (read only).

    Args:
        config: the configuration of every field (defaults when ``None``).
        n_fields: fields (>= 1).
        rng: the generator of the radio and vision noise (``default_rng()`` when None).
        backend: the host-side pipeline's (vision, radio queue): ``"c"``, ``"numpy"`` (the
            reference) or ``"auto"`` (C, as the frame library loads whenever a batch can
            be built).

    Raises:
        envs._frame_native.FrameBuildError: the C frame loop cannot be built (the batch
            has no Python loop).
    """

    def __init__(
        self,
        config: SimConfig | None = None,
        n_fields: int = 8,
        rng: np.random.Generator | None = None,
        backend: str = "auto",
    ) -> None:
        if int(n_fields) != n_fields or n_fields < 1:
            raise ValueError(f"n_fields must be a positive integer, got {n_fields!r}")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.config = cfg = SimConfig() if config is None else config
        self.n_fields = k = int(n_fields)
        self._lib = _frame_native.load()
        world = World(cfg.n_blue, cfg.n_yellow, cfg.robot, cfg.field, cfg.ball, cfg.physics)
        self.fields = [SimCore(cfg, backend="c", world=world) for _ in range(k)]
        f0 = self.fields[0]
        self.n_robots = n = f0.n_robots
        self.robot_names = f0.robot_names
        self.robot_team = f0.robot_team.copy()
        self.robot_ids = f0.robot_ids.copy()
        self.dt = f0.dt
        self.steps_per_frame = f0.steps_per_frame
        self.frame_dt = f0.frame_dt
        self._kdt = np.arange(self.steps_per_frame) * self.dt  # k * dt, as SimCore's t0 + k*dt
        self.nq, self.nv = f0.model.nq, f0.model.nv
        self._ball_q = world.ball_qpos_adr
        self._ball_v = world.ball_qvel_adr
        self.commands = np.zeros((k, n, CMD_FIELDS), dtype=np.int32)
        self.qpos = np.zeros((k, self.nq))
        self.qvel = np.zeros((k, self.nv))
        self._ctx = np.zeros(k, dtype=np.uintp)
        for i in range(k):
            self._attach(i)
        self._teams = [c for c in (BLUE, YELLOW) if np.any(self.robot_team == c)]
        self._team_rows = [np.flatnonzero(self.robot_team == c) for c in (BLUE, YELLOW)]
        self._team_ids = [self.robot_ids[r].tolist() for r in self._team_rows]
        n_teams = len(self._teams)
        self._rng = np.random.default_rng() if rng is None else rng
        self.radio = BatchRadio(cfg.radio, k * n_teams, self._rng)
        native = backend != "numpy"
        self.vision = BatchVision(cfg.vision, k, n, self._rng, "c" if native else "numpy")
        self.tracker = BatchTracker(cfg.tracker, k, self.robot_ids, self.robot_team)
        # frames in flight, per team: arrival time (inf: free slot), send counter, payload
        q = _QUEUE
        self._arrival = [np.full((k, q), np.inf) for _ in range(2)]
        self._order = [np.zeros((k, q), dtype=np.int64) for _ in range(2)]
        self._payload = [
            np.zeros((k, q, rows.size, CMD_FIELDS), dtype=np.int32) for rows in self._team_rows
        ]
        self._bad = [np.zeros((k, q), dtype=bool) for _ in range(2)]
        self._bad_bytes: list[dict[tuple[int, int], bytes]] = [{}, {}]
        self._sequence = np.zeros((k, 2), dtype=np.int64)
        self._sends = 0
        self.decoders = [[FrameDecoder(), FrameDecoder()] for _ in range(k)]
        self.accepted = np.zeros((k, 2), dtype=np.int64)
        self.t = np.zeros(k)
        self.frame = np.zeros(k, dtype=np.int64)
        self.kicked = np.zeros(k, dtype=bool)
        self.kicks: list[tuple[int, int, float, float, bool]] = []
        self._n_kicks = np.zeros(k, dtype=np.int32)
        self._all = np.arange(k)
        self._started = np.zeros(k, dtype=bool)
        self._queue: _frame_native.PipelineRadio | None = None
        if native:
            self._init_queue()

    def seed(self, seed: int | None) -> None:
        """Reseed the batch's noise generator in place (the radio and vision share it)."""
        self._rng.bit_generator.state = np.random.default_rng(seed).bit_generator.state

    # ------------------------------------------------------------------ fields

    def _attach(self, i: int) -> None:
        """Bind field ``i``'s firmware to its command rows and record its C context."""
        f = self.fields[i]
        f.firmware.bind(command=self.commands[i])
        f._context.fw_p, f._context.fw_b = f.firmware.native_structs
        self._ctx[i] = ctypes.addressof(f._context)

    def field_config(self, i: int) -> SimConfig:
        """Field ``i``'s configuration this episode (randomised when that is on)."""
        return self.fields[i].config

    def _channels(self, fields: np.ndarray) -> np.ndarray:
        n_teams = len(self._teams)
        return (fields[:, None] * n_teams + np.arange(n_teams)[None, :]).ravel()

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
        still), as :meth:`SimCore.reset <envs.core.SimCore.reset>`.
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
                cfg = f._randomized(rngs[j])
                if cfg is not f._built_for:
                    f._build(cfg)
                    self._attach(i)
                f.config = cfg
            f._reset_physics(
                poses[j], ball_pos[j], ball_vel[j], None if robot_vels is None else robot_vels[j]
            )
            self.qpos[i] = f.data.qpos
            self.qvel[i] = f.data.qvel
        if randomized:
            vis = [self.fields[i].config.vision for i in idx.tolist()]
            self.vision.set_field_params(
                idx,
                np.array([v.ball_sigma_m for v in vis]),
                np.array([v.robot_sigma_m for v in vis]),
                np.array([v.yaw_sigma_rad for v in vis]),
                np.array([v.total_delay_s for v in vis]),
            )
            latency = [self.fields[i].config.radio.latency_ms for i in idx.tolist()]
            chans = self._channels(idx)
            self.radio.set_latency(chans, np.repeat(latency, len(self._teams)))
        self.radio.reset(self._channels(idx))
        for team in self._teams:
            self._arrival[team][idx] = np.inf
            self._bad[team][idx] = False
            bad = self._bad_bytes[team]
            for key in [key for key in bad if key[0] in set(idx.tolist())]:
                del bad[key]
        self._sequence[idx] = 0
        self.accepted[idx] = 0
        for i in idx.tolist():
            self.decoders[i] = [FrameDecoder(), FrameDecoder()]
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
        self._started[idx] = True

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
        if not self._started.all():
            raise RuntimeError(f"fields {np.flatnonzero(~self._started).tolist()} were never reset")
        self._step_frame(None, rows)
        self.frame += 1

    def _sel(self, arr: np.ndarray, fields: np.ndarray | None) -> np.ndarray:
        return arr if fields is None else arr[fields]

    def _send(self, fields: np.ndarray | None, rows: np.ndarray) -> None:
        """Each selected field's team frames onto their channels."""
        if self._queue is None:
            self._send_numpy(fields, rows)
            return
        n_teams = len(self._teams)
        if fields is None:
            m, f_adr = self.n_fields, None
            t0, chans = self.t, None  # channels None: all, in order, as _channels(_all)
        else:
            f = np.ascontiguousarray(fields, dtype=np.int64)
            m, f_adr = f.size, f.ctypes.data
            t0, chans = self.t[f], self._channels(f)
        t_send = t0 if n_teams == 1 else np.repeat(t0, n_teams)
        _, t_arr, flips = self.radio.transmit(t_send, FRAME_BITS, chans)
        self._sends += 1
        data = rows
        if data.dtype != np.int32 or not data.flags.c_contiguous:
            data = np.ascontiguousarray(data, dtype=np.int32)
        if data.shape != (m, self.n_robots, CMD_FIELDS):
            raise ValueError(f"expected command rows ({m}, {self.n_robots}, 8), got {data.shape}")
        t_arr = np.ascontiguousarray(t_arr, dtype=np.float64)
        args = (m, f_adr, data_address(t_arr), data_address(data), self._sends, self._slot_adr)
        rc = self._c_send(*args)
        if rc > 0:  # a ring is full: grow it, as the reference does, and send again
            for team in (0, 1):
                if rc >> team & 1:
                    self._grow(team)
            rc = self._c_send(*args)
        if rc:
            raise IndexError(f"fields out of range for {self.n_fields} fields: {fields}")
        if flips:
            self._send_corrupted(self._all if fields is None else f, rows, flips)

    def _send_corrupted(
        self, idx: np.ndarray, rows: np.ndarray, flips: dict[int, np.ndarray]
    ) -> None:
        """The rare path of :meth:`_send` (after the C send): each corrupted frame encoded,
        its bits flipped, its slot marked for :meth:`_stage_decoded`."""
        n_teams = len(self._teams)
        slots = self._slot_out
        for sel, positions in flips.items():
            r, j = divmod(sel, n_teams)
            s = int(slots[r, j])
            if s < 0:
                continue
            team = self._teams[j]
            i = int(idx[r])
            cmds = command_rows_to_commands(rows[r][self._team_rows[team]], self._team_ids[team])
            frame = encode_frame(
                cmds,
                sequence=(int(self._sequence[i, team]) - 1) & 0xFFFF,  # C advanced it
                timestamp_ms=int(float(self.t[i]) * 1000.0) & 0xFFFFFFFF,
                team=team,
            )
            self._bad[team][i, s] = True
            self._bad_bytes[team][(i, s)] = flip_bits(frame, positions)

    def _send_numpy(self, fields: np.ndarray | None, rows: np.ndarray) -> None:
        """:meth:`_send` in NumPy (the reference)."""
        idx = self._all if fields is None else fields
        t0 = self._sel(self.t, fields)
        n_teams = len(self._teams)
        chans = self._channels(idx)
        lost, t_arr, flips = self.radio.transmit(np.repeat(t0, n_teams), FRAME_BITS, chans)
        t_arr = t_arr.reshape(-1, n_teams)
        self._sends += 1
        for j, team in enumerate(self._teams):
            arrival = self._arrival[team]
            ok = np.flatnonzero(~np.isinf(t_arr[:, j]))
            if ok.size:
                f_ok = idx[ok]
                free = np.isinf(arrival[f_ok])
                if not free.any(axis=1).all():
                    self._grow(team)
                    arrival = self._arrival[team]
                    free = np.isinf(arrival[f_ok])
                slot = free.argmax(axis=1)
                arrival[f_ok, slot] = t_arr[ok, j]
                self._order[team][f_ok, slot] = self._sends
                self._payload[team][f_ok, slot] = rows[ok][:, self._team_rows[team]]
                self._bad[team][f_ok, slot] = False
                for sel_j in [s for s in flips if s % n_teams == j]:
                    r = sel_j // n_teams
                    if r not in set(ok.tolist()):
                        continue
                    i = int(idx[r])
                    s = int(slot[ok.tolist().index(r)])
                    cmds = command_rows_to_commands(
                        rows[r][self._team_rows[team]], self._team_ids[team]
                    )
                    frame = encode_frame(
                        cmds,
                        sequence=int(self._sequence[i, team]),
                        timestamp_ms=int(float(self.t[i]) * 1000.0) & 0xFFFFFFFF,
                        team=team,
                    )
                    self._bad[team][i, s] = True
                    self._bad_bytes[team][(i, s)] = flip_bits(frame, flips[sel_j])
            self._sequence[idx, team] = (self._sequence[idx, team] + 1) & 0xFFFF

    def _grow(self, team: int) -> None:
        q = self._arrival[team].shape[1]
        k = self.n_fields
        self._arrival[team] = np.concatenate([self._arrival[team], np.full((k, q), np.inf)], 1)
        self._order[team] = np.concatenate([self._order[team], np.zeros((k, q), np.int64)], 1)
        self._bad[team] = np.concatenate([self._bad[team], np.zeros((k, q), bool)], 1)
        p = self._payload[team]
        self._payload[team] = np.concatenate([p, np.zeros_like(p)], 1)
        if self._queue is not None:
            self._bind_queue()

    def _init_queue(self) -> None:
        """The C radio queue's state struct, its fixed output buffers and bound calls."""
        k = self.n_fields
        if self.n_robots > _frame_native.PL_MAX_ROBOTS:
            raise ValueError(f"at most {_frame_native.PL_MAX_ROBOTS} robots per field")
        q = self._queue = _frame_native.PipelineRadio()
        q.n_fields, q.n_robots = k, self.n_robots
        q.n_teams = len(self._teams)
        q.steps = self.steps_per_frame
        for j, team in enumerate(self._teams):
            q.teams[j] = team
        for team, rows in enumerate(self._team_rows):
            q.n_rows[team] = rows.size
            for i, row in enumerate(rows.tolist()):
                q.rows[team][i] = row
        q.steps_dt = self.steps_per_frame * self.dt
        q.kdt = self._kdt.ctypes.data
        q.sequence = self._sequence.ctypes.data
        q.accepted = self.accepted.ctypes.data
        q.commands = self.commands.ctypes.data
        self._bind_queue()
        self._slot_out = np.zeros((k, max(1, q.n_teams)), dtype=np.int32)
        self._deliver = np.zeros(k, dtype=np.int32)
        self._post = np.zeros(k, dtype=np.uint8)
        self._t_del = np.zeros(k)
        self._rare = np.zeros((2 * k, 2), dtype=np.int32)
        self._slot_adr = self._slot_out.ctypes.data
        addr = ctypes.addressof(q)
        lib = self._lib
        self._c_send = functools.partial(lib.pl_radio_send, addr)
        self._c_stage = functools.partial(lib.pl_radio_stage, addr, k, None)  # all fields
        self._c_stage_sub = functools.partial(lib.pl_radio_stage, addr)
        self._stage_out = (
            self._deliver.ctypes.data,
            self._post.ctypes.data,
            self._t_del.ctypes.data,
            self._rare.ctypes.data,
        )

    def _bind_queue(self) -> None:
        """Point the C radio queue at the (new) rings."""
        q = self._queue
        for team in (0, 1):
            q.q[team] = self._arrival[team].shape[1]
            q.arrival[team] = self._arrival[team].ctypes.data
            q.order[team] = self._order[team].ctypes.data
            q.payload[team] = self._payload[team].ctypes.data
            q.bad[team] = self._bad[team].ctypes.data

    def _stage(self, fields: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """Stage the commands that reach each selected field this frame into its command
        rows; returns the delivery step (-1: after the frame) and the post-frame flag (the
        C backend's arrays are overwritten by the next call)."""
        if self._queue is None:
            return self._stage_numpy(fields)
        if fields is None:
            m = self.n_fields
            n_rare = self._c_stage(data_address(self.t), *self._stage_out)
        else:
            f = np.ascontiguousarray(fields, dtype=np.int64)
            m = f.size
            n_rare = self._c_stage_sub(m, f.ctypes.data, data_address(self.t), *self._stage_out)
        if n_rare < 0:
            raise IndexError(f"fields out of range for {self.n_fields} fields: {fields}")
        if n_rare:  # corrupted frames among the arrivals: SimCore's decode, in Python
            t_del = self._t_del
            for r, team in self._rare[:n_rare].tolist():
                i = r if fields is None else int(f[r])
                arrived = self._arrival[team][i] <= t_del[r]
                self._stage_decoded(i, team, arrived, self.commands[i])
                self._arrival[team][i, arrived] = np.inf
        if fields is None:
            return self._deliver, self._post
        return self._deliver[:m], self._post[:m]

    def _stage_numpy(self, fields: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_stage` in NumPy (the reference)."""
        idx = self._all if fields is None else fields
        m = idx.size
        t0 = self._sel(self.t, fields)
        t_next = np.full(m, np.inf)
        for team in self._teams:
            np.minimum(t_next, self._arrival[team][idx].min(axis=1), out=t_next)
        t_k = t0[:, None] + self._kdt[None, :]
        ok = t_next[:, None] <= t_k
        has = ok.any(axis=1)
        step = ok.argmax(axis=1)
        deliver = np.where(has, step, -1).astype(np.int32)
        t_end = t0 + self.steps_per_frame * self.dt
        t_del = np.where(has, t_k[np.arange(m), step], t_end)
        staged = np.zeros((m, self.n_robots, CMD_FIELDS), dtype=np.int32)
        for team in self._teams:
            arrival = self._arrival[team][idx]
            arrived = arrival <= t_del[:, None]
            got = arrived.any(axis=1)
            if not got.any():
                continue
            rows = self._team_rows[team]
            bad = self._bad[team][idx] & arrived
            rare = bad.any(axis=1)
            clean = got & ~rare
            if clean.any():
                latest = np.where(arrived, arrival, -np.inf).max(axis=1)
                cand = arrived & (arrival == latest[:, None])
                slot = np.where(cand, self._order[team][idx], -1).argmax(axis=1)
                c = np.flatnonzero(clean)
                staged[c[:, None], rows[None, :]] = self._payload[team][idx[c], slot[c]]
                self.accepted[idx[c], team] += arrived[c].sum(axis=1)
            for r in np.flatnonzero(rare).tolist():
                self._stage_decoded(int(idx[r]), team, arrived[r], staged[r])
            self._arrival[team][idx[got]] = np.where(
                arrived[got], np.inf, self._arrival[team][idx[got]]
            )
        if fields is None:
            self.commands[...] = staged
        else:
            self.commands[idx] = staged
        return deliver, (deliver < 0).astype(np.uint8)

    def _stage_decoded(self, i: int, team: int, arrived: np.ndarray, staged: np.ndarray) -> None:
        """SimCore's per-frame decode for one field's channel with a corrupted frame among
        the arrivals: every arrival in arrival order (ties: send order)."""
        slots = np.flatnonzero(arrived)
        order = np.lexsort((self._order[team][i, slots], self._arrival[team][i, slots]))
        rows = self._team_rows[team]
        ids = self._team_ids[team]
        decoder = self.decoders[i][team]
        for s in slots[order].tolist():
            if not self._bad[team][i, s]:
                decoder.accepted += 1
                self.accepted[i, team] += 1
                staged[rows] = self._payload[team][i, s]
                continue
            self._bad[team][i, s] = False
            decoded = decoder.decode(self._bad_bytes[team].pop((i, s)))
            if decoded is None:
                continue
            for r, rid in zip(rows.tolist(), ids, strict=True):
                cmd = decoded.command_for(rid)
                if cmd is not None:
                    staged[r] = command_to_row(cmd)

    def _step_frame(self, fields: np.ndarray | None, rows: np.ndarray) -> None:
        self._send(fields, rows)
        deliver, post = self._stage(fields)
        idx = self._all if fields is None else fields
        m = idx.size
        n_kicks = self._n_kicks[:m]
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
        t0 = self._sel(self.t, fields)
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
                buf = self.fields[i]._kick_buffer
                t_start = float(t0[r])
                self.kicks += [
                    (i, e.robot, t_start + e.step * dt, e.speed, bool(e.chip))
                    for e in buf[: int(n_kicks[r])]
                ]
        t_new = t0 + self.steps_per_frame * self.dt
        if fields is None:
            self.t = t_new
        else:
            self.t[idx] = t_new
        self._observe(fields)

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
        import mujoco

        f = self.fields[int(field)]
        for row, pose in (robots or {}).items():
            f.world.set_robot(f.data, int(row), [float(v) for v in pose])
        if ball is not None:
            pos = [float(v) for v in ball] + [self.config.ball.radius_m] * (3 - len(ball))
            vel = [float(v) for v in ball_vel] + [0.0] * (3 - len(ball_vel))
            if len(pos) != 3 or len(vel) != 3 or not all(map(math.isfinite, pos + vel)):
                raise ValueError(
                    f"ball and ball_vel must be 2 or 3 finite values, got {pos}, {vel}"
                )
            f.world.set_ball(f.data, pos, vel)
        mujoco.mj_forward(f.model, f.data)
        if ball is not None:
            f.ball.reset(f.data)
        self.qpos[field] = f.data.qpos
        self.qvel[field] = f.data.qvel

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
