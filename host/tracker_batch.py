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
:class:`firmware_model.firmware.Firmware` does.
"""

from __future__ import annotations

import ctypes
import functools
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from classical.field import BallConfig
from firmware_model.config import ROBOT_ID_MAX
from firmware_model.native import select_backend
from host import _native
from host._native import FRAME_FIELDS, QUERY_FIELDS, TRACKER_POINTERS
from host.world_state import BLUE, YELLOW, BatchWorldArrays

__all__ = ["BACKENDS", "BatchTracker", "TrackerConfig"]

BACKENDS = ("auto", "c", "numpy")

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_PI2 = math.pi**2
# Robot state rows (axis 0 of BatchTracker._robot).
_M = slice(0, 3)  # x, y, yaw
_V = slice(3, 6)  # vx, vy, omega
_A = slice(6, 8)  # var(pos), var(yaw)
_B = slice(8, 10)  # cov(pos, vel), cov(yaw, omega)
_C = slice(10, 12)  # var(vel), var(omega)
_N_ROBOT_ROWS = 12
# Which covariance row (position or yaw) serves each mean row x, y, yaw.
_XYW = np.array([0, 0, 1], dtype=np.intp)
# The ball's state, one (K,) array each (attribute names): the mean, the covariance
# (a, b, c) shared by x and y, the state time, the last accepted measurement's time, and the
# pending outlier (x, y, t); then the flags: ever seen, an outlier pending.
_BALL_FLOATS = ("_bx", "_by", "_bvx", "_bvy", "_ba", "_bb", "_bc", "_bt", "_btm")
_PENDING_FLOATS = ("_pend_x", "_pend_y", "_pend_t")
_BALL_FLAGS = ("_bseen", "_pend_valid")
_COUNTERS = (
    "frames",
    "stale_frames",
    "robot_resets",
    "ball_outliers",
    "ball_resets",
    "stale_measurements",
    "bad_times",
    "bad_positions",
    "bad_orientations",
    "clock_outliers",
    "clock_jumps",
)
_F64 = np.dtype(np.float64)
_I64 = np.dtype(np.int64)
_BOOL = np.dtype(bool)


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker parameters; the defaults match the RC2021 vision preset.

    Attributes:
        robot_pos_sigma_m: robot position measurement noise per axis.
        robot_yaw_sigma_rad: robot yaw measurement noise.
        ball_pos_sigma_m: ball position measurement noise per axis.
        robot_accel_psd: spectral density of the white-noise acceleration driving robot
            x and y, in m^2/s^3 (variance of velocity grows by this per second).
        robot_angular_accel_psd: the same for yaw, in rad^2/s^3.
        ball_accel_psd: the same for the ball, in m^2/s^3.
        ball_friction_m_s2: constant deceleration of a rolling ball used in prediction
            (default: the rolling deceleration of :class:`classical.field.BallConfig`, the
            figure the simulator and the skills use; 0 for a constant-velocity model).
        robot_init_speed_sigma_m_s: velocity standard deviation of a new robot track.
        robot_init_omega_sigma_rad_s: yaw-rate standard deviation of a new robot track.
        ball_init_speed_sigma_m_s: velocity standard deviation of a new ball track.
        ball_gate_chi2: gate on the ball's normalised innovation squared (18.4 is the
            99.99 % point of chi-square with 2 degrees of freedom).
        ball_reset_window_s: two outliers reset the ball only if this close in time.
        ball_max_speed_m_s: two outliers reset the ball only if joining them takes no more
            than this speed (otherwise the second becomes the new candidate).
        robot_reset_distance_m: a robot measurement this far from its prediction restarts
            the track.
        robot_timeout_s: a robot unseen for longer is not visible and restarts when seen.
        ball_timeout_s: the same for the ball.
        robot_max_extrapolation_s: robots are predicted at most this far past their last
            measurement.
        ball_max_extrapolation_s: the same for the ball.
        max_robot_id: highest robot id tracked per team; larger ids are counted and
            ignored.
        max_cameras: camera clocks kept per field (:class:`host.tracker.Tracker` maps the
            first ``max_cameras`` camera ids it meets to them and counts frames of others
            in ``unknown_cameras``).
        max_abs_position_m: a ball or robot position with ``|x|`` or ``|y|`` above this
            (or not finite) is implausible: that measurement is dropped and counted in
            ``bad_positions`` (the largest SSL field, boundary included, is 13.4 m x
            10.4 m).
        max_clock_jump_s: a frame whose capture time lies more than this from the field's
            latest accepted capture time (either way) is a clock jump: a single one is
            dropped (``clock_outliers``) and never enters the state; a second one within
            this of the first confirms it (``clock_jumps``): forward, the frame is applied
            as usual; backward, the field's tracks and clocks restart from it.
    """

    robot_pos_sigma_m: float = 0.0013
    robot_yaw_sigma_rad: float = 0.01
    ball_pos_sigma_m: float = 0.0010
    robot_accel_psd: float = 1.0
    robot_angular_accel_psd: float = 20.0
    ball_accel_psd: float = 0.05
    ball_friction_m_s2: float = BallConfig().roll_deceleration_m_s2
    robot_init_speed_sigma_m_s: float = 2.0
    robot_init_omega_sigma_rad_s: float = 5.0
    ball_init_speed_sigma_m_s: float = 2.0
    ball_gate_chi2: float = 18.4
    ball_reset_window_s: float = 0.1
    ball_max_speed_m_s: float = 15.0
    robot_reset_distance_m: float = 0.5
    robot_timeout_s: float = 0.25
    ball_timeout_s: float = 0.25
    robot_max_extrapolation_s: float = 0.25
    ball_max_extrapolation_s: float = 0.5
    max_robot_id: int = ROBOT_ID_MAX
    max_cameras: int = 8
    max_abs_position_m: float = 10.0
    max_clock_jump_s: float = 1.0

    def __post_init__(self) -> None:
        for name in (
            "robot_pos_sigma_m",
            "robot_yaw_sigma_rad",
            "ball_pos_sigma_m",
            "max_abs_position_m",
            "max_clock_jump_s",
        ):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name} must be positive (the filter divides by it)")
        for name in (
            "robot_accel_psd",
            "robot_angular_accel_psd",
            "ball_accel_psd",
            "ball_friction_m_s2",
            "robot_timeout_s",
            "ball_timeout_s",
            "robot_max_extrapolation_s",
            "ball_max_extrapolation_s",
        ):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0")
        if self.max_robot_id < 0:
            raise ValueError("max_robot_id must be >= 0")
        if self.max_cameras < 1:
            raise ValueError("max_cameras must be >= 1")
        for name, value in vars(self).items():
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value!r}")


