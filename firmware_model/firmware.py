"""The robot's firmware, vectorised over robots (paper, section 2.3 and Fig. 5).

The modules of the robot control program, as the simulator sees them:

* **communication module** (:meth:`Firmware.receive`, once per 1/60 s frame): takes each
  robot's decoded :class:`~firmware_model.packet.RobotCommand`, or ``None`` for a frame
  that was lost or rejected (CRC / ECC failure). On ``None`` the last valid command stays
  in force; after ``communication.watchdog_frames`` consecutive misses the robot stops
  (wheel set-points zero, kicker disarmed, dribbler off). Given the frames' sequence numbers
  (:meth:`Firmware.stage_commands` ``sequence=``, :meth:`Firmware.stage_frames`), it ignores
  a frame older than the command in force: a command whose uint16 sequence ``s`` is equal to
  or behind the last applied ``L`` by less than half the sequence space (``(L - s) mod 65536
  < 32768``, so 65535 -> 0 is a step forward) is stale, counted in
  :attr:`~Firmware.stale_frames` and treated as a missed frame. Once the watchdog has
  stopped the robot any sequence is taken again (a host that restarted its counter is
  followed after ``watchdog_frames`` frames). Commands staged without a sequence are
  applied unchecked, as before.
* **command module** (also in :meth:`~Firmware.receive`): (speed, direction, omega) to
  body velocity to wheel surface speeds (:mod:`firmware_model.kinematics`) to wheel
  angular set-points ``s_j / wheel_radius`` (rad/s, :attr:`~Firmware.commanded_wheel_speed`).
  If any set-point exceeds :func:`~firmware_model.kinematics.max_wheel_speed` (a fraction
  ``pid.max_setpoint_fraction`` of the unloaded wheel speed at battery voltage), all four
  are scaled down by the same factor, which keeps the direction of motion and the ratio of
  translation to rotation. It also sets the dribbler level and the kicker's arm bit, mode
  and power.
* **motor control module** (:meth:`Firmware.step`, once per physics step): runs
  ``round(physics_dt * pid.rate_hz)`` firmware ticks. Each tick, for each wheel:

  1. encoder: the motor angle (wheel angle times ``gear_ratio``) advances by the measured
     wheel surface speed over one tick; the whole counts it crosses
     (``encoder_counts_per_rev`` per motor turn) give the measured wheel speed,
     ``counts * 2*pi / counts_per_rev / gear_ratio * rate_hz``;
  2. PID on the wheel speed error ``e`` (rad/s): ``u = kff * set + kp * e + I +
     kd * de/dt``; duty ``= clip(u, -1, 1)``, motor voltage ``= duty * battery_voltage``
     (PWM);
  3. motor, quasi-static: ``I = (V - k_M * omega_motor) / R`` clamped to
     ``±current_limit``; wheel torque ``(k_M * I - k_M * I_0 * sign(omega_motor)) *
     gear_ratio * gear_efficiency`` (the efficiency scales driving and braking alike);
     force ``= torque / wheel_radius``;
  4. traction: ``|F| <= friction_coefficient * mass * g / 4``;
  5. anti-windup: the integral ``I += ki * e * dt`` is held while the output is saturated
     (duty at ±1, current at its limit, or force at the traction limit) in the direction
     of ``e``, and is clamped to ``±integral_limit``. Holding it at the traction limit
     stands in for wheel slip, which the real encoder would see as a wheel that has
     caught up with its set-point.

  :attr:`~Firmware.wheel_force` is the mean force over the step's ticks.
* **kicker**: the boost converter charges the capacitor at constant power
  (``kicker.charge_power_w``, so empty to full takes ``charge_time_s``) up to
  ``full_voltage_v``. It fires, on the first tick that allows it, when armed, with power
  ``>= min_kick_power``, the capacitor at ``>= ready_fraction`` of full voltage, and either
  a forced kick or the ball sensor set. Straight kicks leave at ``straight_max_speed_m_s *
  power / 255``; chip kicks fly ``chip_max_distance_m * (a*p + b*p**2)`` (``p = power/255``,
  ``(a, b) = chip_fit``) when launched at ``chip_angle_deg``, so their speed is ``sqrt(d *
  g / sin(2 * angle))``. A kick empties the capacitor and disarms the kicker until the next
  *received* command with the arm bit: one kick per command, so a command held through
  missed frames kicks once, and a host that repeats an arming command every frame gets a
  kick every time the capacitor is ready again (``ready_fraction**2 * charge_time_s``,
  1.8 s by default). :attr:`~Firmware.kick_speed` is nonzero only in the step that fired.
* **dribbler**: roller speed ``level / 15 * max_roller_speed_rad_s``, immediately.
* **ball sensor**: :attr:`~Firmware.ball_sensor`, written by the simulator.

Measured with :mod:`firmware_model.plant` and the default config (1200 Hz PID, kp 0.025,
ki 0.3, 2048-count encoder, 600 Hz physics), and asserted in
``tests/firmware_model/test_firmware.py``:

* robot commanded 1 m/s forward from rest: the body speed reaches 90 % in 0.19 s (asserted
  < 0.25 s). The step is traction limited (about 4.8 m/s², all four wheels at ``mu * m * g
  / 4``); overshoot 0.1 %, mean error over the last 0.2 s of 1.5 s below 0.01 %;
* commanded 2 m/s: 90 % in 0.38 s (asserted < 0.5 s), the same steady-state accuracy;
* a pure wheel step (all four wheel set-points 20 rad/s: a spin in place): 90 % in 65 ms
  (asserted < 0.1 s);
* a lifted wheel (rotor inertia only, no traction limit) stepped to 40 rad/s: 90 % in 5 ms
  (asserted < 10 ms), overshoot under 1 %;
* a small step (1.00 to 1.05 m/s, no saturation): 90 % in 25 ms, 10 % overshoot;
* sideways at the traction limit the robot yaws a little (the rotors' inertia and the
  asymmetric wheel layout; about 8 degrees over a 2 m/s sideways start): the firmware has
  no heading loop, the host closes it.

Two backends run the same arithmetic: ``"c"`` (``csrc/firmware.c`` through ctypes, a few
microseconds per step for 12 robots) and ``"numpy"`` (the reference, vectorised over robots
and wheels, looping over ticks); ``"auto"`` takes C when it compiles and warns otherwise.
They agree to the last bit.
"""

