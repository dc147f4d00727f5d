"""Circle-and-pass: the throw-in skill of the paper's section 5 (Figs. 10-12, Table 4).

The kicker R goes around the ball B on a circle C of radius r with its front facing the
ball, and kicks once its front points along the pass direction. Symbols as in the paper:
P is the intersection of C with the segment BR (the robot's foot point on C), G the
intersection of C with the segment BR*, D and theta the length and angle of the arc PG, FP
one frame period (1/60 s).

**What R* is.** The paper calls R* "the target robot", but a robot at G on the segment BR*
that faces B kicks *away* from R*. The geometry only works if R* is the kicker's target
position, the point behind the ball on the line from the receiver through B, and Table 4
agrees: its "rotation angle" theta is the arc the kicker travels (160 degrees takes longer
than 130 for both algorithms). :class:`CirclePass` therefore takes the *receiver* as its
target (the envs' ``reset(target)``) and puts G on C opposite the receiver,
``G = B - r * u`` with ``u`` the unit vector from B to the receiver (the pass direction).
``envs.views.skill.CirclePassEnv``'s ``rotation_deg`` is this theta, the arc (the angle
between kicker and receiver seen from the ball is ``180 - rotation_deg`` degrees).

The algorithm, one call per frame (the numbers are the paper's steps):

1. Move along the arc PG with the front facing B. When the robot is within
   ``goal_tolerance_m`` of G and its front is within ``align_angle_rad`` of ``u`` for
   ``aligned_frames`` (3) consecutive frames (we add: and slower than
   ``settle_speed_m_s``, else a robot that swings through G kicks with its sideways
   velocity added to the ball; ``None`` drops the test), switch to the approach
   (:class:`ApproachKick`): move towards the ball along ``u`` (holding the pass line) and
   kick, straight, normal mode (the kicker fires when the ball sensor sees the ball), with
   the power that brings the ball to the receiver at ``arrival_speed_m_s``.
2. V is the present velocity. v0 is its component along the tangent of C at P, towards G;
   if v0 < |V| - d_m * FP it becomes |V| - d_m * FP (d_m: a deceleration, default the
   limits' D_R: the robot cannot have lost more speed than that in one frame). A negative
   v0 (moving away from G) is planned as 0.
3. A velocity profile on the arc from v0 to rest at G (:func:`arc_profile`): case 1
   (Fig. 11) accelerate, then decelerate, the peak below the cruise speed; case 2 (Fig. 12)
   accelerate, cruise, decelerate. d is the distance it covers in the horizon T; P' is the
   point of C that far from P along the arc.
4. D' = |RP'|; v'0 is the component of V along RP', floored at |V| - d_m * FP like v0.
5. a = 2 (D' / T^2 - v'0 / T), the constant acceleration that covers D' in T starting at
   v'0, truncated to [-D_R, A_R]. The paper's formula writes v_0 here, but step 4 has just
   defined v'_0 as the initial speed along RP' and the sentence says "with an initial speed
   v'_0": we use v'_0.
6. v1 = v'0 + a FP, the speed at the end of this frame (kept in [0, V_max]);
   V'_new = v1 * unit(RP').
7. Command V'_new. The angular velocity keeps the front on the ball: the bearing rate of
   V'_new around B (feed-forward) plus ``heading_gain`` times the heading error
   (P-controller), limited to ``max_omega_rad_s``. The field-frame velocity is turned into
   the robot frame at the heading expected half a frame ahead (the robot turns while it
   moves), then quantised by :meth:`RobotCommand.from_si`.

**The horizon T.** In the paper T is one FP (``horizon_frames=1``): step 5 then asks the
robot to cover D' within the very next frame, a dead-beat position loop of gain 2/FP =
120/s. Our robot reaches a velocity command only after a few frames and its estimated
position carries millimetres of error, against a step d of about a millimetre at low speed,
so with T = FP the direction RP' swings with every error and the robot oscillates radially
by about 1 cm and crawls along the arc (measured time to pass: 2.3 s for a 130 degree arc
and 1.2 s for a 50 degree one, against 1.0 s and 0.7 s with ``horizon_frames=3``). The
default T = 3 FP keeps the algorithm's structure (same profile, same P', same formula for
a and v1, same truncation) with a loop gain the robot can follow. At T = FP every formula
is the paper's.

**The present velocity V.** The host's tracker is a constant-velocity Kalman filter that
bridges the 45 ms vision latency by extrapolation; its velocity is about 3-4 frames old and
its position is off by centimetres while the robot accelerates. V and R are therefore taken
from a :class:`LatencyCompensator`, which replaces that extrapolation with a model of the
robot's response to the commands it was sent (``compensator=False`` uses the tracker as it
is; the traditional throw-in gets the same compensator).

Choices of ours (the paper leaves them to experiment): the thresholds, the horizon, the
profile's acceleration and deceleration (below A_R and D_R, which bound the *commanded*
change per frame while the robot follows more slowly), its cruise speed (default
``sqrt(centripetal * r)``, which keeps the centripetal acceleration within
``centripetal_m_s2``), the approach speed and the gains; all are keyword arguments. The
skill circles once the robot is within ``r + alpha`` of the ball; farther away it first
drives to the circle (facing the ball). ``r=None`` takes the robot's distance from the ball
at the start, as in Table 4 ("the radius r is equal to the distance from the ball to the
start position"), averaged over the first ``radius_frames`` frames.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from classical.field import BallConfig
from classical.path_follow import go_to
from classical.set_piece import (
    ALIGN_ANGLE_RAD,
    ALIGNED_FRAMES,
    APPROACH,
    APPROACH_SPEED_M_S,
    ARRIVAL_SPEED_M_S,
    HEADING_GAIN,
    LATERAL_GAIN,
    MAX_OMEGA_RAD_S,
    POSITION_TOLERANCE_M,
    SETTLE_SPEED_M_S,
    ApproachKick,
    CompensatedSkill,
    LatencyCompensator,
    clip_abs,
    to_robot_frame,
    unit_vector,
)
from classical.world_state import WorldArrays, wrap_angle
from firmware_model.config import FRAME_PERIOD_S, LimitsConfig, RobotConfig
from firmware_model.packet import RobotCommand

__all__ = [
    "CIRCLE",
    "ENTER",
    "ArcGeometry",
    "CirclePass",
    "ProfileStep",
    "arc_geometry",
    "arc_profile",
    "step_acceleration",
]

ENTER, CIRCLE = "enter", "circle"
"""Phases of :class:`CirclePass` before the approach (:data:`~classical.set_piece.APPROACH`,
then :data:`~classical.set_piece.DONE`)."""


# ----------------------------------------------------------------------------------------
# Geometry and profile (pure functions)
# ----------------------------------------------------------------------------------------


def _rotate(v: NDArray[np.float64], angle: float) -> NDArray[np.float64]:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


@dataclass(frozen=True)
class ArcGeometry:
    """The arc PG of Fig. 10.

    Attributes:
        P: (2,) intersection of C with the segment BR.
        G: (2,) the kick position on C, opposite the receiver.
        pass_dir: (2,) unit vector from B to the receiver.
        direction: +1 when the robot goes counter-clockwise around B, -1 clockwise.
        theta: angle of the arc PG in the direction of travel, rad, in [-pi/2, 3 pi/2)
            (negative once the robot has overshot G; with a free ``direction`` in
            [0, pi], the shorter arc).
        D: arc length ``r * theta``, m (signed like theta).
        tangent: (2,) unit tangent of C at P in the direction of travel.
    """

    P: NDArray[np.float64]
    G: NDArray[np.float64]
    pass_dir: NDArray[np.float64]
    direction: int
    theta: float
    D: float
    tangent: NDArray[np.float64]


def arc_geometry(
    ball: ArrayLike,
    robot: ArrayLike,
    receiver: ArrayLike,
    r: float,
    direction: int | None = None,
) -> ArcGeometry:
    """P, G, theta and D for the ball B, kicker R, receiver and radius ``r``.

    Args:
        ball: (2,) B.
        robot: (2,) R.
        receiver: (2,) the pass target; G is ``B - r * unit(receiver - B)``.
        r: radius of C, m.
        direction: +1 (counter-clockwise) / -1 to fix the sense of travel (the skill fixes
            it at its first frame, so that noise near 180 degrees cannot flip it); None
            takes the shorter arc.
    """
    b = np.asarray(ball, dtype=np.float64)[:2]
    rb = np.asarray(robot, dtype=np.float64)[:2] - b
    u = unit_vector(np.asarray(receiver, dtype=np.float64)[:2] - b)
    phi_p = math.atan2(rb[1], rb[0])
    phi_g = math.atan2(-u[1], -u[0])
    signed = wrap_angle(phi_g - phi_p)  # [-pi, pi)
    if direction is None:
        direction = 1 if signed >= 0.0 else -1
    theta = wrap_angle(direction * signed)
    if theta < -0.5 * math.pi:  # far "behind": it is the long way round, still ahead
        theta += 2.0 * math.pi
    radial = np.array([math.cos(phi_p), math.sin(phi_p)])
    tangent = direction * np.array([-radial[1], radial[0]])
    return ArcGeometry(
        P=b + r * radial,
        G=b - r * u,
        pass_dir=u,
        direction=int(direction),
        theta=theta,
        D=r * theta,
        tangent=tangent,
    )


@dataclass(frozen=True)
class ProfileStep:
    """One frame of the arc's velocity profile (step 3).

    Attributes:
        d: distance covered along the arc in the frame, m (never beyond G).
        v_end: profile speed at the end of the frame, m/s.
        case: ``"accel-decel"`` (Fig. 11, case 1), ``"accel-cruise-decel"`` (Fig. 12, case
            2), ``"decel"`` (already at or above the speed from which it must brake to stop
            at G; it then brakes at exactly the rate that stops at G), or ``"stopped"``.
    """

    d: float
    v_end: float
    case: str


def arc_profile(
    v0: float,
    distance: float,
    *,
    acceleration: float,
    deceleration: float,
    max_speed: float,
    fp: float = FRAME_PERIOD_S,
) -> ProfileStep:
    """The step-3 profile from ``v0`` to rest after ``distance``, integrated over ``fp``.

    Piecewise constant acceleration: accelerate at ``acceleration`` to the peak (case 1)
    or to ``max_speed`` (case 2, then cruise), then brake at ``deceleration`` to stop at
    the end. A start above ``max_speed`` first brakes to it. A start too fast to stop
    within ``distance`` at ``deceleration`` brakes at ``v0**2 / (2 * distance)``.

    Args:
        v0: initial speed along the arc (>= 0), m/s.
        distance: arc length to G (>= 0), m.
        acceleration: A of the profile, m/s^2.
        deceleration: D of the profile, m/s^2.
        max_speed: cruise speed, m/s.
        fp: how long to integrate, s: one frame period, or the skill's horizon T.
    """
    v0 = max(0.0, float(v0))
    L = max(0.0, float(distance))
    if L <= 0.0:
        return ProfileStep(0.0, 0.0, "stopped")
    A, Dc, Vm = float(acceleration), float(deceleration), float(max_speed)
    if v0 * v0 >= 2.0 * Dc * L:
        a_req = v0 * v0 / (2.0 * L)
        phases = [(-a_req, v0 / a_req)]
        case = "decel"
    else:
        phases = []
        if v0 > Vm:
            t = (v0 - Vm) / Dc
            phases.append((-Dc, t))
            cruise = L - (v0 * v0 - Vm * Vm) / (2.0 * Dc) - Vm * Vm / (2.0 * Dc)
            phases.append((0.0, cruise / Vm))
            phases.append((-Dc, Vm / Dc))
            case = "accel-cruise-decel"
        else:
            vp = math.sqrt((2.0 * A * Dc * L + Dc * v0 * v0) / (A + Dc))
            if vp <= Vm:
                phases.append((A, (vp - v0) / A))
                phases.append((-Dc, vp / Dc))
                case = "accel-decel"
            else:
                cruise = L - (Vm * Vm - v0 * v0) / (2.0 * A) - Vm * Vm / (2.0 * Dc)
                phases.append((A, (Vm - v0) / A))
                phases.append((0.0, cruise / Vm))
                phases.append((-Dc, Vm / Dc))
                case = "accel-cruise-decel"
    # integrate the piecewise-constant acceleration over [0, fp]
    t_left = fp
    v = v0
    d = 0.0
    for acc, dur in phases:
        if t_left <= 0.0:
            break
        dt = min(max(dur, 0.0), t_left)
        d += v * dt + 0.5 * acc * dt * dt
        v += acc * dt
        t_left -= dt
    if t_left > 0.0:  # the profile ended inside the frame: at rest at G
        v = 0.0
    return ProfileStep(min(max(d, 0.0), L), max(v, 0.0), case)


def step_acceleration(
    D_prime: float, v0_prime: float, limits: LimitsConfig, fp: float = FRAME_PERIOD_S
) -> float:
    """Step 5: ``a = 2 (D'/FP^2 - v'0/FP)``, truncated to ``[-D_R, A_R]``.

    ``fp`` is the time in which D' is to be covered: one frame period in the paper (see
    ``horizon_frames`` of :class:`CirclePass`).
    """
    a = 2.0 * (D_prime / (fp * fp) - v0_prime / fp)
    return min(limits.max_acceleration_m_s2, max(-limits.max_deceleration_m_s2, a))


class CirclePass(CompensatedSkill):
    """The circle-and-pass throw-in (see the module docstring for the algorithm).

    A prior / driver for the envs: call :meth:`reset` with the receiver's position at the
    start of each episode, then ``skill(world, row)`` once a frame.

    Args:
        r: radius of C, m; None: the robot's distance from the ball at the first call
            (clamped to at least ``min_radius_m``).
        alpha: the skill circles once the robot is within ``r + alpha`` of the ball.
        goal_tolerance_m: "close enough to G" (step 1).
        align_angle_rad: "the angle ... is small enough" (step 1).
        aligned_frames: consecutive frames both must hold (3 in the paper).
        settle_speed_m_s: step 1 also asks the robot to be slower than this (None: the
            paper's test alone). Our addition: a robot that swings through G passes the
            paper's two tests for three frames while still moving sideways at a few
            decimetres per second, and that velocity goes into the kicked ball.
        d_m: the deceleration of steps 2 and 4's floor, m/s^2 (None: the limits' D_R).
        profile_acceleration: A of the step-3 profile, m/s^2.
        profile_deceleration: D of the step-3 profile, m/s^2. Both below the limits' A_R and
            D_R by default: step 5 truncates the *commanded* change to one frame of A_R /
            D_R from the present speed, and the robot reaches a command only after a few
            frames, so the speed really changes at roughly half that rate; a profile that
            brakes harder than the robot does overshoots G.
        max_arc_speed: cruise speed of the profile (None: ``sqrt(centripetal_m_s2 * r)``,
            capped at V_max).
        centripetal_m_s2: centripetal acceleration allowed on the arc when
            ``max_arc_speed`` is None.
        step_acceleration: the "maximum acceleration" step 5 truncates a to (None: A_R).
        step_deceleration: the "maximum deceleration" of step 5 (None: D_R).
        heading_gain: P gain on the heading error, 1/s.
        max_omega_rad_s: angular speed limit of the skill.
        approach_speed_m_s: speed of the final approach to the ball.
        approach_acceleration_m_s2: speed-up of the approach (None: A_R); see
            :class:`ApproachKick`.
        lateral_gain: gain that holds the pass line during the approach, 1/s.
        arrival_speed_m_s: planned ball speed at the receiver (sets the kick power).
        kick_power: fixed kick power instead (None: computed).
        min_radius_m: smallest r (default: the front touches the ball at
            ``front_distance + ball_radius``, plus 5 mm).
        compensator: latency compensation of the tracked state (:class:`LatencyCompensator`):
            True a fresh default one, False none (the tracker's estimate as it is), or an
            instance.
        radius_frames: with ``r=None``, r is the mean distance from the ball over this many
            first frames (the tracker's first estimates after a reset are noisy).
        horizon_frames: the horizon T of steps 3 and 5 in frames (1 is the paper's FP; see
            the module docstring for why the default is 3).
        robot: robot configuration (limits, geometry, kicker).
        ball: ball configuration (radius, deceleration).
    """

    def __init__(
        self,
        r: float | None = None,
        alpha: float = 0.03,
        *,
        goal_tolerance_m: float = POSITION_TOLERANCE_M,
        align_angle_rad: float = ALIGN_ANGLE_RAD,
        aligned_frames: int = ALIGNED_FRAMES,
        settle_speed_m_s: float | None = SETTLE_SPEED_M_S,
        d_m: float | None = None,
        profile_acceleration: float = 3.0,
        profile_deceleration: float = 2.5,
        max_arc_speed: float | None = None,
        centripetal_m_s2: float = 3.0,
        step_acceleration: float | None = None,
        step_deceleration: float | None = None,
        heading_gain: float = HEADING_GAIN,
        max_omega_rad_s: float = MAX_OMEGA_RAD_S,
        approach_speed_m_s: float = APPROACH_SPEED_M_S,
        approach_acceleration_m_s2: float | None = None,
        lateral_gain: float = LATERAL_GAIN,
        arrival_speed_m_s: float = ARRIVAL_SPEED_M_S,
        kick_power: int | None = None,
        min_radius_m: float | None = None,
        compensator: LatencyCompensator | bool = True,
        radius_frames: int = 6,
        horizon_frames: int = 3,
        robot: RobotConfig | None = None,
        ball: BallConfig | None = None,
    ) -> None:
        self.robot = robot or RobotConfig()
        self.ball = ball or BallConfig()
        lim = self.robot.limits
        self.limits = lim
        self.radius_frames = max(1, int(radius_frames))
        if horizon_frames < 1:
            raise ValueError("horizon_frames must be >= 1")
        self.horizon_frames = int(horizon_frames)
        if r is not None and not r > 0.0:
            raise ValueError(f"r must be > 0 or None, got {r!r}")
        if aligned_frames < 1:
            raise ValueError("aligned_frames must be >= 1")
        self.r_config = r
        self.alpha = float(alpha)
        self.goal_tolerance_m = float(goal_tolerance_m)
        self.align_angle_rad = float(align_angle_rad)
        self.aligned_frames = int(aligned_frames)
        self.settle_speed_m_s = settle_speed_m_s
        self.d_m = lim.max_deceleration_m_s2 if d_m is None else float(d_m)
        self.profile_acceleration = float(profile_acceleration)
        self.profile_deceleration = float(profile_deceleration)
        self.max_arc_speed = max_arc_speed
        self.centripetal_m_s2 = float(centripetal_m_s2)
        self.step_limits = LimitsConfig(
            max_speed_m_s=lim.max_speed_m_s,
            max_acceleration_m_s2=(
                lim.max_acceleration_m_s2 if step_acceleration is None else step_acceleration
            ),
            max_deceleration_m_s2=(
                lim.max_deceleration_m_s2 if step_deceleration is None else step_deceleration
            ),
            max_angular_speed_rad_s=lim.max_angular_speed_rad_s,
        )
        self.heading_gain = float(heading_gain)
        self.max_omega_rad_s = float(max_omega_rad_s)
        g = self.robot.geometry
        self.min_radius_m = (
            g.front_distance_m + self.ball.radius_m + 0.005
            if min_radius_m is None
            else float(min_radius_m)
        )
        self.approach = ApproachKick(
            approach_speed_m_s, approach_acceleration_m_s2, lateral_gain, heading_gain,
            max_omega_rad_s, arrival_speed_m_s, kick_power,
        )  # fmt: skip
        self._begin(compensator)

    # ------------------------------------------------------------------ episode state

    def reset(self, target: ArrayLike | None) -> None:
        """Start a new throw-in towards the receiver at ``target`` ((2,) m; None keeps the
        previous receiver)."""
        self._start(target, ENTER)
        self.r: float | None = self.r_config
        self._r_samples: list[float] = []
        self.direction: int | None = None
        self.last_geometry: ArcGeometry | None = None

    @property
    def arc_speed(self) -> float:
        """Cruise speed of the step-3 profile for the current r."""
        if self.max_arc_speed is not None:
            return min(self.max_arc_speed, self.limits.max_speed_m_s)
        r = self.r if self.r is not None else self.min_radius_m
        return min(math.sqrt(self.centripetal_m_s2 * r), self.limits.max_speed_m_s)

    # ------------------------------------------------------------------ the frame

    def _frame(self, world: WorldArrays, row: int) -> RobotCommand:
        robot_id = int(world.robot_ids[row])
        ball = world.ball[:2].astype(np.float64)
        pos = world.robots[row, :2].astype(np.float64)
        yaw = float(world.robots[row, 2])
        if self.r_config is None and len(self._r_samples) < self.radius_frames:
            # r = the start distance, averaged over the first frames: the tracker's first
            # estimates after an episode start are several millimetres off
            self._r_samples.append(float(np.hypot(*(pos - ball))))
            self.r = max(self.min_radius_m, float(np.mean(self._r_samples)))

        done = self._finished(world, robot_id, yaw)
        if done is not None:
            return done
        if self.phase == APPROACH:
            return self._approach(world, row, ball)

        dist = float(np.hypot(*(pos - ball)))
        if self.phase == ENTER and dist <= self.r + self.alpha:
            self.phase = CIRCLE
        if self.phase == ENTER:
            geo = arc_geometry(ball, pos, self.target, self.r, self.direction)
            v = go_to(world, row, geo.P, limits=self.limits, previous=self.previous)
            return self._command(robot_id, v, yaw, ball, pos)

        # --- step 1: the switch test
        geo = arc_geometry(ball, pos, self.target, self.r, self.direction)
        if self.direction is None:
            self.direction = geo.direction
        self.last_geometry = geo
        u = geo.pass_dir
        close = float(np.hypot(*(pos - geo.G))) <= self.goal_tolerance_m
        aligned = abs(wrap_angle(math.atan2(u[1], u[0]) - yaw)) <= self.align_angle_rad
        slow = (
            self.settle_speed_m_s is None
            or float(np.hypot(*world.robots[row, 3:5])) <= self.settle_speed_m_s
        )
        self.aligned_count = self.aligned_count + 1 if (close and aligned and slow) else 0
        if self.aligned_count >= self.aligned_frames:
            self.phase = APPROACH
            self._approach_ball = ball.copy()
            return self._approach(world, row, ball)

        # --- steps 2-7
        v_new = self.circle_velocity(world, row, geo)
        return self._command(robot_id, v_new, yaw, ball, pos)

    def circle_velocity(
        self, world: WorldArrays, row: int, geo: ArcGeometry
    ) -> NDArray[np.float64]:
        """Steps 2-6: the field-frame velocity V'_new for this frame."""
        fp = FRAME_PERIOD_S
        lim = self.limits
        r = float(self.r if self.r is not None else self.min_radius_m)
        ball = world.ball[:2].astype(np.float64)
        pos = world.robots[row, :2].astype(np.float64)
        V = world.robots[row, 3:5].astype(np.float64)
        speed = float(np.hypot(*V))
        floor = speed - self.d_m * fp
        # step 2: tangential component (towards G; backwards once G was overshot)
        sense = 1.0 if geo.D >= 0.0 else -1.0
        t_hat = sense * geo.tangent
        v0 = max(float(np.dot(V, t_hat)), floor, 0.0)
        # step 3: the profile on the arc, the distance d it covers in the horizon T, and P'
        horizon = self.horizon_frames * fp
        step = arc_profile(
            v0,
            abs(geo.D),
            acceleration=self.profile_acceleration,
            deceleration=self.profile_deceleration,
            max_speed=self.arc_speed,
            fp=horizon,
        )
        p_prime = ball + _rotate(geo.P - ball, geo.direction * sense * step.d / r)
        # step 4: D', V' and v'0
        rp = p_prime - pos
        D_prime = float(np.hypot(*rp))
        if D_prime < 1e-9:
            return np.zeros(2)
        e = rp / D_prime
        v0p = max(float(np.dot(V, e)), floor)
        # step 5: a that covers D' in T from v'0, truncated
        a = step_acceleration(D_prime, v0p, self.step_limits, horizon)
        # step 6: v1 and V'_new
        v1 = min(lim.max_speed_m_s, max(0.0, v0p + a * fp))
        return v1 * e

    def _command(
        self,
        robot_id: int,
        v: NDArray[np.float64],
        yaw: float,
        ball: NDArray[np.float64],
        pos: NDArray[np.float64],
    ) -> RobotCommand:
        """Step 7: V'_new with the front kept on the ball, in the robot frame."""
        rel = pos - ball
        d2 = float(np.dot(rel, rel))
        ff = (rel[0] * v[1] - rel[1] * v[0]) / d2 if d2 > 1e-9 else 0.0  # bearing rate
        face = math.atan2(-rel[1], -rel[0])
        omega = clip_abs(ff + self.heading_gain * wrap_angle(face - yaw), self.max_omega_rad_s)
        self.previous = np.asarray(v, dtype=np.float64)
        self.omega = omega
        vx, vy = to_robot_frame(v, yaw + 0.5 * omega * FRAME_PERIOD_S)
        return RobotCommand.from_si(robot_id, vx, vy, omega)
