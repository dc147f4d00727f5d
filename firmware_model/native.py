"""Build and load every C hot path with ctypes: one :class:`NativeLibrary` description per
library, and the firmware's (``csrc/firmware.c``).

A :class:`NativeLibrary` names its C sources (the ``.c`` files are compiled into one shared
library, the headers only hashed), the package whose ``_build`` folder caches it, extra
compiler and linker arguments, its error class, and a ``configure(lib)`` callback that types
the library's functions and checks its struct layouts against the ctypes mirrors.
:meth:`NativeLibrary.load` then does the rest, once per process:

* the library file is ``<name>_<hash>.so``, the hash covering the sources, the whole compiler
  command line (``$CC``, default ``cc``, :data:`CFLAGS`, the extra arguments), an optional
  key (a dependency's version) and the platform, so that an edit triggers a rebuild and
  stale libraries are never loaded;
* it lives in ``<package>/_build`` (with a ``.gitignore``), or in the user cache
  (``$XDG_CACHE_HOME/robodragons-rl`` or ``~/.cache/robodragons-rl``) when the package is
  not writable; an already built library in either is taken;
* the compiler writes a temporary file that is renamed into place, so that parallel test
  workers may build at once;
* every failure (no compiler, a compile error, a load error, a layout mismatch) raises the
  library's error class, a subclass of :class:`NativeBuildError`.

Users pick a backend with :func:`select_backend` (per object: ``"c"`` raises, ``"auto"``
warns and falls back) or :class:`ProcessKernel` (one function per process, warned once).
:func:`data_address` is the cheap per-call way to an array's data pointer.

The ctypes structures below mirror ``csrc/firmware.h`` field for field; :data:`FIRMWARE`'s
``configure`` checks their sizes against the library's ``fw_params_size()`` /
``fw_buffers_size()``.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import platform
import shlex
import subprocess
import sys
import tempfile
import threading
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from firmware_model.config import DIRECTION_STEPS, KICK_POWER_MAX

__all__ = [
    "BACKENDS",
    "BUFFER_FIELDS",
    "CFLAGS",
    "CMD_FIELDS",
    "FIRMWARE",
    "Buffers",
    "NativeBuildError",
    "NativeLibrary",
    "Params",
    "ProcessKernel",
    "bind",
    "check_sizes",
    "data_address",
    "library_path",
    "load",
    "select_backend",
]

CFLAGS: tuple[str, ...] = ("-O2", "-std=c99", "-shared", "-fPIC", "-ffp-contract=off")
"""Compiler flags of every library. ``-ffp-contract=off`` forbids fused multiply-adds, which
would make a C backend differ from its NumPy reference in the last bit."""

BACKENDS = ("auto", "c", "numpy")
"""The backends of a hot path with a NumPy reference: ``"c"`` raises where the library does
not build, ``"auto"`` warns and falls back to ``"numpy"``."""

_i32 = ctypes.c_int32
_f64 = ctypes.c_double
_ptr = ctypes.c_void_p


class NativeBuildError(RuntimeError):
    """A C hot path could not be compiled or loaded: the firmware's error, and the base
    class of the other libraries' (``envs._frame_native.FrameBuildError``,
    ``host._native.HostBuildError``)."""


# ------------------------------------------------------------------ building and loading


def cache_dirs(package_dir: Path) -> list[Path]:
    """Where compiled libraries are cached: ``package_dir/_build``, then a user cache."""
    dirs = [package_dir / "_build"]
    xdg = os.environ.get("XDG_CACHE_HOME")
    try:
        base = Path(xdg) if xdg else Path.home() / ".cache"
    except RuntimeError:  # no home directory
        base = Path(tempfile.gettempdir())
    dirs.append(base / "robodragons-rl")
    return dirs


def _writable(path: Path) -> bool:
    """Create ``path`` if needed; whether libraries can be written there (a package's
    ``_build`` folder gets a ``.gitignore`` so that build outputs stay out of git)."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    if not os.access(path, os.W_OK | os.X_OK):
        return False
    ignore = path / ".gitignore"
    if path.name == "_build" and not ignore.exists():
        try:
            ignore.write_text("*\n")
        except OSError:
            pass
    return True


