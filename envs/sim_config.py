"""The configuration a :class:`~envs.core.Core` is built from: :class:`SimConfig` and its
per-episode domain randomisation, :class:`RandomizationConfig` (re-exported by
:mod:`envs.core`)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from dataclasses import field as _field

from envs.field_config import BallConfig, FieldConfig, PhysicsConfig
from envs.vision import VisionConfig
from firmware_model.config import RadioConfig, RobotConfig, radio_preset
from host.tracker import TrackerConfig

__all__ = ["RandomizationConfig", "SimConfig"]


@dataclass(frozen=True)
class RandomizationConfig:
    """Domain randomisation, sampled once per episode from the reset generator.

    Each entry is a ``(low, high)`` multiplicative range around the configured value (1, 1
    disables it), except the latency entries which add milliseconds.

    Attributes:
        ball_deceleration: scales both phases of the ball's deceleration.
        robot_mass: scales the robots' mass (and inertia).
        traction: scales the wheels' friction coefficient.
        motor_torque_constant: scales the motors' torque (and back-EMF) constant.
        vision_noise: scales every vision noise sigma.
        vision_latency_ms: added to the vision transport delay.
        radio_latency_ms: added to the radio latency.
    """

    ball_deceleration: tuple[float, float] = (1.0, 1.0)
    robot_mass: tuple[float, float] = (1.0, 1.0)
    traction: tuple[float, float] = (1.0, 1.0)
    motor_torque_constant: tuple[float, float] = (1.0, 1.0)
    vision_noise: tuple[float, float] = (1.0, 1.0)
    vision_latency_ms: tuple[float, float] = (0.0, 0.0)
    radio_latency_ms: tuple[float, float] = (0.0, 0.0)

    @classmethod
    def typical(cls) -> RandomizationConfig:
        """A moderate preset for sim-to-real training."""
        return cls(
            ball_deceleration=(0.8, 1.25),
            robot_mass=(0.9, 1.1),
            traction=(0.8, 1.1),
            motor_torque_constant=(0.9, 1.1),
            vision_noise=(0.5, 2.0),
            vision_latency_ms=(-10.0, 15.0),
            radio_latency_ms=(0.0, 4.0),
        )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            low, high = getattr(self, f.name)
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise ValueError(
                    f"RandomizationConfig.{f.name} must be (low <= high), got {(low, high)}"
                )

    @property
    def active(self) -> bool:
        return any(
            getattr(self, f.name)[0] != getattr(self, f.name)[1]
            or getattr(self, f.name)[0] != (0.0 if f.name.endswith("_ms") else 1.0)
            for f in dataclasses.fields(self)
        )


@dataclass(frozen=True)
class SimConfig:
    """Everything a :class:`~envs.core.Core` is built from (every field alike).

    Attributes:
        n_blue, n_yellow: robots per team (0-6 each; the packet carries six).
        robot: the robot (firmware, geometry, motor, kicker ...).
        field, ball, physics: the world.
        vision: the vision model (default ER-Force RC2021 realism).
        radio: the radio channel (default ER-Force RC2021: 3 % loss).
        tracker: the host's Kalman tracker.
        randomization: per-episode domain randomisation (off by default).
        warmup_frames: frames run at reset with every robot commanded to stand still, so
            that the tracker has a state before the first observation (the ball keeps the
            velocity it was given and moves meanwhile).
    """

    n_blue: int = 1
    n_yellow: int = 0
    robot: RobotConfig = _field(default_factory=RobotConfig)
    field: FieldConfig = _field(default_factory=FieldConfig)
    ball: BallConfig = _field(default_factory=BallConfig)
    physics: PhysicsConfig = _field(default_factory=PhysicsConfig)
    vision: VisionConfig = _field(default_factory=VisionConfig.rc2021)
    radio: RadioConfig = _field(default_factory=lambda: radio_preset("rc2021"))
    tracker: TrackerConfig = _field(default_factory=TrackerConfig)
    randomization: RandomizationConfig = _field(default_factory=RandomizationConfig)
    warmup_frames: int = 4

    def __post_init__(self) -> None:
        for name in ("n_blue", "n_yellow"):
            n = getattr(self, name)
            if not isinstance(n, int) or not 0 <= n <= 6:
                raise ValueError(f"SimConfig.{name} must be an int in 0..6, got {n!r}")
        if self.n_blue + self.n_yellow == 0:
            raise ValueError("SimConfig needs at least one robot")
        if self.warmup_frames < 1:
            raise ValueError("SimConfig.warmup_frames must be >= 1")
