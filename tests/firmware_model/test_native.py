"""The native-library loader every C hot path shares (firmware_model.native)."""

from __future__ import annotations

import ctypes
import dataclasses
import os
import shlex
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest

from firmware_model import native
from firmware_model.native import (
    NativeBuildError,
    NativeLibrary,
    ProcessKernel,
    check_sizes,
    data_address,
    select_backend,
)

HAS_CC = shutil.which(shlex.split(os.environ.get("CC", "cc"))[0]) is not None  # what is built with
needs_cc = pytest.mark.skipif(not HAS_CC, reason="no C compiler")

TOY_C = """
#include "toy.h"
size_t toy_pair_size(void) { return sizeof(toy_pair); }
double toy_sum(const toy_pair *p) { return p->a + p->b + TOY_BIAS; }
"""
TOY_H = """
#include <stddef.h>
#define TOY_BIAS 0.5
typedef struct { double a, b; } toy_pair;
"""


class ToyError(NativeBuildError):
    """The toy library's error."""


class Pair(ctypes.Structure):
    _fields_ = [("a", ctypes.c_double), ("b", ctypes.c_double)]


def _configure(lib: ctypes.CDLL) -> None:
    native.bind(lib, {"toy_sum": (ctypes.c_double, [ctypes.c_void_p])})
    check_sizes(lib, ToyError, {"toy_pair_size": ctypes.sizeof(Pair)})


def toy(tmp_path: Path, **changes) -> NativeLibrary:
    """A toy library in its own package folder under tmp_path."""
    package = tmp_path / "pkg"
    (package / "csrc").mkdir(parents=True, exist_ok=True)
    (package / "csrc" / "toy.c").write_text(TOY_C)
    (package / "csrc" / "toy.h").write_text(TOY_H)
    lib = NativeLibrary(
        name="toy",
        package_dir=package,
        sources=(package / "csrc" / "toy.c", package / "csrc" / "toy.h"),
        configure=_configure,
        error=ToyError,
        what="the toy library",
        compile_args=lambda: (f"-I{package / 'csrc'}",),
    )
    return dataclasses.replace(lib, **changes) if changes else lib


@pytest.fixture(autouse=True)
def _user_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))


@needs_cc
def test_builds_configures_and_caches_per_process(tmp_path):
    lib = toy(tmp_path)
    assert not lib.path().exists()
    loaded = lib.load()
    assert lib.load() is loaded
    path = lib.path()
    assert path.parent == tmp_path / "pkg" / "_build"
    assert path.name == f"toy_{lib.digest()}.so" and path.is_file()
    assert (path.parent / ".gitignore").read_text() == "*\n"
    assert sorted(p.name for p in path.parent.iterdir()) == [".gitignore", path.name]  # no temps
    pair = Pair(1.0, 2.0)
    assert loaded.toy_sum(ctypes.addressof(pair)) == 3.5


@needs_cc
def test_the_name_hashes_sources_flags_and_key(tmp_path):
    lib = toy(tmp_path)
    name = lib.path().name
    assert toy(tmp_path).path().name == name  # deterministic
    assert dataclasses.replace(lib, cflags=(*lib.cflags, "-DX")).path().name != name
    assert dataclasses.replace(lib, key=lambda: "2.0").path().name != name
    assert dataclasses.replace(lib, link_args=lambda: ("-lc",)).path().name != name
    (tmp_path / "pkg" / "csrc" / "toy.h").write_text(TOY_H + "/* edited */\n")
    assert lib.path().name != name  # a header edit rebuilds too


@needs_cc
def test_user_cache_when_the_package_is_not_writable(tmp_path):
    blocked = tmp_path / "a_file"
    blocked.write_text("")
    lib = toy(tmp_path, package_dir=blocked)  # blocked/_build cannot be created
    target = lib.path()
    assert target.parent == tmp_path / "xdg" / "robodragons-rl" and not target.exists()
    lib.load()
    assert list(target.parent.iterdir()) == [target]
    # a library already built in the user cache is taken even where the package is writable
    assert toy(tmp_path).path() == target


