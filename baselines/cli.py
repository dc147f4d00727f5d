"""``dragons``: the project's one command-line entry point.

Subcommands are registered in :data:`COMMANDS`; each lives in its own module and is imported
only when it runs, so that ``dragons bench`` does not pay for torch.

**Errors.** Every failure ends with one line on stderr, ``dragons <command>: error: <what>``
naming the argument or the problem, and a non-zero exit status, never a traceback:

* a bad argument (argparse's errors, the ranges of :data:`VALIDATION`, an output path of
  :data:`OUTPUTS` that cannot be written) exits 2 before anything runs;
* bad input found while running exits 2: a :class:`UsageError` (its message names the
  argument: ``--env``, ``--skill``, ``--env-kwargs``), a
  ``train.checkpoint.CheckpointError``, an ``OSError``; another ``ValueError`` too, with
  the hint ``(rerun with --debug for the traceback)``;
* anything else is a bug: ``dragons <command>: internal error: <type>: <message>`` and the
  hint, exit 1 (``TypeError`` and ``KeyError`` included: where they mean bad input, such as
  an unknown env keyword, the command turns them into a :class:`UsageError`);
* Ctrl-C: ``dragons <command>: interrupted``, exit 130.

``dragons --debug ...`` (or ``--debug`` after the command, or ``DRAGONS_DEBUG=1``) lets
exceptions through with their traceback.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NoReturn

# name -> (module, help). Each module defines ``add_arguments(parser)`` and ``run(args) -> int``.
COMMANDS: dict[str, tuple[str, str]] = {
    "demo": ("baselines.demo", "run the main job on an embedded default and print what it did"),
    "bench": ("baselines.bench", "benchmark the codec, firmware and simulator; table + JSON"),
    "evaluate": ("baselines.evaluate", "seeded episodes of an env, skills side by side"),
    "table4": ("baselines.table4", "the paper's Table 4: circle-and-pass vs traditional"),
    "kicktable": ("baselines.kick_table", "the dynamic kick over ball speeds and angles"),
    "render": ("baselines.render_cmd", "render an env under a simple policy to .mp4 or .gif"),
    "capability": ("baselines.capability", "measure the modelled robot's speed and accelerations"),
    "train": ("baselines.train_cmd", "PPO / SAC on a batched skill env into a run folder"),
    "export": ("baselines.export_cmd", "a policy folder to ONNX, NumPy and C for the host"),
    "ship": ("baselines.ship_cmd", "a run's best policy and training record as a shipped folder"),
    "trainreport": ("baselines.train_report", "shipped policies vs classical on unseen seeds"),
    "sim": ("baselines.sim_cmd", "the simulator over UDP: vision, radio, ssl-sim control, referee"),
    "host": ("baselines.host_cmd", "the host program: vision + referee in, 60 Hz radio frames out"),
    "view": ("baselines.view_cmd", "the View module: a live page of the host, simulator or a log"),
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
    "demo": (_SEED, ("seconds", _positive("s")), _EPISODES, ("policy_episodes", _whole(1))),
    "bench": (("repeats", _whole(1)), ("fields", _whole(1)), ("rounds", _whole(1))),
    "evaluate": (_EPISODES, _SEED),
    "table4": (_EPISODES, _SEED),
    "kicktable": (
        ("speeds", _within(0.0, 6.5, "m/s (the SSL's largest legal ball speed)")),
        ("angles", _within(-180.0, 180.0, "degrees")),
        _EPISODES,
        _SEED,
    ),
    "render": (("seconds", _positive("s")), _SEED, ("width", _whole(16))),
    "capability": (("omega", _within(0.0, 35.7, "rad/s (the packet's 2047 deg/s)")),),
    "train": (_SEED, ("steps", _whole(1)), ("fields", _whole(1)), ("threads", _whole(1))),
    "export": (),
    "trainreport": (_EPISODES, _SEED),
    "sim": (
        ("blue", _within(0, 6, "robots")),
        ("yellow", _within(0, 6, "robots")),
        ("seconds", _positive("s")),
        _SEED,
    ),
    "host": (
        ("seconds", _positive("s")),
        ("log_every", _whole(1)),
        ("goalie", _within(0, 15, "(a robot id)")),
    ),
}
"""Per subcommand: ``(dest, (check, what the value must be))`` for each numeric argument
(every element of a list argument is checked). A value that fails gives an argparse error
naming the argument, before anything runs."""


OUTPUTS: dict[str, tuple[tuple[str, str], ...]] = {
    "demo": (("out", "dir"),),
    "bench": (("json", "file"),),
    "evaluate": (("json", "file"), ("out", "dir")),
    "table4": (("json", "file"), ("out", "dir")),
    "kicktable": (("json", "file"), ("out", "dir")),
    "render": (("out", "file"),),
    "capability": (("json", "file"),),
    "train": (("out", "dir"),),
    "export": (("out", "dir"),),
    "ship": (("out", "dir"),),
    "trainreport": (("json", "file"), ("out", "dir")),
}
"""Per subcommand: ``(dest, "file" | "dir")`` for each output path, checked before anything
runs (:func:`check_output`), so that a long run never fails at its last step."""


class UsageError(ValueError):
    """Bad input found while a command runs (an unknown name, a keyword the env refuses); the
    message names the argument. Exit status 2, one line, no traceback."""


def _expected() -> tuple[type[BaseException], ...]:
    """Exceptions whose message is the whole story (exit 2, no hint): bad input named by the
    code that found it, a checkpoint refused, a path the system refused."""
    from train.checkpoint import CheckpointError  # standard library only: in every install

    return (UsageError, CheckpointError, OSError)


EXTRAS: dict[str, str] = {
    "mujoco": "sim",
    "gymnasium": "sim",
    "pettingzoo": "sim",
    "imageio": "sim",
    "imageio_ffmpeg": "sim",
    "matplotlib": "sim",
    "tqdm": "sim",
    "yaml": "sim",
    "torch": "train",
    "stable_baselines3": "train",
    "onnx": "train",
    "tensorboard": "train",
}
"""Third-party package -> the pyproject extra that brings it. The base install is the host
(numpy, protobuf, onnxruntime); a command whose module needs a package of an extra that is
not installed stays listed and, when run, says which extra to install."""


class _NeedsExtra:
    """Stands in for a command module that could not be imported for want of an extra's
    package: takes any arguments and fails with a line naming the extra."""

    def __init__(self, command: str, exc: ImportError, extra: str) -> None:
        self.command, self.missing, self.extra = command, exc.name, extra

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        """None: :func:`main` lets this command's arguments through unparsed."""

    def message(self) -> str:
        return (
            f"this command needs the {self.extra!r} extra (no module named "
            f"{self.missing!r} in this install): pip install 'robodragons-rl[{self.extra}]'"
        )

    def run(self, args: argparse.Namespace) -> int:
        raise UsageError(self.message())


