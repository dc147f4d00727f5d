"""Tiny NumPy plants that close the firmware loop without MuJoCo (tests, demo, tuning).

:class:`RigidBodyPlant` is a planar rigid body per robot (mass and yaw inertia from
:class:`~firmware_model.config.GeometryConfig`) pushed by the four wheel forces that
:class:`~firmware_model.firmware.Firmware` outputs. The wheels roll without slip, so their
surface speeds are ``J @ (vx, vy, omega)`` (:mod:`firmware_model.kinematics`); the motor
rotors, turning ``gear_ratio`` times faster, add their reflected inertia
``rotor_inertia * gear_ratio**2 / wheel_radius**2`` along each wheel's drive direction. Each
wheel loses, along its drive direction, a Coulomb force ``rolling_resistance * m * g / 4``
(smoothed below ``stiction_speed_m_s``) and a viscous ``viscous_loss_n_s_m * s``
(:class:`~firmware_model.config.TractionConfig`).

:class:`WheelBenchPlant` is four lifted wheels: each a free rotor (reflected inertia only),
for a pure wheel step response without the robot's mass.

Both integrate with semi-implicit Euler at the physics step.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from firmware_model import kinematics
from firmware_model.config import GRAVITY_M_S2, PHYSICS_DT_S, RobotConfig

__all__ = ["RigidBodyPlant", "WheelBenchPlant", "reflected_rotor_mass"]


def reflected_rotor_mass(config: RobotConfig | None = None) -> float:
    """A motor rotor's inertia seen at the wheel contact, as a mass (kg) along ``t_j``."""
    cfg = RobotConfig() if config is None else config
    m, g = cfg.motor, cfg.geometry
    return m.rotor_inertia_kg_m2 * m.gear_ratio**2 / g.wheel_radius_m**2


class RigidBodyPlant:
    """Planar rigid-body robots driven by their wheel forces.

    Attributes:
        velocity: ``(n, 3)`` robot-frame ``(vx, vy, omega)``, m/s and rad/s.
        pose: ``(n, 3)`` world ``(x, y, theta)``, m and rad.

    Args:
        n_robots: number of robots.
        config: robot configuration (the default robot's when ``None``).
        dt: integration step, s (the firmware's ``physics_dt``).
        rotor_inertia: include the motors' reflected rotor inertia.
        losses: include the wheels' Coulomb and viscous losses.
        stiction_speed_m_s: below this surface speed the Coulomb loss is scaled down
            linearly (a numerical regularisation that avoids chatter at rest).
    """

    def __init__(
        self,
        n_robots: int,
        config: RobotConfig | None = None,
        dt: float = PHYSICS_DT_S,
        *,
        rotor_inertia: bool = True,
        losses: bool = True,
        stiction_speed_m_s: float = 0.01,
    ) -> None:
        cfg = RobotConfig() if config is None else config
        g = cfg.geometry
        self._n = int(n_robots)
        self._dt = float(dt)
        self._geometry = g
        self._mass = g.mass_kg
        self._j = kinematics.wheel_matrix(g)
        mass_matrix = np.diag([g.mass_kg, g.mass_kg, g.inertia_zz])
        if rotor_inertia:
            mass_matrix = mass_matrix + reflected_rotor_mass(cfg) * (self._j.T @ self._j)
        self._minv_t = np.linalg.inv(mass_matrix).T
        n_wheels = kinematics.N_WHEELS
        weight_share = g.mass_kg * GRAVITY_M_S2 / n_wheels
        self._coulomb = cfg.traction.rolling_resistance * weight_share if losses else 0.0
        self._viscous = cfg.traction.viscous_loss_n_s_m if losses else 0.0
        self._stiction = float(stiction_speed_m_s)
        self.velocity = np.zeros((self._n, 3), dtype=np.float64)
        self.pose = np.zeros((self._n, 3), dtype=np.float64)

    def reset(self) -> None:
        """Robots at rest at the origin."""
        self.velocity[...] = 0.0
        self.pose[...] = 0.0

    def wheel_speeds(self) -> NDArray[np.float64]:
        """``(n, 4)`` wheel surface speeds, m/s along each ``t_j`` (a new array)."""
        return self.velocity @ self._j.T

    def step(self, wheel_force: ArrayLike) -> None:
        """Advance one ``dt`` under ``(n, 4)`` wheel forces (N along each ``t_j``)."""
        f = np.asarray(wheel_force, dtype=np.float64).reshape(self._n, kinematics.N_WHEELS)
        v = self.velocity
        s = v @ self._j.T
        if self._coulomb or self._viscous:
            f = f - self._coulomb * np.clip(s / self._stiction, -1.0, 1.0) - self._viscous * s
        generalised = f @ self._j  # (Fx, Fy, Tz) robot frame
        omega = v[:, 2]
        # the robot frame rotates: d(v_body)/dt = a - omega x v_body
        generalised[:, 0] += self._mass * omega * v[:, 1]
        generalised[:, 1] -= self._mass * omega * v[:, 0]
        v += self._dt * (generalised @ self._minv_t)
        theta = self.pose[:, 2]
        c, sn = np.cos(theta), np.sin(theta)
        self.pose[:, 0] += self._dt * (c * v[:, 0] - sn * v[:, 1])
        self.pose[:, 1] += self._dt * (sn * v[:, 0] + c * v[:, 1])
        self.pose[:, 2] += self._dt * v[:, 2]


class WheelBenchPlant:
    """Lifted wheels: each wheel a free rotor with its motor's reflected inertia.

    Attributes:
        speed: ``(n, 4)`` wheel surface speeds, m/s along each ``t_j``.

    Args:
        n_robots: number of robots.
        config: robot configuration (the default robot's when ``None``).
        dt: integration step, s.
    """

    def __init__(
        self, n_robots: int, config: RobotConfig | None = None, dt: float = PHYSICS_DT_S
    ) -> None:
        self._inv_mass = 1.0 / reflected_rotor_mass(config)
        self._dt = float(dt)
        self.speed = np.zeros((int(n_robots), kinematics.N_WHEELS), dtype=np.float64)

    def step(self, wheel_force: ArrayLike) -> None:
        """Advance one ``dt`` under ``(n, 4)`` wheel forces."""
        f = np.asarray(wheel_force, dtype=np.float64).reshape(self.speed.shape)
        self.speed += self._dt * self._inv_mass * f
