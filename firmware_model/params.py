"""The firmware's constants: the kicker's ball speeds and the ``fw_params`` struct.

:func:`build_params` derives, once per :class:`~firmware_model.firmware.Firmware`, every
constant the tick loop and the command module need (both backends read the same struct);
:func:`straight_kick_speed` and :func:`chip_kick_speed` are the kicker's model (see the
firmware's module docstring), tabulated per kick power by :func:`kick_speed_table`.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from firmware_model import kinematics
from firmware_model.config import (
    ANGULAR_SPEED_MAX_DEG_S,
    GRAVITY_M_S2,
    KICK_POWER_MAX,
    SPEED_MAX_MM_S,
    RobotConfig,
)
from firmware_model.native import Params

__all__ = [
    "build_params",
    "chip_kick_speed",
    "kick_speed_table",
    "straight_kick_speed",
    "ticks_per_step",
    "validate_config",
]

N_WHEELS = kinematics.N_WHEELS


def straight_kick_speed(power: int | NDArray, config: RobotConfig | None = None) -> NDArray:
    """Ball speed (m/s) of a straight kick: linear in power, ``straight_max_speed`` at 255."""
    k = (config or RobotConfig()).kicker
    p = np.asarray(power, dtype=np.float64) / KICK_POWER_MAX
    return k.straight_max_speed_m_s * p


def chip_kick_speed(power: int | NDArray, config: RobotConfig | None = None) -> NDArray:
    """Launch speed (m/s) of a chip kick that flies ``chip_max_distance * (a*p + b*p**2)``.

    The flight distance of a ball launched at angle ``theta`` with speed ``v`` is
    ``v**2 * sin(2*theta) / g`` (no drag), so ``v = sqrt(d * g / sin(2*theta))``.
    """
    k = (config or RobotConfig()).kicker
    a, b = k.chip_fit
    p = np.asarray(power, dtype=np.float64) / KICK_POWER_MAX
    distance = k.chip_max_distance_m * (a * p + b * p * p)
    return np.sqrt(distance * GRAVITY_M_S2 / math.sin(2.0 * math.radians(k.chip_angle_deg)))


def kick_speed_table(config: RobotConfig | None = None) -> tuple[NDArray, NDArray]:
    """``(straight, chip)`` ball speeds for each of the 256 kick powers."""
    powers = np.arange(KICK_POWER_MAX + 1)
    return straight_kick_speed(powers, config), chip_kick_speed(powers, config)


def validate_config(cfg: RobotConfig) -> None:
    """Raise ValueError for a config the firmware cannot run (its error messages)."""
    k = cfg.kicker
    a, b = k.chip_fit
    if abs(a + b - 1.0) > 1e-9:
        raise ValueError(f"kicker.chip_fit must sum to 1 (p = 1 is the maximum), got {a + b}")
    if not 0.0 < k.chip_angle_deg < 90.0:
        raise ValueError(f"kicker.chip_angle_deg must be in (0, 90), got {k.chip_angle_deg}")
    if not 0.0 < k.ready_fraction <= 1.0:
        raise ValueError(f"kicker.ready_fraction must be in (0, 1], got {k.ready_fraction}")
    if cfg.communication.watchdog_frames < 0:
        raise ValueError("communication.watchdog_frames must be >= 0")
    if cfg.dribbler.levels < 2:
        raise ValueError("dribbler.levels must be >= 2")
    if cfg.pid.encoder_counts_per_rev < 1:
        raise ValueError("pid.encoder_counts_per_rev must be >= 1")


def build_params(cfg: RobotConfig, n_robots: int, ticks: int) -> Params:
    """Every constant the tick loop and the command module need, derived once."""
    g, m, pid, k = cfg.geometry, cfg.motor, cfg.pid, cfg.kicker
    rate = pid.rate_hz
    dt_tick = 1.0 / rate
    kff = pid.kff
    if kff is None:
        kff = m.torque_constant_nm_a * m.gear_ratio / m.battery_voltage_v
    p = Params()
    p.n_robots = n_robots
    p.ticks = ticks
    p.watchdog_frames = cfg.communication.watchdog_frames
    p.min_kick_power = k.min_kick_power
    p.speed_max = SPEED_MAX_MM_S
    p.angular_speed_max = ANGULAR_SPEED_MAX_DEG_S
    p.dribble_max = cfg.dribbler.levels - 1
    p.kick_power_max = KICK_POWER_MAX
    # encoder: counts per metre of surface travel = gear / (2 pi r) * counts_per_rev
    counts_per_m = m.gear_ratio / (2.0 * math.pi * g.wheel_radius_m) * pid.encoder_counts_per_rev
    p.counts_per_tick_per_mps = counts_per_m * dt_tick
    p.wheel_rad_s_per_count = 2.0 * math.pi / pid.encoder_counts_per_rev / m.gear_ratio * rate
    p.kp = pid.kp
    p.ki_dt = pid.ki * dt_tick
    p.kd_rate = pid.kd * rate
    p.kff = kff
    p.integral_limit = pid.integral_limit
    p.battery_voltage = m.battery_voltage_v
    p.torque_constant = m.torque_constant_nm_a
    p.resistance = m.resistance_ohm
    p.friction_torque = m.torque_constant_nm_a * m.no_load_current_a
    p.current_limit = m.current_limit_a
    p.motor_rad_s_per_mps = m.gear_ratio / g.wheel_radius_m
    p.force_per_motor_torque = m.gear_ratio * m.gear_efficiency / g.wheel_radius_m
    p.traction_limit = cfg.traction.friction_coefficient * g.mass_kg * GRAVITY_M_S2 / N_WHEELS
    p.inv_ticks = 1.0 / ticks
    p.capacitor_full_v = k.full_voltage_v
    p.capacitor_full_v2 = k.full_voltage_v * k.full_voltage_v
    p.charge_v2_per_tick = 2.0 * k.charge_power_w * dt_tick / k.capacitance_f
    p.ready_v = k.ready_fraction * k.full_voltage_v
    wm = kinematics.wheel_matrix(g)
    for j in range(N_WHEELS):
        for c in range(3):
            p.wheel_matrix[j][c] = float(wm[j, c])
    p.inv_wheel_radius = 1.0 / g.wheel_radius_m
    p.max_wheel_rad_s = kinematics.max_wheel_speed(m, pid)
    p.mm_to_m = kinematics.MM_TO_M
    p.deg_to_rad = kinematics.DEG_TO_RAD
    p.dribbler_rad_s_per_level = cfg.dribbler.max_roller_speed_rad_s / (cfg.dribbler.levels - 1)
    cos, sin = kinematics.direction_table()
    p.cos_table[:] = cos.tolist()
    p.sin_table[:] = sin.tolist()
    straight, chip = kick_speed_table(cfg)
    p.straight_speed[:] = straight.tolist()
    p.chip_speed[:] = chip.tolist()
    return p


def ticks_per_step(physics_dt: float, rate_hz: float) -> int:
    """Firmware ticks per physics step, ``physics_dt * rate_hz``; ValueError unless whole."""
    exact = physics_dt * rate_hz
    ticks = round(exact)
    if ticks < 1 or abs(exact - ticks) > 1e-6 * max(1.0, exact):
        raise ValueError(
            f"physics_dt * pid.rate_hz must be a whole number >= 1 of firmware ticks, got "
            f"{physics_dt} s * {rate_hz} Hz = {exact}"
        )
    return ticks