def _command_module(name: str, module_name: str):
    """The command's module, or a :class:`_NeedsExtra` where a package of an extra is
    missing from this install, found importing the module or building its arguments (on a
    scratch parser: some take their choices from the envs); any other import error is a
    bug and propagates."""
    try:
        module = importlib.import_module(module_name)
        module.add_arguments(argparse.ArgumentParser(add_help=False))
        return module
    except ModuleNotFoundError as exc:
        extra = EXTRAS.get((exc.name or "").split(".")[0])
        if extra is None:
            raise
        return _NeedsExtra(name, exc, extra)


def check_output(path: Path, kind: str) -> str | None:
    """Why ``path`` cannot be written as a ``kind`` (``"file"`` or ``"dir"``), or None.

    The path itself must not be of the other kind; its nearest existing ancestor must be a
    writable directory (the missing ones are created when the command writes)."""
    if path.exists() and path.is_dir() != (kind == "dir"):
        what, wanted = ("directory", "file") if path.is_dir() else ("file", "directory")
        return f"{str(path)!r} is a {what}, not a {wanted}"
    parent = path.absolute().parent if kind == "file" or not path.exists() else path.absolute()
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        return f"{str(path)!r} cannot be created: {str(parent)!r} is a file, not a directory"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"{str(path)!r} cannot be written: no write permission in {str(parent)!r}"
    return None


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
    for dest, kind in OUTPUTS.get(args.command, ()):
        value = getattr(args, dest, None)
        why = None if value is None else check_output(Path(value), kind)
        if why is not None:
            parser.error(f"argument --{dest.replace('_', '-')}: {why}")


