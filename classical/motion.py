"""One-dimensional motion profiles: the maths of the paper's Figs. 8 and 9 (section 4).

A profile is a run of constant-acceleration segments, :class:`Profile1D`. Two builders:

* :func:`max_reach` / :func:`max_reach_profile`: the profile of Figs. 8 and 9. Starting at
  ``v0`` it accelerates at ``a`` (or brakes at ``d`` while above ``v_max``), cruises at
  ``v_max`` if it gets there, and brakes at ``d`` so as to end at ``vf`` exactly at time
  ``T``. Of all profiles that take ``T`` and end at ``vf`` within those limits it covers the
  most distance; the dynamic kick (:mod:`classical.dynamic_kick`) uses it for the direction
  ``p`` of the ball's velocity and solves the time ``T`` at which that distance equals the
  distance the robot has to make good.
* :func:`exact_time_profile`: a profile that covers a given distance in exactly ``T`` and ends
  at rest (the paper's section 4.2, the lateral direction ``q``). It is a trapezoid whose
  cruise speed is solved for (see its docstring for the shape).

Everything here is scalar arithmetic with :mod:`math`, no NumPy, so that one dynamic-kick
plan costs tens of microseconds. Units: s, m, m/s, m/s²; accelerations and decelerations are
given as positive magnitudes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = [
    "FIG8",
    "FIG9",
    "INFEASIBLE",
    "Profile1D",
    "exact_time_profile",
    "max_reach",
    "max_reach_profile",
    "reach_time",
]

INFEASIBLE = 0
"""Case code of :func:`max_reach`: no profile within the limits takes ``T`` to end at ``vf``."""
FIG8 = 8
"""Case code: accelerate, then brake (the triangle of the paper's Fig. 8)."""
FIG9 = 9
"""Case code: accelerate (or brake) to ``v_max``, cruise, brake (the paper's Fig. 9)."""


@dataclass(frozen=True, slots=True)
class Profile1D:
    """A velocity profile of constant-acceleration segments, starting at t = 0.

    Attributes:
        v0: velocity at t = 0.
        durations: length of each segment, s (each >= 0).
        accels: acceleration during each segment, m/s² (signed).
        feasible: False when the builder could not meet its end conditions within the
            limits and returned its best effort instead (see the builder).
    """

    v0: float
    durations: tuple[float, ...]
    accels: tuple[float, ...]
    feasible: bool = True

    @property
    def duration(self) -> float:
        """Total time of the profile."""
        return math.fsum(self.durations)

    @property
    def final_velocity(self) -> float:
        """Velocity at the end of the last segment."""
        v = self.v0
        for dt, acc in zip(self.durations, self.accels, strict=True):
            v += acc * dt
        return v

    @property
    def distance(self) -> float:
        """Distance covered by the whole profile (the area under it)."""
        return self.position(self.duration)

    def velocity(self, t: float) -> float:
        """Velocity at time ``t``; before 0 it is ``v0``, after the end the final velocity."""
        v = self.v0
        if t <= 0.0:
            return v
        for dt, acc in zip(self.durations, self.accels, strict=True):
            if t <= dt:
                return v + acc * t
            v += acc * dt
            t -= dt
        return v

    def position(self, t: float) -> float:
        """Distance covered from 0 to ``t`` (after the end it keeps the final velocity)."""
        v = self.v0
        x = 0.0
        if t <= 0.0:
            return v * t
        for dt, acc in zip(self.durations, self.accels, strict=True):
            if t <= dt:
                return x + v * t + 0.5 * acc * t * t
            x += v * dt + 0.5 * acc * dt * dt
            v += acc * dt
            t -= dt
        return x + v * t


def max_reach(
    v0: float,
    vf: float,
    T: float,
    a: float,
    d: float,
    v_max: float,
    dvf_dT: float = 0.0,
) -> tuple[float, float, int, float, float, float]:
    """Distance of the paper's Fig. 8 / Fig. 9 profile for a given ``T``, and its derivative.

    Fig. 8 (``V1 <= v_max``)::

        b  = vf + d T                    (the braking line, extended back to t = 0)
        T1 = (b - v0) / (d + a)          (accelerate at a from v0 ...)
        T2 = T - T1                      (... then brake at d to vf)
        V1 = a T1 + v0
        dist = ((v0 + V1) T1 + (V1 + vf) T2) / 2

    Fig. 9 (``V1 > v_max``)::

        T1 = (v_max - v0) / a            (or (v0 - v_max) / d, braking, when v0 > v_max)
        T2 = (b - v_max) / d - T1        (cruise at v_max)
        T3 = T - (T1 + T2)               (brake at d to vf)
        dist = v_max T - ((v_max - v0) T1 + (v_max - vf) T3) / 2

    Args:
        v0: initial velocity along the direction (may be negative).
        vf: final velocity, >= 0 (the ball's speed ``|V'_B|`` at ``T``).
        T: the profile's duration, >= 0.
        a: acceleration limit ``A'_R`` (> 0).
        d: deceleration limit ``D'_R`` (> 0).
        v_max: speed limit ``V'_max`` (> 0, >= vf).
        dvf_dT: derivative of ``vf`` with respect to ``T`` (``-D_B`` while the ball rolls,
            0 once it has stopped), for the derivative of the distance.

    Returns:
        ``(dist, ddist_dT, case, T1, T2, T3)``: ``case`` is :data:`FIG8`, :data:`FIG9` or
        :data:`INFEASIBLE` (``T1 < 0``: the robot cannot brake to ``vf`` within ``T``;
        ``T2 < 0``: it cannot speed up to ``vf`` within ``T``; ``T3 < 0``: ``vf > v_max``).
        For :data:`FIG8` the third time is 0. For an infeasible ``T`` the distance is that
        of the formulas' continuous extension and is not a real profile.
    """
    b = vf + d * T
    ad = a + d
    T1 = (b - v0) / ad
    T2 = T - T1
    V1 = a * T1 + v0
    if T1 < 0.0 or T2 < 0.0:
        dist = 0.5 * ((v0 + V1) * T1 + (V1 + vf) * T2)
        return dist, 0.0, INFEASIBLE, T1, T2, 0.0
    if V1 <= v_max:
        db = dvf_dT + d
        dT1 = db / ad
        dT2 = 1.0 - dT1
        dV1 = a * dT1
        dist = 0.5 * ((v0 + V1) * T1 + (V1 + vf) * T2)
        ddist = 0.5 * (dV1 * T1 + (v0 + V1) * dT1 + (dV1 + dvf_dT) * T2 + (V1 + vf) * dT2)
        return dist, ddist, FIG8, T1, T2, 0.0
    T1 = (v_max - v0) / a if v0 <= v_max else (v0 - v_max) / d
    T12 = (b - v_max) / d
    T2 = T12 - T1
    T3 = T - T12
    dist = v_max * T - 0.5 * ((v_max - v0) * T1 + (v_max - vf) * T3)
    if T3 < 0.0:  # vf > v_max: the ball is faster than the robot may run
        return dist, 0.0, INFEASIBLE, T1, T2, T3
    # dT3/dT = 1 - (dvf_dT + d) / d = -dvf_dT / d; T1 does not depend on T
    ddist = v_max - 0.5 * (-dvf_dT * T3 + (v_max - vf) * (-dvf_dT / d))
    return dist, ddist, FIG9, T1, T2, T3


def max_reach_profile(
    v0: float, vf: float, T: float, a: float, d: float, v_max: float
) -> tuple[Profile1D, int]:
    """The Fig. 8 / Fig. 9 profile of :func:`max_reach` as a :class:`Profile1D`.

    Returns:
        ``(profile, case)``. When ``case`` is :data:`INFEASIBLE` the profile is the best
        effort, with ``feasible=False``: brake at ``d`` for all of ``T`` (the robot is too
        fast to reach ``vf``), accelerate at ``a`` for all of ``T`` (too slow), or, when
        ``vf > v_max``, accelerate to ``v_max`` and hold it.
    """
    _, _, case, T1, T2, T3 = max_reach(v0, vf, T, a, d, v_max)
    if case == FIG8:
        return Profile1D(v0, (T1, T2), (a, -d)), case
    if case == FIG9:
        acc1 = a if v0 <= v_max else -d
        return Profile1D(v0, (T1, T2, T3), (acc1, 0.0, -d)), case
    T = max(T, 0.0)
    if T1 < 0.0:  # too fast: even braking all the way ends above vf
        return Profile1D(v0, (T,), (-d,), feasible=False), case
    if vf > v_max and T3 < 0.0:
        acc1 = a if v0 <= v_max else -d
        t1 = min(abs(v_max - v0) / (a if v0 <= v_max else d), T)
        return Profile1D(v0, (t1, T - t1), (acc1, 0.0), feasible=False), case
    return Profile1D(v0, (T,), (a,), feasible=False), case


# ---------------------------------------------------------------------------------------
# exact-time profile ending at rest (section 4.2)
# ---------------------------------------------------------------------------------------


def _phase1(v0: float, v: float, a: float, d: float) -> tuple[float, float]:
    """Time and area of going from ``v0`` to ``v``: speed up at ``a``, slow down at ``d``;
    through zero (a change of sign) brake to 0 at ``d``, then speed up at ``a``."""
    if v0 * v < 0.0:
        t_b = abs(v0) / d
        t_a = abs(v) / a
        return t_b + t_a, 0.5 * v0 * t_b + 0.5 * v * t_a
    t = abs(v - v0) / (a if abs(v) > abs(v0) else d)
    return t, 0.5 * (v0 + v) * t


def _exact_time_distance(v: float, v0: float, T: float, a: float, d: float) -> float:
    """Distance of the trapezoid v0 -> v (cruise) -> 0 that takes exactly ``T``."""
    t1, area1 = _phase1(v0, v, a, d)
    t3 = abs(v) / d
    return area1 + v * (T - t1 - t3) + 0.5 * v * t3


def _trapezoid(v0: float, v: float, T: float, a: float, d: float, feasible: bool) -> Profile1D:
    durations: list[float] = []
    accels: list[float] = []
    if v0 * v < 0.0:
        durations += [abs(v0) / d, abs(v) / a]
        accels += [-math.copysign(d, v0), math.copysign(a, v)]
    else:
        t1, _ = _phase1(v0, v, a, d)
        if t1 > 0.0:
            durations.append(t1)
            accels.append((v - v0) / t1)
    t3 = abs(v) / d
    cruise = max(0.0, T - math.fsum(durations) - t3)
    durations += [cruise, t3]
    accels += [0.0, -math.copysign(d, v) if v != 0.0 else 0.0]
    return Profile1D(v0, tuple(durations), tuple(accels), feasible)


def _speed_bound(v0: float, T: float, a: float, d: float, sign: float) -> float:
    """The cruise speed (of sign ``sign``) beyond which the trapezoid needs more than ``T``:
    ``t1(v) + |v| / d = T``."""
    u0 = sign * v0  # initial velocity in the direction of ``sign``
    inv = 1.0 / a + 1.0 / d
    if u0 >= 0.0:
        u = (T + u0 / a) / inv
        if u < u0:  # not even a pure slow-down from u0 fits: can't get faster than u0
            u = u0 if T * d >= u0 else -1.0
    else:
        u = (T - (-u0) / d) / inv
    return sign * u


def exact_time_profile(
    v0: float, distance: float, T: float, a: float, d: float, v_max: float
) -> Profile1D:
    """A profile that covers ``distance`` in exactly ``T`` and ends at rest (section 4.2).

    Shape: from ``v0`` ramp to a cruise velocity ``v`` (speeding up at ``a``, slowing down at
    ``d``; a change of direction brakes to 0 at ``d`` and speeds up at ``a``), cruise at
    ``v``, brake to 0 at ``d`` so as to stop exactly at ``T``. The distance of this trapezoid
    grows monotonically with ``v`` (its derivative is the cruise time), so ``v`` is unique;
    it is found in closed form (the distance is a quadratic in ``v`` between the breakpoints
    ``0`` and ``v0``). ``|v| <= v_max``.

    When no such trapezoid fits (``T`` shorter than the time to stop from ``v0``, or the
    distance beyond what ``T`` allows) the result has ``feasible=False``: the cruise speed is
    clamped to the end of its range (a triangle that covers as much of the distance as ``T``
    allows and still stops at ``T``), or, if the robot cannot even stop within ``T``, a
    plain brake at ``d`` for ``T``.

    Args:
        v0: initial velocity.
        distance: signed distance to cover.
        T: duration, > 0.
        a: acceleration limit (> 0).
        d: deceleration limit (> 0).
        v_max: speed limit (> 0).
    """
    if T <= 0.0:
        return Profile1D(v0, (), (), feasible=abs(v0) == 0.0 and distance == 0.0)
    if abs(v0) > d * T:  # cannot stop within T
        return Profile1D(v0, (T,), (-math.copysign(d, v0),), feasible=False)
    v_hi = min(_speed_bound(v0, T, a, d, 1.0), v_max)
    v_lo = max(_speed_bound(v0, T, a, d, -1.0), -v_max)
    d_hi = _exact_time_distance(v_hi, v0, T, a, d)
    d_lo = _exact_time_distance(v_lo, v0, T, a, d)
    if distance >= d_hi:
        return _trapezoid(v0, v_hi, T, a, d, feasible=distance - d_hi <= 1e-12)
    if distance <= d_lo:
        return _trapezoid(v0, v_lo, T, a, d, feasible=d_lo - distance <= 1e-12)
    # bracket between breakpoints where the distance is one quadratic in v
    lo, hi, f_lo = v_lo, v_hi, d_lo
    for bp in sorted((0.0, v0)):
        if lo < bp < hi:
            f_bp = _exact_time_distance(bp, v0, T, a, d)
            if f_bp >= distance:
                hi = bp
                break
            lo, f_lo = bp, f_bp
    f_hi = _exact_time_distance(hi, v0, T, a, d)
    mid = 0.5 * (lo + hi)
    f_mid = _exact_time_distance(mid, v0, T, a, d)
    # quadratic through (lo, f_lo), (mid, f_mid), (hi, f_hi), in x = v - mid
    h = 0.5 * (hi - lo)
    c2 = (f_hi - 2.0 * f_mid + f_lo) / (2.0 * h * h)
    c1 = (f_hi - f_lo) / (2.0 * h)
    c0 = f_mid - distance
    if abs(c2) * h < 1e-12 * max(abs(c1), 1e-300):
        x = -c0 / c1
    else:
        disc = max(0.0, c1 * c1 - 4.0 * c2 * c0)
        # the root on the increasing branch, written to avoid cancellation
        q = -0.5 * (c1 + math.copysign(math.sqrt(disc), c1))
        x1 = q / c2
        x2 = c0 / q if q != 0.0 else x1
        x = x1 if abs(x1) <= h * (1.0 + 1e-9) else x2
    v = min(max(mid + x, lo), hi)
    return _trapezoid(v0, v, T, a, d, feasible=True)


def reach_time(
    ex: float, ey: float, vx: float, vy: float, a: float, dcc: float, vmax: float
) -> float:
    """Time to move by (ex, ey) and stop there, from velocity (vx, vy): a 1-D trapezoid
    along the move with acceleration ``a``, deceleration ``dcc`` and top speed ``vmax``,
    plus the time to brake the velocity across the move."""
    dist = math.hypot(ex, ey)
    if dist < 1e-9:
        return math.hypot(vx, vy) / dcc
    ux, uy = ex / dist, ey / dist
    v0 = vx * ux + vy * uy
    extra = abs(-vx * uy + vy * ux) / dcc
    t = 0.0
    if v0 < 0.0:  # first stop the motion away from the goal
        t += -v0 / dcc
        dist += v0 * v0 / (2.0 * dcc)
        v0 = 0.0
    stop = v0 * v0 / (2.0 * dcc)
    if stop > dist:  # too fast: brake, then come back
        t += v0 / dcc
        back = stop - dist
        vp = math.sqrt(back / (0.5 / a + 0.5 / dcc))
        return t + vp / a + vp / dcc + extra
    vp = math.sqrt((dist + v0 * v0 / (2.0 * a)) / (0.5 / a + 0.5 / dcc))
    if vp <= vmax:
        return t + (vp - v0) / a + vp / dcc + extra
    d_acc = (vmax * vmax - v0 * v0) / (2.0 * a)
    d_dec = vmax * vmax / (2.0 * dcc)
    return t + (vmax - v0) / a + (dist - d_acc - d_dec) / vmax + vmax / dcc + extra