@needs_cc
def test_failures_raise_the_library_error_and_are_not_cached(tmp_path, monkeypatch):
    bad = toy(tmp_path)
    (tmp_path / "pkg" / "csrc" / "toy.c").write_text(TOY_C + "this is not C;\n")
    with pytest.raises(ToyError, match="compiling the toy library failed"):
        bad.load()
    assert [p.name for p in (tmp_path / "pkg" / "_build").iterdir()] == [".gitignore"]
    (tmp_path / "pkg" / "csrc" / "toy.c").write_text(TOY_C)
    assert bad.load() is bad.load()  # the next call tries again

    class Wide(ctypes.Structure):
        _fields_ = [("a", ctypes.c_double)] * 3

    def wrong_layout(lib: ctypes.CDLL) -> None:
        check_sizes(lib, ToyError, {"toy_pair_size": ctypes.sizeof(Wide)})

    with pytest.raises(ToyError, match=r"struct layout mismatch \(toy_pair_size\): C \(16,\)"):
        toy(tmp_path, configure=wrong_layout).load()

    def missing(lib: ctypes.CDLL) -> None:
        lib.toy_nothing.restype = None

    with pytest.raises(ToyError, match="toy_nothing"):
        toy(tmp_path, configure=missing).load()
    monkeypatch.setenv("CC", "no-such-compiler-here")
    with pytest.raises(ToyError, match="no C compiler"):
        toy(tmp_path).load()  # CC is part of the name: this one is not built yet


def test_no_writable_directory(tmp_path, monkeypatch):
    blocked = tmp_path / "a_file"
    blocked.write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocked / "cache"))
    with pytest.raises(ToyError, match="no writable cache directory"):
        toy(tmp_path, package_dir=blocked).path()


def test_select_backend():
    def broken() -> ctypes.CDLL:
        raise ToyError("no compiler here")

    sentinel = object()
    assert select_backend("auto", lambda: sentinel, "toy") is sentinel
    assert select_backend("c", lambda: sentinel, "toy") is sentinel
    with pytest.raises(ToyError):
        select_backend("c", broken, "toy")
    with pytest.warns(RuntimeWarning, match="toy unavailable, using the Python loop: no comp"):
        assert select_backend("auto", broken, "toy", fallback="the Python loop") is None


def test_process_kernel_loads_once_and_warns_once():
    calls = []

    def broken():
        calls.append(1)
        raise ToyError("no compiler here")

    kernel = ProcessKernel("toy hot path", broken)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert kernel("numpy") is None  # never loads
    assert not calls
    with pytest.warns(RuntimeWarning, match="toy hot path unavailable, using the NumPy backend"):
        assert kernel("auto") is None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert kernel("auto") is None
    with pytest.raises(ToyError, match="toy hot path unavailable: no compiler here"):
        kernel("c")
    with pytest.raises(ValueError, match="backend"):
        kernel("fortran")
    assert calls == [1]

    def fn() -> None:
        pass

    good = ProcessKernel("toy", lambda: fn)
    assert good("auto") is fn and good("c") is fn and good("numpy") is None


def test_data_address_matches_ctypes():
    base = np.arange(60.0).reshape(3, 4, 5)
    frozen = np.ones(4)
    frozen.flags.writeable = False
    arrays = (base, base[1:, ::2, 1], base.T, base[::-1], np.zeros(0), np.ones(3, bool), frozen)
    for a in arrays:
        assert data_address(a) == a.ctypes.data
    assert data_address is not native._slow_address  # the fast reader passed its probes here


def test_every_library_error_is_a_native_build_error():
    from envs._frame_native import FrameBuildError
    from host._native import HostBuildError, TrackerBuildError

    assert issubclass(FrameBuildError, NativeBuildError)
    assert TrackerBuildError is HostBuildError and issubclass(HostBuildError, NativeBuildError)
