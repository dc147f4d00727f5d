"""The dynamic kick's plan: its parameters (:class:`PlanParams`) and result (:class:`KickPlan`).

The symbols are the paper's (section 4, Table 3); the planner that fills a
:class:`KickPlan` is :func:`classical.kick_plan.plan`. The defaults of :class:`PlanParams`
come from the shared configs (one source for each figure).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from classical.field import BallConfig, FieldConfig
from classical.motion import Profile1D
from firmware_model.config import KICK_POWER_MAX, RobotConfig

__all__ = ["APPROACH_MARGIN_M", "KickPlan", "PlanParams"]

_SQRT1_2 = math.sqrt(0.5)
_ROBOT = RobotConfig()
_BALL = BallConfig()
_FIELD = FieldConfig()

APPROACH_MARGIN_M = 0.01
"""The gap between the robot's front and the ball at R' (chosen), m: ``L = front distance +
ball radius + this``."""


@dataclass(frozen=True, slots=True)
class PlanParams:
    """Everything :func:`plan` needs besides the state.

    The defaults are those of the default configs (:class:`~firmware_model.config.RobotConfig`,
    :class:`~classical.field.BallConfig`, :class:`~classical.field.FieldConfig`), as
    :meth:`from_configs` gives them for other configs.

    Attributes:
        max_speed: V_max, m/s.
        max_accel: A_R, m/s².
        max_decel: D_R, m/s².
        split: factor applied to the three limits for each of the p and q directions (the
            paper's 1/√2: ``A'_R = A_R/√2`` etc., so that the two together never exceed
            the limits).
        adaptive_split: an improvement on the paper, off by default: after the solve with
            ``split``, solve again with the shares ``(cos β, sin β)`` where β is the angle of
            ``d_R`` from p (each share at least ``min_split``): the vector sum of the two
            profiles' limits still stays within ``A_R``, ``D_R``, ``V_max``, but a robot
            running nearly along p may use most of them there (``V'_max = V_max/√2`` is
            2.6 m/s, slower than a freshly kicked 3 m/s ball).
        min_split: the smallest share of the limits either direction gets.
        ball_decel: D_B of Eq. (1), m/s² (default: the rolling deceleration).
        slide_decel: deceleration of a sliding ball, used only when :func:`plan` is given
            a ``ball_switch_speed`` (the two-phase prediction).
        offset: L, m.
        offset_along: ``"aim"`` (``R' = B' - L h``, h the kick heading) or ``"velocity"``
            (``R' = B' - L p``).
        kick_speed: the kicker's ball speed, m/s, for the heading compensation; 0 aims
            straight at G.
        max_angular_speed: cap on ω, rad/s (the packet's 2047 deg/s by default).
        turn_lead: 0 (the paper): ω turns the front to the aim over exactly T. Otherwise the
            turn ends this much before T, ``ω = Δθ / max(T - turn_lead, turn_lead)``, so
            that the heading has settled when the ball arrives and a small T never asks for
            a huge ω.
        min_ball_speed: below this the ball counts as stopped (no direction p), m/s.
        half_length, half_width: the field; ``T`` is capped at the time the predicted ball
            leaves it.
        max_time: cap on ``T``, s.
        lateral_ratio: the paper's assumption ``d^(p) >= d^(q)``, as
            ``|d^(q)| <= lateral_ratio * d^(p)`` (1 is the paper's).
        overshoot_tolerance: if even the time-optimal profile with the smallest feasible
            ``T`` carries the robot past R', by at most this much the plan still holds (the
            robot meets the ball a little early), m.
        tol_time: Newton / bisection tolerance on ``T``, s.
        max_iter: iteration limit of the root finder.
    """

    max_speed: float = _ROBOT.limits.max_speed_m_s
    max_accel: float = _ROBOT.limits.max_acceleration_m_s2
    max_decel: float = _ROBOT.limits.max_deceleration_m_s2
    split: float = _SQRT1_2
    adaptive_split: bool = False
    min_split: float = 0.3
    ball_decel: float = _BALL.roll_deceleration_m_s2
    slide_decel: float = _BALL.slide_deceleration_m_s2
    offset: float = _ROBOT.geometry.front_distance_m + _BALL.radius_m + APPROACH_MARGIN_M
    offset_along: str = "aim"
    kick_speed: float = _ROBOT.kicker.straight_max_speed_m_s
    max_angular_speed: float = _ROBOT.limits.max_angular_speed_rad_s
    turn_lead: float = 0.0
    min_ball_speed: float = 0.1
    half_length: float = _FIELD.half_length_m
    half_width: float = _FIELD.half_width_m
    max_time: float = 8.0
    lateral_ratio: float = 1.0
    overshoot_tolerance: float = 0.03
    tol_time: float = 1e-7
    max_iter: int = 50

    def __post_init__(self) -> None:
        for name in ("max_speed", "max_accel", "max_decel", "split", "ball_decel", "max_time"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"PlanParams.{name} must be > 0, got {getattr(self, name)!r}")
        if self.offset_along not in ("aim", "velocity"):
            raise ValueError(
                f"PlanParams.offset_along must be 'aim' or 'velocity', got {self.offset_along!r}"
            )

    @classmethod
    def from_configs(
        cls,
        robot: RobotConfig | None = None,
        ball: BallConfig | None = None,
        field_config: FieldConfig | None = None,
        *,
        approach_margin: float = APPROACH_MARGIN_M,
        ball_decel: float | None = None,
        kick_power: int = KICK_POWER_MAX,
        **overrides: float | str | int,
    ) -> PlanParams:
        """Parameters from the shared configs (the one source of each figure).

        Args:
            robot: V_max, A_R, D_R (``limits``), the front distance (``geometry``) and the
                kick speed of ``kick_power`` (``kicker``).
            ball: D_B (``roll_deceleration_m_s2`` unless ``ball_decel`` is given), the
                sliding deceleration and the ball radius.
            field_config: the field size.
            approach_margin: the gap between the front and the ball at R', m.
            ball_decel: D_B override.
            kick_power: the power the skill kicks with (0-255).
            **overrides: any other :class:`PlanParams` field.
        """
        r = robot if robot is not None else RobotConfig()
        b = ball if ball is not None else BallConfig()
        f = field_config if field_config is not None else FieldConfig()
        lim = r.limits
        values: dict[str, float | str | int] = {
            "max_speed": lim.max_speed_m_s,
            "max_accel": lim.max_acceleration_m_s2,
            "max_decel": lim.max_deceleration_m_s2,
            "ball_decel": b.roll_deceleration_m_s2 if ball_decel is None else ball_decel,
            "slide_decel": b.slide_deceleration_m_s2,
            "offset": r.geometry.front_distance_m + b.radius_m + approach_margin,
            "kick_speed": r.kicker.straight_max_speed_m_s * kick_power / KICK_POWER_MAX,
            "max_angular_speed": lim.max_angular_speed_rad_s,
            "half_length": f.half_length_m,
            "half_width": f.half_width_m,
        }
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]


@dataclass(frozen=True, slots=True)
class KickPlan:
    """One dynamic-kick plan (the symbols of the paper's Table 3).

    Attributes:
        ok: the paper's assumptions hold and the plan is usable (else see ``reason``).
        reason: ``""`` when ok; else ``"ball_stopped"``, ``"ball_toward_robot"``,
            ``"cannot_catch_up"`` (no ``T`` before the ball leaves the field or
            ``max_time``: V^(p) never reaches the ball), ``"lateral_dominant"``
            (``d^(p) < d^(q)``) or ``"overshoot"`` (the robot is too fast or too close to
            end at R' with the ball's speed).
        T: the time from R to R', s.
        iterations: root-finder iterations (Newton steps or bisections).
        evaluations: evaluations of ``d(T) - d^(p)(T)``, the bracket scan included.
        converged: the root finder met its tolerance.
        method: ``"newton"`` or ``"bisection"``.
        case: :data:`~classical.motion.FIG8` or :data:`~classical.motion.FIG9` (0 when no
            profile was made).
        p, q: unit vectors (``q`` is ``p`` turned +90°).
        ball_final: B', field frame.
        ball_speed_final: |V'_B|.
        robot_final: R'.
        d_p, d_q: components of ``d_R = R' - R`` along p and q.
        residual: ``d(T) - d^(p)(T)`` at the solution, m.
        profile_p: the Fig. 8 / Fig. 9 profile of V_R^(p).
        profile_q: the profile of V_R^(q) (ends at 0 at T).
        aim: heading of the robot's front at the kick, rad.
        omega: the constant angular velocity that turns the front to ``aim`` over T, rad/s.
        split: the shares of the limits used for p and q (the paper's ``(1/√2, 1/√2)``
            unless :attr:`PlanParams.adaptive_split`).
    """

    ok: bool
    reason: str
    T: float
    iterations: int
    evaluations: int
    converged: bool
    method: str
    case: int
    p: tuple[float, float]
    q: tuple[float, float]
    ball_final: tuple[float, float]
    ball_speed_final: float
    robot_final: tuple[float, float]
    d_p: float
    d_q: float
    residual: float
    profile_p: Profile1D | None
    profile_q: Profile1D | None
    aim: float
    omega: float
    split: tuple[float, float]

    def velocity(self, t: float) -> tuple[float, float]:
        """``V_R(t) = V^(p)(t) p + V^(q)(t) q`` in the field frame (zeros without profiles)."""
        if self.profile_p is None or self.profile_q is None:
            return 0.0, 0.0
        vp = self.profile_p.velocity(t)
        vq = self.profile_q.velocity(t)
        return vp * self.p[0] + vq * self.q[0], vp * self.p[1] + vq * self.q[1]

    def position(self, t: float, start: tuple[float, float]) -> tuple[float, float]:
        """The planned robot position at ``t`` from ``start`` (R), field frame."""
        if self.profile_p is None or self.profile_q is None:
            return start
        sp = self.profile_p.position(t)
        sq = self.profile_q.position(t)
        return (
            start[0] + sp * self.p[0] + sq * self.q[0],
            start[1] + sp * self.p[1] + sq * self.q[1],
        )
