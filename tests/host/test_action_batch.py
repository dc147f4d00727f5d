"""The action quantisation over K fields: command rows equal to the documented
quantisation (the packet's from_si, half-to-even rounding), the one-field commands to the
rows, and the C backend to the NumPy reference, bit for bit."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from firmware_model.config import DIRECTION_STEPS
from firmware_model.firmware import _COMMAND_FIELDS, Firmware
from firmware_model.packet import DIRECTION_STEP_RAD, KICK_ARM, KICK_CHIP, KICK_FORCED, RobotCommand
from host import _native, action
from host.action import (
    ACTION_SIZE,
    COMMAND_ROW_FIELDS,
    ActionConfig,
    actions_to_command_rows,
    actions_to_commands,
    bind_command_rows,
    command_rows_backend,
    command_rows_to_actions,
    command_rows_to_commands,
    command_to_action,
)


def _c_available() -> bool:
    try:
        return command_rows_backend("c") == "c"
    except _native.NativeBuildError:
        return False


needs_c = pytest.mark.skipif(not _c_available(), reason="the C hot path cannot be built here")
BACKENDS = ("numpy", pytest.param("c", marks=needs_c))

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


def reference_rows(actions: np.ndarray, ids: np.ndarray, config: ActionConfig) -> np.ndarray:
    """The module table's quantisation, robot by robot, from documented pieces only: the
    packet's :meth:`RobotCommand.from_si` for the velocity, ``round`` (half to even) for
    kick power and dribble level, and the Firmware's staging of the command."""
    out = []
    for field in actions:
        cmds = []
        for robot_id, (vx, vy, omega, kick, chip, dribble) in zip(ids, field.tolist(), strict=True):
            power = round(min(max(kick, 0.0), 1.0) * 255)
            mode = (KICK_ARM | (KICK_CHIP if chip > 0 else 0)) if power else 0
            if power and config.forced_kick:
                mode |= KICK_FORCED
            s, w = config.max_speed_m_s, config.max_angular_speed_rad_s
            cmds.append(
                RobotCommand.from_si(
                    int(robot_id),
                    vx * s,
                    vy * s,
                    omega * w,
                    dribble=round((min(max(dribble, -1.0), 1.0) + 1.0) / 2 * 15),
                    kick_power=power,
                    kick_mode=mode,
                )
            )
        out.append([[1, *_COMMAND_FIELDS(c)] for c in cmds])
    return np.array(out, dtype=np.int32).reshape(actions.shape[0], actions.shape[1], 8)


def random_actions(rng: np.random.Generator, m: int) -> np.ndarray:
    kind = rng.integers(4, size=(K, m, ACTION_SIZE))
    a = np.where(kind == 0, rng.uniform(-3, 3, (K, m, ACTION_SIZE)), 0.0)
    a = np.where(kind == 1, rng.uniform(-1, 1, (K, m, ACTION_SIZE)), a)
    a = np.where(kind == 2, rng.choice(_EDGES, (K, m, ACTION_SIZE)), a)
    return np.where(kind == 3, rng.normal(0, 0.3, (K, m, ACTION_SIZE)), a)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("config", CONFIGS)
@pytest.mark.parametrize("m", [1, 6, 12])
def test_rows_equal_the_documented_quantisation(config, m, backend):
    rng = np.random.default_rng(m)
    ids = rng.integers(0, 16, m)
    for _ in range(30):
        actions = random_actions(rng, m)
        rows = actions_to_command_rows(actions, ids, config, backend=backend)
        assert rows.dtype == np.int32 and rows.shape == (K, m, len(COMMAND_ROW_FIELDS))
        np.testing.assert_array_equal(rows, reference_rows(actions, ids, config))


@pytest.mark.parametrize("backend", BACKENDS)
def test_rows_equal_the_documented_quantisation_on_velocity_ties(backend):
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
        actions_to_command_rows(actions, ids, config, backend=backend),
        reference_rows(actions, ids, config),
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


@pytest.mark.parametrize("backend", BACKENDS)
def test_non_finite_actions_name_the_field_agent_and_entry(backend):
    ids = np.arange(3)
    actions = np.zeros((K, 3, ACTION_SIZE))
    actions[4, 2, 2] = np.nan
    actions[5, 0, 0] = np.inf
    with pytest.raises(ValueError, match=r"field 4 agent 2 .*\['omega'\]"):
        actions_to_command_rows(actions, ids, ActionConfig(), backend=backend)
    actions[4, 2, 2] = 0.0
    actions[5, 0, 5] = -np.inf
    with pytest.raises(ValueError, match=r"field 5 agent 0 .*\['vx', 'dribble'\]"):
        actions_to_command_rows(actions, ids, ActionConfig(), backend=backend)
    actions[5, 0] = 0.0
    actions[6, 1, 1] = 1e308  # finite, but not once scaled by 4.095 m/s
    with pytest.raises(ValueError, match=r"field 6 agent 1 scales to non-finite \['vy'\]"):
        actions_to_command_rows(actions, ids, ActionConfig(), backend=backend)


