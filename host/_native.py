"""Build and load the host's C hot paths: one library from every ``csrc/*.c``.

* ``tracker_batch.c``: :class:`host.tracker_batch.BatchTracker` (``tb_update``,
  ``tb_world``; state struct :class:`TrackerStruct`, frame and query structs of int64
  members :data:`FRAME_FIELDS` and :data:`QUERY_FIELDS`);
* ``observation_batch.c``: :func:`host.observation.build_observations_batch`
  (``obs_batch``; layout struct :class:`Layout`);
* ``action_batch.c``: :func:`host.action.actions_to_command_rows` (``act_rows``; constants
  struct :class:`ActionParams`).

It is built and cached as every C hot path is (:class:`firmware_model.native.NativeLibrary`,
:data:`~firmware_model.native.CFLAGS` with ``-ffp-contract=off``, plus ``-fno-math-errno``
so that ``sqrt`` compiles to one instruction; errno is never read): on first use into
``host/_build/host_<hash>.so``, the hash covering all ``csrc`` sources, the compiler and its
flags, or into the user cache when ``host/`` is not writable. :func:`load` checks every
struct's size against the library's ``*_size()``; each hot path checks the header constants
it relies on (:func:`check_constants`) when it first asks for its function, and keeps its
NumPy reference as the fallback: the host needs no compiler.

:func:`data_address` (from :mod:`firmware_model.native`) is the per-call way to an array's
data pointer: ``ndarray.ctypes.data`` costs about a microsecond, a plain read of the pointer
a tenth of that.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

from firmware_model.native import (
    CFLAGS,
    NativeBuildError,
    NativeLibrary,
    bind,
    check_sizes,
    data_address,
)
from host.tracker_config import COUNTERS

__all__ = [
    "FRAME_FIELDS",
    "HOST",
    "QUERY_FIELDS",
    "TRACKER_POINTERS",
    "ActionParams",
    "HostBuildError",
    "Layout",
    "NativeBuildError",
    "TrackerBuildError",
    "TrackerStruct",
    "check_constants",
    "data_address",
    "library_path",
    "load",
]

_CSRC = Path(__file__).resolve().parent / "csrc"

_i32 = ctypes.c_int32
_i64 = ctypes.c_int64
_f64 = ctypes.c_double
_ptr = ctypes.c_void_p


class HostBuildError(NativeBuildError):
    """The host's C hot paths could not be compiled or loaded."""


TrackerBuildError = HostBuildError
"""The name the batch tracker raises it under."""


# ------------------------------------------------------------------ tracker_batch.h

TRACKER_POINTERS: tuple[str, ...] = (
    "robot",
    "robot_t",
    "robot_seen",
    "bx",
    "by",
    "bvx",
    "bvy",
    "ba",
    "bb",
    "bc",
    "bt",
    "btm",
    "pend_x",
    "pend_y",
    "pend_t",
    "bseen",
    "pend_valid",
    "camera_t",
    "t_last",
    "jump_t",
    *COUNTERS,
)
"""The state pointers of ``tb_tracker``, in order."""


class TrackerStruct(ctypes.Structure):
    """Mirror of ``tb_tracker``: the constants, then one data pointer per state array."""

    _fields_ = [
        ("n_fields", _i64),
        ("n_robots", _i64),
        ("n_cameras", _i64),
        ("robot_r", _f64 * 2),
        ("robot_q", _f64 * 2),
        ("robot_init_rate_var", _f64 * 2),
        ("robot_init_yaw_var_no_yaw", _f64),
        ("robot_timeout", _f64),
        ("robot_reset2", _f64),
        ("robot_max_ext", _f64),
        ("ball_r", _f64),
        ("ball_q", _f64),
        ("ball_decel", _f64),
        ("ball_init_var", _f64),
        ("ball_timeout", _f64),
        ("ball_gate", _f64),
        ("ball_window", _f64),
        ("ball_max_speed", _f64),
        ("ball_max_ext", _f64),
        ("max_pos", _f64),
        ("max_jump", _f64),
        *((name, _ptr) for name in TRACKER_POINTERS),
    ]


FRAME_FIELDS: tuple[str, ...] = (
    "m",
    "fields",
    "t",
    "t_s",
    "camera",
    "camera_s",
    "present",
    "present_s",
    "ball_xy",
    "ball_xy_s0",
    "ball_xy_s1",
    "ball_seen",
    "ball_seen_s",
    "robot_xy",
    "robot_xy_s0",
    "robot_xy_s1",
    "robot_xy_s2",
    "robot_yaw",
    "robot_yaw_s0",
    "robot_yaw_s1",
    "robot_seen",
    "robot_seen_s0",
    "robot_seen_s1",
)
"""The int64 members of ``tb_frame``, in order (addresses and byte strides)."""