from __future__ import annotations

import ctypes
import functools
import math
import operator
import struct
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from firmware_model import kinematics, native
from firmware_model.config import (
    ANGULAR_SPEED_MAX_DEG_S,
    DIRECTION_STEPS,
    GRAVITY_M_S2,
    KICK_POWER_MAX,
    PHYSICS_DT_S,
    SPEED_MAX_MM_S,
    RobotConfig,
)
from firmware_model.native import (
    BUFFER_FIELDS,
    CMD_FIELDS,
    Buffers,
    Params,
    data_address,
    select_backend,
)
from firmware_model.packet import RobotCommand

__all__ = [
    "BACKENDS",
    "SEQUENCE_MODULUS",
    "Firmware",
    "chip_kick_speed",
    "kick_speed_table",
    "sequence_is_stale",
    "straight_kick_speed",
]

BACKENDS = ("auto", "c", "numpy")

N_WHEELS = kinematics.N_WHEELS

_ARM = 4
_CHIP = 2
_FORCED = 1

_MAX_STAGED = 8  # frames of one delivery staged without allocating
SEQUENCE_MODULUS = 1 << 16
"""Frame sequence numbers are uint16 and wrap around (``firmware_model.frame``)."""
_HALF_SEQUENCE = SEQUENCE_MODULUS // 2

_COMMAND_FIELDS = operator.attrgetter(
    "speed", "direction", "dribble", "rotate_cw", "angular_speed", "kick_power", "kick_mode"
)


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


def sequence_is_stale(sequence: int | NDArray, last: int | NDArray) -> bool | NDArray:
    """Whether a frame with ``sequence`` is stale against the ``last`` one applied (the
    communication module's rule, see the module docstring): ``last >= 0`` and ``(last -
    sequence) mod 65536 < 32768``. ``last = -1`` means none applied yet (nothing is stale)."""
    s = np.asarray(sequence, dtype=np.int64)
    L = np.asarray(last, dtype=np.int64)
    out = (L >= 0) & (((L - s) & (SEQUENCE_MODULUS - 1)) < _HALF_SEQUENCE)
    return bool(out) if out.ndim == 0 else out


def _stage_numpy(
    rows: NDArray[np.int32],
    sequence: NDArray[np.int32],
    command: NDArray[np.int32],
    last_sequence: NDArray[np.int32],
    missed: NDArray[np.int32],
    watchdog_frames: int,
    stale: NDArray[np.int64],
) -> None:
    """The sequence check of staging, in NumPy (the reference of ``fw_stage`` in
    ``csrc/firmware.c``): ``rows`` (m, n, 8) and ``sequence`` (m, n) (-1: unchecked) of m
    frames in arrival order; writes each robot's last row taken into ``command`` (n, 8)
    (zeros when none) and updates ``last_sequence`` and ``stale`` (n,) in place."""
    last = np.where((missed > 0) & (missed >= watchdog_frames), -1, last_sequence)
    out = np.zeros(command.shape, dtype=np.int32)
    for r, s in zip(rows, sequence, strict=True):
        valid = r[:, 0] != 0
        checked = valid & (s >= 0)
        old = checked & (last >= 0) & (((last - s) & (SEQUENCE_MODULUS - 1)) < _HALF_SEQUENCE)
        take = valid & ~old
        stale += old
        last = np.where(take & checked, s & (SEQUENCE_MODULUS - 1), last)
        out[take] = r[take]
    command[...] = out
    last_sequence[...] = last