class _Parser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line (``prog: error: message``), no usage."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {one_line(message)}\n")


def one_line(text: str) -> str:
    """``text`` with its line breaks and runs of blanks made single spaces."""
    return " ".join(str(text).split())


def _message(exc: BaseException) -> str:
    if isinstance(exc, KeyError) and len(exc.args) == 1:
        return one_line(exc.args[0])
    if isinstance(exc, OSError) and exc.filename is not None:
        return one_line(f"{exc.strerror or exc}: {str(exc.filename)!r}")
    return one_line(str(exc)) or type(exc).__name__


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="dragons",
        description="RoboDragons skill stack: firmware model, simulator, skills, training.",
    )
    debug_help = "show the traceback of a failure (also DRAGONS_DEBUG=1)"
    parser.add_argument("--debug", action="store_true", help=debug_help)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, help_text) in COMMANDS.items():
        module = _command_module(name, module_name)
        p = sub.add_parser(name, help=help_text, description=help_text)
        module.add_arguments(p)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=debug_help)
        p.set_defaults(_module=module, _parser=p)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run one ``dragons`` command; returns its exit status (module docstring: Errors).

    Argument errors exit through ``SystemExit(2)`` as argparse does."""
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown and not isinstance(args._module, _NeedsExtra):  # it takes any arguments
        args._parser.error(f"unrecognized arguments: {' '.join(unknown)}")
    validate(args, args._parser)
    if args.debug or os.environ.get("DRAGONS_DEBUG", "") not in ("", "0"):
        return int(args._module.run(args) or 0)
    try:
        return int(args._module.run(args) or 0)
    except KeyboardInterrupt:
        print(f"{args._parser.prog}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - reported in one line, see report()
        return report(args._parser.prog, exc)


def report(prog: str, exc: Exception) -> int:
    """Print the one line for ``exc`` raised by a command; its exit status.

    :func:`_expected` ones: ``prog: error: message``, 2. Another ``ValueError`` (a value
    refused deeper down): the same plus the ``--debug`` hint, 2. Anything else is a bug:
    ``prog: internal error: Type: message`` and the hint, 1."""
    hint = " (rerun with --debug for the traceback)"
    extra = EXTRAS.get((exc.name or "").split(".")[0]) if isinstance(exc, ImportError) else None
    if extra is not None:  # a package of an extra this install lacks, imported on the way
        print(f"{prog}: error: {_NeedsExtra(prog, exc, extra).message()}", file=sys.stderr)
        return 2
    if isinstance(exc, _expected()):
        print(f"{prog}: error: {_message(exc)}", file=sys.stderr)
        return 2
    if isinstance(exc, ValueError):
        print(f"{prog}: error: {_message(exc)}{hint}", file=sys.stderr)
        return 2
    print(f"{prog}: internal error: {type(exc).__name__}: {_message(exc)}{hint}", file=sys.stderr)
    return 1


if __name__ == "__main__":
    # ``python -m baselines.cli``: this file runs as ``__main__``, a second module beside the
    # ``baselines.cli`` that the commands import (``from baselines.cli import UsageError``),
    # with its own ``UsageError`` class that theirs are not instances of. Run the imported
    # module's ``main``, so that there is one ``UsageError``.
    from baselines.cli import main as _main

    sys.exit(_main())
