"""The tracker's parameters (:class:`TrackerConfig`), its counters and :func:`py_hypot`.

Part of :mod:`host.tracker_batch` (the tracker), kept apart so that the NumPy reference
(:mod:`host.tracker_numpy`), the C binding (:mod:`host.tracker_native`, :mod:`host._native`)
and the tracker share them without importing one another.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from classical.field import BallConfig
from firmware_model.config import ROBOT_ID_MAX

__all__ = ["COUNTERS", "TrackerConfig", "py_hypot"]

COUNTERS = (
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
"""The tracker's counters, (K,) int64 attributes of :class:`~host.tracker_batch.BatchTracker`
(and, in this order, the last state pointers of the C struct ``tb_tracker``)."""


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
