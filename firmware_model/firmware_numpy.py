"""The NumPy reference of the firmware's C hot path (``csrc/firmware.c``).

:func:`receive` is ``fw_receive`` (communication and command modules), :func:`step` is
``fw_step`` (the ticks of one physics step), on the same ``fw_params`` and on a namespace
``b`` holding the arrays that ``fw_buffers`` points at (its attributes are
:data:`~firmware_model.native.BUFFER_FIELDS`). The model is
:class:`~firmware_model.firmware.Firmware`'s; both backends agree to the last bit.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
from numpy.typing import NDArray

from firmware_model import kinematics
from firmware_model.config import DIRECTION_STEPS, GeometryConfig
from firmware_model.native import Params

__all__ = ["receive", "step"]

ARM = 4
CHIP = 2
FORCED = 1
"""The kick mode's bits: arm, chip, forced."""


def receive(p: Params, b: SimpleNamespace, geometry: GeometryConfig) -> None:
    """``fw_receive``: the communication and command modules on the staged commands."""
    cmd = b.command
    missing = cmd[:, 0] == 0
    if missing.any():
        wf = p.watchdog_frames
        b.missed[missing] = np.minimum(b.missed[missing] + 1, wf)
        stop = missing & (b.missed >= wf)
        b.setpoint[stop] = 0.0
        b.dribbler_speed[stop] = 0.0
        b.armed[stop] = 0
    valid = ~missing
    if not valid.any():
        return
    c = cmd[valid]
    b.missed[valid] = 0
    speed = np.clip(c[:, 1], 0, p.speed_max)
    direction = c[:, 2] % DIRECTION_STEPS
    dribble = np.clip(c[:, 3], 0, p.dribble_max)
    angular = np.clip(c[:, 5], 0, p.angular_speed_max)
    power = np.clip(c[:, 6], 0, p.kick_power_max)
    mode = c[:, 7]
    vx, vy, w = kinematics.command_body_velocity(speed, direction, angular, c[:, 4])
    b.setpoint[valid] = kinematics.wheel_setpoints(vx, vy, w, geometry, limit=p.max_wheel_rad_s)
    b.dribbler_speed[valid] = dribble * p.dribbler_rad_s_per_level
    b.armed[valid] = (mode & ARM) != 0
    b.chip[valid] = (mode & CHIP) != 0
    b.forced[valid] = (mode & FORCED) != 0
    b.kick_power[valid] = power


def step(p: Params, b: SimpleNamespace, straight_table: NDArray, chip_table: NDArray) -> None:
    """``fw_step``: one physics step of firmware ticks (encoder, PID, motor, traction,
    kicker)."""
    s = b.wheel_speed
    setpoint = b.setpoint
    w_motor = s * p.motor_rad_s_per_mps
    increment = s * p.counts_per_tick_per_mps
    feed_forward = p.kff * setpoint
    friction = p.friction_torque * np.sign(w_motor)
    kp, ki_dt, kd_rate = p.kp, p.ki_dt, p.kd_rate
    ilim, tlim, intlim = p.current_limit, p.traction_limit, p.integral_limit
    fraction = b.encoder_fraction
    integral = b.integral
    prev_error = b.prev_error
    total = np.zeros_like(setpoint)
    for _ in range(p.ticks):
        fraction = fraction + increment
        counts = np.floor(fraction)
        fraction = fraction - counts
        measured = counts * p.wheel_rad_s_per_count
        error = setpoint - measured
        u = feed_forward + kp * error + integral + kd_rate * (error - prev_error)
        duty = np.clip(u, -1.0, 1.0)
        voltage = duty * p.battery_voltage
        i_raw = (voltage - p.torque_constant * w_motor) / p.resistance
        current = np.clip(i_raw, -ilim, ilim)
        torque = p.torque_constant * current - friction
        f_raw = torque * p.force_per_motor_torque
        force = np.clip(f_raw, -tlim, tlim)
        upper = (u > 1.0) | (i_raw > ilim) | (f_raw > tlim)
        lower = (u < -1.0) | (i_raw < -ilim) | (f_raw < -tlim)
        hold = (upper & (error > 0.0)) | (lower & (error < 0.0))
        integral = np.where(hold, integral, np.clip(integral + ki_dt * error, -intlim, intlim))
        prev_error = error
        total = total + force
    b.encoder_fraction[...] = fraction
    b.integral[...] = integral
    b.prev_error[...] = prev_error
    b.duty[...] = duty
    b.current[...] = current
    b.measured[...] = measured
    b.wheel_force[...] = total * p.inv_ticks

    v = b.capacitor_voltage.copy()
    b.kick_speed[...] = 0.0
    b.kick_chip[...] = 0
    can_fire = (b.kick_power >= p.min_kick_power) & ((b.forced != 0) | (b.ball_sensor != 0))
    for _ in range(p.ticks):
        v2 = v * v + p.charge_v2_per_tick
        v = np.where(v2 >= p.capacitor_full_v2, p.capacitor_full_v, np.sqrt(v2))
        fire = can_fire & (b.armed != 0) & (v >= p.ready_v)
        if fire.any():
            power = b.kick_power[fire]
            chip = b.chip[fire]
            b.kick_speed[fire] = np.where(chip != 0, chip_table[power], straight_table[power])
            b.kick_chip[fire] = chip
            b.armed[fire] = 0
            v[fire] = 0.0
    b.capacitor_voltage[...] = v
