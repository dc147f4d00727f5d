"""``dragons``: the project's one command-line entry point.

Subcommands are registered in :data:`COMMANDS`; each lives in its own module and is imported
only when it runs, so that ``dragons bench`` does not pay for torch.
"""

from __future__ import annotations

import argparse
import importlib
import math
import sys
from collections.abc import Callable, Sequence

# name -> (module, help). Each module defines ``add_arguments(parser)`` and ``run(args) -> int``.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("baselines.demo", "run the main job on an embedded default and print what it did"),
    "bench": ("baselines.bench", "benchmark the codec, firmware and simulator; table + JSON"),
    "evaluate": ("baselines.evaluate", "seeded episodes of an env, skills side by side"),
    "table4": ("baselines.table4", "the paper's Table 4: circle-and-pass vs traditional"),
    "kicktable": ("baselines.kick_table", "the dynamic kick over ball speeds and angles"),
    "render": ("baselines.render_cmd", "render an env under a simple policy to .mp4 or .gif"),
}


def _whole(low: int) -> tuple[Callable[[object], bool], str]:
    return (lambda v: isinstance(v, int) and v >= low), f"a whole number >= {low}"


def _within(low: float, high: float, unit: str) -> tuple[Callable[[object], bool], str]:
    def ok(v: object) -> bool:
        return isinstance(v, (int, float)) and math.isfinite(v) and low <= v <= high

    return ok, f"in [{low:g}, {high:g}] {unit}"


def _positive(unit: str) -> tuple[Callable[[object], bool], str]:
    def ok(v: object) -> bool:
        return isinstance(v, (int, float)) and math.isfinite(v) and v > 0

    return ok, f"a finite number > 0 {unit}"


_EPISODES, _SEED = ("episodes", _whole(1)), ("seed", _whole(0))
VALIDATION: dict[str, tuple[tuple[str, tuple[Callable[[object], bool], str]], ...]] = {
    "demo": (_SEED, ("seconds", _positive("s")), _EPISODES),
    "bench": (("repeats", _whole(1)), ("fields", _whole(1))),
    "evaluate": (_EPISODES, _SEED),
    "table4": (_EPISODES, _SEED),
    "kicktable": (
        ("speeds", _within(0.0, 6.5, "m/s (the SSL's largest legal ball speed)")),
        ("angles", _within(-180.0, 180.0, "degrees")),
        _EPISODES,
        _SEED,
    ),
    "render": (("seconds", _positive("s")), _SEED, ("width", _whole(16))),
}
"""Per subcommand: ``(dest, (check, what the value must be))`` for each numeric argument
(every element of a list argument is checked). A value that fails gives an argparse error
naming the argument, before anything runs."""


def validate(args: argparse.Namespace, parser: argparse.ArgumentParser) -> None:
    """Check the parsed arguments of ``args.command`` against :data:`VALIDATION`; exit
    through ``parser.error`` (status 2, the argument named) at the first bad value."""
    for dest, (ok, what) in VALIDATION.get(args.command, ()):
        value = getattr(args, dest, None)
        if value is None:
            continue
        for v in value if isinstance(value, list) else (value,):
            if isinstance(v, bool) or not ok(v):
                flag = "--" + dest.replace("_", "-")
                parser.error(f"argument {flag}: {v!r} is not {what}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="dragons",
        description="RoboDragons skill stack: firmware model, simulator, skills, training.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, help_text) in COMMANDS.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.set_defaults(_module=module, _parser=p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    validate(args, args._parser)
    return int(args._module.run(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