def _choose_path(name: str, dirs: list[Path], error: type[Exception]) -> Path:
    """An already built ``name`` in any of ``dirs``, else the first writable one."""
    for d in dirs:
        if (d / name).is_file():
            return d / name
    for d in dirs:
        if _writable(d):
            return d / name
    raise error(f"no writable cache directory among {[str(d) for d in dirs]}")


def _compile(
    command: Callable[[str], list[str]], target: Path, error: type[Exception], what: str
) -> None:
    """Run ``command(tmp_output)`` and move the result to ``target`` atomically (parallel
    test workers may build at once)."""
    fd, tmp = tempfile.mkstemp(prefix=target.stem + ".", suffix=".tmp.so", dir=target.parent)
    os.close(fd)
    cmd = command(tmp)
    try:
        result = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            raise error(f"compiling {what} failed ({shlex.join(cmd)}):\n{result.stderr}")
        os.replace(tmp, target)
    except FileNotFoundError as exc:
        raise error(f"no C compiler ({cmd[0]!r}): {exc}") from exc
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def _no_args() -> tuple[str, ...]:
    return ()


def _no_key() -> str:
    return ""


@dataclass(frozen=True, eq=False)
class NativeLibrary:
    """One shared library built from C sources on first use and loaded with ctypes.

    Attributes:
        name: the file's stem; the library is ``<name>_<hash>.so``.
        package_dir: the package whose ``_build`` folder caches the library.
        sources: the C files (``.c`` compiled in this order, ``.h`` only hashed).
        configure: types the loaded library's functions and checks its layouts (struct
            sizes, constants) against the Python side, raising ``error`` on a mismatch.
        error: what every failure raises (a :class:`NativeBuildError` subclass).
        what: the library in messages ("the firmware hot path").
        compile_args: extra compiler arguments (include folders), computed when the
            command is built; may raise ``error``.
        link_args: arguments after the sources (libraries to link), likewise.
        key: an extra string hashed into the name (a dependency's version).
        cflags: the compiler flags (:data:`CFLAGS`).
    """

    name: str
    package_dir: Path
    sources: tuple[Path, ...]
    configure: Callable[[ctypes.CDLL], None]
    error: type[NativeBuildError] = NativeBuildError
    what: str = "a C hot path"
    compile_args: Callable[[], Sequence[str]] = _no_args
    link_args: Callable[[], Sequence[str]] = _no_args
    key: Callable[[], str] = _no_key
    cflags: tuple[str, ...] = CFLAGS
    _loaded: list[ctypes.CDLL] = field(default_factory=list, init=False, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, init=False, repr=False)

    def command(self, output: str) -> list[str]:
        """The compiler command line writing the library to ``output`` (``$CC``, default
        ``cc``)."""
        return [
            *shlex.split(os.environ.get("CC", "cc")),
            *self.cflags,
            *self.compile_args(),
            "-o",
            output,
            *(str(src) for src in self.sources if src.suffix == ".c"),
            *self.link_args(),
            "-lm",
        ]

    def digest(self) -> str:
        """The hash in the file name: sources, command line, key and platform."""
        h = hashlib.sha256()
        for src in self.sources:
            h.update(src.name.encode() + b"\0")
            h.update(src.read_bytes())
        for part in (*self.command(""), self.key(), platform.machine(), platform.system()):
            h.update(part.encode() + b"\0")
        return h.hexdigest()[:16]

    def cache_dirs(self) -> list[Path]:
        """:func:`cache_dirs` of the package."""
        return cache_dirs(self.package_dir)

    def path(self) -> Path:
        """Where the library of the current sources, compiler and flags lives (or will): an
        already built one in any cache directory, else the first writable directory.

        Raises:
            NativeBuildError: (``error``) no writable directory, or ``compile_args`` /
                ``link_args`` / ``key`` raised it.
        """
        return _choose_path(f"{self.name}_{self.digest()}.so", self.cache_dirs(), self.error)

    def build(self, target: Path) -> None:
        """Compile the library into ``target`` (atomically)."""
        _compile(self.command, target, self.error, self.what)

    def load(self) -> ctypes.CDLL:
        """Build (if needed), load and configure the library; cached per process.

        Raises:
            NativeBuildError: (``error``) no compiler, a compile or load error, a layout
                mismatch. Nothing is cached then: the next call tries again.
        """
        with self._lock:
            if not self._loaded:
                self._loaded.append(self._load())
            return self._loaded[0]

    def _load(self) -> ctypes.CDLL:
        try:
            target = self.path()
            if not target.is_file():
                self.build(target)
            lib = ctypes.CDLL(str(target))
            self.configure(lib)
        except (OSError, AttributeError) as exc:  # AttributeError: a function is missing
            raise self.error(f"cannot build or load {self.what}: {exc}") from exc
        return lib


