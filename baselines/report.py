"""Writing a command's results: the ``--json`` file and the tables of the ``--out`` folder."""

from __future__ import annotations

import json
from pathlib import Path

__all__ = ["write_json", "write_table"]


def write_json(path: Path, data: object, announce: bool = True) -> None:
    """Write ``data`` as indented JSON to ``path``, creating its folder; print the path
    when ``announce``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=2))
    if announce:
        print(f"\nwrote {path}")


def write_table(out: Path, name: str, table: str) -> None:
    """Write a markdown ``table`` to ``out / name``, creating the folder."""
    out.mkdir(parents=True, exist_ok=True)
    (out / name).write_text(table + "\n")
