"""Loading trained policies: a broken or unknown checkpoint is refused by name."""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Any

ALGORITHMS = ("PPO", "SAC", "TD3", "A2C", "DDPG")


class CheckpointError(ValueError):
    """A checkpoint that cannot be loaded (missing, not an SB3 archive, unknown algorithm) or
    that does not fit the env it is run in."""


def load_policy(path: str | Path):
    """Load an SB3 checkpoint (``.zip``) for evaluation.

    Every algorithm of :data:`ALGORITHMS` is tried in turn (SB3's ``load`` refuses an
    archive saved by another algorithm).

    Raises:
        CheckpointError: naming the file and what is wrong with it.
    """
    path = Path(path)
    if not path.is_file():
        what = "is a directory, not a file" if path.is_dir() else "does not exist"
        raise CheckpointError(f"checkpoint {str(path)!r} {what}")
    if not zipfile.is_zipfile(path):
        raise CheckpointError(f"checkpoint {str(path)!r} is not an SB3 .zip archive")
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
    except (zipfile.BadZipFile, OSError) as exc:
        raise CheckpointError(f"checkpoint {str(path)!r} is a broken .zip archive: {exc}") from exc
    if "data" not in names:
        raise CheckpointError(
            f"checkpoint {str(path)!r} is a .zip archive but not an SB3 checkpoint "
            "(it has no 'data' entry)"
        )
    import stable_baselines3 as sb3

    errors: dict[str, list[str]] = {}  # message -> algorithms that gave it
    for name in ALGORITHMS:
        try:
            return getattr(sb3, name).load(path, device="cpu")
        except Exception as exc:  # noqa: BLE001 - every failure is reported below
            lines = str(exc).strip().splitlines() or [""]
            errors.setdefault(f"{type(exc).__name__}: {lines[0]}", []).append(name)
    reasons = "; ".join(f"{'/'.join(algos)}: {msg}" for msg, algos in errors.items())
    raise CheckpointError(f"checkpoint {str(path)!r} could not be loaded: {reasons}")


def check_spaces(model: Any, observation_space: Any, action_space: Any, path: str, env: str):
    """Refuse a loaded model whose observation or action shape differs from the env's.

    Raises:
        CheckpointError: naming the checkpoint, both shapes and the env (``env``: what to
            call it, e.g. ``"RoboDragons/DynamicKick-v0"`` or ``"ssl_soccer_v0 agent
            blue_0"``).
    """
    for what, mine, theirs in (
        ("observations", model.observation_space, observation_space),
        ("actions", model.action_space, action_space),
    ):
        shape, expected = getattr(mine, "shape", None), getattr(theirs, "shape", None)
        if shape != expected:
            raise CheckpointError(
                f"checkpoint {str(path)!r} has {what} of shape {shape}, but {env} has "
                f"{what} of shape {expected}"
            )
