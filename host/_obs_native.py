"""Build and load the C hot path of :func:`host.observation.build_observations_batch`
(``csrc/observation_batch.c``) with ctypes.

Built and cached as :mod:`firmware_model._native` builds the firmware (whose helpers this
module reuses): on first use the source is compiled with ``$CC`` (default ``cc``) and
:data:`firmware_model._native.CFLAGS` (``-ffp-contract=off`` among them) into
``host/_build/observation_batch_<hash>.so``, the hash covering the sources, the compiler and
its flags; when ``host/`` is not writable the library goes to the user cache.

:class:`Layout` mirrors ``obs_layout`` of ``csrc/observation_batch.h`` field for field;
:func:`load` checks its size and the header's constants against the Python ones.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import platform
import shlex
from pathlib import Path

from firmware_model._native import (
    CFLAGS,
    NativeBuildError,
    cache_dirs,
    choose_path,
    compile_library,
)

__all__ = ["Layout", "NativeBuildError", "library_path", "load"]

_CSRC = Path(__file__).resolve().parent / "csrc"
_SOURCES = (_CSRC / "observation_batch.c", _CSRC / "observation_batch.h")

_i64 = ctypes.c_int64
_f64 = ctypes.c_double
_ptr = ctypes.c_void_p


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


def library_path() -> Path:
    """Where the library for the current sources and compiler lives (or will): an already
    built one in any cache directory, else the first writable directory."""
    name = f"observation_batch_{_digest(_compiler())}.so"
    return choose_path(name, cache_dirs(Path(__file__).resolve().parent), NativeBuildError)


@functools.lru_cache(maxsize=1)
def load(constants: tuple[int, ...]) -> ctypes.CDLL:
    """Compile (if needed) and load the hot path; the result is cached per process.

    Args:
        constants: robot columns, ball columns, fixed-block size, slot size and prior size
            as the Python side has them; the header's must be equal.

    Returns:
        The library with ``obs_batch(layout, n_fields, robots, robot_visible, ball,
        ball_visible, targets, priors, out)`` typed (pointers as ``c_void_p``).

    Raises:
        NativeBuildError: no compiler, a compile error, or a layout or constant mismatch.
    """
    target = library_path()
    if not target.is_file():
        compiler = _compiler()
        compile_library(
            lambda out: [*compiler, *CFLAGS, "-o", out, str(_SOURCES[0]), "-lm"],
            target,
            NativeBuildError,
            "the observation hot path",
        )
    try:
        lib = ctypes.CDLL(str(target))
    except OSError as exc:
        raise NativeBuildError(f"cannot load {target}: {exc}") from exc
    lib.obs_layout_size.restype = ctypes.c_size_t
    lib.obs_layout_size.argtypes = []
    lib.obs_constants.restype = None
    lib.obs_constants.argtypes = [_ptr]
    lib.obs_batch.restype = None
    lib.obs_batch.argtypes = [_ptr, _i64, _ptr, _ptr, _ptr, _ptr, _ptr, _ptr, _ptr]
    if lib.obs_layout_size() != ctypes.sizeof(Layout):
        raise NativeBuildError(
            f"obs_layout mismatch: C {lib.obs_layout_size()}, ctypes {ctypes.sizeof(Layout)}"
        )
    got = (_i64 * 5)()
    lib.obs_constants(ctypes.addressof(got))
    if tuple(got) != tuple(constants):
        raise NativeBuildError(f"constants mismatch: C {tuple(got)}, Python {constants}")
    return lib