QUERY_FIELDS: tuple[str, ...] = (
    "m",
    "fields",
    "t_now",
    "t_now_s",
    "ball",
    "ball_visible",
    "robots",
    "robot_visible",
)
"""The int64 members of ``tb_query``, in order."""


# ------------------------------------------------------------------ observation_batch.h


class Layout(ctypes.Structure):
    """Mirror of ``obs_layout``: what one (team column, agents, spec) fixes."""

    _fields_ = [
        ("k", _i64),
        ("n", _i64),
        ("n_other", _i64),
        ("size", _i64),
        ("prior", _i64),
        ("half_length", _f64),
        ("half_width", _f64),
        ("pos_scale", _f64),
        ("vel_scale", _f64),
        ("omega_scale", _f64),
        ("height_scale", _f64),
        ("agents", _ptr),
        ("sign", _ptr),
        ("slots", _ptr),
    ]


# ------------------------------------------------------------------ action_batch.h


class ActionParams(ctypes.Structure):
    """Mirror of ``act_params``: the packet's constants of the action quantisation."""

    _fields_ = [
        ("speed_max", _f64),
        ("angular_max", _f64),
        ("direction_step", _f64),
        ("rad_to_deg", _f64),
        ("saturate", _f64),
        ("tie_band", _f64),
        ("dribble_max", _f64),
        ("kick_power_max", _f64),
        ("direction_steps", _i64),
        ("robot_id_max", _i64),
        ("kick_arm", _i32),
        ("kick_chip", _i32),
    ]


# ------------------------------------------------------------------ the library


def _configure(lib: ctypes.CDLL) -> None:
    bind(
        lib,
        {
            "tb_update": (None, [_ptr, _ptr]),
            "tb_world": (None, [_ptr, _ptr]),
            "tb_py_hypot": (_f64, [_f64, _f64]),
            "obs_constants": (None, [_ptr]),
            "obs_batch": (None, [_ptr, _i64, _ptr, _ptr, _ptr, _ptr, _ptr, _ptr, _ptr]),
            "act_constants": (None, [_ptr]),
            "act_rows": (_i64, [_ptr, _f64, _f64, _i32, _i64, _i64, _ptr, _ptr, _ptr]),
        },
    )
    check_sizes(
        lib,
        HostBuildError,
        {
            "tb_tracker_size": ctypes.sizeof(TrackerStruct),
            "tb_frame_size": 8 * len(FRAME_FIELDS),
            "tb_query_size": 8 * len(QUERY_FIELDS),
            "obs_layout_size": ctypes.sizeof(Layout),
            "act_params_size": ctypes.sizeof(ActionParams),
        },
    )


HOST = NativeLibrary(
    name="host",
    package_dir=_CSRC.parent,
    sources=(*sorted(_CSRC.glob("*.c")), *sorted(_CSRC.glob("*.h"))),
    configure=_configure,
    error=HostBuildError,
    what="the host's C hot paths",
    cflags=(*CFLAGS, "-fno-math-errno"),  # sqrt inline; no result changes
)
"""The host's library (every ``csrc/*.c``)."""


def library_path() -> Path:
    """Where the host's library for the current sources and compiler lives (or will): an
    already built one in any cache directory, else the first writable directory."""
    return HOST.path()


def load() -> ctypes.CDLL:
    """Compile (if needed) and load the host's hot paths; the result is cached per process.

    Returns:
        The library with ``tb_update`` / ``tb_world`` typed ``(void*, void*) -> void``,
        ``obs_batch`` and ``act_rows`` typed (pointers as ``c_void_p``).

    Raises:
        HostBuildError: no compiler, a compile error, or a struct layout mismatch.
    """
    return HOST.load()


def check_constants(lib: ctypes.CDLL, name: str, expected: tuple[int, ...]) -> None:
    """Compare the int64 constants ``name(int64_t out[len(expected)])`` of the library
    writes with the Python side's.

    Raises:
        HostBuildError: they differ.
    """
    got = (_i64 * len(expected))()
    getattr(lib, name)(ctypes.addressof(got))
    if tuple(got) != tuple(expected):
        raise HostBuildError(f"{name} mismatch: C {tuple(got)}, Python {tuple(expected)}")
