"""Every test runs in its own temporary directory, so that nothing a test or a library
writes to the working directory (MuJoCo's ``MUJOCO_LOG.TXT`` on a warning, for one) lands
in the checkout.

Ray (the ``scale`` extra's tests) starts throwaway clusters on loopback here: token
authentication is off for them, or its first ``ray.init`` writes a token to
``~/.ray/auth_token``, outside the test's folder. Ray reads the mode when it is imported, so
it is set before any test module imports it."""

from __future__ import annotations

import os

import pytest

os.environ.setdefault("RAY_AUTH_MODE", "disabled")


@pytest.fixture(autouse=True)
def _in_tmp_path(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
