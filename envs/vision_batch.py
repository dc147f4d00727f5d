"""Simulated SSL-Vision for K >= 1 fields at once: the one vision model of the simulator.

:class:`BatchVision` models K independent cameras, one per field, each watching the same
number ``n`` of robots. Every frame it takes, per selected field, the true ball centre and
the true robot poses and puts a detection in flight; :meth:`BatchVision.poll` hands back what
has reached the host. The per-frame path is a handful of NumPy operations over all selected
fields: no Python loop over fields or robots.

What is modelled (see ``envs/vision.py``):
Gaussian noise on ball and robot positions and on robot yaw (yaw wrapped to [-pi, pi)), the
projection of a ball in the air onto the plane of a resting ball's centre, independent ball
and robot misses, a delay from capture to arrival, and the 60 Hz frame cadence
(:meth:`BatchVision.due`).

Parameters per field (domain randomisation per episode, :meth:`BatchVision.set_field_params`):
the ball, robot position and yaw noise sigmas and the total delay (capture to arrival). The
rest is shared, from the one :class:`~envs.vision.VisionConfig`: camera position and height,
ball plane height, miss probabilities, frame rate, processing delay, camera id. The
defaults of the per-field parameters are the config's.

Randomness. One generator serves all fields. Each :meth:`BatchVision.observe` over ``m``
selected fields draws, in this order:

1. ``rng.standard_normal((m, n + 1, 3))``: row 0 is the ball (columns 0, 1 scaled by the
   field's ball sigma; column 2 unused), rows 1..n the robots (x, y scaled by the robot
   sigma, column 2 by the yaw sigma). Skipped when every sigma of every field is zero.
2. ``rng.random(m)``: the ball misses (missed where the draw is below
   ``ball_miss_probability``). Skipped when that probability is zero.
3. ``rng.random((m, n))``: the robot misses. Skipped when ``robot_miss_probability`` is zero.

The draws of one field therefore depend on which other fields are observed with it.

Frames in flight live in a fixed-capacity ring buffer per field, sized from the largest
delay; it grows (keeping its contents and their order) when a larger delay is set or when a
field has more frames in flight than it holds. Frames leave a field first in, first out:
after a delay change, a later frame with a shorter delay waits
for the earlier ones.

Missed detections carry NaN values (and ``False`` in the ``*_seen`` masks), so no true value
leaks out of a missed frame.

Backends. ``backend="c"`` runs the capture (noise on the truth, yaw wrap, ball projection,
misses, the ring write) and the poll in C (``envs/csrc/pipeline.c``, compiled into the frame
library by :mod:`envs._frame_native`); ``"numpy"`` is the reference implementation in
NumPy; ``"auto"`` (the default) takes C when the library loads and NumPy otherwise, with a
:class:`RuntimeWarning`. The random numbers are NumPy's in both (the C backend draws them
into buffers with ``out=``, the same stream), and the C code repeats the NumPy arithmetic
operation by operation (no fused multiply-adds; the yaw's mod is NumPy's), so the two give
the same frames bit for bit (a test checks it). The C backend reuses its output: the
arrays of the :class:`VisionFrames` a :meth:`BatchVision.poll` returns are overwritten by
the next poll (use :meth:`VisionFrames.copy` to keep one).

Not modelled: several cameras, field-of-view edges, occlusion, false
ball blobs, timing jitter, misidentified robots. There is no "no ball on the field" input: a
ball is always passed to :meth:`BatchVision.observe` (use the miss mask to hide it).
"""

from __future__ import annotations

import ctypes
import functools
import math
from dataclasses import dataclass
from dataclasses import fields as dataclass_fields

import numpy as np

from envs import _frame_native
from envs.vision import VisionConfig
from firmware_model.native import data_address, select_backend

__all__ = ["BACKENDS", "BatchVision", "VisionFrames"]

BACKENDS = ("auto", "c", "numpy")

