"""The policy's action and its path to the wire.

A policy (learned or classical) acts with a normalised robot-frame command; this module turns
it into the Table 2 :class:`~firmware_model.packet.RobotCommand` the radio carries, and back.
The simulator and the host use this one function, so a trained policy meets on the robot
exactly the quantisation it met in training.

Action vector (float, nominally in [-1, 1]):

====  ==========  ==========================================================================
idx   name        meaning
====  ==========  ==========================================================================
0     vx          robot-frame velocity to the front, times ``max_speed_m_s``
1     vy          robot-frame velocity to the left, times ``max_speed_m_s``
2     omega       yaw rate (counter-clockwise positive), times ``max_angular_speed_rad_s``
3     kick        > 0 arms the kicker with power ``round(kick * 255)``; <= 0: no kick
4     chip        > 0 selects the chip kicker for that kick, else straight
5     dribble     dribbler level ``round((dribble + 1) / 2 * 15)``
====  ==========  ==========================================================================

Out-of-range values are not an error: they follow the packet's documented clamp (speed to
4095 mm/s keeping the direction, angular speed to 2047 deg/s, kick power to 255, dribble to
0..15). NaN or infinite values raise ``ValueError`` naming the agent and the entry. Kicks
are "normal" (fire when the ball sensor sees the ball) unless ``forced_kick`` is set.

The quantisation is written once, over ``K`` fields: :func:`actions_to_command_rows` gives
the firmware's command-buffer rows (:data:`COMMAND_ROW_FIELDS`), what
:meth:`~firmware_model.firmware.Firmware.stage_commands` writes for the commands;
:func:`actions_to_commands` and :func:`action_to_command` are its one-field call, read back
as :class:`~firmware_model.packet.RobotCommand`; :func:`command_rows_to_commands` and
:func:`command_rows_to_actions` read rows back. It runs in C (``csrc/action_batch.c``,
loaded by :mod:`host._native`) where that compiles and in NumPy, the reference, otherwise
(``backend=``, :func:`command_rows_backend`); the two agree bit for bit.
"""

from __future__ import annotations

import ctypes
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from firmware_model.config import (
    ANGULAR_SPEED_MAX_DEG_S,
    DIRECTION_STEPS,
    DRIBBLE_MAX,
    KICK_POWER_MAX,
    ROBOT_ID_MAX,
    SPEED_MAX_MM_S,
)
from firmware_model.native import CMD_FIELDS, ProcessKernel, data_address
from firmware_model.packet import (
    _SATURATE,
    _TIE_BAND,
    DIRECTION_STEP_RAD,
    KICK_ARM,
    KICK_CHIP,
    KICK_FORCED,
    RobotCommand,
    _quantize,
)
from host import _native

ACTION_NAMES = ("vx", "vy", "omega", "kick", "chip", "dribble")
ACTION_SIZE = len(ACTION_NAMES)
ACTION_LATERAL = np.array([False, True, True, False, False, False])
"""Entries whose sign flips when the field is mirrored across its long axis."""
COMMAND_ROW_FIELDS = (
    "valid",
    "speed",
    "direction",
    "dribble",
    "rotate_cw",
    "angular_speed",
    "kick_power",
    "kick_mode",
)
"""Columns of a command row: the firmware's command buffer (``CMD_FIELDS``), as
:meth:`~firmware_model.firmware.Firmware.stage_commands` writes it."""
assert len(COMMAND_ROW_FIELDS) == CMD_FIELDS


@dataclass(frozen=True)
class ActionConfig:
    """Scales of the normalised action.

    Attributes:
        max_speed_m_s: speed at |action| = 1; defaults to the packet's 4.095 m/s.
        max_angular_speed_rad_s: yaw rate at |omega| = 1 (default 4*pi rad/s; the packet
            carries up to 2047 deg/s = 35.7 rad/s, beyond which it clamps).
        forced_kick: kick in forced mode (fire at once) instead of normal mode.
    """

    max_speed_m_s: float = SPEED_MAX_MM_S / 1000.0
    max_angular_speed_rad_s: float = 4.0 * math.pi
    forced_kick: bool = False