def bind(lib: ctypes.CDLL, signatures: Mapping[str, tuple[Any, Sequence[Any]]]) -> None:
    """Set ``restype`` and ``argtypes`` of the library's functions: ``{name: (restype,
    argtypes)}``."""
    for name, (restype, argtypes) in signatures.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = list(argtypes)


def check_sizes(lib: ctypes.CDLL, error: type[Exception], sizes: Mapping[str, int]) -> None:
    """Compare each ``size_t name(void)`` of the library with the size the ctypes mirror has.

    Raises:
        error: a size differs (the message lists both sides).
    """
    got = []
    for name in sizes:
        fn = getattr(lib, name)
        fn.restype = ctypes.c_size_t
        fn.argtypes = []
        got.append(fn())
    expected = tuple(sizes.values())
    if tuple(got) != expected:
        names = ", ".join(sizes)
        raise error(f"struct layout mismatch ({names}): C {tuple(got)}, ctypes {expected}")


# ------------------------------------------------------------------ choosing a backend


def select_backend(
    backend: str,
    load: Callable[[], ctypes.CDLL],
    what: str,
    fallback: str = "the NumPy backend",
    stacklevel: int = 2,
) -> ctypes.CDLL | None:
    """The library of an object whose ``backend`` is ``"c"`` or ``"auto"`` (the caller
    handles its reference backend and checks the name).

    Returns:
        ``load()``; None where it raises and ``backend`` is ``"auto"``, after a
        :class:`RuntimeWarning` ("``what`` unavailable, using ``fallback``: why").

    Raises:
        NativeBuildError: ``backend="c"`` and ``load()`` raised it.
    """
    try:
        return load()
    except NativeBuildError as exc:
        if backend == "c":
            raise
        warnings.warn(
            f"{what} unavailable, using {fallback}: {exc}",
            RuntimeWarning,
            stacklevel=stacklevel + 1,
        )
        return None


class ProcessKernel:
    """A C function behind a module-level hot path with a ``backend=`` argument
    (:data:`BACKENDS`), loaded on first use and kept for the process.

    ``kernel(backend)`` is the function, or None where the NumPy reference is to run:
    ``"numpy"``; ``"auto"`` where the function cannot be loaded (one :class:`RuntimeWarning`
    per process). ``"c"`` then raises. The load is tried once.

    Args:
        what: the hot path in messages ("observation C hot path").
        load: returns the function (loading its library, checking its constants); raises
            :class:`NativeBuildError`.
    """

    def __init__(self, what: str, load: Callable[[], Callable[..., Any]]) -> None:
        self.what = what
        self._load = load
        self._state: tuple[Callable[..., Any] | None, NativeBuildError | None] | None = None
        self._warned = False

    def __call__(self, backend: str, stacklevel: int = 3) -> Callable[..., Any] | None:
        """The function for ``backend``; ``stacklevel`` as for ``warnings.warn`` here (3:
        the caller of the function that asks).

        Raises:
            ValueError: an unknown backend.
            NativeBuildError: ``backend="c"`` and the function cannot be loaded.
        """
        state = self._state
        if backend == "auto" and state is not None and state[0] is not None:
            return state[0]
        if backend == "numpy":
            return None
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if state is None:
            try:
                state = (self._load(), None)
            except NativeBuildError as exc:
                state = (None, exc)
            self._state = state
        fn, error = state
        if fn is None:
            if backend == "c":
                raise type(error)(f"{self.what} unavailable: {error}") from error
            if not self._warned:
                self._warned = True
                warnings.warn(
                    f"{self.what} unavailable, using the NumPy backend: {error}",
                    RuntimeWarning,
                    stacklevel=stacklevel,
                )
        return fn

    def backend(self, backend: str = "auto") -> str:
        """The backend a call with ``backend`` runs: ``"c"`` or ``"numpy"`` (raises as
        calling the kernel does)."""
        return "numpy" if self(backend, stacklevel=4) is None else "c"


