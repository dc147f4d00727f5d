"""Batched action quantisation: command rows equal to the scalar path, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from firmware_model.firmware import _COMMAND_FIELDS, Firmware
from firmware_model.packet import RobotCommand
from host.action import (
    ACTION_SIZE,
    COMMAND_ROW_FIELDS,
    ActionConfig,
    actions_to_command_rows,
    actions_to_commands,
    command_rows_to_actions,
    command_rows_to_commands,
    command_to_action,
)

K = 7
CONFIGS = (
    ActionConfig(),
    ActionConfig(forced_kick=True),
    ActionConfig(max_speed_m_s=1.0, max_angular_speed_rad_s=np.pi / 180.0),
)
# values on the clamps, on rounding ties and just beside them
_EDGES = np.array(
    [-1.0, 0.0, -0.0, 1.0, 0.0625, 1 / 255, 0.5 / 255, 1.5 / 255, 254.5 / 255, 1 / 15 - 1.0]
    + [(2 * j + 1) / 15 - 1.0 for j in range(15)]
    + [np.nextafter(1.0, 2.0), np.nextafter(0.0, 1.0), 1e-300, 1e300, -1e300, 3.0, -3.0]
)


def scalar_rows(actions: np.ndarray, ids: np.ndarray, config: ActionConfig) -> np.ndarray:
    """The rows Firmware.stage_commands writes for actions_to_commands, field by field."""
    names = [f"agent_{i}" for i in range(actions.shape[1])]
    out = []
    for field in actions:
        cmds = actions_to_commands(field, ids, config, names)
        out.append([[1, *_COMMAND_FIELDS(c)] for c in cmds])
    return np.array(out, dtype=np.int32).reshape(actions.shape[0], actions.shape[1], 8)


def random_actions(rng: np.random.Generator, m: int) -> np.ndarray:
    kind = rng.integers(4, size=(K, m, ACTION_SIZE))
    a = np.where(kind == 0, rng.uniform(-3, 3, (K, m, ACTION_SIZE)), 0.0)
    a = np.where(kind == 1, rng.uniform(-1, 1, (K, m, ACTION_SIZE)), a)
    a = np.where(kind == 2, rng.choice(_EDGES, (K, m, ACTION_SIZE)), a)
    return np.where(kind == 3, rng.normal(0, 0.3, (K, m, ACTION_SIZE)), a)


@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("m", [1, 6, 12])
def test_rows_equal_the_scalar_path(config, m):
    rng = np.random.default_rng(m)
    ids = rng.integers(0, 16, m)
    for _ in range(30):
        actions = random_actions(rng, m)
        rows = actions_to_command_rows(actions, ids, config)
        assert rows.dtype == np.int32 and rows.shape == (K, m, len(COMMAND_ROW_FIELDS))
        np.testing.assert_array_equal(rows, scalar_rows(actions, ids, config))


def test_rows_equal_the_scalar_path_on_velocity_ties():
    """Speeds on half-integer mm/s (and directions near half steps) take the packet's tie
    path in the scalar code; the rows agree there too."""
    config = ActionConfig(max_speed_m_s=1.0)
    k = (np.arange(4095) + 0.5) / 1000.0  # on or within an ulp of x.5 mm/s
    vx = np.concatenate([k, -k, k * np.cos(0.3), k / np.sqrt(2)])
    vy = np.concatenate([0 * k, 0 * k, k * np.sin(0.3), k / np.sqrt(2)])
    actions = np.zeros((4, len(k), ACTION_SIZE))
    actions[..., 0] = vx.reshape(4, -1)
    actions[..., 1] = vy.reshape(4, -1)
    actions[..., 2] = np.linspace(-1, 1, len(k))
    ids = np.zeros(len(k), dtype=np.int64)
    np.testing.assert_array_equal(
        actions_to_command_rows(actions, ids, config), scalar_rows(actions, ids, config)
    )


def test_rows_are_what_the_firmware_stages():
    rng = np.random.default_rng(3)
    ids = np.arange(6)
    actions = random_actions(rng, 6)
    rows = actions_to_command_rows(actions, ids, ActionConfig())
    fw = Firmware(6, backend="numpy")
    for f in range(K):
        cmds = actions_to_commands(actions[f], ids, ActionConfig(), [str(i) for i in ids])
        fw.stage_commands(cmds)
        np.testing.assert_array_equal(fw._command, rows[f])


def test_rows_to_commands_round_trip():
    rng = np.random.default_rng(4)
    ids = np.array([3, 0, 15, 7])
    actions = random_actions(rng, 4)
    rows = actions_to_command_rows(actions, ids, ActionConfig())
    for f in range(K):
        expected = actions_to_commands(actions[f], ids, ActionConfig(), list("abcd"))
        assert command_rows_to_commands(rows[f], ids) == expected
    rows[0, 1, 0] = 0
    cmds = command_rows_to_commands(rows[0], ids)
    assert cmds[1] is None and cmds[0] is not None
    bad = rows[0].copy()
    bad[2, 1] = 5000
    with pytest.raises(ValueError, match="speed"):
        command_rows_to_commands(bad, ids)
    with pytest.raises(ValueError, match="shape"):
        command_rows_to_commands(rows[0], ids[:3])


@pytest.mark.parametrize("config", CONFIGS)
def test_rows_to_actions_equal_command_to_action(config):
    rng = np.random.default_rng(5)
    n = 2000
    rows = np.column_stack(
        [
            rng.integers(0, 2, n),
            rng.integers(0, 4096, n),
            rng.integers(0, 512, n),
            rng.integers(0, 16, n),
            rng.integers(0, 2, n),
            rng.integers(0, 2048, n),
            np.where(rng.random(n) < 0.2, 0, rng.integers(0, 256, n)),
            rng.integers(0, 8, n),
        ]
    ).astype(np.int32)
    got = command_rows_to_actions(rows.reshape(4, 500, 8), config).reshape(n, ACTION_SIZE)
    expected = np.array([command_to_action(RobotCommand(0, *r[1:]), config) for r in rows.tolist()])
    np.testing.assert_array_equal(got, expected)
    assert got.dtype == np.float64


def test_non_finite_actions_name_the_field_agent_and_entry():
    ids = np.arange(3)
    actions = np.zeros((K, 3, ACTION_SIZE))
    actions[4, 2, 2] = np.nan
    actions[5, 0, 0] = np.inf
    with pytest.raises(ValueError, match=r"field 4 agent 2 .*\['omega'\]"):
        actions_to_command_rows(actions, ids, ActionConfig())
    actions[4, 2, 2] = 0.0
    actions[5, 0, 5] = -np.inf
    with pytest.raises(ValueError, match=r"field 5 agent 0 .*\['vx', 'dribble'\]"):
        actions_to_command_rows(actions, ids, ActionConfig())
    actions[5, 0] = 0.0
    actions[6, 1, 1] = 1e308  # finite, but not once scaled by 4.095 m/s
    with pytest.raises(ValueError, match=r"field 6 agent 1 scales to non-finite \['vy'\]"):
        actions_to_command_rows(actions, ids, ActionConfig())


def test_shapes_and_ids_are_checked():
    cfg = ActionConfig()
    with pytest.raises(ValueError, match="shape"):
        actions_to_command_rows(np.zeros((3, ACTION_SIZE)), np.arange(3), cfg)
    with pytest.raises(ValueError, match="shape"):
        actions_to_command_rows(np.zeros((2, 3, 5)), np.arange(3), cfg)
    with pytest.raises(ValueError, match="robot_ids"):
        actions_to_command_rows(np.zeros((2, 3, ACTION_SIZE)), np.arange(4), cfg)
    with pytest.raises(ValueError, match="robot_id must be an integer in 0..15, got 16"):
        actions_to_command_rows(np.zeros((2, 2, ACTION_SIZE)), np.array([1, 16]), cfg)
    with pytest.raises(ValueError, match="robot_id must be an integer"):
        actions_to_command_rows(np.zeros((2, 2, ACTION_SIZE)), np.array([1.0, 2.0]), cfg)
    assert actions_to_command_rows(np.zeros((0, 2, ACTION_SIZE)), [0, 1], cfg).shape == (0, 2, 8)
    assert actions_to_command_rows(np.zeros((3, 0, ACTION_SIZE)), [], cfg).shape == (3, 0, 8)