def action_to_command(
    action: np.ndarray, robot_id: int, config: ActionConfig, agent: str = "agent"
) -> RobotCommand:
    """Quantise one normalised action into the robot's wire command.

    Args:
        action: (6,) normalised action (see the module table).
        robot_id: the robot's id on the wire (0-15).
        config: action scales.
        agent: name used in error messages.

    Raises:
        ValueError: if the action has the wrong shape or a NaN/infinite entry.
    """
    a = np.asarray(action, dtype=np.float64)
    if a.shape != (ACTION_SIZE,):
        raise ValueError(f"action of {agent} must have shape ({ACTION_SIZE},), got {a.shape}")
    return actions_to_commands(a[None, :], np.array([robot_id]), config, (agent,))[0]


def command_to_action(cmd: RobotCommand, config: ActionConfig) -> np.ndarray:
    """The normalised action that quantises to ``cmd`` (the prior's command as an action).

    ``action_to_command(command_to_action(c), ...)`` returns ``c`` up to the packet's own
    rounding; kick power 0 maps to kick = -1 (no kick).
    """
    vx, vy, omega = cmd.to_si()
    s = config.max_speed_m_s
    kick = cmd.kick_power / KICK_POWER_MAX if cmd.kick_armed and cmd.kick_power > 0 else -1.0
    chip = 1.0 if cmd.kick_chip else -1.0
    dribble = 2.0 * cmd.dribble / DRIBBLE_MAX - 1.0
    return np.array(
        [vx / s, vy / s, omega / config.max_angular_speed_rad_s, kick, chip, dribble],
        dtype=np.float64,
    )


def actions_to_commands(
    actions: np.ndarray,
    robot_ids: np.ndarray,
    config: ActionConfig,
    agents: list[str] | tuple[str, ...],
) -> list[RobotCommand]:
    """:func:`action_to_command` for many robots at once: :func:`actions_to_command_rows`
    of one field, as commands.

    Args:
        actions: (k, 6) normalised actions.
        robot_ids: (k,) wire ids.
        config: action scales.
        agents: k names for error messages.

    Raises:
        ValueError: wrong shapes, a robot id out of 0..15, or a NaN or infinite entry (or
            one whose scaled velocity overflows); the message names the agent.
    """
    a = np.asarray(actions, dtype=np.float64)
    k = len(agents)
    if a.shape != (k, ACTION_SIZE):
        raise ValueError(f"actions must have shape ({k}, {ACTION_SIZE}), got {a.shape}")
    return _commands(a, robot_ids, config, agents)


def _commands(
    actions: np.ndarray | list,
    robot_ids: np.ndarray | list,
    config: ActionConfig,
    agents: list[str] | tuple[str, ...] | None = None,
) -> list[RobotCommand]:
    """:func:`actions_to_commands` less its shape check ((k, 6) actions as an array or
    nested lists, ``robot_ids`` as an array or a list): the rows of one field as commands.
    ``agents`` names the agents in errors (their indices when None)."""
    if type(robot_ids) is np.ndarray:
        id_array, ids = robot_ids, robot_ids.tolist()
    else:
        ids = list(robot_ids)
        id_array = np.asarray(ids)
    a = actions if type(actions) is np.ndarray else np.asarray(actions, dtype=np.float64)
    rows = _rows(a[None], id_array, config, "auto", agents)[0].tolist()
    new, put = _new, _set
    out = []
    for robot_id, (_, speed, direction, dribble, cw, angular, power, mode) in zip(
        ids, rows, strict=True
    ):
        # Python ints in range (the rows' checks): the instance the constructor's checks
        # would accept, with the fields set directly
        cmd = new(RobotCommand)
        put(cmd, "robot_id", robot_id)
        put(cmd, "speed", speed)
        put(cmd, "direction", direction)
        put(cmd, "dribble", dribble)
        put(cmd, "rotate_cw", cw)
        put(cmd, "angular_speed", angular)
        put(cmd, "kick_power", power)
        put(cmd, "kick_mode", mode)
        out.append(cmd)
    return out


_KICK_ARM = int(KICK_ARM)
_KICK_CHIP = int(KICK_CHIP)
_KICK_FORCED = int(KICK_FORCED)
_new = object.__new__
_set = object.__setattr__
assert RobotCommand.__slots__ == ("robot_id", *COMMAND_ROW_FIELDS[1:])