def _bind_stage(lib: ctypes.CDLL) -> Callable[..., None]:
    """``fw_stage`` of the firmware library, typed (idempotent)."""
    fn = lib.fw_stage
    if fn.argtypes is None:
        i32, ptr = ctypes.c_int32, ctypes.c_void_p
        fn.argtypes = [i32, i32, ptr, ptr, ptr, ptr, ptr, i32, ptr]
        fn.restype = None
    return fn


def _validate_config(cfg: RobotConfig) -> None:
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


def _build_params(cfg: RobotConfig, n_robots: int, ticks: int) -> Params:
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


def _sequence_row(sequence: int | Sequence[int | None] | None, n: int) -> list[int]:
    """One frame's sequence per robot as ints, -1 for none; raises ValueError when bad."""
    if sequence is None:
        return [-1] * n
    if isinstance(sequence, (int, np.integer)) and not isinstance(sequence, bool):
        values: list[int | None] = [int(sequence)] * n
    else:
        try:
            values = list(sequence)  # type: ignore[arg-type]
        except TypeError:
            raise ValueError(
                f"sequence must be an integer in 0..65535, one per robot, or None, got {sequence!r}"
            ) from None
        if len(values) != n:
            raise ValueError(f"expected {n} sequence numbers, got {len(values)}")
    out = []
    for v in values:
        if v is None:
            out.append(-1)
        elif isinstance(v, (int, np.integer)) and not isinstance(v, bool) and 0 <= v <= 0xFFFF:
            out.append(int(v))
        else:
            raise ValueError(f"a sequence number is an integer in 0..65535 or None, got {v!r}")
    return out


def _ticks_per_step(physics_dt: float, rate_hz: float) -> int:
    exact = physics_dt * rate_hz
    ticks = round(exact)
    if ticks < 1 or abs(exact - ticks) > 1e-6 * max(1.0, exact):
        raise ValueError(
            f"physics_dt * pid.rate_hz must be a whole number >= 1 of firmware ticks, got "
            f"{physics_dt} s * {rate_hz} Hz = {exact}"
        )
    return ticks


