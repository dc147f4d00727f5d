"""Skips for tests of code that has no Python fallback."""

from __future__ import annotations

import pytest


def require_frame_library() -> None:
    """Skip the calling test module when the C frame loop cannot be built here: the batched
    core (:mod:`envs.batch`) and its facades run only on it (the scalar core falls back to
    its Python loop)."""
    from envs import _frame_native

    try:
        _frame_native.load()
    except _frame_native.FrameBuildError as exc:  # pragma: no cover - depends on the machine
        pytest.skip(f"the C frame loop does not build here: {exc}", allow_module_level=True)
