"""The host's tracker: Kalman filters for the ball and every robot, over ``K >= 1`` fields.

The paper (section 3.1): "The Rserver module receives the data sent from the SSL-Vision
system and compensates the positions of the ball and robots by using the Kalman Filter in
the tracker submodule." :class:`BatchTracker` is that tracker, written once over arrays of
``K`` fields with the same ``n`` robot rows; :class:`host.tracker.Tracker` is its one-field
view fed with :class:`host.world_state.Detection` frames. It answers the world at any time,
predicting every track from its last capture time to the time asked for: that prediction
compensates the vision latency and carries a track through missed detections.

Models
------
Robots: state ``(x, y, yaw, vx, vy, omega)``, constant velocity driven by continuous white
noise acceleration (spectral densities ``robot_accel_psd`` for x and y,
``robot_angular_accel_psd`` for yaw), measurement ``(x, y, yaw)`` with independent Gaussian
noise; the yaw innovation is wrapped to [-pi, pi). Because the model, the noise and the
measurement are the same for x and y and act on each coordinate separately, the 6x6
covariance is block diagonal with three 2x2 (position, rate) blocks, and the x and y blocks
stay equal. The filter keeps those blocks only: this is the exact linear Kalman filter for
this model, not an approximation. A frame without a robot's orientation updates its
position only.

Ball: state ``(x, y, vx, vy)``, the same constant-velocity filter (``ball_accel_psd``) whose
mean prediction also applies a constant friction deceleration ``ball_friction_m_s2`` against
the velocity until the ball stops (the covariance uses the constant-velocity Jacobian).
Outliers are gated on the normalised innovation squared (``ball_gate_chi2``, chi-square with
2 degrees of freedom). A single outlier is dropped; when the next measurement is also
outside the gate and consistent with the first (the ball was kicked or deflected), the track
is reset to it with the velocity of the two outlying measurements.

Tracks: a robot or ball not measured for longer than its timeout is reported
``visible=False``; a measurement after a timeout starts the track afresh (zero velocity,
wide velocity variance). Prediction never runs further than the ``*_max_extrapolation_s``
past a track's last measurement. A robot measurement farther than
``robot_reset_distance_m`` from its prediction (a robot put down elsewhere) restarts that
robot's track.

Ordering: frames from each camera must arrive in capture order; a frame whose ``t_capture``
is not later than the previous frame of the same camera is ignored and counted in
``stale_frames``. A measurement older than its track's state (from another camera that
lags) is ignored and counted in ``stale_measurements``.

Default noise figures match the simulator's RC2021 vision preset (``envs.vision``): ball
1.0 mm, robot 1.3 mm, yaw 0.01 rad.

Entry checks (issue 12: one bad datagram must not poison the host): a capture time that is
not finite, a clock jump (``max_clock_jump_s``: one frame far from the field's latest
accepted capture time is dropped; a second one close to it confirms the jump), a position
that is not finite or beyond ``max_abs_position_m`` and an infinite orientation are
dropped where they enter and counted by kind; NaN never enters the state.

Layout and backends
-------------------
State layout: robots in one ``(12, K, n)`` array, component first so that a mask over
``(fields, robots)`` broadcasts over the components: rows ``x, y, yaw, vx, vy, omega`` then
the covariance blocks ``A`` (variance of position, of yaw), ``B`` (covariance of position
and rate, of yaw and its rate), ``C`` (variance of rate, of yaw rate), two rows each; their
state time (the last measurement's) and a seen flag ``(K, n)``. The ball: one ``(K,)``
array per scalar (``x, y, vx, vy``, covariance ``a, b, c``, state time, last measurement
time, the pending outlier's ``x, y, t``, seen and pending flags); with only ``K`` elements
each, NumPy's per-call cost dominates and flat arrays are the cheapest to operate on.

Backends: ``"numpy"`` is the reference described above. Its per-frame work is a fixed
number of NumPy calls whatever ``K`` and ``n`` (rare branches, such as new tracks, resets,
outliers or NaN yaw, run only when some field needs them): about 140-250 µs per frame
(update + world_arrays) for ``K`` = 16-64, almost all of it NumPy's per-call cost.
``"c"`` (``host/csrc/tracker_batch.c`` through ctypes, built as the firmware's hot path
is, see :mod:`host._native`) runs the same arithmetic field by field and robot by robot,
term by term in the same float64 order, on the same state arrays (updated in place: the C
code holds their addresses from construction on), with about 4 µs of Python per call; it
reads the inputs through their strides (views are not copied). About 13 µs per frame for
``K`` = 64, ``n`` = 1 and 30 µs for ``K`` = 64, ``n`` = 12 on the 2-core development VM.
The two backends agree bit for bit, on every platform: the ball's speed takes
:func:`py_hypot` (CPython 3.11's ``math.hypot``, written out in C and in NumPy; the
platform's ``hypot`` differs from it in the last bit at times), so the numbers are also
those of the former scalar tracker. ``"auto"`` (the default) takes C when it compiles and
falls back to NumPy with a :class:`RuntimeWarning`, as
:class:`firmware_model.firmware.Firmware` does. A C caller can run the update and the
world query itself, with no Python per frame (:meth:`BatchTracker.native_functions`,
:meth:`~BatchTracker.frame_block`, :meth:`~BatchTracker.query_block`: the simulator's
one-call frame does).

Modules: :mod:`host.tracker_config` (the config, the counters, :func:`py_hypot`),
:mod:`host.tracker_numpy` (the NumPy reference), :mod:`host.tracker_native` (the C
binding) and this one (:class:`BatchTracker`: checks, dispatch, state).
"""