# ------------------------------------------------------------------ batched (K fields)


def actions_to_command_rows(
    actions: np.ndarray, robot_ids: np.ndarray, config: ActionConfig, backend: str = "auto"
) -> np.ndarray:
    """:func:`actions_to_commands` for ``K`` fields at once, as firmware command rows.

    Row ``[f, i]`` is ``[1, speed, direction, dribble, rotate_cw, angular_speed, kick_power,
    kick_mode]`` of the command :func:`actions_to_commands` gives agent ``i`` of field
    ``f``: what :meth:`~firmware_model.firmware.Firmware.stage_commands` writes into the
    command buffer for it (the id is not part of a row). Bit for bit the scalar path: the
    velocity takes :func:`~firmware_model.packet.quantize_si`'s rounding, whose NumPy
    kernels give every element the same bits whatever the array's size.

    Two backends compute the rows: ``"c"`` (``csrc/action_batch.c`` through ctypes, the
    same float64 operations in the same order; about 3 µs of call overhead) and ``"numpy"``
    (the reference); ``"auto"`` takes C when it compiles and otherwise NumPy, with one
    :class:`RuntimeWarning` per process. The C backend calls libm's ``hypot`` and
    ``atan2``; NumPy's ``arctan2`` may use SIMD kernels a last bit away from libm's, which
    can only matter for a speed or direction within ``packet._TIE_BAND`` of a rounding
    tie: those agents are recomputed with NumPy, as
    :func:`~firmware_model.packet._quantize_one` does, so the backends agree bit for bit.
    Inputs that are not of the documented kinds and calls that raise go to the NumPy
    reference whatever the backend (the error is the reference's).

    Args:
        actions: (K, m, 6) normalised actions (see the module table).
        robot_ids: (m,) wire ids (0-15), shared by the fields; checked as the command's
            constructor checks them.
        config: action scales.
        backend: ``"auto"``, ``"c"`` or ``"numpy"``.

    Returns:
        (K, m, 8) int32.

    Raises:
        ValueError: wrong shapes, a robot id that is not an integer in 0..15, or a NaN or
            infinite action entry (or one whose scaled velocity overflows); the message
            names the field, the agent index and the entry. An unknown backend.
        NativeBuildError: ``backend="c"`` and the C hot path cannot be built.
    """
    return _rows(actions, robot_ids, config, backend, None)


def _rows(
    actions: np.ndarray,
    robot_ids: np.ndarray,
    config: ActionConfig,
    backend: str,
    agents: list[str] | tuple[str, ...] | None,
) -> np.ndarray:
    """:func:`actions_to_command_rows`; errors name ``agents[i]`` (one field) when given."""
    kernel = _rows_kernel(backend)
    if kernel is not None:
        rows = _rows_native(kernel, actions, robot_ids, config)
        if rows is not None:
            return rows
    return _rows_numpy(actions, robot_ids, config, agents)


def command_rows_backend(backend: str = "auto") -> str:
    """The backend :func:`actions_to_command_rows` runs for ``backend``: ``"c"`` or
    ``"numpy"``.

    Raises:
        ValueError: an unknown backend.
        NativeBuildError: ``backend="c"`` and the C hot path cannot be built.
    """
    return _rows_kernel.backend(backend)


def _load_rows_kernel() -> functools.partial:
    lib = _native.load()
    _native.check_constants(lib, "act_constants", (ACTION_SIZE, CMD_FIELDS, _ACT_TIE))
    return _bind_rows_kernel(lib)


def _bind_rows_kernel(lib: ctypes.CDLL, tie_band: float = _TIE_BAND) -> functools.partial:
    """``act_rows`` bound to the packet's constants (kept alive by the partial); another
    ``tie_band`` is for tests (1.0 sends every agent through the NumPy recomputation)."""
    params = _native.ActionParams(
        speed_max=SPEED_MAX_MM_S,
        angular_max=ANGULAR_SPEED_MAX_DEG_S,
        direction_step=DIRECTION_STEP_RAD,
        rad_to_deg=_RAD_TO_DEG,
        saturate=_SATURATE,
        tie_band=tie_band,
        dribble_max=DRIBBLE_MAX,
        kick_power_max=KICK_POWER_MAX,
        direction_steps=DIRECTION_STEPS,
        robot_id_max=ROBOT_ID_MAX,
        kick_arm=_KICK_ARM,
        kick_chip=_KICK_CHIP,
    )
    kernel = functools.partial(lib.act_rows, ctypes.addressof(params))
    kernel.params = params  # type: ignore[attr-defined]
    return kernel


