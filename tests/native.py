"""Skips for tests that need the C frame library (``envs/csrc``, :mod:`envs._frame_native`).

The core runs without it (``Core(backend="python")``, and ``"auto"`` falls back with a
warning), so only the tests that run the C backend by name skip where it cannot be built:
mark a test with :data:`needs_c`, or call :func:`require_frame_library` at the top of a
module whose every test compares the C backend with the Python one."""

from __future__ import annotations

import pytest


def frame_library_builds() -> bool:
    """Whether the C frame library builds (and loads) here."""
    from envs import _frame_native

    try:
        _frame_native.load()
    except _frame_native.FrameBuildError:  # pragma: no cover - depends on the machine
        return False
    return True


needs_c = pytest.mark.skipif(
    not frame_library_builds(), reason="the C frame loop does not build here"
)
"""Mark of a test that runs the C backend by name."""


def require_frame_library() -> None:
    """Skip the calling test module when the C frame library cannot be built here."""
    from envs import _frame_native

    try:
        _frame_native.load()
    except _frame_native.FrameBuildError as exc:  # pragma: no cover - depends on the machine
        pytest.skip(f"the C frame loop does not build here: {exc}", allow_module_level=True)