_TIME_EPS = 1e-9  # the same tolerance as envs.vision (due and poll)
_TWO_PI = 2.0 * math.pi
_F64 = 8  # bytes per float64
_INT32_MIN = -(2**31)  # pl_vision_poll's code for a field index out of range
_address = data_address  # the address of an array's first element, the cheap way


@dataclass(frozen=True, eq=False)
class VisionFrames:
    """One round of :meth:`BatchVision.poll`: the j-th arrived frame of each selected field.

    Rows are the selected fields, in the order of ``fields``. A row without a j-th frame
    (``present`` False) holds NaN times and values, ``False`` masks and frame number -1.

    Attributes:
        t_capture: (m,) capture times in s.
        t_sent: (m,) times the frames left the vision processor:
            ``t_capture + min(processing_delay_s, total delay of the field)``.
        t_received: (m,) arrival times at the host, ``t_capture + total delay``.
        present: (m,) bool, whether the field has a j-th frame in this poll.
        ball_xy: (m, 2) detected ball positions in m (projected when in the air, noisy); NaN
            where not seen.
        ball_seen: (m,) bool, the ball was detected.
        robot_xy: (m, n, 2) detected robot positions in m; NaN where not seen.
        robot_yaw: (m, n) detected robot headings in rad, in [-pi, pi); NaN where not seen.
        robot_seen: (m, n) bool, the robot was detected.
        frame_number: (m,) int64 per-field frame counter of the frame (from 0 after reset).

    The arrays are valid until the next :meth:`BatchVision.poll`: the C backend writes the
    next poll's frames into them (:meth:`copy` keeps one).
    """

    t_capture: np.ndarray
    t_sent: np.ndarray
    t_received: np.ndarray
    present: np.ndarray
    ball_xy: np.ndarray
    ball_seen: np.ndarray
    robot_xy: np.ndarray
    robot_yaw: np.ndarray
    robot_seen: np.ndarray
    frame_number: np.ndarray

    def copy(self) -> VisionFrames:
        """A copy that owns its arrays (the poll's are overwritten by the next poll)."""
        return VisionFrames(**{f.name: getattr(self, f.name).copy() for f in _FIELDS})


_FIELDS = dataclass_fields(VisionFrames)


