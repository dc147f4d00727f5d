"""The `dragons` subcommands: outputs, JSON schemas, errors."""

from __future__ import annotations

import json

import pytest

from baselines.cli import COMMANDS, main


def test_every_command_has_help(capsys):
    for name in COMMANDS:
        with pytest.raises(SystemExit) as exc:
            main([name, "--help"])
        assert exc.value.code == 0
        assert name in capsys.readouterr().out


def test_demo_firmware_part_prints_counters(capsys):
    assert main(["demo", "--part", "firmware", "--seconds", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "decoder: accepted" in out and "radio: sent 30" in out


def test_bench_codec_and_firmware_write_json(tmp_path):
    path = tmp_path / "b.json"
    assert (
        main(["bench", "--only", "codec", "firmware", "--repeats", "1", "--json", str(path)]) == 0
    )
    data = json.loads(path.read_text())
    assert data["commands_encoded_per_s"] > 1e4
    assert data["commands_decoded_per_s"] > 1e4
    assert data["firmware_step_12_c_us"] > 0


def test_evaluate_compares_skills_on_the_same_seeds(tmp_path, capsys):
    path = tmp_path / "e.json"
    argv = ["evaluate", "--env", "RoboDragons/DynamicKick-v0", "--skill", "dynamic_kick",
            "zero", "--episodes", "3", "--seed", "5", "--json", str(path), "--out",
            str(tmp_path), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    data = json.loads(path.read_text())
    assert set(data) == {"dynamic_kick", "zero"}
    for skill in data.values():
        assert skill["episodes"] == 3
        assert 0.0 <= skill["success_rate"] <= 1.0
        assert set(skill["time_s"]) >= {"mean", "std"}
    assert data["zero"]["success_rate"] == 0.0  # standing still never kicks
    assert data["dynamic_kick"]["success_rate"] > 0.5
    assert (tmp_path / "evaluate.md").read_text().startswith("| skill |")
    assert (tmp_path / "evaluate.png").stat().st_size > 1000


def test_evaluate_env_kwargs_reach_the_env(tmp_path):
    path = tmp_path / "e.json"
    argv = ["evaluate", "--env", "RoboDragons/CirclePass-v0", "--skill", "circle_pass",
            "--episodes", "2", "--env-kwargs", '{"rotation_deg": 160, "start_distance_mm": 119}',
            "--json", str(path), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    data = json.loads(path.read_text())["circle_pass"]
    assert data["success_rate"] == 1.0
    assert data["pass_error_rad"]["mean"] < 0.05


def test_unknown_skill_and_broken_checkpoint_are_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown skill 'nope'"):
        main(["evaluate", "--env", "RoboDragons/DynamicKick-v0", "--skill", "nope",
              "--episodes", "1", "--no-progress"])  # fmt: skip
    broken = tmp_path / "policy.zip"
    broken.write_bytes(b"not a zip at all")
    from train.checkpoint import CheckpointError

    with pytest.raises(CheckpointError, match="policy.zip"):
        main(["evaluate", "--env", "RoboDragons/DynamicKick-v0", "--skill", str(broken),
              "--episodes", "1", "--no-progress"])  # fmt: skip


def test_table4_json_schema(tmp_path, monkeypatch):
    import baselines.table4 as t4

    monkeypatch.setattr(t4, "DISTANCES_MM", (119, 149))
    path = tmp_path / "t4.json"
    assert main(["table4", "--episodes", "1", "--json", str(path), "--no-progress"]) == 0
    data = json.loads(path.read_text())
    assert set(data) == {"130", "160"}
    for angle in data.values():
        assert set(angle) == {"circle", "traditional"}
        for row in angle.values():
            assert set(row) >= {"time_s", "moving_distance_mm", "max_distance_mm",
                                "pass_error_rad", "success_rate", "start_distance_mm"}  # fmt: skip


def test_kicktable_writes_grid(tmp_path):
    path = tmp_path / "k.json"
    argv = ["kicktable", "--speeds", "1.0", "--angles", "0", "--episodes", "2", "--json",
            str(path), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    grid = json.loads(path.read_text())
    assert grid["1"]["0"]["episodes"] == 2


def test_skill_tables_refuse_bad_arguments(capsys):
    """Out-of-range arguments are argparse errors (status 2) naming the argument, its value
    and, for a physical quantity, its range (test_cli_validation.py checks every command)."""
    for argv, shown in (
        (["table4", "--episodes", "0"], "--episodes: 0 is not a whole number >= 1"),
        (["kicktable", "--episodes", "0"], "--episodes: 0 is not a whole number >= 1"),
        (["kicktable", "--speeds", "-1", "--angles", "0"], "--speeds: -1.0 is not in [0, 6.5] m/s"),
    ):
        with pytest.raises(SystemExit) as info:
            main([*argv, "--no-progress"])
        assert info.value.code == 2
        assert f"error: argument {shown}" in capsys.readouterr().err
