"""The NumPy reference of :class:`host.tracker_batch.BatchTracker` (the models are stated in
that module's docstring): the update (:class:`NumpyTracker`) and the world query on the
state arrays, in a fixed number of NumPy calls whatever ``K`` and ``n``.
"""

from __future__ import annotations

import math

import numpy as np

from host.tracker_config import py_hypot

__all__ = ["NumpyTracker"]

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
_F64 = np.dtype(np.float64)
_I64 = np.dtype(np.int64)
_BOOL = np.dtype(bool)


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


class NumpyTracker:
    """The NumPy reference of :class:`~host.tracker_batch.BatchTracker`'s update and world
    query (a base class of it: the state arrays and the counters are the tracker's)."""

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

    def _world_numpy(
        self, idx: slice | np.ndarray, m: int, t_now: np.ndarray, every: bool
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The world query's NumPy reference: ball (m, 6), ball_visible (m,), robots
        (m, n, 6), robot_visible (m, n) of the fields ``idx`` at ``t_now``."""
        cfg = self.config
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
        return ball, ball_visible, rows, visible
