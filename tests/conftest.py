"""Every test runs in its own temporary directory, so that nothing a test or a library
writes to the working directory (MuJoCo's ``MUJOCO_LOG.TXT`` on a warning, for one) lands
in the checkout."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True)
def _in_tmp_path(tmp_path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
