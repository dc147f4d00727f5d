"""dragons: numeric arguments out of range give an argparse error naming the argument."""

from __future__ import annotations

import pytest

from baselines.cli import VALIDATION, main

BAD = [
    ("kicktable --speeds -1", "--speeds"),
    ("kicktable --speeds 1.0 nan", "--speeds"),
    ("kicktable --speeds 100", "--speeds"),
    ("kicktable --angles 1000", "--angles"),
    ("kicktable --angles -500", "--angles"),
    ("kicktable --episodes 0", "--episodes"),
    ("kicktable --episodes -3", "--episodes"),
    ("kicktable --seed -5", "--seed"),
    ("table4 --episodes 0", "--episodes"),
    ("table4 --seed -1", "--seed"),
    ("evaluate --env RoboDragons/DynamicKick-v0 --skill zero --episodes -3", "--episodes"),
    ("evaluate --env RoboDragons/DynamicKick-v0 --skill zero --seed -5", "--seed"),
    ("demo --seconds 0", "--seconds"),
    ("demo --seconds inf", "--seconds"),
    ("bench --repeats 0", "--repeats"),
    ("bench --against HEAD --rounds 0", "--rounds"),
    ("render --env x --out y.gif --seconds -1", "--seconds"),
    ("render --env x --out y.gif --width 0", "--width"),
]


@pytest.mark.parametrize(("argv", "flag"), BAD)
def test_bad_numeric_argument_is_an_argparse_error(
    argv: str, flag: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as info:
        main(argv.split())
    assert info.value.code == 2
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) == 1, lines  # no usage lines: the error alone (issue 12)
    assert f"error: argument {flag}: " in lines[0] and "Traceback" not in lines[0]


def test_every_validated_command_exists() -> None:
    from baselines.cli import COMMANDS

    assert set(VALIDATION) <= set(COMMANDS)