_rows_kernel = ProcessKernel("action C hot path", _load_rows_kernel)
_ACT_TIE = 2  # the valid column of a row the C kernel leaves to NumPy (ACT_TIE)
_RAD_TO_DEG = 180.0 / math.pi  # what np.degrees multiplies by (npy_rad2deg: x * (180.0/NPY_PI))
_F64 = np.dtype(np.float64)
_I64 = np.dtype(np.int64)
_SCALES = (float, int)  # config scales the C kernel takes as doubles, as NumPy does


def _rows_native(
    kernel: functools.partial, actions: np.ndarray, robot_ids: np.ndarray, config: ActionConfig
) -> np.ndarray | None:
    """:func:`actions_to_command_rows` through the C kernel; None where the inputs are not
    of the documented kinds or the reference raises (it then answers, or raises)."""
    a = actions
    if type(a) is not np.ndarray or a.dtype != _F64 or not a.flags.c_contiguous:
        a = np.ascontiguousarray(a, dtype=np.float64)
    shape = a.shape
    if len(shape) != 3 or shape[2] != ACTION_SIZE:
        return None
    n_fields, m = shape[0], shape[1]
    ids = robot_ids
    if type(ids) is not np.ndarray or ids.dtype != _I64:
        ids = np.asarray(ids)
        if ids.dtype.kind not in "iu":
            return None
        ids = ids.astype(np.int64)  # an id past int64 wraps negative: still out of range
    if ids.shape != (m,):
        return None
    s = config.max_speed_m_s
    w = config.max_angular_speed_rad_s
    if type(s) not in _SCALES or type(w) not in _SCALES:  # NumPy scalars: NumPy's promotion
        return None
    n = n_fields * m
    rows = np.empty((n_fields, m, CMD_FIELDS), dtype=np.int32)
    address = data_address
    found = kernel(
        s,
        w,
        _KICK_FORCED if config.forced_kick else 0,
        n,
        m,
        address(a),
        address(ids),
        address(rows),
    )
    if found < 0:  # an id out of range or a non-finite entry: the reference raises
        return None
    if found:  # speeds or directions within _TIE_BAND of a tie: NumPy's own rounding
        _requantize(a, rows, s, w)
    return rows


def _requantize(a: np.ndarray, rows: np.ndarray, s: float, w: float) -> None:
    """The agents the C kernel left to NumPy (speeds or directions within ``_TIE_BAND`` of
    a rounding tie: ``valid`` = ``_ACT_TIE``), quantised by NumPy in ``rows``."""
    n = rows.shape[0] * rows.shape[1]
    out = rows.reshape(n, CMD_FIELDS)
    index = np.flatnonzero(out[:, 0] == _ACT_TIE)
    flat = a.reshape(n, ACTION_SIZE)[index]
    q = _quantize(flat[:, 0] * s, flat[:, 1] * s, flat[:, 2] * w)
    out[index, 0] = 1
    out[index, 1] = q.speed
    out[index, 2] = q.direction
    out[index, 4] = q.rotate_cw
    out[index, 5] = q.angular_speed


