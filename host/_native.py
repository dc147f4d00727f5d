"""Build and load the C hot path of :mod:`host.tracker_batch` (``csrc/tracker_batch.c``).

The library is built and loaded as :mod:`firmware_model._native` builds the firmware's
(its helpers and :data:`~firmware_model._native.CFLAGS`, ``-ffp-contract=off`` included):
on first use the source is compiled with ``$CC`` (default ``cc``) into
``host/_build/tracker_batch_<hash>.so``, the hash covering the sources, the compiler and its
flags, or into the user cache when the package directory is not writable.

The ctypes structures below mirror ``csrc/tracker_batch.h`` field for field; :func:`load`
checks their sizes against the library's ``tb_*_size()``.

:func:`data_address` is the per-call way to an array's data pointer: ``ndarray.ctypes.data``
costs about a microsecond, a plain read of the pointer a tenth of that.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import platform
import shlex
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np

from firmware_model._native import CFLAGS, cache_dirs, choose_path, compile_library

__all__ = [
    "FRAME_FIELDS",
    "QUERY_FIELDS",
    "TrackerBuildError",
    "TrackerStruct",
    "data_address",
    "library_path",
    "load",
]

_CSRC = Path(__file__).resolve().parent / "csrc"
_SOURCES = (_CSRC / "tracker_batch.c", _CSRC / "tracker_batch.h")

_i64 = ctypes.c_int64
_f64 = ctypes.c_double
_ptr = ctypes.c_void_p


class TrackerBuildError(RuntimeError):
    """The tracker's C hot path could not be compiled or loaded."""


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
    "frames",
    "stale_frames",
    "robot_resets",
    "ball_outliers",
    "ball_resets",
)
"""The state pointers of ``tb_tracker``, in order."""


class TrackerStruct(ctypes.Structure):
    """Mirror of ``tb_tracker``: the constants, then one data pointer per state array."""

    _fields_ = [
        ("n_fields", _i64),
        ("n_robots", _i64),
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
        ("tiny", _f64),
        *((name, _ptr) for name in TRACKER_POINTERS),
    ]


FRAME_FIELDS: tuple[str, ...] = (
    "m",
    "fields",
    "t",
    "t_s",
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


def _compiler() -> list[str]:
    return shlex.split(os.environ.get("CC", "cc"))


def _digest(compiler: list[str]) -> str:
    h = hashlib.sha256()
    for src in _SOURCES:
        h.update(src.name.encode())
        h.update(src.read_bytes())
    h.update("\0".join(compiler).encode())
    h.update("\0".join(CFLAGS).encode())
    h.update(platform.machine().encode())
    h.update(platform.system().encode())
    return h.hexdigest()[:16]


def _cache_dirs() -> list[Path]:
    return cache_dirs(Path(__file__).resolve().parent)


def library_path() -> Path:
    """Where the compiled library for the current sources and compiler lives (or will).

    An already built library in any cache directory is preferred; otherwise the first
    writable directory is chosen.
    """
    return choose_path(f"tracker_batch_{_digest(_compiler())}.so", _cache_dirs(), TrackerBuildError)


def _build(target: Path) -> None:
    compiler = _compiler()
    compile_library(
        lambda out: [*compiler, *CFLAGS, "-o", out, str(_SOURCES[0]), "-lm"],
        target,
        TrackerBuildError,
        "the batch tracker's hot path",
    )


@functools.lru_cache(maxsize=1)
def load() -> ctypes.CDLL:
    """Compile (if needed) and load the hot path; the result is cached per process.

    Returns:
        The library with ``tb_update`` and ``tb_world`` typed ``(void*, void*) -> void``.

    Raises:
        TrackerBuildError: no compiler, a compile error, or a struct layout mismatch.
    """
    try:
        target = library_path()
        if not target.is_file():
            _build(target)
        lib = ctypes.CDLL(str(target))
    except OSError as exc:
        raise TrackerBuildError(f"cannot build or load the tracker hot path: {exc}") from exc
    for name in ("tb_tracker_size", "tb_frame_size", "tb_query_size"):
        fn = getattr(lib, name)
        fn.restype = ctypes.c_size_t
        fn.argtypes = []
    for fn in (lib.tb_update, lib.tb_world):
        fn.restype = None
        fn.argtypes = [_ptr, _ptr]
    sizes = (lib.tb_tracker_size(), lib.tb_frame_size(), lib.tb_query_size())
    expected = (ctypes.sizeof(TrackerStruct), 8 * len(FRAME_FIELDS), 8 * len(QUERY_FIELDS))
    if sizes != expected:
        raise TrackerBuildError(f"struct layout mismatch: C {sizes}, ctypes {expected}")
    return lib


def _slow_address(a: np.ndarray) -> int:
    return a.ctypes.data


def _fast_address() -> Callable[[np.ndarray], int] | None:
    """A reader of the ``data`` member of NumPy's ``PyArrayObject``, or None.

    In CPython ``id(a)`` is the object's address and NumPy's array struct begins with
    ``PyObject_HEAD`` followed by the ``data`` pointer (``PyArrayObject_fields``, part of
    NumPy's ABI); the reader is used only when it agrees with ``ndarray.ctypes.data`` on a
    set of probe arrays (fresh, views, empty, strided, read-only).
    """
    if sys.implementation.name != "cpython":
        return None
    offset = object.__basicsize__  # sizeof(PyObject): where PyObject_HEAD ends
    read = ctypes.c_size_t.from_address
    if ctypes.sizeof(ctypes.c_size_t) != ctypes.sizeof(ctypes.c_void_p):
        return None
    base = np.arange(24.0).reshape(4, 6)
    frozen = np.ones(3)
    frozen.flags.writeable = False
    probes = (base, base[1:, ::2], base.T, np.zeros(0), np.zeros((2, 0)), frozen, np.ones(5, bool))

    def address(a: np.ndarray) -> int:
        return read(id(a) + offset).value

    if all(address(a) == a.ctypes.data for a in probes):
        return address
    return None


data_address: Callable[[np.ndarray], int] = _fast_address() or _slow_address
"""The address of an ndarray's first element (``a.ctypes.data``, read cheaply where the
interpreter allows). Only for ``numpy.ndarray`` instances (subclasses included)."""
