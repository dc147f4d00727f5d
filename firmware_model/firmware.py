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
import operator
from collections.abc import Sequence
from types import SimpleNamespace

import numpy as np
from numpy.typing import NDArray

from firmware_model import firmware_numpy, kinematics, native
from firmware_model.config import (
    PHYSICS_DT_S,
    RobotConfig,
)
from firmware_model.native import (
    BUFFER_FIELDS,
    CMD_FIELDS,
    Buffers,
    select_backend,
)
from firmware_model.packet import RobotCommand
from firmware_model.params import build_params, ticks_per_step, validate_config
from firmware_model.sequence import FrameStager

__all__ = [
    "BACKENDS",
    "Firmware",
]

BACKENDS = ("auto", "c", "numpy")

N_WHEELS = kinematics.N_WHEELS

_COMMAND_FIELDS = operator.attrgetter(
    "speed", "direction", "dribble", "rotate_cw", "angular_speed", "kick_power", "kick_mode"
)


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
        validate_config(self._config)
        n = self._n = int(n_robots)
        self._physics_dt = float(physics_dt)
        self._ticks = ticks_per_step(self._physics_dt, self._config.pid.rate_hz)
        self._params = build_params(self._config, n, self._ticks)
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
        self._backend = self._select_backend(backend)
        self._buffers = Buffers()
        self._c_step = self._c_receive = None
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
            self._step_impl = self._c_step
            self._receive_impl = self._c_receive
        else:
            arrays = SimpleNamespace(**{f: getattr(self, "_" + f) for f in BUFFER_FIELDS})
            self._step_impl = functools.partial(
                firmware_numpy.step, self._params, arrays, self._straight_table, self._chip_table
            )
            self._receive_impl = functools.partial(
                firmware_numpy.receive, self._params, arrays, self._config.geometry
            )
        self._stager = FrameStager(
            self._command,
            self._last_sequence,
            self._missed,
            self._stale,
            self._params.watchdog_frames,
            self._flat,
            self._lib if self._backend == "c" else None,
        )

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
        self._stager.stage_commands(commands, sequence)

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
        self._stager.stage_frames(frames)

    def receive_staged(self) -> None:
        """Run the communication and command modules on the commands that
        :meth:`stage_commands` wrote (``receive(c)`` is ``stage_commands(c)`` then this)."""
        self._receive_impl()

    def step(self) -> None:
        """One physics step: ``ticks_per_step`` firmware ticks (encoder, PID, motor,
        traction, kicker); writes ``wheel_force``, ``kick_speed`` and ``kick_chip``."""
        self._step_impl()