def bind_command_rows(
    actions: np.ndarray,
    robot_ids: np.ndarray,
    config: ActionConfig,
    out: np.ndarray,
    backend: str = "auto",
) -> Callable[[], bool]:
    """:func:`actions_to_command_rows` on arrays fixed once, for a caller that refills
    ``actions`` every frame: a call without arguments that writes the rows of what
    ``actions`` holds at call time into ``out`` and returns True, or returns False where
    :func:`actions_to_command_rows` must answer instead (the NumPy backend, a non-finite
    entry, a scaled velocity that overflows: it raises then). The C backend packs the
    addresses here, once.

    Args:
        actions: (K, m, 6) float64, C-contiguous (kept alive, changed in place only).
        robot_ids: (m,) wire ids, checked here.
        config: the action scales.
        out: (K, m, 8) int32, C-contiguous.
        backend: ``"auto"``, ``"c"`` or ``"numpy"``.

    Raises:
        ValueError: arrays of other kinds or shapes, or a bad robot id.
    """
    k, m = actions.shape[:2] if actions.ndim == 3 else (0, 0)
    if not (
        actions.dtype == _F64
        and actions.shape == (k, m, ACTION_SIZE)
        and actions.flags.c_contiguous
        and out.dtype == np.int32
        and out.shape == (k, m, CMD_FIELDS)
        and out.flags.c_contiguous
    ):
        raise ValueError(
            f"actions must be C-contiguous float64 (K, m, {ACTION_SIZE}) and out int32 "
            f"(K, m, {CMD_FIELDS})"
        )
    _rows_numpy(np.zeros_like(actions), robot_ids, config)  # the ids' and scales' checks
    ids = np.asarray(robot_ids).astype(np.int64)
    kernel = _rows_kernel(backend)
    s, w = config.max_speed_m_s, config.max_angular_speed_rad_s
    if kernel is None or type(s) not in _SCALES or type(w) not in _SCALES:
        return lambda: False
    call = functools.partial(
        kernel,
        s,
        w,
        _KICK_FORCED if config.forced_kick else 0,
        k * m,
        m,
        data_address(actions),
        data_address(ids),
        data_address(out),
    )

    def rows() -> bool:
        found = call()
        if found > 0:
            _requantize(actions, out, s, w)
        return found >= 0

    rows.keep = (actions, ids, out)  # type: ignore[attr-defined]
    return rows


def _rows_numpy(
    actions: np.ndarray,
    robot_ids: np.ndarray,
    config: ActionConfig,
    agents: list[str] | tuple[str, ...] | None = None,
) -> np.ndarray:
    """The NumPy reference of :func:`actions_to_command_rows` (errors name ``agents[i]``
    when given, else field and agent index)."""

    def who(f: int, i: int) -> str:
        return f"field {f} agent {i}" if agents is None else str(agents[i])

    a = np.asarray(actions, dtype=np.float64)
    if a.ndim != 3 or a.shape[2] != ACTION_SIZE:
        raise ValueError(f"actions must have shape (K, m, {ACTION_SIZE}), got {a.shape}")
    n_fields, m = a.shape[:2]
    ids = np.asarray(robot_ids)
    if ids.shape != (m,):
        raise ValueError(f"robot_ids must have shape ({m},), got {ids.shape}")
    if m and (ids.dtype.kind not in "iu" or ids.min() < 0 or ids.max() > ROBOT_ID_MAX):
        bad = ids.tolist()
        if ids.dtype.kind in "iu":
            bad = [v for v in bad if not 0 <= v <= ROBOT_ID_MAX]
        raise ValueError(f"robot_id must be an integer in 0..{ROBOT_ID_MAX}, got {bad[0]!r}")
    finite = np.isfinite(a)
    if not finite.all():
        f, i = (int(v) for v in np.argwhere(~finite.all(axis=2))[0])
        bad = [ACTION_NAMES[j] for j in np.flatnonzero(~finite[f, i])]
        raise ValueError(f"action of {who(f, i)} has non-finite entries {bad}: {a[f, i].tolist()}")
    vx = a[..., 0] * config.max_speed_m_s
    vy = a[..., 1] * config.max_speed_m_s
    omega = a[..., 2] * config.max_angular_speed_rad_s
    scaled = np.isfinite(vx) & np.isfinite(vy) & np.isfinite(omega)
    if not scaled.all():
        f, i = (int(v) for v in np.argwhere(~scaled)[0])
        bad = [
            name
            for name, v in (("vx", vx), ("vy", vy), ("omega", omega))
            if not np.isfinite(v[f, i])
        ]
        raise ValueError(f"action of {who(f, i)} scales to non-finite {bad}: {a[f, i].tolist()}")
    q = _quantize(vx, vy, omega)
    rows = np.empty((n_fields, m, CMD_FIELDS), dtype=np.int32)
    rows[..., 0] = 1
    rows[..., 1] = q.speed
    rows[..., 2] = q.direction
    # dribble: round((clip(d, -1, 1) + 1) / 2 * 15), half to even
    rows[..., 3] = np.rint((np.clip(a[..., 5], -1.0, 1.0) + 1.0) * 0.5 * DRIBBLE_MAX)
    rows[..., 4] = q.rotate_cw
    rows[..., 5] = q.angular_speed
    # kick power: kick > 1 -> 255, kick <= 0 -> 0, else round(kick * 255)
    power = np.rint(np.clip(a[..., 3], 0.0, 1.0) * KICK_POWER_MAX)
    rows[..., 6] = power
    forced = _KICK_FORCED if config.forced_kick else 0
    mode = np.where(a[..., 4] > 0, _KICK_ARM | _KICK_CHIP | forced, _KICK_ARM | forced)
    rows[..., 7] = np.where(power > 0, mode, 0)
    return rows