_SPLIT = 134217729.0  # 2^27 + 1, Veltkamp's splitting constant


def _add_exact(total: np.ndarray, err: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Neumaier's compensated step: ``total + x`` and ``err`` plus its rounding error."""
    new = total + x
    return new, err + ((total - new) + x)


def py_hypot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``math.hypot`` of CPython 3.11 element by element, bit for bit: its algorithm
    (power-of-two scaling, Veltkamp-Dekker squares, compensated sums, a differential
    correction of the square root) in NumPy, as ``py_hypot`` of ``csrc/tracker_batch.c``
    writes it in C.

    ``np.hypot`` is the platform's libm ``hypot``, which differs from it in the last bit at
    times; the tracker's ball speed takes this one, the same on every platform.
    """
    ax = np.abs(x)
    ay = np.abs(y)
    big = np.fmax(ax, ay)
    ok = np.isfinite(big) & (big > 0.0) & ~np.isnan(ax) & ~np.isnan(ay)
    e = np.frexp(np.where(ok, big, 1.0))[1]
    tiny = ok & (e < -1023)  # ldexp(1, -e) would overflow: divide by the larger instead
    scale = np.ldexp(1.0, np.where(tiny, 0, -e))
    csum = np.ones_like(ax)
    frac1 = frac2 = frac3 = np.zeros_like(ax)
    plain = ok & ~tiny
    for v in (ax, ay):
        d = np.where(plain, v, 0.5) * scale  # 0.5: a harmless stand-in for the rest
        t = d * _SPLIT
        hi = t - (t - d)
        lo = d - hi
        csum, frac1 = _add_exact(csum, frac1, hi * hi)
        csum, frac2 = _add_exact(csum, frac2, 2.0 * hi * lo)
        frac3 = frac3 + lo * lo
    h = np.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    t = h * _SPLIT
    hi = t - (t - h)
    lo = h - hi
    csum, frac1 = _add_exact(csum, frac1, -hi * hi)
    csum, frac2 = _add_exact(csum, frac2, -2.0 * hi * lo)
    csum, frac3 = _add_exact(csum, frac3, -lo * lo)
    out = (h + (csum - 1.0 + (frac1 + frac2 + frac3)) / (2.0 * h)) / scale
    if np.count_nonzero(tiny):
        s1 = 1.0
        e1 = np.zeros_like(ax)
        for v in (ax, ay):
            d = np.where(tiny, v / np.where(tiny, big, 1.0), 0.0)
            s1, e1 = _add_exact(s1, e1, d * d)
        out = np.where(tiny, np.where(tiny, big, 0.0) * np.sqrt(s1 - 1.0 + e1), out)
    if not ok.all():  # zeros, infinities and NaN: np.hypot gives what math.hypot gives
        out = np.where(ok, out, np.hypot(x, y))
    return out


def _ball_predict(
    x: np.ndarray,
    y: np.ndarray,
    vx: np.ndarray,
    vy: np.ndarray,
    dt: np.ndarray,
    decel: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The ball's mean prediction on (m,) arrays: constant velocity with a constant
    deceleration against the velocity until rest; plain constant velocity where
    ``dt <= 0`` (and everywhere when ``decel <= 0``); a ball at rest stays put."""
    if decel <= 0.0:
        return x + vx * dt, y + vy * dt, vx, vy
    speed = py_hypot(vx, vy)
    tau = np.minimum(dt, speed / decel)
    travelled = speed * tau - 0.5 * decel * tau * tau
    new_speed = speed - decel * tau
    rest = speed == 0.0
    any_rest = np.count_nonzero(rest)
    if any_rest:
        speed = np.where(rest, 1.0, speed)
    ux = vx / speed
    uy = vy / speed
    px = x + ux * travelled
    py = y + uy * travelled
    pvx = ux * new_speed
    pvy = uy * new_speed
    if any_rest:
        px = np.where(rest, x, px)
        py = np.where(rest, y, py)
        pvx = np.where(rest, 0.0, pvx)
        pvy = np.where(rest, 0.0, pvy)
    back = dt <= 0.0
    if np.count_nonzero(back):
        px = np.where(back, x + vx * dt, px)
        py = np.where(back, y + vy * dt, py)
        pvx = np.where(back, vx, pvx)
        pvy = np.where(back, vy, pvy)
    return px, py, pvx, pvy


def _wrap(angle: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Wrap to [-pi, pi), bit for bit as the scalar tracker's ``(a + pi) % 2pi - pi``.

    Python's float ``%`` is ``fmod`` moved into the divisor's sign (and ``+0.0`` for a zero
    remainder, which gives the same ``-pi``); ``np.fmod`` with that correction is cheaper
    than ``np.remainder``.
    """
    out = np.add(angle, _PI, out=out)
    np.fmod(out, _TWO_PI, out=out)
    out += (out < 0.0) * _TWO_PI  # + 0.0 elsewhere: the same float (-0.0 turns +0.0)
    out -= _PI
    return out


class BatchTracker:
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

    def _bind(self) -> None:
        """Fill the C struct: the filter constants and the state arrays' addresses.

        The C backend updates those arrays in place, so this runs once, at construction
        (the NumPy backend's full-batch path swaps in new arrays and never calls C).
        """
        cfg = self.config
        st = self._struct = _native.TrackerStruct()
        st.n_fields, st.n_robots, st.n_cameras = self.n_fields, self.n_robots, self.n_cameras
        st.robot_r[:] = self._r2.ravel().tolist()
        st.robot_q[:] = self._q2.ravel().tolist()
        st.robot_init_rate_var[:] = self._init_yaw[10:12].ravel().tolist()
        st.robot_init_yaw_var_no_yaw = float(self._init_no_yaw[7, 0, 0])
        st.robot_timeout = float(cfg.robot_timeout_s)
        st.robot_reset2 = float(cfg.robot_reset_distance_m**2)
        st.robot_max_ext = float(cfg.robot_max_extrapolation_s)
        st.ball_r = self._ball_r
        st.ball_q = float(cfg.ball_accel_psd)
        st.ball_decel = float(cfg.ball_friction_m_s2)
        st.ball_init_var = self._ball_init_var
        st.ball_timeout = float(cfg.ball_timeout_s)
        st.ball_gate = float(cfg.ball_gate_chi2)
        st.ball_window = float(cfg.ball_reset_window_s)
        st.ball_max_speed = float(cfg.ball_max_speed_m_s)
        st.ball_max_ext = float(cfg.ball_max_extrapolation_s)
        st.max_pos = float(cfg.max_abs_position_m)
        st.max_jump = float(cfg.max_clock_jump_s)
        for name in TRACKER_POINTERS:
            arr = getattr(self, name if name in _COUNTERS else "_" + name)
            if not (arr.flags.c_contiguous and arr.flags.writeable):
                raise RuntimeError(f"state array {name} is not C-contiguous and writable")
            setattr(st, name, arr.ctypes.data)
        # The per-call argument blocks (int64 members of tb_frame / tb_query), packed by
        # one struct call each; the C calls are bound to the blocks' addresses.
        self._frame = np.zeros(len(FRAME_FIELDS), dtype=np.int64)
        self._query = np.zeros(len(QUERY_FIELDS), dtype=np.int64)
        self._pack_frame = functools.partial(
            struct.Struct(f"={len(FRAME_FIELDS)}q").pack_into, memoryview(self._frame).cast("B"), 0
        )
        self._pack_query = functools.partial(
            struct.Struct(f"={len(QUERY_FIELDS)}q").pack_into, memoryview(self._query).cast("B"), 0
        )
        addr = ctypes.addressof(st)
        self._c_update = functools.partial(self._lib.tb_update, addr, self._frame.ctypes.data)
        self._c_world = functools.partial(self._lib.tb_world, addr, self._query.ctypes.data)

    @staticmethod
    def _c_frame(pack: Callable, arrays: tuple, m: int, fields: int) -> None:
        """Pack a ``tb_frame`` (:data:`host._native.FRAME_FIELDS`) of ``arrays`` (t,
        camera or None, present, ball_xy, ball_seen, robot_xy, robot_yaw, robot_seen)."""
        t, camera, present, ball_xy, ball_seen, robot_xy, robot_yaw, robot_seen = arrays
        addr = _native.data_address
        pack(
            m,
            fields,
            addr(t),
            *t.strides,
            0 if camera is None else addr(camera),
            0 if camera is None else camera.strides[0],
            addr(present),
            *present.strides,
            addr(ball_xy),
            *ball_xy.strides,
            addr(ball_seen),
            *ball_seen.strides,
            addr(robot_xy),
            *robot_xy.strides,
            addr(robot_yaw),
            *robot_yaw.strides,
            addr(robot_seen),
            *robot_seen.strides,
        )

    # The C bindings: ctypes objects holding addresses, rebuilt rather than copied.
    _C_ATTRS = frozenset(
        (
            "_lib",
            "_struct",
            "_frame",
            "_query",
            "_pack_frame",
            "_pack_query",
            "_c_update",
            "_c_world",
        )
    )

    def __getstate__(self) -> dict:
        """The state without the C bindings, so that a tracker pickles and deep-copies."""
        return {k: v for k, v in vars(self).items() if k not in self._C_ATTRS}

    def __setstate__(self, state: dict) -> None:
        """Restore :meth:`__getstate__`'s state; a C tracker binds its new arrays (or, built
        with ``"auto"`` where C does not build now, goes on with NumPy: same state)."""
        vars(self).update(state)
        if self._backend == "c":
            self._backend = self._select_backend(self._requested_backend)
            if self._backend == "c":
                self._bind()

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

    def _update_numpy(
        self,
        idx: slice | np.ndarray,
        t: np.ndarray,
        present: np.ndarray,
        camera: np.ndarray | None,
        ball_xy: np.ndarray,
        ball_seen: np.ndarray,
        robot_xy: np.ndarray,
        robot_yaw: np.ndarray,
        robot_seen: np.ndarray,
    ) -> None:
        """The NumPy reference of :meth:`update` on checked inputs."""
        accepted = self._accept(idx, t, present, camera)
        bound = self.config.max_abs_position_m
        ball_meas = accepted & ball_seen
        bad = ball_meas & ~(np.abs(ball_xy) <= bound).all(axis=1)  # NaN is not <=
        robot_meas = accepted[:, None] & robot_seen
        bad_pos = robot_meas & ~(np.abs(robot_xy) <= bound).all(axis=2)
        bad_yaw = robot_meas & np.isinf(robot_yaw)
        bad_yaw &= ~bad_pos
        if np.count_nonzero(bad) + np.count_nonzero(bad_pos) + np.count_nonzero(bad_yaw):
            self.bad_positions[idx] += bad + np.count_nonzero(bad_pos, axis=1)
            self.bad_orientations[idx] += np.count_nonzero(bad_yaw, axis=1)
            ball_meas ^= bad
            dropped = bad_pos | bad_yaw
            robot_meas ^= dropped
            ball_xy = np.where(bad[:, None], 0.0, ball_xy)  # no inf or NaN into the sums
            robot_xy = np.where(dropped[..., None], 0.0, robot_xy)
            robot_yaw = np.where(dropped, 0.0, robot_yaw)
        self._update_ball(idx, t, ball_meas, ball_xy)
        self._update_robots(idx, t, robot_meas, robot_xy, robot_yaw)

    def _accept(
        self, idx: slice | np.ndarray, t: np.ndarray, present: np.ndarray, camera: np.ndarray | None
    ) -> np.ndarray:
        """The frame checks of :meth:`update` (NumPy): the (m,) frames to apply; counts the
        others by kind and keeps the clocks."""
        finite = np.isfinite(t)
        if not finite.all():
            self.bad_times[idx] += present & ~finite
            present = present & finite
            t = np.where(finite, t, 0.0)
        bound = self.config.max_clock_jump_s
        t_last = self._t_last[idx]
        far = present & (np.abs(t - t_last) > bound)  # NaN (no frame yet) is not >
        if np.count_nonzero(far):
            jump_t = self._jump_t[idx]
            confirmed = far & (np.abs(t - jump_t) <= bound)
            single = far ^ confirmed
            self.clock_outliers[idx] += single
            self.clock_jumps[idx] += confirmed
            self._jump_t[idx] = np.where(single, t, jump_t)
            back = confirmed & (t < t_last)
            if np.count_nonzero(back):
                self._forget(np.arange(self.n_fields)[idx][back])
                t_last = self._t_last[idx]
            present = present ^ single
        rows = np.arange(self.n_fields)[idx]
        column = 0 if camera is None else camera
        camera_t = self._camera_t[rows, column]
        stale = present & (t <= camera_t)
        accepted = present ^ stale
        self.stale_frames[idx] += stale
        self.frames[idx] += accepted
        self._camera_t[rows, column] = np.where(accepted, t, camera_t)
        self._t_last[idx] = np.where(accepted, np.fmax(t_last, t), t_last)
        self._jump_t[idx] = np.where(accepted, np.nan, self._jump_t[idx])
        return accepted

    def _update_robots(
        self,
        idx: slice | np.ndarray,
        t: np.ndarray,
        meas: np.ndarray,
        xy: np.ndarray,
        yaw: np.ndarray,
    ) -> None:
        """The robot half of :meth:`host.tracker.Tracker._update_robots`, all at once.

        Every (field, robot) is computed as if measured and the result kept where
        ``meas``: predict the mean, wrap the yaw innovation, restart after a timeout or a
        jump, else predict the covariance blocks and update (no yaw update where the yaw
        is NaN).
        """
        cfg = self.config
        full = isinstance(idx, slice)
        state = self._robot[:, idx]  # (12, m, n)
        t_state = self._robot_t[idx]
        seen = self._robot_seen[idx]
        tt = t[:, None]
        dt = tt - t_state
        new = dt > cfg.robot_timeout_s  # the state time is the last measurement's
        new |= ~seen
        if self.n_cameras > 1:  # with one camera no measurement is older than its track
            stale = meas & ~new & (dt < 0.0)
            if np.count_nonzero(stale):
                self.stale_measurements[idx] += np.count_nonzero(stale, axis=1)
                meas = meas ^ stale
        rate = state[_V]
        mean = rate * dt
        mean += state[_M]
        no_yaw = np.isnan(yaw)
        any_no_yaw = np.count_nonzero(no_yaw) > 0
        innov = np.empty_like(mean)
        np.subtract(xy.transpose(2, 0, 1), mean[0:2], out=innov[0:2])
        np.subtract(yaw, mean[2], out=innov[2])
        _wrap(innov[2], out=innov[2])
        if any_no_yaw:
            np.copyto(innov[2], 0.0, where=no_yaw)
        jump = innov[0] * innov[0]
        jump += innov[1] * innov[1]
        jump = jump > cfg.robot_reset_distance_m**2
        jumped = jump & meas
        jumped &= ~new
        if np.count_nonzero(jumped):
            self.robot_resets[idx] += np.count_nonzero(jumped, axis=1)
        new |= jump
        # Predict the covariance blocks (continuous white-noise acceleration). In-place
        # sums keep the scalar tracker's order: x += y is y + x, the same float.
        q = self._q2
        dt2 = dt * dt
        dt3 = dt2 * dt
        dt3 /= 3.0
        hdt2 = 0.5 * dt2
        a0, b0, c0 = state[_A], state[_B], state[_C]
        a = (2.0 * dt) * b0
        a += a0
        a += dt2 * c0
        a += q * dt3
        b = dt * c0
        b += b0
        b += q * hdt2
        c = q * dt
        c += c0
        # Update with the measurement (no yaw update where the yaw is unknown).
        s = a + self._r2
        ka = a / s
        kb = b / s
        if any_no_yaw:
            np.copyto(ka[1], 0.0, where=no_yaw)
            np.copyto(kb[1], 0.0, where=no_yaw)
        updated = np.empty_like(state)
        u = updated[_M]
        np.multiply(ka[_XYW], innov, out=u)
        u += mean
        _wrap(u[2], out=u[2])
        u = updated[_V]
        np.multiply(kb[_XYW], innov, out=u)
        u += rate
        for k, x, y, row in ((ka, a, a, _A), (ka, b, b, _B), (kb, b, c, _C)):
            u = updated[row]
            np.multiply(k, x, out=u)
            np.subtract(y, u, out=u)
        restart = new & meas
        if np.count_nonzero(restart):
            init = np.where(no_yaw, self._init_no_yaw, self._init_yaw)
            init[0:2] = xy.transpose(2, 0, 1)
            np.copyto(init[2], yaw, where=~no_yaw)
            np.copyto(updated, init, where=restart)
        np.copyto(updated, state, where=~meas)
        t_state = np.where(meas, tt, t_state)
        seen = seen | meas
        if full:
            self._robot, self._robot_t, self._robot_seen = updated, t_state, seen
        else:
            self._robot[:, idx] = updated
            self._robot_t[idx] = t_state
            self._robot_seen[idx] = seen

    def _update_ball(
        self, idx: slice | np.ndarray, t: np.ndarray, meas: np.ndarray, z: np.ndarray
    ) -> None:
        """:meth:`host.tracker.Tracker._update_ball` for the fields where ``meas``."""
        cfg = self.config
        r = self._ball_r
        q = cfg.ball_accel_psd
        x, y, vx, vy, a, b, c, t_state, t_meas = (getattr(self, k)[idx] for k in _BALL_FLOATS)
        seen = self._bseen[idx]
        pending_valid = self._pend_valid[idx]
        zx = z[:, 0]
        zy = z[:, 1]
        dt = t - t_state
        new = t - t_meas > cfg.ball_timeout_s
        new |= ~seen
        new &= meas
        old = meas ^ new
        if self.n_cameras > 1:  # with one camera no measurement is older than its track
            stale = old & (dt < 0.0)
            if np.count_nonzero(stale):
                self.stale_measurements[idx] += stale
                meas = meas ^ stale
                old = old ^ stale
        # Predict (the scalar tracker's sums in its order) and gate.
        px, py, pvx, pvy = _ball_predict(x, y, vx, vy, dt, cfg.ball_friction_m_s2)
        dt2 = dt * dt
        pa = a + 2.0 * dt * b + dt2 * c + q * dt2 * dt / 3.0
        pb = b + dt * c + 0.5 * q * dt2
        pc = c + q * dt
        ix = zx - px
        iy = zy - py
        s = pa + r
        outlier = (ix * ix + iy * iy) / s > cfg.ball_gate_chi2
        outlier &= old
        ka = pa / s
        kb = pb / s
        new_state = [
            px + ka * ix,
            py + ka * iy,
            pvx + kb * ix,
            pvy + kb * iy,
            pa - ka * pa,
            pb - ka * pb,
            pc - kb * pb,
        ]
        if np.count_nonzero(outlier):
            self.ball_outliers[idx] += outlier
            pend_x, pend_y, pend_t = (getattr(self, k)[idx] for k in _PENDING_FLOATS)
            gap = t - pend_t
            reset = (
                outlier
                & pending_valid
                & (gap > 0.0)
                & (gap <= cfg.ball_reset_window_s)
                & (py_hypot(zx - pend_x, zy - pend_y) <= cfg.ball_max_speed_m_s * gap)
            )
            keep = outlier ^ reset
            # An outlier keeps the prediction (the state moves to t, the measurement is
            # dropped) and becomes the pending outlier.
            predicted = (px, py, pvx, pvy, pa, pb, pc)
            new_state = [np.where(keep, p, u) for p, u in zip(predicted, new_state, strict=True)]
            if np.count_nonzero(reset):
                # Two consistent outliers (the ball was kicked): restart from them.
                self.ball_resets[idx] += reset
                gap = np.where(reset, gap, 1.0)
                restarted = (
                    zx,
                    zy,
                    (zx - pend_x) / gap,
                    (zy - pend_y) / gap,
                    r,
                    r / gap,
                    2.0 * r / (gap * gap),
                )
                new_state = [
                    np.where(reset, p, u) for p, u in zip(restarted, new_state, strict=True)
                ]
            if np.count_nonzero(keep):
                self._store(
                    idx,
                    _PENDING_FLOATS,
                    (
                        np.where(keep, zx, pend_x),
                        np.where(keep, zy, pend_y),
                        np.where(keep, t, pend_t),
                    ),
                )
        else:
            keep = outlier  # all False
        if np.count_nonzero(new):
            # A new track (first sight or after a timeout).
            fresh = (zx, zy, 0.0, 0.0, r, 0.0, self._ball_init_var)
            new_state = [np.where(new, p, u) for p, u in zip(fresh, new_state, strict=True)]
        values = [
            np.where(meas, u, v) for u, v in zip(new_state, (x, y, vx, vy, a, b, c), strict=True)
        ]
        values.append(np.where(meas, t, t_state))
        values.append(np.where(meas ^ keep, t, t_meas))  # keep lies within meas
        self._store(idx, _BALL_FLOATS, values)
        self._store(idx, _BALL_FLAGS, (seen | meas, np.where(meas, keep, pending_valid)))

    def _store(self, idx: slice | np.ndarray, names: tuple[str, ...], values: object) -> None:
        """Write (m,) ``values`` to the (K,) attributes ``names`` at ``idx``."""
        if isinstance(idx, slice):  # all fields: the new arrays replace the old
            vars(self).update(zip(names, values, strict=True))
        else:
            for name, value in zip(names, values, strict=True):
                getattr(self, name)[idx] = value

    def bound_calls(
        self, frame: tuple, query: tuple
    ) -> tuple[Callable[[], None], Callable[[], None]]:
        """:meth:`update` and :meth:`world_arrays` of all fields on arrays fixed once, for a
        caller that refills the same arrays every frame (the C backend packs their
        addresses here, once).

        Args:
            frame: ``(t_capture, camera, present, ball_xy, ball_seen, robot_xy, robot_yaw,
                robot_seen)`` as :meth:`update` takes them for all ``K`` fields, of exactly
                its dtypes (float64, int64 or None for camera, bool) and shapes.
            query: ``(t_now, ball, ball_visible, robots, robot_visible)``: (K,) float64
                and the C-contiguous outputs (K, 6) float64, (K,) bool, (K, n, 6) float64,
                (K, n) bool.

        Returns:
            ``(update, world)``: calls without arguments; the first folds the frame the
            arrays hold at call time into the tracks, the second writes the world at
            ``t_now`` into the outputs. Bind again after copying or unpickling the tracker.

        Raises:
            ValueError: an array of another dtype, shape or layout.
        """
        k, n = self.n_fields, self.n_robots
        f64, b8 = _F64, _BOOL
        kinds = (f64, _I64, b8, f64, b8, f64, f64, b8, f64, f64, b8, f64, b8)
        shapes = ((k,), (k,), (k,), (k, 2), (k,), (k, n, 2), (k, n), (k, n))
        shapes += ((k,), (k, 6), (k,), (k, n, 6), (k, n))
        for i, (a, kind, shape) in enumerate(zip((*frame, *query), kinds, shapes, strict=True)):
            if i == 1 and a is None:
                continue
            if not (
                isinstance(a, np.ndarray)
                and a.dtype == kind
                and a.shape == shape
                and a.flags.c_contiguous
            ):
                raise ValueError(f"bound array {i} must be C-contiguous {kind} of shape {shape}")
        t, camera, present, ball_xy, ball_seen, robot_xy, robot_yaw, robot_seen = frame
        t_now, ball, ball_visible, robots, robot_visible = query
        if self._backend != "c":

            def update() -> None:
                self.update(
                    t, present, ball_xy, ball_seen, robot_xy, robot_yaw, robot_seen, None, camera
                )

            def world() -> None:
                w = self.world_arrays(t_now)
                ball[:] = w.ball
                ball_visible[:] = w.ball_visible
                robots[:] = w.robots
                robot_visible[:] = w.robot_visible

            return update, world
        blocks = []
        for fields in (FRAME_FIELDS, QUERY_FIELDS):
            block = np.zeros(len(fields), dtype=np.int64)
            blocks.append(block)
        pack = struct.Struct(f"={len(FRAME_FIELDS)}q").pack_into
        self._c_frame(functools.partial(pack, memoryview(blocks[0]).cast("B"), 0), frame, k, 0)
        addr = _native.data_address
        struct.Struct(f"={len(QUERY_FIELDS)}q").pack_into(
            memoryview(blocks[1]).cast("B"),
            0,
            *(k, 0, addr(t_now), t_now.strides[0], addr(ball), addr(ball_visible)),
            *(addr(robots), addr(robot_visible)),
        )
        st = ctypes.addressof(self._struct)
        calls = []
        for fn, block in zip((self._lib.tb_update, self._lib.tb_world), blocks, strict=True):
            call = functools.partial(fn, st, block.ctypes.data)
            call.keep = (self._struct, block, frame, query)  # type: ignore[attr-defined]
            calls.append(call)
        return calls[0], calls[1]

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
        cfg = self.config
        idx, m = self._index(fields)
        t_now = self._array(t_now, _F64, (m,), "t_now")
        if self._backend == "c":
            n = self.n_robots
            ball = np.empty((m, 6))
            ball_visible = np.empty(m, dtype=bool)
            rows = np.empty((m, n, 6))
            visible = np.empty((m, n), dtype=bool)
            if m:
                addr = _native.data_address
                self._pack_query(
                    m,
                    0 if fields is None else addr(idx),
                    addr(t_now),
                    t_now.strides[0],
                    addr(ball),
                    addr(ball_visible),
                    addr(rows),
                    addr(visible),
                )
                self._c_world()
            return BatchWorldArrays(
                t=t_now.copy(),
                ball=ball,
                ball_visible=ball_visible,
                robot_ids=self.robot_ids,
                robot_team=self.robot_team,
                robots=rows,
                robot_visible=visible,
            )

        t_meas = self._btm[idx]
        t_target = np.minimum(t_now, t_meas + cfg.ball_max_extrapolation_s)
        ball = np.zeros((m, 6))
        ball[:, 0], ball[:, 1], ball[:, 3], ball[:, 4] = _ball_predict(
            self._bx[idx],
            self._by[idx],
            self._bvx[idx],
            self._bvy[idx],
            t_target - self._bt[idx],
            cfg.ball_friction_m_s2,
        )
        ball_visible = self._bseen[idx] & (t_now - t_meas <= cfg.ball_timeout_s)

        # A robot never seen has a zero state, which predicts to a zero row.
        robot = self._robot[0:6, idx]
        t_state = self._robot_t[idx]
        tn = t_now[:, None]
        # fmin: the scalar tracker's (t_now if t_now <= t_to else t_to), NaN included.
        dt = np.fmin(tn, t_state + cfg.robot_max_extrapolation_s)
        dt -= t_state
        rows = np.empty((6, m, self.n_robots))
        mean = rows[_M]
        np.multiply(robot[_V], dt, out=mean)
        mean += robot[_M]
        _wrap(mean[2], out=mean[2])
        rows[_V] = robot[_V]
        rows = rows.transpose(1, 2, 0).copy()
        visible = self._robot_seen[idx] & (tn - t_state <= cfg.robot_timeout_s)
        return BatchWorldArrays(
            t=t_now.copy(),
            ball=ball,
            ball_visible=ball_visible,
            robot_ids=self.robot_ids,
            robot_team=self.robot_team,
            robots=rows,
            robot_visible=visible,
        )