@pytest.mark.parametrize("backend", BACKENDS)
def test_shapes_and_ids_are_checked(backend):
    def rows(actions, ids):
        return actions_to_command_rows(actions, ids, ActionConfig(), backend=backend)

    with pytest.raises(ValueError, match="shape"):
        rows(np.zeros((3, ACTION_SIZE)), np.arange(3))
    with pytest.raises(ValueError, match="shape"):
        rows(np.zeros((2, 3, 5)), np.arange(3))
    with pytest.raises(ValueError, match="robot_ids"):
        rows(np.zeros((2, 3, ACTION_SIZE)), np.arange(4))
    with pytest.raises(ValueError, match="robot_id must be an integer in 0..15, got 16"):
        rows(np.zeros((2, 2, ACTION_SIZE)), np.array([1, 16]))
    with pytest.raises(ValueError, match="robot_id must be an integer"):
        rows(np.zeros((2, 2, ACTION_SIZE)), np.array([1.0, 2.0]))
    assert rows(np.zeros((0, 2, ACTION_SIZE)), [0, 1]).shape == (0, 2, 8)
    assert rows(np.zeros((3, 0, ACTION_SIZE)), []).shape == (3, 0, 8)


# ------------------------------------------------------------------ C and NumPy backends


def adversarial_actions() -> np.ndarray:
    """(n, 6) actions on the quantisation's edges (for max_speed 1 m/s, omega 1 rad/s)."""
    rows = []
    # speeds on half-integer mm/s (rint ties to even), an ulp beside them, and at the clamp
    for mm in [*range(0, 40), *range(4080, 4100)]:
        for v in ((mm + 0.5) / 1000.0, mm / 1000.0):
            for x in (v, np.nextafter(v, 0.0), np.nextafter(v, 1.0), -v):
                rows.append([x, 0.0, 0.0, 0.0, 0.0, 0.0])
                rows.append([0.0, x, 0.0, 0.0, 0.0, 0.0])
    # directions on half steps and on the steps themselves, +-pi with both zeros
    for k in range(-DIRECTION_STEPS // 2, DIRECTION_STEPS // 2 + 1):
        for off in (0.5, 0.0):
            ang = (k + off) * DIRECTION_STEP_RAD
            rows.append([math.cos(ang), math.sin(ang), 0.0, 0.0, 0.0, 0.0])
    rows += [[-1.0, 0.0, 0, 0, 0, 0], [-1.0, -0.0, 0, 0, 0, 0], [-0.0, -0.0, 0, 0, 0, 0]]
    # angular speeds on half-integer degrees, zeros and tiny negatives (rotate_cw 0 there)
    for deg in [0.5, 1.5, 2.5, 2046.5, 2047.0, 2047.5, 2048.0]:
        for w in (math.radians(deg), -math.radians(deg)):
            rows.append([0.0, 0.0, w, 0.0, 0.0, 0.0])
    for w in (0.0, -0.0, -5e-324, 5e-324, -1e-300, 1e6, -1e6, 1e300, -1e300):
        rows.append([0.0, 0.0, w, 0.0, 0.0, 0.0])
    # saturation and huge values; subnormals; a speed that rounds to 0 with a direction
    for big in (1e6, -1e6, 1e6 + 1, 1e300, -1e300, 1e-7, -1e-7, 5e-324):
        rows.append([big, big / 3, big, 0.0, 0.0, 0.0])
    # kick and dribble on their ties and clamps, chip sign edges
    kicks = [-1.0, -0.0, 0.0, 5e-324, 0.5 / 255, 1.5 / 255, 254.5 / 255, 1.0, 1.0 + 1e-16, 3.0]
    dribbles = [-3.0, -1.0, -0.0, 0.0, 1.0, 3.0] + [(2 * j + 1) / 15 - 1.0 for j in range(15)]
    for kick in kicks:
        for chip in (-0.0, 0.0, 5e-324, 1.0, -1.0):
            rows.append([0.0, 0.0, 0.0, kick, chip, 0.0])
    for d in dribbles:
        rows.append([0.0, 0.0, 0.0, 0.0, 0.0, d])
    return np.array(rows, dtype=np.float64)


@needs_c
@pytest.mark.parametrize(
    "config",
    (*CONFIGS, ActionConfig(max_speed_m_s=1.0, max_angular_speed_rad_s=1.0, forced_kick=True)),
)
def test_c_equals_numpy_and_the_reference_on_adversarial_inputs(config):
    base = adversarial_actions()
    rng = np.random.default_rng(11)
    mixed = np.where(rng.random(base.shape) < 0.5, base, base[rng.permutation(len(base))])
    for a in (base, mixed):
        n = len(a) - len(a) % 4
        actions = a[:n].reshape(4, n // 4, ACTION_SIZE)
        ids = rng.integers(0, 16, n // 4)
        got = actions_to_command_rows(actions, ids, config, backend="c")
        np.testing.assert_array_equal(got, actions_to_command_rows(actions, ids, config, "numpy"))
        np.testing.assert_array_equal(got, reference_rows(actions, ids, config))


@needs_c
def test_c_equals_numpy_on_many_random_actions():
    rng = np.random.default_rng(12)
    for config in CONFIGS:
        for scale in (0.01, 1.0, 3.0, 1e4):
            actions = rng.normal(0.0, scale, (64, 12, ACTION_SIZE))
            ids = np.arange(12)
            np.testing.assert_array_equal(
                actions_to_command_rows(actions, ids, config, backend="c"),
                actions_to_command_rows(actions, ids, config, backend="numpy"),
            )


@needs_c
def test_the_tie_band_recomputation_is_numpys():
    """With a tie band of 1 every agent takes the NumPy recomputation; with the packet's
    band the exact ties do: both give the reference rows."""
    lib = _native.load()
    config = ActionConfig(max_speed_m_s=1.0, max_angular_speed_rad_s=1.0)
    actions = adversarial_actions()[None]
    ids = np.zeros(actions.shape[1], dtype=np.int64)
    want = actions_to_command_rows(actions, ids, config, backend="numpy")
    for band in (1.0, action._TIE_BAND):
        kernel = action._bind_rows_kernel(lib, tie_band=band)
        np.testing.assert_array_equal(action._rows_native(kernel, actions, ids, config), want)
    # the C loop alone reports the ties it leaves to NumPy
    n = actions.shape[1]
    rows = np.empty((1, n, 8), dtype=np.int32)
    pointers = [a.ctypes.data for a in (actions, ids, rows)]
    kernel = action._bind_rows_kernel(lib)
    found = kernel(1.0, 1.0, 0, n, n, *pointers)
    assert 0 < found < n
    assert (rows[..., 0] == 2).sum() == found  # marked for NumPy (ACT_TIE)
    kernel = action._bind_rows_kernel(lib, tie_band=1.0)
    assert kernel(1.0, 1.0, 0, n, n, *pointers) == n


@needs_c
def test_c_equals_numpy_a_few_ulp_beside_half_steps():
    """NumPy's arctan2 may be a last bit away from libm's atan2 (SIMD kernels: about 7 % of
    random inputs where measured), which moves a direction within an ulp or so of a half
    step across it; the tie band sends those agents to NumPy."""
    rng = np.random.default_rng(15)
    k = rng.integers(-256, 256, 20000)
    ang = (k + 0.5) * DIRECTION_STEP_RAD
    ang += rng.integers(-8, 9, k.size) * np.spacing(ang)
    r = rng.uniform(0.01, 1.0, k.size)
    actions = np.zeros((4, k.size // 4, ACTION_SIZE))
    actions[..., 0] = (r * np.cos(ang)).reshape(4, -1)
    actions[..., 1] = (r * np.sin(ang)).reshape(4, -1)
    ids = np.zeros(k.size // 4, dtype=np.int64)
    config = ActionConfig(max_speed_m_s=1.0)
    np.testing.assert_array_equal(
        actions_to_command_rows(actions, ids, config, backend="c"),
        actions_to_command_rows(actions, ids, config, backend="numpy"),
    )


@needs_c
def test_c_takes_any_layout_and_dtype():
    rng = np.random.default_rng(13)
    actions = random_actions(rng, 6)
    want = actions_to_command_rows(actions, np.arange(6), ActionConfig(), backend="numpy")
    kernel = action._rows_kernel("c")
    for a, ids in (
        (np.asfortranarray(actions), np.arange(6, dtype=np.uint8)),
        (np.repeat(actions, 2, axis=1)[:, ::2], np.arange(6, dtype=np.int32)),
        (actions.tolist(), list(range(6))),
        (np.clip(actions, -1e30, 1e30).astype(np.float32), np.arange(6, dtype=np.uint64)),
    ):
        got = action._rows_native(kernel, a, ids, ActionConfig())
        assert got is not None  # the C path answered
        expected = want if np.asarray(a).dtype != np.float32 else None
        if expected is None:
            expected = actions_to_command_rows(a, ids, ActionConfig(), backend="numpy")
        np.testing.assert_array_equal(got, expected)
    # the reference answers (and raises) what C does not take
    huge = np.array([1, 2**64 - 1], dtype=np.uint64)
    with pytest.raises(ValueError, match="robot_id must be an integer in 0..15, got 18446744"):
        actions_to_command_rows(np.zeros((1, 2, ACTION_SIZE)), huge, ActionConfig(), "c")
    with pytest.raises(ValueError, match="got -1"):
        actions_to_command_rows(np.zeros((1, 2, ACTION_SIZE)), [0, -1], ActionConfig(), "c")


def test_auto_falls_back_to_numpy_with_one_warning(monkeypatch):
    def fail():
        raise _native.HostBuildError("no C compiler (test)")

    monkeypatch.setattr(_native, "load", fail)
    monkeypatch.setattr(action._rows_kernel, "_state", None)
    monkeypatch.setattr(action._rows_kernel, "_warned", False)
    rng = np.random.default_rng(14)
    actions = random_actions(rng, 3)
    ids = np.arange(3)
    with pytest.warns(RuntimeWarning, match="action C hot path unavailable.*no C compiler"):
        got = actions_to_command_rows(actions, ids, ActionConfig())
    np.testing.assert_array_equal(got, reference_rows(actions, ids, ActionConfig()))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once per process
        np.testing.assert_array_equal(actions_to_command_rows(actions, ids, ActionConfig()), got)
        assert command_rows_backend() == "numpy"
    with pytest.raises(_native.NativeBuildError, match="no C compiler"):
        actions_to_command_rows(actions, ids, ActionConfig(), backend="c")
    with pytest.raises(ValueError, match="backend"):
        actions_to_command_rows(actions, ids, ActionConfig(), backend="fortran")


@needs_c
def test_auto_uses_c_when_it_builds():
    assert command_rows_backend() == "c"
    assert command_rows_backend("numpy") == "numpy"


@needs_c
def test_scales_of_other_types_agree():
    rng = np.random.default_rng(16)
    actions = random_actions(rng, 4)
    ids = np.arange(4)
    kernel = action._rows_kernel("c")
    for config, c_path in (
        (ActionConfig(max_speed_m_s=2, max_angular_speed_rad_s=3), True),
        (ActionConfig(max_speed_m_s=np.float32(1.3), max_angular_speed_rad_s=2.0), False),
    ):
        got = actions_to_command_rows(actions, ids, config, backend="c")
        np.testing.assert_array_equal(got, reference_rows(actions, ids, config))
        np.testing.assert_array_equal(got, actions_to_command_rows(actions, ids, config, "numpy"))
        assert (action._rows_native(kernel, actions, ids, config) is not None) == c_path


@pytest.mark.parametrize("backend", BACKENDS)
def test_bound_rows_equal_the_function_and_leave_bad_inputs_to_it(backend):
    """bind_command_rows: the rows of what the fixed array holds at call time (ties
    included), or False where actions_to_command_rows must answer (and raise)."""
    config = ActionConfig(max_speed_m_s=1.0, max_angular_speed_rad_s=1.0)
    base = adversarial_actions()
    n = len(base) - len(base) % 4
    acts = np.zeros((4, n // 4, ACTION_SIZE))
    out = np.zeros((4, n // 4, 8), dtype=np.int32)
    ids = np.arange(n // 4) % 16
    call = bind_command_rows(acts, ids, config, out, backend)
    rng = np.random.default_rng(5)
    for a in (base[:n], base[rng.permutation(n)]):
        acts[...] = a.reshape(acts.shape)
        want = actions_to_command_rows(acts, ids, config, "numpy")
        if call():
            np.testing.assert_array_equal(out, want)
        else:
            assert backend == "numpy"
    acts[1, 2, 3] = np.nan
    assert not call()
    with pytest.raises(ValueError, match="field 1 agent 2"):
        actions_to_command_rows(acts, ids, config, backend)
    with pytest.raises(ValueError, match="C-contiguous"):
        bind_command_rows(acts[:, ::2], ids[::2], config, out[:, ::2], backend)
    with pytest.raises(ValueError, match="robot_id"):
        bind_command_rows(acts, ids + 16, config, out, backend)