# ------------------------------------------------------------------ data pointers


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
"""The address of an ndarray's first element (``a.ctypes.data``, read in about a tenth of
its microsecond where the interpreter allows; writable or not, empty or not). Only for
``numpy.ndarray`` instances (subclasses included); the caller keeps the array alive."""


# ------------------------------------------------------------------ the firmware's library

CMD_FIELDS = 8
"""Columns of the command buffer: valid, speed, direction, dribble, rotate_cw,
angular_speed, kick_power, kick_mode (``FW_CMD_FIELDS``)."""

_WHEELS = 4
_KICK_LEVELS = KICK_POWER_MAX + 1


class Params(ctypes.Structure):
    """Mirror of ``fw_params``."""

    _fields_ = [
        ("n_robots", _i32),
        ("ticks", _i32),
        ("watchdog_frames", _i32),
        ("min_kick_power", _i32),
        ("speed_max", _i32),
        ("angular_speed_max", _i32),
        ("dribble_max", _i32),
        ("kick_power_max", _i32),
        ("counts_per_tick_per_mps", _f64),
        ("wheel_rad_s_per_count", _f64),
        ("kp", _f64),
        ("ki_dt", _f64),
        ("kd_rate", _f64),
        ("kff", _f64),
        ("integral_limit", _f64),
        ("battery_voltage", _f64),
        ("torque_constant", _f64),
        ("resistance", _f64),
        ("friction_torque", _f64),
        ("current_limit", _f64),
        ("motor_rad_s_per_mps", _f64),
        ("force_per_motor_torque", _f64),
        ("traction_limit", _f64),
        ("inv_ticks", _f64),
        ("capacitor_full_v", _f64),
        ("capacitor_full_v2", _f64),
        ("charge_v2_per_tick", _f64),
        ("ready_v", _f64),
        ("wheel_matrix", (_f64 * 3) * _WHEELS),
        ("inv_wheel_radius", _f64),
        ("max_wheel_rad_s", _f64),
        ("mm_to_m", _f64),
        ("deg_to_rad", _f64),
        ("dribbler_rad_s_per_level", _f64),
        ("cos_table", _f64 * DIRECTION_STEPS),
        ("sin_table", _f64 * DIRECTION_STEPS),
        ("straight_speed", _f64 * _KICK_LEVELS),
        ("chip_speed", _f64 * _KICK_LEVELS),
    ]


BUFFER_FIELDS: tuple[str, ...] = (
    "wheel_speed",
    "ball_sensor",
    "command",
    "wheel_force",
    "kick_speed",
    "kick_chip",
    "dribbler_speed",
    "setpoint",
    "encoder_fraction",
    "integral",
    "prev_error",
    "duty",
    "current",
    "measured",
    "capacitor_voltage",
    "armed",
    "chip",
    "forced",
    "kick_power",
    "missed",
)
"""The pointer fields of ``fw_buffers``, in order."""


class Buffers(ctypes.Structure):
    """Mirror of ``fw_buffers``: one data pointer per array."""

    _fields_ = [(name, _ptr) for name in BUFFER_FIELDS]


def _configure_firmware(lib: ctypes.CDLL) -> None:
    bind(lib, {"fw_step": (None, [_ptr, _ptr]), "fw_receive": (None, [_ptr, _ptr])})
    check_sizes(
        lib,
        NativeBuildError,
        {"fw_params_size": ctypes.sizeof(Params), "fw_buffers_size": ctypes.sizeof(Buffers)},
    )


_PACKAGE = Path(__file__).resolve().parent

FIRMWARE = NativeLibrary(
    name="firmware",
    package_dir=_PACKAGE,
    sources=(_PACKAGE / "csrc" / "firmware.c", _PACKAGE / "csrc" / "firmware.h"),
    configure=_configure_firmware,
    what="the firmware hot path",
)
"""The firmware's library: ``fw_step`` and ``fw_receive`` typed ``(void*, void*) -> void``."""


def library_path() -> Path:
    """Where the firmware's library for the current sources and compiler lives (or will)."""
    return FIRMWARE.path()


def load() -> ctypes.CDLL:
    """Compile (if needed) and load the firmware's hot path; cached per process.

    Returns:
        The library with ``fw_step`` and ``fw_receive`` typed ``(void*, void*) -> void``.

    Raises:
        NativeBuildError: no compiler, a compile error, or a struct layout mismatch.
    """
    return FIRMWARE.load()