class Firmware:
    """The firmware of ``n_robots`` robots, one physics step at a time.

    Buffers (NumPy arrays, shape ``(n, 4)`` per wheel or ``(n,)`` per robot, float64
    C-contiguous unless noted). They are properties: write *into* them (``fw.ball_sensor[:]
    = ...``), and use :meth:`bind` to replace the three the simulator shares.

    ========================== ====== ========= ==============================================
    name                       shape  direction meaning
    ========================== ====== ========= ==============================================
    ``wheel_speed``            (n,4)  input     measured wheel surface speed, m/s along t_j
    ``ball_sensor``            (n,)   input     uint8, 1 = the ball sensor sees the ball
    ``wheel_force``            (n,4)  output    N along t_j at the contact, mean over a step
    ``kick_speed``             (n,)   output    ball speed (m/s) the kicker imparted this step
    ``kick_chip``              (n,)   output    uint8, 1 = that kick was a chip
    ``dribbler_speed``         (n,)   output    roller speed, rad/s
    ``commanded_wheel_speed``  (n,4)  state     PID set-points, wheel rad/s (not m/s)
    ``capacitor_voltage``      (n,)   state     kicker capacitor, V
    ``duty``                   (n,4)  state     last tick's PWM duty in [-1, 1]
    ``motor_current``          (n,4)  state     last tick's motor current, A
    ``measured_wheel_speed``   (n,4)  state     last tick's encoder wheel speed, rad/s
    ``integral``               (n,4)  state     PID integral term, duty
    ``kicker_armed``           (n,)   state     uint8
    ``missed_frames``          (n,)   state     int32, consecutive frames without a command
    ``last_sequence``          (n,)   state     int32, sequence of the command in force, -1
    ``stale_frames``           (n,)   counter   int64, commands ignored as stale
    ========================== ====== ========= ==============================================

    Per frame call :meth:`receive` (or :meth:`stage_commands` / :meth:`stage_frames`, then
    :meth:`receive_staged`), per physics step :meth:`step`. See the module docstring
    for the model and the measured step responses.

    Args:
        n_robots: number of robots (>= 1).
        config: robot configuration; the default robot's when ``None``.
        physics_dt: the simulator's step; ``physics_dt * pid.rate_hz`` must be a whole
            number of firmware ticks (>= 1).
        backend: ``"c"``, ``"numpy"`` or ``"auto"`` (C if it compiles, else NumPy with a
            :class:`RuntimeWarning`).

    Raises:
        ValueError: bad ``n_robots``, ``physics_dt``, ``backend`` or config.
        NativeBuildError: ``backend="c"`` and the C hot path cannot be built.
    """

    def __init__(
        self,
        n_robots: int,
        config: RobotConfig | None = None,
        physics_dt: float = PHYSICS_DT_S,
        backend: str = "auto",
    ) -> None:
        if int(n_robots) != n_robots or n_robots < 1:
            raise ValueError(f"n_robots must be a positive integer, got {n_robots}")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self._config = RobotConfig() if config is None else config
        _validate_config(self._config)
        n = self._n = int(n_robots)
        self._physics_dt = float(physics_dt)
        self._ticks = _ticks_per_step(self._physics_dt, self._config.pid.rate_hz)
        self._params = _build_params(self._config, n, self._ticks)
        self._straight_table, self._chip_table = (
            np.array(self._params.straight_speed, dtype=np.float64),
            np.array(self._params.chip_speed, dtype=np.float64),
        )

        def wheels() -> NDArray[np.float64]:
            return np.zeros((n, N_WHEELS), dtype=np.float64)

        def robots(dtype: type = np.float64) -> NDArray:
            return np.zeros(n, dtype=dtype)

        # inputs
        self._wheel_speed = wheels()
        self._ball_sensor = robots(np.uint8)
        self._command = np.zeros((n, CMD_FIELDS), dtype=np.int32)
        # outputs
        self._wheel_force = wheels()
        self._kick_speed = robots()
        self._kick_chip = robots(np.uint8)
        self._dribbler_speed = robots()
        # state
        self._setpoint = wheels()
        self._encoder_fraction = wheels()
        self._integral = wheels()
        self._prev_error = wheels()
        self._duty = wheels()
        self._current = wheels()
        self._measured = wheels()
        self._capacitor_voltage = robots()
        self._armed = robots(np.uint8)
        self._chip = robots(np.uint8)
        self._forced = robots(np.uint8)
        self._kick_power = robots(np.int32)
        self._missed = robots(np.int32)
        # communication module: sequence of the command in force (-1: none), stale frames
        self._last_sequence = np.full(n, -1, dtype=np.int32)
        self._stale = robots(np.int64)

        self._command_list = [0] * (n * CMD_FIELDS)
        self._pack_command = functools.partial(
            struct.Struct(f"={n * CMD_FIELDS}i").pack_into, memoryview(self._command).cast("B"), 0
        )
        # the rows and sequence numbers of up to _MAX_STAGED frames, packed in place before
        # fw_stage (slot 0: the one frame of stage_commands)
        self._rows_m = np.zeros((_MAX_STAGED, n, CMD_FIELDS), dtype=np.int32)
        self._seq_m = np.full((_MAX_STAGED, n), -1, dtype=np.int32)
        self._rows1, self._seq1 = self._rows_m[:1], self._seq_m[:1]
        self._row_struct = struct.Struct(f"={n * CMD_FIELDS}i")
        self._seq_struct = struct.Struct(f"={n}i")
        self._mv_rows = memoryview(self._rows_m).cast("B")
        self._mv_seq = memoryview(self._seq_m).cast("B")
        self._pack_rows = functools.partial(self._row_struct.pack_into, self._mv_rows, 0)
        self._pack_sequence = functools.partial(self._seq_struct.pack_into, self._mv_seq, 0)

        self._backend = self._select_backend(backend)
        self._buffers = Buffers()
        self._c_step = self._c_receive = self._c_stage = None
        self._refresh_pointers()
        self.reset()

    # ---------------------------------------------------------------- construction

    def _select_backend(self, backend: str) -> str:
        if backend == "numpy":
            return "numpy"
        self._lib = select_backend(backend, native.load, "firmware C hot path", stacklevel=3)
        return "numpy" if self._lib is None else "c"

    def _refresh_pointers(self) -> None:
        """Point the C buffer struct at the current arrays and rebuild the bound calls."""
        b = self._buffers
        for field in BUFFER_FIELDS:
            setattr(b, field, getattr(self, "_" + field).ctypes.data)
        if self._backend == "c":
            params = ctypes.addressof(self._params)
            buffers = ctypes.addressof(self._buffers)
            self._c_step = functools.partial(self._lib.fw_step, params, buffers)
            self._c_receive = functools.partial(self._lib.fw_receive, params, buffers)
            self._c_stage = _bind_stage(self._lib)
            self._step_impl = self._c_step
            self._receive_impl = self._c_receive
            self._stage_one = functools.partial(
                self._c_stage,
                self._n,
                1,
                *map(data_address, (self._rows1, self._seq1, self._command)),
                *map(data_address, (self._last_sequence, self._missed)),
                self._params.watchdog_frames,
                data_address(self._stale),
            )
        else:
            self._step_impl = self._step_numpy
            self._receive_impl = self._receive_numpy
            self._stage_one = self._stage_one_numpy

    # ---------------------------------------------------------------- properties

    @property
    def n_robots(self) -> int:
        return self._n

    @property
    def config(self) -> RobotConfig:
        return self._config

    @property
    def backend(self) -> str:
        """``"c"`` or ``"numpy"``: the backend in use."""
        return self._backend

    @property
    def native_structs(self) -> tuple[int, int]:
        """Addresses of this firmware's ``fw_params`` and ``fw_buffers`` structs, for a C
        caller of ``fw_step`` / ``fw_receive`` (``csrc/firmware.h``). Valid while the
        firmware lives, whatever the backend; :meth:`bind` updates the buffers in place."""
        return ctypes.addressof(self._params), ctypes.addressof(self._buffers)

    @property
    def physics_dt(self) -> float:
        return self._physics_dt

    @property
    def ticks_per_step(self) -> int:
        """Firmware ticks per :meth:`step`, ``physics_dt * pid.rate_hz``."""
        return self._ticks

    @property
    def max_wheel_speed(self) -> float:
        """The command module's cap on wheel set-points, wheel rad/s."""
        return self._params.max_wheel_rad_s

    @property
    def traction_limit(self) -> float:
        """The most force (N) one wheel can push, ``mu * m * g / 4``."""
        return self._params.traction_limit

    @property
    def wheel_speed(self) -> NDArray[np.float64]:
        """Input ``(n, 4)``: measured wheel surface speed, m/s along each t_j."""
        return self._wheel_speed

    @property
    def ball_sensor(self) -> NDArray[np.uint8]:
        """Input ``(n,)`` uint8: 1 when the ball sensor sees the ball."""
        return self._ball_sensor

    @property
    def wheel_force(self) -> NDArray[np.float64]:
        """Output ``(n, 4)``: force in N along each t_j at the contact, mean over the step."""
        return self._wheel_force

    @property
    def kick_speed(self) -> NDArray[np.float64]:
        """Output ``(n,)``: ball speed m/s imparted by a kick in the last step, else 0."""
        return self._kick_speed

    @property
    def kick_chip(self) -> NDArray[np.uint8]:
        """Output ``(n,)`` uint8: 1 when the last step's kick was a chip kick."""
        return self._kick_chip

    @property
    def dribbler_speed(self) -> NDArray[np.float64]:
        """Output ``(n,)``: dribbler roller speed, rad/s."""
        return self._dribbler_speed

    @property
    def commanded_wheel_speed(self) -> NDArray[np.float64]:
        """State ``(n, 4)``: the PID set-points in wheel rad/s (``s_j / wheel_radius``).

        :meth:`receive` writes them; a bench test may write into them directly.
        """
        return self._setpoint

    @property
    def capacitor_voltage(self) -> NDArray[np.float64]:
        """State ``(n,)``: kicker capacitor voltage, V."""
        return self._capacitor_voltage

    @property
    def duty(self) -> NDArray[np.float64]:
        """State ``(n, 4)``: the last tick's saturated PWM duty, in [-1, 1]."""
        return self._duty

    @property
    def motor_voltage(self) -> NDArray[np.float64]:
        """``duty * battery_voltage`` (a new array), V."""
        return self._duty * self._config.motor.battery_voltage_v

    @property
    def motor_current(self) -> NDArray[np.float64]:
        """State ``(n, 4)``: the last tick's motor current after the driver's limit, A."""
        return self._current

    @property
    def measured_wheel_speed(self) -> NDArray[np.float64]:
        """State ``(n, 4)``: the last tick's encoder-derived wheel speed, rad/s."""
        return self._measured

    @property
    def integral(self) -> NDArray[np.float64]:
        """State ``(n, 4)``: the PID's integral term, in duty."""
        return self._integral

    @property
    def kicker_armed(self) -> NDArray[np.uint8]:
        """State ``(n,)`` uint8: 1 while the kicker waits to fire."""
        return self._armed

    @property
    def missed_frames(self) -> NDArray[np.int32]:
        """State ``(n,)`` int32: consecutive frames without a valid command (capped)."""
        return self._missed

    @property
    def last_sequence(self) -> NDArray[np.int32]:
        """State ``(n,)`` int32: sequence number of the command in force, -1 when none (or
        when the watchdog has stopped the robot and the next frame is taken whatever its
        sequence)."""
        return self._last_sequence

    @property
    def stale_frames(self) -> NDArray[np.int64]:
        """Counter ``(n,)`` int64: commands ignored as stale (not newer than the one in
        force) since the last :meth:`reset`."""
        return self._stale

    # ---------------------------------------------------------------- binding

    def _check(
        self, arr: object, name: str, shapes: tuple, dtypes: tuple, writeable: bool
    ) -> NDArray:
        if not isinstance(arr, np.ndarray):
            raise ValueError(f"{name} must be a numpy array, got {type(arr).__name__}")
        if arr.dtype not in dtypes:
            raise ValueError(
                f"{name} must have dtype {' or '.join(map(str, dtypes))}, got {arr.dtype}"
            )
        if arr.shape not in shapes:
            raise ValueError(
                f"{name} must have shape {' or '.join(map(str, shapes))}, got {arr.shape}"
            )
        if not arr.flags.c_contiguous or not arr.flags.aligned:
            raise ValueError(f"{name} must be C-contiguous and aligned")
        if writeable and not arr.flags.writeable:
            raise ValueError(f"{name} must be writeable")
        return arr.reshape(shapes[-1])

    def bind(
        self,
        wheel_speed: NDArray[np.float64] | None = None,
        wheel_force: NDArray[np.float64] | None = None,
        ball_sensor: NDArray[np.uint8] | None = None,
        command: NDArray[np.int32] | None = None,
        *,
        missed: NDArray[np.int32] | None = None,
        last_sequence: NDArray[np.int32] | None = None,
        stale_frames: NDArray[np.int64] | None = None,
    ) -> None:
        """Share caller-owned arrays instead of the firmware's own, so nothing is copied.

        For example numpy views of ``MjData.actuator_velocity`` and ``MjData.ctrl``. The
        arrays are used in place from now on (the firmware keeps a reference); pointers are
        taken once, here.

        Args:
            wheel_speed: float64, C-contiguous, shape ``(n*4,)`` or ``(n, 4)``; read only.
            wheel_force: float64, C-contiguous, writeable, shape ``(n*4,)`` or ``(n, 4)``.
            ball_sensor: uint8 or bool, C-contiguous, shape ``(n,)``; read only.
            command: int32, C-contiguous, writeable, shape ``(n, 8)``: the command buffer
                that :meth:`stage_commands` writes and the communication module reads (rows
                ``valid, speed, direction, dribble, rotate_cw, angular, power, mode``), so
                that a batched caller can stage many robots' commands with one array write.
            missed, last_sequence, stale_frames: int32, int32 and int64, C-contiguous,
                writeable, shape ``(n,)``: the communication module's state (see the
                properties of those names), so that a batched caller can run ``fw_stage``
                over many fields' robots in one call. The current values are copied in.

        Raises:
            ValueError: wrong type, dtype, shape, layout or (for ``wheel_force``) a
                read-only array. Nothing is bound then.
        """
        n = self._n
        wheel_shapes = ((n * N_WHEELS,), (n, N_WHEELS))
        f64 = (np.dtype(np.float64),)
        new = {}
        if wheel_speed is not None:
            new["_wheel_speed"] = self._check(wheel_speed, "wheel_speed", wheel_shapes, f64, False)
        if wheel_force is not None:
            new["_wheel_force"] = self._check(wheel_force, "wheel_force", wheel_shapes, f64, True)
        if ball_sensor is not None:
            dtypes = (np.dtype(np.uint8), np.dtype(np.bool_))
            arr = self._check(ball_sensor, "ball_sensor", ((n,),), dtypes, False)
            new["_ball_sensor"] = arr.view(np.uint8)
        if command is not None:
            i32 = (np.dtype(np.int32),)
            new["_command"] = self._check(command, "command", ((n, CMD_FIELDS),), i32, True)
        for name, arr, dtype in (
            ("missed", missed, np.int32),
            ("last_sequence", last_sequence, np.int32),
            ("stale", stale_frames, np.int64),
        ):
            if arr is not None:
                label = "stale_frames" if name == "stale" else name
                new["_" + name] = self._check(arr, label, ((n,),), (np.dtype(dtype),), True)
        for key in ("_missed", "_last_sequence", "_stale"):
            if key in new:
                new[key][...] = getattr(self, key)
        for key, value in new.items():
            setattr(self, key, value)
        self._pack_command = functools.partial(
            struct.Struct(f"={n * CMD_FIELDS}i").pack_into, memoryview(self._command).cast("B"), 0
        )
        self._refresh_pointers()

    # ---------------------------------------------------------------- reset

    def reset(self, robots: Sequence[int] | None = None, *, capacitor_full: bool = True) -> None:
        """Zero the firmware state and outputs (of ``robots``, or of all).

        Set-points, encoder, PID, forces, kick outputs, dribbler, arm state, watchdog
        counter and stale-frame counter go to zero; no sequence is in force. The inputs
        (``wheel_speed``, ``ball_sensor``) are left alone.

        Args:
            robots: robot indices to reset; all when ``None``.
            capacitor_full: start with the capacitor at full voltage (else empty).
        """
        idx = slice(None) if robots is None else np.asarray(robots, dtype=np.intp)
        for arr in (
            self._wheel_force,
            self._kick_speed,
            self._kick_chip,
            self._dribbler_speed,
            self._setpoint,
            self._encoder_fraction,
            self._integral,
            self._prev_error,
            self._duty,
            self._current,
            self._measured,
            self._armed,
            self._chip,
            self._forced,
            self._kick_power,
            self._missed,
            self._command,
        ):
            arr[idx] = 0
        full = self._config.kicker.full_voltage_v
        self._capacitor_voltage[idx] = full if capacitor_full else 0.0
        self._last_sequence[idx] = -1
        self._stale[idx] = 0

    # ---------------------------------------------------------------- the loop

    def receive(
        self,
        commands: Sequence[RobotCommand | None],
        sequence: int | Sequence[int | None] | None = None,
    ) -> None:
        """One radio frame: the communication and command modules.

        Args:
            commands: one entry per robot, in robot order: its decoded command, or ``None``
                when its command was lost or rejected this frame.
            sequence: the frame's sequence number(s), as for :meth:`stage_commands`.

        Raises:
            ValueError: ``len(commands) != n_robots``, or a bad ``sequence``.
        """
        self.stage_commands(commands, sequence)
        self._receive_impl()

    def stage_commands(
        self,
        commands: Sequence[RobotCommand | None],
        sequence: int | Sequence[int | None] | None = None,
    ) -> None:
        """Write one frame's commands into the command buffer without running the
        communication and command modules; :meth:`receive_staged` (or a C caller of
        ``fw_receive``, see :attr:`native_structs`) runs them later. Call it once per
        delivery (several frames delivered at once: :meth:`stage_frames`).

        Args:
            commands: as for :meth:`receive`.
            sequence: None: the commands are applied unchecked (no sequence number). Else
                the sequence number (0-65535) of the frame, for every robot, or one per
                robot (None for a robot without one): a command not newer than the one in
                force is stale (module docstring), staged as a missed frame and counted
                in :attr:`stale_frames`.

        Raises:
            ValueError: ``len(commands) != n_robots``, or a bad ``sequence``.
        """
        if len(commands) != self._n:
            raise ValueError(f"expected {self._n} commands, got {len(commands)}")
        if sequence is None:
            self._pack_command(*self._flat(commands))
            return
        if type(sequence) is int and 0 <= sequence <= 0xFFFF:  # the common case, fast
            self._pack_sequence(*[sequence] * self._n)
        else:
            self._pack_sequence(*_sequence_row(sequence, self._n))
        self._pack_rows(*self._flat(commands))
        self._stage_one()

    def _flat(self, commands: Sequence[RobotCommand | None]) -> list[int]:
        """One frame's commands as the command buffer's flat int list (a row whose valid
        field is 0 keeps stale values in its other fields; nothing reads them)."""
        flat = self._command_list
        get = _COMMAND_FIELDS
        o = 0
        for c in commands:
            if c is None:
                flat[o] = 0
            else:
                flat[o] = 1
                flat[o + 1 : o + CMD_FIELDS] = get(c)
            o += CMD_FIELDS
        return flat

    def stage_frames(
        self,
        frames: Sequence[tuple[Sequence[RobotCommand | None], int | Sequence[int | None] | None]],
    ) -> None:
        """Stage the frames that one delivery brings, in arrival order: ``(commands,
        sequence)`` pairs as for :meth:`stage_commands`. Each robot gets the last of its
        commands that is not stale against the command in force and the frames before it
        (a frame overtaken by a newer one in the same delivery is stale too); none of them:
        a missed frame.

        Raises:
            ValueError: a frame without ``n_robots`` commands, or a bad ``sequence``.
        """
        if len(frames) == 1:  # the common case: one frame per delivery
            commands, sequence = frames[0]
            if sequence is None:
                sequence = [None] * self._n
            self.stage_commands(commands, sequence)
            return
        n = self._n
        m = len(frames)
        if m > _MAX_STAGED:
            rows = np.zeros((m, n, CMD_FIELDS), dtype=np.int32)
            seq = np.empty((m, n), dtype=np.int32)
        else:
            rows, seq = self._rows_m[:m], self._seq_m[:m]
        row_bytes, seq_bytes = self._row_struct.size, self._seq_struct.size
        mv_rows, mv_seq = memoryview(rows).cast("B"), memoryview(seq).cast("B")
        for f, (commands, sequence) in enumerate(frames):
            if len(commands) != n:
                raise ValueError(f"expected {n} commands, got {len(commands)}")
            if type(sequence) is int and 0 <= sequence <= 0xFFFF:
                self._seq_struct.pack_into(mv_seq, f * seq_bytes, *[sequence] * n)
            else:
                self._seq_struct.pack_into(mv_seq, f * seq_bytes, *_sequence_row(sequence, n))
            self._row_struct.pack_into(mv_rows, f * row_bytes, *self._flat(commands))
        self._stage_sequenced(rows, seq)

    def _stage_one_numpy(self) -> None:
        self._stage_sequenced(self._rows1, self._seq1)

    def _stage_sequenced(self, rows: NDArray[np.int32], seq: NDArray[np.int32]) -> None:
        """``fw_stage`` (C backend) or :func:`_stage_numpy` on (m, n, 8) rows."""
        wf = self._params.watchdog_frames
        if self._backend == "c":
            self._c_stage(
                self._n,
                rows.shape[0],
                data_address(rows),
                data_address(seq),
                data_address(self._command),
                data_address(self._last_sequence),
                data_address(self._missed),
                wf,
                data_address(self._stale),
            )
        else:
            _stage_numpy(
                rows, seq, self._command, self._last_sequence, self._missed, wf, self._stale
            )

    def receive_staged(self) -> None:
        """Run the communication and command modules on the commands that
        :meth:`stage_commands` wrote (``receive(c)`` is ``stage_commands(c)`` then this)."""
        self._receive_impl()

    def step(self) -> None:
        """One physics step: ``ticks_per_step`` firmware ticks (encoder, PID, motor,
        traction, kicker); writes ``wheel_force``, ``kick_speed`` and ``kick_chip``."""
        self._step_impl()

    # ---------------------------------------------------------------- NumPy backend

    def _receive_numpy(self) -> None:
        p = self._params
        cmd = self._command
        missing = cmd[:, 0] == 0
        if missing.any():
            wf = p.watchdog_frames
            self._missed[missing] = np.minimum(self._missed[missing] + 1, wf)
            stop = missing & (self._missed >= wf)
            self._setpoint[stop] = 0.0
            self._dribbler_speed[stop] = 0.0
            self._armed[stop] = 0
        valid = ~missing
        if not valid.any():
            return
        c = cmd[valid]
        self._missed[valid] = 0
        speed = np.clip(c[:, 1], 0, p.speed_max)
        direction = c[:, 2] % DIRECTION_STEPS
        dribble = np.clip(c[:, 3], 0, p.dribble_max)
        angular = np.clip(c[:, 5], 0, p.angular_speed_max)
        power = np.clip(c[:, 6], 0, p.kick_power_max)
        mode = c[:, 7]
        vx, vy, w = kinematics.command_body_velocity(speed, direction, angular, c[:, 4])
        self._setpoint[valid] = kinematics.wheel_setpoints(
            vx, vy, w, self._config.geometry, limit=p.max_wheel_rad_s
        )
        self._dribbler_speed[valid] = dribble * p.dribbler_rad_s_per_level
        self._armed[valid] = (mode & _ARM) != 0
        self._chip[valid] = (mode & _CHIP) != 0
        self._forced[valid] = (mode & _FORCED) != 0
        self._kick_power[valid] = power

    def _step_numpy(self) -> None:
        p = self._params
        s = self._wheel_speed
        setpoint = self._setpoint
        w_motor = s * p.motor_rad_s_per_mps
        increment = s * p.counts_per_tick_per_mps
        feed_forward = p.kff * setpoint
        friction = p.friction_torque * np.sign(w_motor)
        kp, ki_dt, kd_rate = p.kp, p.ki_dt, p.kd_rate
        ilim, tlim, intlim = p.current_limit, p.traction_limit, p.integral_limit
        fraction = self._encoder_fraction
        integral = self._integral
        prev_error = self._prev_error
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
        self._encoder_fraction[...] = fraction
        self._integral[...] = integral
        self._prev_error[...] = prev_error
        self._duty[...] = duty
        self._current[...] = current
        self._measured[...] = measured
        self._wheel_force[...] = total * p.inv_ticks

        v = self._capacitor_voltage.copy()
        self._kick_speed[...] = 0.0
        self._kick_chip[...] = 0
        can_fire = (self._kick_power >= p.min_kick_power) & (
            (self._forced != 0) | (self._ball_sensor != 0)
        )
        for _ in range(p.ticks):
            v2 = v * v + p.charge_v2_per_tick
            v = np.where(v2 >= p.capacitor_full_v2, p.capacitor_full_v, np.sqrt(v2))
            fire = can_fire & (self._armed != 0) & (v >= p.ready_v)
            if fire.any():
                power = self._kick_power[fire]
                chip = self._chip[fire]
                self._kick_speed[fire] = np.where(
                    chip != 0, self._chip_table[power], self._straight_table[power]
                )
                self._kick_chip[fire] = chip
                self._armed[fire] = 0
                v[fire] = 0.0
        self._capacitor_voltage[...] = v