def command_rows_to_commands(rows: np.ndarray, robot_ids: np.ndarray) -> list[RobotCommand | None]:
    """The commands of one field's command rows (the inverse of
    :func:`actions_to_command_rows` for one field; for rare paths, not the frame's).

    Args:
        rows: (m, 8) command rows (:data:`COMMAND_ROW_FIELDS`).
        robot_ids: (m,) wire ids.

    Returns:
        m commands, None where a row's ``valid`` column is 0 (what
        :meth:`~firmware_model.firmware.Firmware.stage_commands` writes for None).

    Raises:
        ValueError: wrong shapes, or a field out of its range (the command's own checks).
    """
    r = np.asarray(rows)
    m = len(robot_ids)
    if r.shape != (m, CMD_FIELDS):
        raise ValueError(f"rows must have shape ({m}, {CMD_FIELDS}), got {r.shape}")
    return [
        RobotCommand(robot_id, *row[1:]) if row[0] else None
        for robot_id, row in zip(np.asarray(robot_ids).tolist(), r.tolist(), strict=True)
    ]


def command_to_row(cmd: RobotCommand) -> list[int]:
    """One command as a valid command row (:data:`COMMAND_ROW_FIELDS`), the inverse of
    :func:`command_rows_to_commands` for one robot."""
    return [
        1,
        cmd.speed,
        cmd.direction,
        cmd.dribble,
        int(cmd.rotate_cw),
        cmd.angular_speed,
        cmd.kick_power,
        cmd.kick_mode,
    ]


def command_rows_to_actions(rows: np.ndarray, config: ActionConfig) -> np.ndarray:
    """:func:`command_to_action` of every command row at once (the ``valid`` column is
    not read: each row reads as the command its other columns hold).

    Args:
        rows: (..., 8) command rows (:data:`COMMAND_ROW_FIELDS`), in range.
        config: action scales.

    Returns:
        (..., 6) float64, equal bit for bit to :func:`command_to_action` row by row.
    """
    r = np.asarray(rows)
    if r.shape[-1:] != (CMD_FIELDS,):
        raise ValueError(f"rows must have shape (..., {CMD_FIELDS}), got {r.shape}")
    out = np.empty((*r.shape[:-1], ACTION_SIZE), dtype=np.float64)
    speed = r[..., 1] / 1000.0
    angle = r[..., 2] * DIRECTION_STEP_RAD
    s = config.max_speed_m_s
    out[..., 0] = speed * np.cos(angle) / s
    out[..., 1] = speed * np.sin(angle) / s
    omega = np.radians(r[..., 5].astype(np.float64))
    out[..., 2] = np.where(r[..., 4] != 0, -omega, omega) / config.max_angular_speed_rad_s
    power = r[..., 6]
    mode = r[..., 7]
    armed = ((mode & _KICK_ARM) != 0) & (power > 0)
    out[..., 3] = np.where(armed, power / KICK_POWER_MAX, -1.0)
    out[..., 4] = np.where((mode & _KICK_CHIP) != 0, 1.0, -1.0)
    out[..., 5] = 2.0 * r[..., 3] / DRIBBLE_MAX - 1.0
    return out
