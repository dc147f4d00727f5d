"""The `dragons` subcommands: outputs, JSON schemas, errors."""

from __future__ import annotations

import json
from pathlib import Path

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


def test_unknown_skill_and_broken_checkpoint_are_refused(tmp_path, capsys):
    """One line on stderr naming the argument, status 2 (test_cli_errors.py has the rest)."""
    argv = ["evaluate", "--env", "RoboDragons/DynamicKick-v0", "--episodes", "1", "--no-progress"]
    assert main([*argv, "--skill", "nope"]) == 2
    assert "error: --skill: unknown skill 'nope'" in capsys.readouterr().err
    broken = tmp_path / "policy.zip"
    broken.write_bytes(b"not a zip at all")
    assert main([*argv, "--skill", str(broken)]) == 2
    err = capsys.readouterr().err
    assert "policy.zip' is not an SB3 .zip archive" in err and len(err.splitlines()) == 1


def test_evaluate_soccer_throw_in_line_ups_are_paired(tmp_path):
    """ssl_soccer_v0 line-ups: the same seeds give the same starts, so a line-up spelled two
    ways gives the same numbers; outcome rates and returns are reported."""
    path = tmp_path / "s.json"
    argv = ["evaluate", "--env", "ssl_soccer_v0", "--skill", "scripted", "blue=scripted",
            "blue_0=circle_pass", "zero,yellow=zero", "--episodes", "2", "--seed", "3",
            "--env-kwargs", '{"max_frames": 90}', "--json", str(path), "--out", str(tmp_path),
            "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    data = json.loads(path.read_text())
    assert list(data) == ["scripted", "blue=scripted", "blue_0=circle_pass", "zero,yellow=zero"]
    assert data["scripted"] == data["blue=scripted"]
    outcomes = ("success", "foul", "interception", "out_of_play", "max_frames")
    for row in data.values():
        assert row["episodes"] == 2
        rates = [row[f"outcome_{o}"]["mean"] for o in outcomes]
        assert sum(rates) == pytest.approx(1.0)
        assert row["success_rate"] == row["outcome_success"]["mean"]
        assert 1 <= row["frame"]["mean"] <= 90
        assert set(row) >= {"restarts", "score_blue", "kicker_touched", "pass_distance_m"}
    zero = data["zero,yellow=zero"]
    assert zero["outcome_max_frames"]["mean"] == 1.0 and zero["kicker_touched"]["mean"] == 0.0
    assert {"return_blue", "return_yellow"} <= set(zero)
    assert (tmp_path / "evaluate.md").read_text().startswith("| skill |")
    assert (tmp_path / "evaluate.png").stat().st_size > 1000


def test_evaluate_soccer_open_play_random_teams(tmp_path):
    path = tmp_path / "o.json"
    kwargs = '{"scenario": "open_play", "n_blue": 2, "n_yellow": 2, "max_frames": 40}'
    argv = ["evaluate", "--env", "ssl_soccer_v0", "--env-kwargs", kwargs, "--skill",
            "random,yellow=go_to_ball", "--episodes", "2", "--json", str(path),
            "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    row = json.loads(path.read_text())["random,yellow=go_to_ball"]
    assert row["outcome_goal"]["mean"] + row["outcome_max_frames"]["mean"] == 1.0
    assert "return_blue" in row and "return_yellow" not in row


def tiny_checkpoint(path: Path, obs_size: int) -> Path:
    """An untrained SB3 PPO checkpoint with ``(obs_size,)`` observations, 6 actions."""
    import gymnasium as gym
    import numpy as np
    from stable_baselines3 import PPO

    class Boxes(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_size,), np.float32)
        action_space = gym.spaces.Box(-1.0, 1.0, (6,), np.float32)

    PPO("MlpPolicy", Boxes(), n_steps=8, batch_size=8, device="cpu").save(path)
    return path


def test_evaluate_soccer_policy_per_team(tmp_path):
    """A checkpoint plays every agent of its team (throw_in: 49 observations per agent)."""
    pol = tiny_checkpoint(tmp_path / "p.zip", 49)
    path = tmp_path / "p.json"
    lineup = f"blue={pol},yellow={pol}"
    argv = ["evaluate", "--env", "ssl_soccer_v0", "--skill", lineup, "--episodes", "1",
            "--env-kwargs", '{"max_frames": 20}', "--json", str(path), "--no-progress"]  # fmt: skip
    assert main(argv) == 0
    row = json.loads(path.read_text())[lineup]
    assert row["episodes"] == 1 and {"return_blue", "return_yellow"} <= set(row)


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