from __future__ import annotations

import numpy as np

from firmware_model.native import select_backend
from host import _native
from host.tracker_config import COUNTERS, TrackerConfig, py_hypot
from host.tracker_native import NativeTracker
from host.tracker_numpy import (
    _BALL_FLAGS,
    _BALL_FLOATS,
    _BOOL,
    _F64,
    _I64,
    _N_ROBOT_ROWS,
    _PENDING_FLOATS,
    _PI2,
    NumpyTracker,
)
from host.world_state import BLUE, YELLOW, BatchWorldArrays

__all__ = ["BACKENDS", "BatchTracker", "TrackerConfig", "py_hypot"]

BACKENDS = ("auto", "c", "numpy")
_COUNTERS = COUNTERS  # the name host.tracker imports


class BatchTracker(NumpyTracker, NativeTracker):
    """:class:`host.tracker.Tracker` for ``K`` fields with the same fixed robots.

    Every method takes an optional ``fields``: a 1-D integer index array of distinct field
    indices (``0 <= k < K``) selecting the fields meant; inputs then have a leading axis of
    ``len(fields)`` in that order. None means all ``K`` fields (leading axis ``K``), the fast
    path.

    Attributes:
        config: the parameters (those of the scalar tracker).
        n_fields: ``K``.
        n_robots: ``n``.
        robot_ids: (n,) int64 wire ids of the rows (read-only).
        robot_team: (n,) int8 team codes of the rows (read-only).
        frames: (K,) int64 frames applied per field.
        stale_frames: (K,) frames ignored because the capture time did not advance.
        robot_resets: (K,) robot tracks restarted after a jump.
        ball_outliers: (K,) ball measurements rejected by the gate.
        ball_resets: (K,) ball tracks reset by two consistent outliers.
        stale_measurements: (K,) measurements older than their track (from a camera that
            lags another one of the field).
        bad_times: (K,) frames dropped for a capture time that is not finite.
        bad_positions: (K,) ball or robot measurements dropped for a position that is not
            finite or beyond ``max_abs_position_m``.
        bad_orientations: (K,) robot measurements dropped for an infinite orientation (NaN
            means "no orientation": the position is used).
        clock_outliers: (K,) frames dropped as a single clock jump (``max_clock_jump_s``).
        clock_jumps: (K,) clock jumps confirmed by a second frame.

    The counters are updated in place; read them, do not rebind them.
    """

    def __init__(
        self,
        config: TrackerConfig | None,
        n_fields: int,
        robot_ids: np.ndarray,
        robot_team: np.ndarray,
        backend: str = "auto",
        n_cameras: int = 1,
    ) -> None:
        """Create ``n_fields`` empty sets of tracks.

        Args:
            config: parameters; ``TrackerConfig()`` (RC2021 figures) when None.
            n_fields: ``K``, at least 1.
            robot_ids: (n,) wire ids of the robot rows, each in ``0..max_robot_id``.
            robot_team: (n,) :data:`host.world_state.BLUE` or
                :data:`host.world_state.YELLOW` per row; the rows must list blue then
                yellow, each team by increasing id.
            backend: ``"c"``, ``"numpy"`` or ``"auto"`` (C if it compiles, else NumPy with
                a :class:`RuntimeWarning`); see the module docstring.
            n_cameras: camera clocks per field (``camera`` of :meth:`update` indexes them).

        Raises:
            ValueError: a bad ``n_fields`` or ``backend``, shapes that disagree, an id out
                of range, an unknown team code, or rows out of order or repeated.
            host._native.TrackerBuildError: ``backend="c"`` and the C hot path cannot be
                built.
        """
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self.config = cfg = config if config is not None else TrackerConfig()
        if isinstance(n_fields, bool) or not isinstance(n_fields, int | np.integer):
            raise ValueError(f"n_fields must be an int, got {n_fields!r}")
        if n_fields < 1:
            raise ValueError(f"n_fields must be >= 1, got {n_fields}")
        if isinstance(n_cameras, bool) or not isinstance(n_cameras, int) or n_cameras < 1:
            raise ValueError(f"n_cameras must be an int >= 1, got {n_cameras!r}")
        self.n_cameras = n_cameras
        ids = np.asarray(robot_ids)
        team = np.asarray(robot_team)
        if ids.ndim != 1 or team.shape != ids.shape:
            raise ValueError(
                f"robot_ids and robot_team must both have shape (n,), got {ids.shape} "
                f"and {team.shape}"
            )
        if ids.size and ids.dtype.kind not in "iu":
            raise ValueError("robot_ids must be integers")
        if team.size and team.dtype.kind not in "iu":
            raise ValueError("robot_team must be integers (BLUE or YELLOW)")
        ids = ids.astype(np.int64)
        team = team.astype(np.int64)
        if ids.size and (ids.min() < 0 or ids.max() > cfg.max_robot_id):
            raise ValueError(f"robot_ids must lie in 0..{cfg.max_robot_id} (max_robot_id)")
        if not np.isin(team, (BLUE, YELLOW)).all():
            raise ValueError("robot_team entries must be BLUE or YELLOW")
        slots = team * (cfg.max_robot_id + 1) + ids
        if (np.diff(slots) <= 0).any():
            raise ValueError(
                "robot rows must be distinct and ordered blue then yellow, each team by id"
            )
        self.n_fields = int(n_fields)
        self.n_robots = int(ids.shape[0])
        self.robot_ids = ids
        self.robot_team = team.astype(np.int8)
        self.robot_ids.flags.writeable = False
        self.robot_team.flags.writeable = False

        # Constants of the filters, shaped to broadcast over (position, yaw) rows.
        r = float(cfg.robot_pos_sigma_m**2)
        r_yaw = float(cfg.robot_yaw_sigma_rad**2)
        self._r2 = np.array([r, r_yaw]).reshape(2, 1, 1)
        self._q2 = np.array([float(cfg.robot_accel_psd), float(cfg.robot_angular_accel_psd)])
        self._q2 = self._q2.reshape(2, 1, 1)
        # A new robot track with and without a yaw measurement (the mean x, y and, where
        # measured, yaw are written over these).
        init = np.zeros(_N_ROBOT_ROWS)
        init[6] = r
        init[10] = float(cfg.robot_init_speed_sigma_m_s**2)
        init[11] = float(cfg.robot_init_omega_sigma_rad_s**2)
        init_yaw = init.copy()
        init_yaw[7] = r_yaw
        init[7] = _PI2
        self._init_yaw = init_yaw.reshape(-1, 1, 1)
        self._init_no_yaw = init.reshape(-1, 1, 1)
        self._ball_r = float(cfg.ball_pos_sigma_m**2)
        self._ball_init_var = float(cfg.ball_init_speed_sigma_m_s**2)

        k, n = self.n_fields, self.n_robots
        self._robot = np.zeros((_N_ROBOT_ROWS, k, n))
        self._robot_t = np.zeros((k, n))  # state time = last measurement time
        self._robot_seen = np.zeros((k, n), dtype=bool)
        for name in _BALL_FLOATS + _PENDING_FLOATS:
            setattr(self, name, np.zeros(k))
        for name in _BALL_FLAGS:
            setattr(self, name, np.zeros(k, dtype=bool))
        # NaN: no frame yet (no capture time compares as not later than it: any first
        # frame is accepted), no clock jump pending.
        self._camera_t = np.full((k, n_cameras), np.nan)
        self._t_last = np.full(k, np.nan)
        self._jump_t = np.full(k, np.nan)
        for name in _COUNTERS:
            setattr(self, name, np.zeros(k, dtype=np.int64))
        self._requested_backend = backend
        self._backend = self._select_backend(backend)
        if self._backend == "c":
            self._bind()

    def _select_backend(self, backend: str) -> str:
        if backend == "numpy":
            return "numpy"
        self._lib = select_backend(backend, _native.load, "batch tracker C hot path", stacklevel=3)
        return "numpy" if self._lib is None else "c"

    @property
    def backend(self) -> str:
        """``"c"`` or ``"numpy"``: the backend in use."""
        return self._backend

    # ------------------------------------------------------------------------------------
    # Helpers
    # ------------------------------------------------------------------------------------

    def _index(self, fields: np.ndarray | None) -> tuple[slice | np.ndarray, int]:
        """The index of the fields meant and their number; validates ``fields``."""
        if fields is None:
            return slice(None), self.n_fields
        f = np.asarray(fields)
        if f.ndim != 1 or (f.size and f.dtype.kind not in "iu"):
            raise ValueError("fields must be a 1-D integer index array")
        f = np.ascontiguousarray(f, dtype=np.int64)  # the C backend reads it as int64
        m = f.shape[0]
        if m:
            if f.min() < 0 or f.max() >= self.n_fields:
                raise ValueError(f"fields must lie in 0..{self.n_fields - 1}")
            if m > 1 and np.unique(f).shape[0] != m:
                raise ValueError("fields must be distinct")
        return f, m

    @staticmethod
    def _array(value: object, dtype: np.dtype, shape: tuple[int, ...], name: str) -> np.ndarray:
        """``value`` as an array of ``dtype`` and ``shape`` (itself when it is one)."""
        if value.__class__ is np.ndarray and value.dtype is dtype and value.shape == shape:
            return value  # the common case, checked cheaply
        arr = np.asarray(value, dtype=dtype)
        if arr.shape != shape:
            raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
        return arr

    def reset(self, fields: np.ndarray | None = None) -> None:
        """Forget the tracks of ``fields`` (all when None) and zero their counters."""
        idx, _ = self._index(fields)
        self._forget(idx)
        self._jump_t[idx] = np.nan
        for name in _COUNTERS:
            getattr(self, name)[idx] = 0

    def _forget(self, idx: slice | np.ndarray) -> None:
        """Forget the tracks and clocks of the fields ``idx`` (the counters stay)."""
        self._robot[:, idx] = 0.0
        self._robot_t[idx] = 0.0
        self._robot_seen[idx] = False
        for name in _BALL_FLOATS + _PENDING_FLOATS + _BALL_FLAGS:
            getattr(self, name)[idx] = 0
        self._camera_t[idx] = np.nan
        self._t_last[idx] = np.nan

    # ------------------------------------------------------------------------------------
    # Updates
    # ------------------------------------------------------------------------------------

    def update(
        self,
        t_capture: np.ndarray,
        present: np.ndarray,
        ball_xy: np.ndarray,
        ball_seen: np.ndarray,
        robot_xy: np.ndarray,
        robot_yaw: np.ndarray,
        robot_seen: np.ndarray,
        fields: np.ndarray | None = None,
        camera: np.ndarray | None = None,
    ) -> None:
        """Fold one camera frame per selected field into its tracks.

        Entries that are not seen (``ball_seen`` or ``robot_seen`` False, or the field not
        ``present``) are ignored, whatever their values (NaN is fine). Every input that is
        seen is checked where it enters: a capture time that is not finite, a clock jump
        (``max_clock_jump_s``), a position that is not finite or implausible
        (``max_abs_position_m``) or an infinite orientation drops that frame or
        measurement, counted by kind (see the class attributes); none of them changes the
        state.

        Args:
            t_capture: (m,) capture time of each field's frame in s; each camera's frames
                must come in capture order (a time that does not advance on the camera's
                last accepted frame is a stale frame).
            present: (m,) whether the field got a frame at all; fields without one are
                left untouched.
            ball_xy: (m, 2) ball position in m.
            ball_seen: (m,) whether the frame holds the ball.
            robot_xy: (m, n, 2) robot positions in m, rows as at construction.
            robot_yaw: (m, n) robot headings in rad; NaN where a detection has no
                orientation (its position is still used).
            robot_seen: (m, n) whether the frame holds each robot.
            fields: the fields meant (see the class docstring); None for all.
            camera: (m,) int64 camera index of each frame in ``0..n_cameras - 1``; None
                for camera 0.

        Raises:
            ValueError: a bad ``fields`` or ``camera``, or an input of the wrong shape.
        """
        idx, m = self._index(fields)
        n = self.n_robots
        f64, b8 = _F64, _BOOL
        t = self._array(t_capture, f64, (m,), "t_capture")
        present = self._array(present, b8, (m,), "present")
        ball_xy = self._array(ball_xy, f64, (m, 2), "ball_xy")
        ball_seen = self._array(ball_seen, b8, (m,), "ball_seen")
        robot_xy = self._array(robot_xy, f64, (m, n, 2), "robot_xy")
        robot_yaw = self._array(robot_yaw, f64, (m, n), "robot_yaw")
        robot_seen = self._array(robot_seen, b8, (m, n), "robot_seen")
        if camera is not None:
            camera = self._array(camera, _I64, (m,), "camera")
            if m and (camera.min() < 0 or camera.max() >= self.n_cameras):
                raise ValueError(f"camera must lie in 0..{self.n_cameras - 1}")
        if self._backend == "c":
            if m:
                self._c_frame(
                    self._pack_frame,
                    (t, camera, present, ball_xy, ball_seen, robot_xy, robot_yaw, robot_seen),
                    m,
                    0 if fields is None else _native.data_address(idx),
                )
                self._c_update()
            return
        with np.errstate(all="ignore"):  # entries not measured may hold anything
            self._update_numpy(
                idx, t, present, camera, ball_xy, ball_seen, robot_xy, robot_yaw, robot_seen
            )

    # ------------------------------------------------------------------------------------
    # Queries
    # ------------------------------------------------------------------------------------

    def world_arrays(self, t_now: np.ndarray, fields: np.ndarray | None = None) -> BatchWorldArrays:
        """Every track of the selected fields predicted to ``t_now`` (m,).

        As :meth:`host.tracker.Tracker.world_arrays` per field, except that every robot row
        is present: a robot never seen is a row of zeros, not visible. Robots and ball
        unseen for longer than their timeout are predicted (at most the maximum
        extrapolation past their last measurement) and not visible; a ball never seen is
        at the origin, not visible.
        """
        idx, m = self._index(fields)
        t_now = self._array(t_now, _F64, (m,), "t_now")
        world = self._world_c if self._backend == "c" else self._world_numpy
        ball, ball_visible, robots, robot_visible = world(idx, m, t_now, fields is None)
        return BatchWorldArrays(
            t=t_now.copy(),
            ball=ball,
            ball_visible=ball_visible,
            robot_ids=self.robot_ids,
            robot_team=self.robot_team,
            robots=robots,
            robot_visible=robot_visible,
        )
