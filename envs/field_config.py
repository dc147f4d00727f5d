"""The simulated world's figures: field, ball and physics options.

Robot figures live in :mod:`firmware_model.config`, field and ball figures in
:mod:`classical.field` (re-exported here, since the skills read them too); this module adds
the MuJoCo solver options. All are frozen dataclasses; change a figure with
:func:`dataclasses.replace` or :func:`firmware_model.config.with_overrides`.

The sources of the field and ball figures are in :mod:`classical.field`; "chosen" means ours,
documented and configurable.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from classical.field import BallConfig, DribbleConfig, FieldConfig, ball_preset
from firmware_model.config import FRAME_RATE_HZ, PHYSICS_DT_S

_INTEGRATORS = ("euler", "implicitfast", "implicit", "rk4")
_SOLVERS = ("newton", "cg", "pgs")

__all__ = [
    "BallConfig",
    "DribbleConfig",
    "FieldConfig",
    "PhysicsConfig",
    "WorldConfig",
    "ball_preset",
    "default_config",
]


@dataclass(frozen=True)
class PhysicsConfig:
    """MuJoCo options, chosen for speed.

    The default step is :data:`firmware_model.config.PHYSICS_DT_S` (1/600 s; the firmware
    and the plant default to the same figure), so that one 1/60 s command frame is exactly
    10 physics steps and the 1200 Hz firmware PID runs 2 ticks per step. At the ball's top speed
    (8 m/s) a step moves it 13 mm, less than its 21.5 mm radius, so it cannot pass through a
    robot or a wall between two steps.

    Attributes:
        timestep_s: physics step.
        integrator: ``"euler"`` (semi-implicit; nothing here needs implicit damping),
            ``"implicitfast"``, ``"implicit"`` or ``"rk4"``.
        solver: ``"newton"``, ``"cg"`` or ``"pgs"``.
        iterations: solver iterations (few: the contact systems are tiny).
        ls_iterations: line-search iterations of the Newton / CG solver.
        tolerance: solver tolerance.
        robot_restitution: normal restitution of every contact that involves a robot
            (ball-robot, robot-robot, robot-wall; chosen: the kicker plate and roller absorb
            much of an incoming ball).
        contact_stiffness: position stiffness (m/s² per m of penetration) of the ball's and
            the robots' contacts; small, so that restitution comes from the damping term
            alone (see :func:`envs.scene.restitution_solref`).
        floor_solref: (timeconst, dampratio) of the ball-floor contact: critically damped,
            since bounces are the ball model's (:mod:`envs.ball`).
        reflected_rotor_inertia: add the motor rotors' inertia seen at the wheels to the
            robot joints as armature (see :mod:`envs.scene` for the isotropic
            approximation).
        wheel_viscous_loss: apply :attr:`~firmware_model.config.TractionConfig.
            viscous_loss_n_s_m` natively through the wheel actuators' velocity bias.
        discard_visual: drop the visual-only geoms at compile time (faster training; no
            rendering).
    """

    timestep_s: float = PHYSICS_DT_S
    integrator: str = "euler"
    solver: str = "newton"
    iterations: int = 8
    ls_iterations: int = 8
    tolerance: float = 1e-8
    robot_restitution: float = 0.3
    contact_stiffness: float = 5000.0
    floor_solref: tuple[float, float] = (0.005, 1.0)
    reflected_rotor_inertia: bool = True
    wheel_viscous_loss: bool = True
    discard_visual: bool = False

    def __post_init__(self) -> None:
        if self.integrator not in _INTEGRATORS:
            raise ValueError(f"integrator must be one of {_INTEGRATORS}, got {self.integrator!r}")
        if self.solver not in _SOLVERS:
            raise ValueError(f"solver must be one of {_SOLVERS}, got {self.solver!r}")
        if not self.timestep_s > 0.0:
            raise ValueError(f"timestep_s must be positive, got {self.timestep_s}")

    @property
    def steps_per_frame(self) -> int:
        """Physics steps per 1/60 s command frame; raises if the frame is not whole steps."""
        steps = 1.0 / (FRAME_RATE_HZ * self.timestep_s)
        n = round(steps)
        if n < 1 or not math.isclose(steps, n, rel_tol=1e-9):
            raise ValueError(
                f"timestep {self.timestep_s} s does not divide the 1/{FRAME_RATE_HZ} s frame"
            )
        return n


@dataclass(frozen=True)
class WorldConfig:
    """Field, ball and physics together (the robot comes from ``firmware_model.config``)."""

    field: FieldConfig = dataclasses.field(default_factory=FieldConfig)
    ball: BallConfig = dataclasses.field(default_factory=BallConfig)
    physics: PhysicsConfig = dataclasses.field(default_factory=PhysicsConfig)


def default_config() -> WorldConfig:
    """A fresh default world configuration (TIGERs ball, 1/600 s step)."""
    return WorldConfig()