class BatchVision:
    """Simulated SSL-Vision cameras for ``n_fields`` fields of ``n_robots`` robots each.

    Every method takes an optional ``fields``: a one-dimensional integer array of distinct
    field indices to act on (None: all fields). Per-field inputs then have a leading axis of
    ``len(fields)`` (``n_fields`` for None); scalars are broadcast where noted.

    Attributes:
        config: the shared parameters (and the defaults of the per-field ones).
        n_fields: K.
        n_robots: n.
        backend: ``"c"`` or ``"numpy"``, the backend in use.
    """

    def __init__(
        self,
        config: VisionConfig,
        n_fields: int,
        n_robots: int,
        rng: np.random.Generator,
        backend: str = "auto",
    ) -> None:
        """Create the cameras.

        Args:
            config: shared parameters; its sigmas and total delay are every field's defaults.
            n_fields: number of fields K (>= 1).
            n_robots: robots per field n (>= 0).
            rng: the only source of randomness (shared by all fields).
            backend: ``"c"``, ``"numpy"`` or ``"auto"`` (C if the frame library loads, else
                NumPy with a :class:`RuntimeWarning`).

        Raises:
            envs._frame_native.FrameBuildError: ``backend="c"`` and the library cannot be
                built.
        """
        if not isinstance(rng, np.random.Generator):
            raise TypeError("rng must be a numpy.random.Generator")
        if int(n_fields) < 1:
            raise ValueError("n_fields must be >= 1")
        if int(n_robots) < 0:
            raise ValueError("n_robots must be >= 0")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.config = config
        self.n_fields = k = int(n_fields)
        self.n_robots = n = int(n_robots)
        self._rng = rng
        self._all = np.arange(k, dtype=np.int64)
        self._period = config.frame_period_s
        self._cam = np.asarray(config.camera_xy_m, dtype=np.float64)
        self._h0 = config.ball_plane_height_m
        self._cam_h = config.camera_height_m
        self._plane_depth = config.camera_height_m - config.ball_plane_height_m
        self._p_ball = config.ball_miss_probability
        self._p_robot = config.robot_miss_probability
        self.backend = self._select_backend(backend)
        self._state: _frame_native.PipelineVision | None = None
        self._c_observe = self._c_poll = None

        # per-field parameters
        self._ball_sigma = np.full(k, config.ball_sigma_m)
        self._robot_sigma = np.full(k, config.robot_sigma_m)
        self._yaw_sigma = np.full(k, config.yaw_sigma_rad)
        self._delay = np.full(k, config.total_delay_s)
        self._sent_delay = np.minimum(config.processing_delay_s, self._delay)
        self._scale = np.zeros((k, n + 1, 3))  # noise scale, laid out as the noise draw
        self._noisy = False
        self._update_scale()

        # per-field state
        self._head = np.zeros(k, dtype=np.int64)  # ring slot of the oldest frame in flight
        self._count = np.zeros(k, dtype=np.int64)  # frames in flight
        self._frame_number = np.zeros(k, dtype=np.int64)  # the next frame's number
        self._last_capture = np.full(k, np.nan)  # NaN: no frame since reset

        # the ring buffer: (K, C, ...) per frame slot
        self._cap = 0
        self._times = np.empty((k, 0, 3))  # t_capture, t_sent, t_received
        self._fnum = np.empty((k, 0), dtype=np.int64)
        self._meas = np.empty((k, 0, n + 1, 3))  # row 0: ball (x, y, 0); rows 1..n: robots
        self._seen = np.empty((k, 0, n + 1), dtype=bool)
        if self.backend == "c":
            self._init_native()
        self._grow(self._capacity_for(float(self._delay.max())))

    def _select_backend(self, backend: str) -> str:
        if backend == "numpy":
            return "numpy"
        self._lib = select_backend(backend, _frame_native.load, "vision C kernel", stacklevel=3)
        return "numpy" if self._lib is None else "c"

    # ------------------------------------------------------------------ parameters

    def set_field_params(
        self,
        fields: np.ndarray | None = None,
        ball_sigma_m: np.ndarray | float | None = None,
        robot_sigma_m: np.ndarray | float | None = None,
        yaw_sigma_rad: np.ndarray | float | None = None,
        total_delay_s: np.ndarray | float | None = None,
    ) -> None:
        """Override per-field parameters (None leaves a parameter as it is).

        Args:
            fields: the fields to change (None: all).
            ball_sigma_m: (m,) or scalar, ball position noise per axis in m.
            robot_sigma_m: (m,) or scalar, robot position noise per axis in m.
            yaw_sigma_rad: (m,) or scalar, robot yaw noise in rad.
            total_delay_s: (m,) or scalar, capture to arrival at the host in s. Frames
                already in flight keep their arrival times.

        Raises:
            ValueError: a value is negative or not finite, or has the wrong length (the
                message names the parameter). Nothing is changed then.
        """
        f = self._select(fields)
        m = f.shape[0]
        values = {}
        for name, value in (
            ("ball_sigma_m", ball_sigma_m),
            ("robot_sigma_m", robot_sigma_m),
            ("yaw_sigma_rad", yaw_sigma_rad),
            ("total_delay_s", total_delay_s),
        ):
            if value is None:
                continue
            arr = np.asarray(value, dtype=np.float64)
            if arr.ndim == 0:
                arr = np.full(m, float(arr))
            if arr.shape != (m,):
                raise ValueError(f"{name} must be a scalar or have shape ({m},), not {arr.shape}")
            if not np.isfinite(arr).all():
                raise ValueError(f"{name} must be finite")
            if (arr < 0.0).any():
                raise ValueError(f"{name} must be >= 0")
            values[name] = arr
        if "ball_sigma_m" in values:
            self._ball_sigma[f] = values["ball_sigma_m"]
        if "robot_sigma_m" in values:
            self._robot_sigma[f] = values["robot_sigma_m"]
        if "yaw_sigma_rad" in values:
            self._yaw_sigma[f] = values["yaw_sigma_rad"]
        if "total_delay_s" in values:
            self._delay[f] = values["total_delay_s"]
            self._sent_delay[f] = np.minimum(self.config.processing_delay_s, self._delay[f])
            need = self._capacity_for(float(self._delay.max()))
            if need > self._cap:
                self._grow(need)
        self._update_scale()

    def field_params(self) -> dict[str, np.ndarray]:
        """Copies of the per-field parameters, (K,) each, keyed as in set_field_params."""
        return {
            "ball_sigma_m": self._ball_sigma.copy(),
            "robot_sigma_m": self._robot_sigma.copy(),
            "yaw_sigma_rad": self._yaw_sigma.copy(),
            "total_delay_s": self._delay.copy(),
        }

    # ------------------------------------------------------------------ state

    def reset(self, fields: np.ndarray | None = None) -> None:
        """Drop the frames in flight of ``fields`` and restart their frame counters and
        cadence (parameters and the generator are kept)."""
        f = self._select(fields)
        self._head[f] = 0
        self._count[f] = 0
        self._frame_number[f] = 0
        self._last_capture[f] = np.nan

    @property
    def pending(self) -> np.ndarray:
        """(K,) frames captured but not yet delivered, per field."""
        return self._count.copy()

    @property
    def frame_number(self) -> np.ndarray:
        """(K,) frames captured since reset (the next frame's number), per field."""
        return self._frame_number.copy()

    @property
    def capacity(self) -> int:
        """Frames in flight the ring buffer holds per field (grows on demand)."""
        return self._cap

    def due(self, t: np.ndarray | float, fields: np.ndarray | None = None) -> np.ndarray:
        """(m,) bool: whether a camera frame is due at ``t`` (one frame period since the
        field's last capture, or none since reset)."""
        f = self._select(fields)
        last = self._last_capture[f]
        # NaN (never captured) compares False, so the negation makes it due
        return ~(np.asarray(t, dtype=np.float64) < last + self._period - _TIME_EPS)

    # ------------------------------------------------------------------ frames

    def observe(
        self,
        t: np.ndarray | float,
        ball_pos: np.ndarray,
        robot_pose: np.ndarray,
        fields: np.ndarray | None = None,
    ) -> None:
        """Capture one frame per selected field and put it in flight.

        Args:
            t: (m,) capture times in s (or a scalar for all).
            ball_pos: (m, 3) true ball centres in m ((m, 2): on the ground).
            robot_pose: (m, n, 3) true robot poses (x, y, yaw) in m and rad.
            fields: the fields observed (None: all).
        """
        if self._c_observe is not None:
            self._observe_c(t, ball_pos, robot_pose, fields)
            return
        f = self._select(fields)
        m = f.shape[0]
        if m == 0:
            return
        n = self.n_robots
        t = np.asarray(t, dtype=np.float64)
        if t.ndim == 0:
            t = np.full(m, float(t))
        ball = np.asarray(ball_pos, dtype=np.float64)
        pose = np.asarray(robot_pose, dtype=np.float64)
        self._check_inputs(m, t, ball, pose)
        all_fields = fields is None

        # the ball: a ball above the plane is projected along the camera ray onto it
        bxy = ball[:, :2]
        if ball.shape[1] > 2:
            z = ball[:, 2]
            air = z > self._h0
            if air.any():
                cam = self._cam
                scale = self._plane_depth / (self._cam_h - z[:, None])
                bxy = np.where(air[:, None], cam + (bxy - cam) * scale, bxy)
        rng = self._rng
        if self._noisy:
            # the scaled noise plus the truth (float addition commutes: truth + noise * sigma)
            meas = rng.standard_normal((m, n + 1, 3))
            meas *= self._scale if all_fields else self._scale[f]
            meas[:, 1:] += pose
            meas[:, 0, :2] += bxy
        else:
            meas = np.empty((m, n + 1, 3))
            meas[:, 1:] = pose
            meas[:, 0, :2] = bxy
            meas[:, 0, 2] = 0.0
        # yaw to [-pi, pi) as (yaw + pi) mod 2 pi - pi; the mod is skipped where it would
        # change nothing (every yaw already in range), the common case
        yaw = meas[:, 1:, 2] + math.pi
        if n and not (yaw.min() >= 0.0 and yaw.max() < _TWO_PI):
            np.mod(yaw, _TWO_PI, out=yaw)
        yaw -= math.pi
        meas[:, 1:, 2] = yaw

        seen = np.ones((m, n + 1), dtype=bool)
        if self._p_ball > 0.0:
            ball_seen = rng.random(m) >= self._p_ball
            seen[:, 0] = ball_seen
        if self._p_robot > 0.0 and n > 0:
            seen[:, 1:] = rng.random((m, n)) >= self._p_robot
            meas[~seen] = np.nan
        elif self._p_ball > 0.0:
            meas[:, 0, :2][~ball_seen] = np.nan

        count = self._count[f]
        if count.max() >= self._cap:  # more in flight than the ring holds: make room
            self._grow(2 * self._cap)
        head = self._head[f]
        slot = head + count
        slot %= self._cap
        times = np.empty((m, 3))
        times[:, 0] = t
        if all_fields:
            times[:, 1] = t + self._sent_delay
            times[:, 2] = t + self._delay
            self._count += 1
            fnum = self._frame_number.copy()
            self._frame_number += 1
            self._last_capture[:] = t
        else:
            times[:, 1] = t + self._sent_delay[f]
            times[:, 2] = t + self._delay[f]
            self._count[f] = count + 1
            fnum = self._frame_number[f]
            self._frame_number[f] = fnum + 1
            self._last_capture[f] = t
        self._times[f, slot] = times
        self._fnum[f, slot] = fnum
        self._meas[f, slot] = meas
        self._seen[f, slot] = seen

    def poll(
        self, t_now: np.ndarray | float, fields: np.ndarray | None = None
    ) -> list[VisionFrames]:
        """Frames of ``fields`` that have reached the host by ``t_now`` (arrival <= t_now,
        with the scalar model's 1e-9 s tolerance), removed from flight.

        Returns:
            Rounds, oldest first: round j holds each field's j-th arrived frame (``present``
            marks the fields that have one). Empty when nothing arrived. With a constant
            delay and one capture per poll, at most one round. The arrays are valid until
            the next poll (the C backend overwrites them then).
        """
        if self._c_poll is not None:
            return self._poll_c(t_now, fields)
        f = self._select(fields)
        m = f.shape[0]
        if m == 0:
            return []
        limit = np.asarray(t_now, dtype=np.float64) + _TIME_EPS
        head = self._head[f]
        count = self._count[f]
        cap = self._cap
        rounds: list[VisionFrames] = []
        taken = np.zeros(m, dtype=np.intp)
        ready = count > 0
        pos = head
        while True:
            times = self._times[f, pos]
            ready &= times[:, 2] <= limit
            if not ready.any():
                break
            rounds.append(self._round(f, pos, times, ready))
            taken += ready
            ready = ready & (count > taken)  # a new array: the round keeps its mask
            if not ready.any():  # the steady state: one round, no second look
                break
            pos = head + taken
            pos %= cap
        if rounds:
            self._count[f] = count - taken
            head += taken
            head %= cap
            self._head[f] = head
        return rounds

    def _round(
        self, f: np.ndarray, pos: np.ndarray, times: np.ndarray, present: np.ndarray
    ) -> VisionFrames:
        """The frames in ring slots ``pos`` of fields ``f`` as one :class:`VisionFrames`;
        rows where ``present`` is False are blanked."""
        meas = self._meas[f, pos]
        seen = self._seen[f, pos]
        fnum = self._fnum[f, pos]
        if not present.all():
            absent = ~present
            times[absent] = np.nan
            meas[absent] = np.nan
            seen[absent] = False
            fnum[absent] = -1
        return VisionFrames(
            t_capture=times[:, 0],
            t_sent=times[:, 1],
            t_received=times[:, 2],
            present=present,
            ball_xy=meas[:, 0, :2],
            ball_seen=seen[:, 0],
            robot_xy=meas[:, 1:, :2],
            robot_yaw=meas[:, 1:, 2],
            robot_seen=seen[:, 1:],
            frame_number=fnum,
        )

    # ------------------------------------------------------------------ C backend

    def _observe_c(
        self,
        t: np.ndarray | float,
        ball_pos: np.ndarray,
        robot_pose: np.ndarray,
        fields: np.ndarray | None,
    ) -> None:
        """:meth:`observe` in C: the draws into the fixed buffers, then one call."""
        m, f_adr, f = self._c_selection(fields)
        if m == 0:
            return
        t = np.asarray(t, dtype=np.float64)
        if t.ndim == 0:
            self._t_fill[:m] = t
            t = self._t_fill[:m]
        ball = np.asarray(ball_pos, dtype=np.float64)
        pose = np.asarray(robot_pose, dtype=np.float64)
        self._check_inputs(m, t, ball, pose)
        # aligned, strides in whole elements, the last axis contiguous (else a copy)
        if t.strides[0] != _F64 or not t.flags.aligned:
            t = np.ascontiguousarray(t)
        bs = ball.strides
        if bs[1] != _F64 or bs[0] % _F64 or not ball.flags.aligned:
            ball = np.ascontiguousarray(ball)
            bs = ball.strides
        ps = pose.strides
        if self.n_robots and (
            ps[2] != _F64 or ps[1] % _F64 or ps[0] % _F64 or not pose.flags.aligned
        ):
            pose = np.ascontiguousarray(pose)
            ps = pose.strides
        rng = self._rng
        if m == self.n_fields:
            self.draw_all()
        else:
            if self._noisy:
                rng.standard_normal(out=self._noise[:m])
            if self._p_ball > 0.0:
                rng.random(out=self._u_ball[:m])
            if self._robot_miss:
                rng.random(out=self._u_robot[:m])
        args = (
            m,
            f_adr,
            _address(t),
            _address(ball),
            bs[0] // _F64,
            ball.shape[1],
            _address(pose) if self.n_robots else None,
            ps[0] // _F64,
            ps[1] // _F64,
        )
        rc = self._c_observe(*args)
        if rc == 1:  # more in flight than the ring holds: make room (the draws are kept)
            self._grow(2 * self._cap)
            rc = self._c_observe(*args)
        if rc:
            raise IndexError(f"fields out of range for {self.n_fields} fields: {fields}")

    def draw_all(self) -> None:
        """The C backend's draws of an :meth:`observe` of every field into its buffers
        (for a caller that runs the capture itself, ``pl_core_step``)."""
        rng = self._rng
        if self._noisy:
            rng.standard_normal(out=self._noise)
        if self._p_ball > 0.0:
            rng.random(out=self._u if self._robot_miss else self._u_ball)
        elif self._robot_miss:
            rng.random(out=self._u_robot)

    def round_views(self, rounds: int) -> list[VisionFrames]:
        """The first ``rounds`` rounds of the C backend's poll output over every field
        (views, valid until the next poll)."""
        return self._views(self.n_fields, rounds)

    def _views(self, m: int, rounds: int) -> list[VisionFrames]:
        """The first ``rounds`` round buffers' first ``m`` rows (cached views)."""
        frames = self._frames.get(m)
        if frames is None:
            frames = self._frames[m] = self._round_views(m)
        return frames[:rounds]

    @property
    def native_state(self) -> int:
        """The address of the C backend's ``pl_vision`` struct."""
        return ctypes.addressof(self._state)

    def grow(self) -> None:
        """Double the rings (a caller's capture found one full)."""
        self._grow(2 * self._cap)

    def _poll_c(self, t_now: np.ndarray | float, fields: np.ndarray | None) -> list[VisionFrames]:
        """:meth:`poll` in C: one call writes the rounds into the output buffers."""
        m, f_adr, f = self._c_selection(fields)
        if m == 0:
            return []
        if isinstance(t_now, (float, int)):
            self._t_now[0] = t_now
            t_adr, stride = self._t_now_adr, 0
        else:
            t = np.asarray(t_now, dtype=np.float64)
            if t.size == 1 and t.ndim <= 1:
                self._t_now[0] = t.reshape(())
                t_adr, stride = self._t_now_adr, 0
            elif t.shape == (m,):
                if t.strides[0] % _F64 or not t.flags.aligned:
                    t = np.ascontiguousarray(t)
                t_adr, stride = _address(t), t.strides[0] // _F64
            else:
                raise ValueError(f"t_now must be a scalar or have shape ({m},), not {t.shape}")
        rounds = self._c_poll(m, f_adr, t_adr, stride)
        if rounds == 0:
            return []
        if rounds < 0:
            if rounds == _INT32_MIN:
                raise IndexError(f"fields out of range for {self.n_fields} fields: {fields}")
            raise RuntimeError(f"{-rounds} rounds exceed the {self._cap} round buffers")
        return self._views(m, rounds)

    def _init_native(self) -> None:
        """The C state struct and the fixed buffers of the draws and the time inputs."""
        k, n = self.n_fields, self.n_robots
        st = self._state = _frame_native.PipelineVision()
        st.n_fields, st.n_robots = k, n
        self._robot_miss = self._p_robot > 0.0 and n > 0
        st.ball_miss = int(self._p_ball > 0.0)
        st.robot_miss = int(self._robot_miss)
        st.cam_x, st.cam_y = (float(v) for v in self._cam)
        st.h0, st.cam_h, st.plane_depth = self._h0, self._cam_h, self._plane_depth
        st.p_ball, st.p_robot = float(self._p_ball), float(self._p_robot)
        st.time_eps = _TIME_EPS
        self._noise = np.zeros((k, n + 1, 3))
        # the ball's and the robots' miss uniforms in one buffer: one draw fills both, the
        # same numbers as two (the generator fills arrays in order)
        self._u = np.zeros(k + k * max(n, 1))
        self._u_ball = self._u[:k]
        self._u_robot = self._u[k:].reshape(k, max(n, 1))
        self._t_fill = np.zeros(k)
        self._t_now = np.zeros(1)
        self._t_now_adr = self._t_now.ctypes.data
        self._frames: dict[int, list[VisionFrames]] = {}
        for name in (
            "scale",
            "delay",
            "sent_delay",
            "head",
            "count",
            "frame_number",
            "last_capture",
            "noise",
            "u_ball",
            "u_robot",
        ):
            setattr(st, name, getattr(self, "_" + name).ctypes.data)
        st.noisy = int(self._noisy)
        addr = ctypes.addressof(st)
        self._c_observe = functools.partial(self._lib.pl_vision_observe, addr)
        self._c_poll = functools.partial(self._lib.pl_vision_poll, addr)

    def _bind_ring(self) -> None:
        """Point the C state at the (new) ring and size the poll's round buffers to it."""
        st = self._state
        k, n, cap = self.n_fields, self.n_robots, self._cap
        st.cap = st.rounds = cap
        self._o_times = np.full((cap, k, 3), np.nan)
        self._o_meas = np.full((cap, k, n + 1, 3), np.nan)
        self._o_seen = np.zeros((cap, k, n + 1), dtype=bool)
        self._o_fnum = np.full((cap, k), -1, dtype=np.int64)
        self._o_present = np.zeros((cap, k), dtype=bool)
        for name in ("times", "fnum", "meas", "seen"):
            setattr(st, name, getattr(self, "_" + name).ctypes.data)
        for name in ("times", "meas", "seen", "fnum", "present"):
            setattr(st, "o_" + name, getattr(self, "_o_" + name).ctypes.data)
        self._frames.clear()

    def _round_views(self, m: int) -> list[VisionFrames]:
        """Every round buffer's first ``m`` rows as a :class:`VisionFrames` (views)."""
        out = []
        for j in range(self._cap):
            times, meas, seen = self._o_times[j, :m], self._o_meas[j, :m], self._o_seen[j, :m]
            out.append(
                VisionFrames(
                    t_capture=times[:, 0],
                    t_sent=times[:, 1],
                    t_received=times[:, 2],
                    present=self._o_present[j, :m],
                    ball_xy=meas[:, 0, :2],
                    ball_seen=seen[:, 0],
                    robot_xy=meas[:, 1:, :2],
                    robot_yaw=meas[:, 1:, 2],
                    robot_seen=seen[:, 1:],
                    frame_number=self._o_fnum[j, :m],
                )
            )
        return out

    # ------------------------------------------------------------------ internals

    def _c_selection(self, fields: np.ndarray | None) -> tuple[int, int | None, np.ndarray | None]:
        """The C calls' selection: ``(m, address of the int64 indices or None for all, the
        index array or None)``."""
        if fields is None:
            return self.n_fields, None, None
        f = self._select(fields)
        return f.shape[0], f.ctypes.data, f

    def _select(self, fields: np.ndarray | None) -> np.ndarray:
        """The field index array for ``fields`` (None: all)."""
        if fields is None:
            return self._all
        f = np.ascontiguousarray(fields, dtype=np.int64)
        if f.ndim != 1:
            raise ValueError("fields must be a one-dimensional index array")
        return f

    def _check_inputs(self, m: int, t: np.ndarray, ball: np.ndarray, pose: np.ndarray) -> None:
        n = self.n_robots
        if (
            t.shape != (m,)
            or ball.ndim != 2
            or ball.shape[0] != m
            or ball.shape[1] < 2
            or pose.shape != (m, n, 3)
        ):
            raise ValueError(
                f"observe expects t ({m},), ball_pos ({m}, 3) and robot_pose ({m}, {n}, 3); got "
                f"{t.shape}, {ball.shape} and {pose.shape}"
            )

    def _capacity_for(self, delay: float) -> int:
        """Ring slots for a delay: the frames captured at the frame rate while one is in
        flight, plus slack for one capture before the poll."""
        return max(4, math.ceil(delay / self._period + _TIME_EPS) + 2)

    def _update_scale(self) -> None:
        """Rebuild the per-field noise scale, laid out as the noise draw."""
        s = self._scale
        s[:, 0, 0] = self._ball_sigma
        s[:, 0, 1] = self._ball_sigma
        s[:, 1:, 0] = self._robot_sigma[:, None]
        s[:, 1:, 1] = self._robot_sigma[:, None]
        s[:, 1:, 2] = self._yaw_sigma[:, None]
        self._noisy = bool(s.any())
        if self._state is not None:
            self._state.noisy = int(self._noisy)

    def _grow(self, cap: int) -> None:
        """Enlarge the ring to ``cap`` slots, frames in flight moved to slots 0.. in order."""
        old = self._cap
        if cap <= old:
            return
        k, n = self.n_fields, self.n_robots
        times = np.full((k, cap, 3), np.nan)
        fnum = np.full((k, cap), -1, dtype=np.int64)
        meas = np.full((k, cap, n + 1, 3), np.nan)
        seen = np.zeros((k, cap, n + 1), dtype=bool)
        if old:
            order = (self._head[:, None] + np.arange(old)) % old
            rows = self._all[:, None]
            times[:, :old] = self._times[rows, order]
            fnum[:, :old] = self._fnum[rows, order]
            meas[:, :old] = self._meas[rows, order]
            seen[:, :old] = self._seen[rows, order]
        self._times, self._fnum, self._meas, self._seen = times, fnum, meas, seen
        self._head[:] = 0
        self._cap = cap
        if self._state is not None:
            self._bind_ring()
