"""The communication module ignores a command frame older than the one in force (issue 12):
uint16 sequence numbers with wrap-around, stale frames counted, C and NumPy equal."""

from __future__ import annotations

import ctypes
import dataclasses

import numpy as np
import pytest

from firmware_model import native
from firmware_model.config import radio_preset
from firmware_model.firmware import Firmware
from firmware_model.frame import FrameDecoder, encode_frame
from firmware_model.packet import RobotCommand
from firmware_model.radio import RadioChannel
from firmware_model.sequence import bind_stage, sequence_is_stale, stage_numpy


def _backends() -> list[str]:
    try:
        native.load()
    except native.NativeBuildError:
        return ["numpy"]
    return ["numpy", "c"]


BACKENDS = _backends()
DT = 1.0 / 60.0
N = 6


def command_of(k: int, robot: int) -> RobotCommand:
    """Frame ``k``'s command for ``robot``: distinct wheel set-points for every k < 1536."""
    return RobotCommand(robot, speed=600 + 300 * (k // 512), direction=k % 512)


def setpoint_table(n_frames: int) -> dict[tuple[float, ...], int]:
    """Robot 0's wheel set-points -> the frame whose command gives them."""
    fw = Firmware(1, backend="numpy")
    table = {}
    for k in range(n_frames):
        fw.receive([command_of(k, 0)])
        table[tuple(fw.commanded_wheel_speed[0].tolist())] = k
    assert len(table) == n_frames
    return table


def run_radio(backend: str, sequenced: bool, n_frames: int = 1500) -> tuple[int, int, Firmware]:
    """``n_frames`` frames at 60 Hz over a 30 ms / 20 ms-jitter radio, decoded and delivered
    at each frame's end. Returns (frames that applied an older command than the one in
    force, frames that applied a command, the firmware)."""
    cfg = dataclasses.replace(radio_preset("ideal"), latency_ms=30.0, jitter_ms=20.0)
    radio = RadioChannel(cfg, np.random.default_rng(0))
    decoder = FrameDecoder()
    fw = Firmware(N, backend=backend)
    table = setpoint_table(n_frames)
    in_force = -1
    older = applied = 0
    for k in range(n_frames):
        t = k * DT
        cmds = [command_of(k, i) for i in range(N)]
        radio.transmit(encode_frame(cmds, sequence=k & 0xFFFF, timestamp_ms=int(t * 1e3)), t)
        frames = []
        for data in radio.receive(t + DT):
            decoded = decoder.decode(data)
            assert decoded is not None
            frames.append(([decoded.command_for(i) for i in range(N)], decoded.sequence))
        if not frames:
            fw.receive([None] * N)
            continue
        if sequenced:
            fw.stage_frames(frames)
        else:  # last arrival wins, as the core stages today
            fw.stage_commands(frames[-1][0])
        fw.receive_staged()
        now = table[tuple(fw.commanded_wheel_speed[0].tolist())]
        if now != in_force:
            applied += 1
            older += now < in_force
            in_force = now
        if sequenced:
            assert fw.last_sequence[0] == in_force
    return older, applied, fw


@pytest.mark.parametrize("backend", BACKENDS)
def test_jittery_radio_never_applies_an_older_command(backend: str) -> None:
    older_before, applied_before, _ = run_radio(backend, sequenced=False)
    older, applied, fw = run_radio(backend, sequenced=True)
    assert older_before > 100  # reordering is common at 20 ms jitter on a 16.7 ms frame
    assert older == 0
    assert applied > 800  # of 1500: the rest were overtaken within one delivery or stale
    assert (fw.stale_frames == fw.stale_frames[0]).all() and fw.stale_frames[0] >= older_before


def frame(seq: int | None, speed: int = 1000) -> tuple[list[RobotCommand | None], int | None]:
    return [RobotCommand(0, speed=speed, direction=0)], seq


@pytest.mark.parametrize("backend", BACKENDS)
def test_wrap_around(backend: str) -> None:
    fw = Firmware(1, backend=backend)
    for s in (65533, 65534, 65535, 0, 1):
        fw.receive(*frame(s))
        assert fw.last_sequence[0] == s and fw.missed_frames[0] == 0
    assert fw.stale_frames[0] == 0
    for s in (65535, 1, 0):  # behind, equal (a replay), behind across the wrap
        fw.receive(*frame(s, speed=50))
        assert fw.last_sequence[0] == 1
    assert fw.stale_frames[0] == 3 and fw.missed_frames[0] == 3
    sp = fw.commanded_wheel_speed.copy()
    fw.receive(*frame(1 + 32769, speed=50))  # behind by 32767: stale
    assert fw.stale_frames[0] == 4 and fw.last_sequence[0] == 1
    np.testing.assert_array_equal(fw.commanded_wheel_speed, sp)
    fw.receive(*frame(1 + 32768, speed=50))  # ahead by half the space: taken
    assert fw.last_sequence[0] == 32769 and fw.missed_frames[0] == 0
    assert not np.array_equal(fw.commanded_wheel_speed, sp)


def test_sequence_is_stale_rule() -> None:
    assert sequence_is_stale(0, 65535) is False
    assert sequence_is_stale(65535, 0) is True
    assert sequence_is_stale(7, 7) is True
    assert sequence_is_stale(5, -1) is False
    np.testing.assert_array_equal(
        sequence_is_stale(np.array([10, 9, 32778, 32779]), 10), [True, True, False, True]
    )


@pytest.mark.parametrize("backend", BACKENDS)
def test_one_delivery_with_an_overtaken_frame(backend: str) -> None:
    fw = Firmware(2, backend=backend)
    a = [RobotCommand(0, speed=500), RobotCommand(1, speed=700)]
    b = [RobotCommand(0, speed=900), None]  # robot 1's slot was bad in the newer frame
    fw.receive(a, 10)
    # the newer frame 12 arrives first, then the older 11 it overtook
    fw.stage_frames([(b, 12), ([RobotCommand(0, speed=100), RobotCommand(1, speed=100)], 11)])
    fw.receive_staged()
    assert fw.last_sequence.tolist() == [12, 11]  # robot 1 had nothing newer than 10
    assert fw.stale_frames.tolist() == [1, 0]
    ref = Firmware(2, backend="numpy")
    ref.receive([RobotCommand(0, speed=900), RobotCommand(1, speed=100)])
    np.testing.assert_array_equal(fw.commanded_wheel_speed, ref.commanded_wheel_speed)


@pytest.mark.parametrize("backend", BACKENDS)
def test_watchdog_forgets_the_sequence_after_a_host_restart(backend: str) -> None:
    fw = Firmware(1, backend=backend)
    wf = fw.config.communication.watchdog_frames
    fw.receive(*frame(5000))
    for s in range(wf):  # the host restarted at 0: stale until the watchdog stops the robot
        fw.receive(*frame(s))
    assert fw.stale_frames[0] == wf and fw.missed_frames[0] == wf
    assert (fw.commanded_wheel_speed == 0.0).all()
    fw.receive(*frame(wf))
    assert fw.last_sequence[0] == wf and fw.missed_frames[0] == 0
    assert (fw.commanded_wheel_speed != 0.0).any()
    fw.reset()
    assert fw.last_sequence[0] == -1 and fw.stale_frames[0] == 0


def test_unsequenced_commands_are_unchecked_and_bad_sequences_raise() -> None:
    fw = Firmware(1, backend="numpy")
    fw.receive(*frame(100))
    fw.receive(*frame(None, speed=10))  # no sequence: applied, last one kept
    assert fw.stale_frames[0] == 0 and fw.last_sequence[0] == 100
    for bad in (-1, 65536, 1.5, True, "3", [1, 2]):
        with pytest.raises(ValueError, match="sequence"):
            fw.stage_commands([RobotCommand(0)], bad)  # type: ignore[arg-type]


@pytest.mark.skipif("c" not in BACKENDS, reason="no C compiler")
def test_c_and_numpy_stage_agree() -> None:
    rng = np.random.default_rng(5)
    stage = bind_stage(native.load())
    for _ in range(300):
        m, n = int(rng.integers(1, 4)), int(rng.integers(1, 9))
        rows = rng.integers(-5, 300, (m, n, 8)).astype(np.int32)
        rows[..., 0] = rng.random((m, n)) < 0.8
        seq = rng.choice([-1, 0, 1, 2, 32767, 32768, 65534, 65535], (m, n)).astype(np.int32)
        last = rng.choice([-1, 0, 1, 65535, 32768], n).astype(np.int32)
        missed = rng.integers(0, 8, n).astype(np.int32)
        stale = rng.integers(0, 3, n).astype(np.int64)
        out = [np.full((n, 8), 77, np.int32) for _ in range(2)]
        lasts, stales = [last.copy(), last.copy()], [stale.copy(), stale.copy()]
        stage_numpy(rows, seq, out[0], lasts[0], missed, 6, stales[0])
        ptr = [ctypes.c_void_p(a.ctypes.data) for a in (rows, seq, out[1], lasts[1], missed)]
        stage(n, m, *ptr, 6, ctypes.c_void_p(stales[1].ctypes.data))
        np.testing.assert_array_equal(out[0], out[1])
        np.testing.assert_array_equal(lasts[0], lasts[1])
        np.testing.assert_array_equal(stales[0], stales[1])
        if m == 1:  # in place: the command rows are the rows staged
            inplace, last2, stale2 = rows.copy(), last.copy(), stale.copy()
            a = [ctypes.c_void_p(x.ctypes.data) for x in (inplace, seq, inplace, last2, missed)]
            stage(n, m, *a, 6, ctypes.c_void_p(stale2.ctypes.data))
            np.testing.assert_array_equal(inplace[0], out[0])
            np.testing.assert_array_equal(last2, lasts[0])


@pytest.mark.parametrize("backend", BACKENDS)
def test_sequenced_staging_writes_a_bound_command_buffer(backend: str) -> None:
    fw = Firmware(2, backend=backend)
    external = np.zeros((2, 8), dtype=np.int32)
    fw.bind(command=external)
    fw.stage_commands([RobotCommand(0, speed=321), None], 9)
    assert external[0, :2].tolist() == [1, 321] and external[1, 0] == 0
    fw.receive_staged()
    fw.stage_commands([RobotCommand(0, speed=999), None], 8)  # stale: a missed frame
    assert external[0, 0] == 0 and fw.stale_frames.tolist() == [1, 0]
    fw.stage_frames([([None, RobotCommand(1, speed=5)], 3), ([RobotCommand(0), None], 10)])
    assert external[:, 0].tolist() == [1, 1] and fw.last_sequence.tolist() == [10, 3]


@pytest.mark.parametrize("backend", BACKENDS)
def test_bound_sequence_state_and_in_place_fw_stage(backend: str) -> None:
    """A batched caller owns (K, n) state arrays; each field's firmware binds a row, and
    fw_stage may run in place on the command rows of all K fields at once."""
    k, n = 3, 2
    missed = np.zeros((k, n), np.int32)
    last = np.zeros((k, n), np.int32)
    stale = np.zeros((k, n), np.int64)
    commands = np.zeros((k, n, 8), np.int32)
    fws = [Firmware(n, backend=backend) for _ in range(k)]
    for i, fw in enumerate(fws):
        fw.bind(command=commands[i], missed=missed[i], last_sequence=last[i],
                stale_frames=stale[i])  # fmt: skip
    assert (last == -1).all()  # the state was copied in
    for i, fw in enumerate(fws):
        fw.receive([RobotCommand(0, speed=100 * (i + 1)), RobotCommand(1)], 40)
    # one call over every field's robots, in place (rows and command are the same array)
    commands[..., 0] = 1
    seq = np.array([[39, 41], [40, 0], [41, 41]], np.int32)
    stage_numpy(commands.reshape(1, k * n, 8), seq.reshape(1, k * n),
                 commands.reshape(k * n, 8), last.reshape(-1), missed.reshape(-1), 6,
                 stale.reshape(-1))  # fmt: skip
    assert last.tolist() == [[40, 41], [40, 40], [41, 41]]
    assert stale.tolist() == [[1, 0], [1, 1], [0, 0]]
    assert commands[..., 0].tolist() == [[0, 1], [0, 0], [1, 1]]
    for fw in fws:
        fw.receive_staged()
    assert missed.tolist() == [[1, 0], [1, 1], [0, 0]]
    assert [fw.stale_frames.tolist() for fw in fws] == stale.tolist()
    with pytest.raises(ValueError, match="stale_frames must have dtype int64"):
        fws[0].bind(stale_frames=np.zeros(n, np.int32))


@pytest.mark.parametrize("backend", BACKENDS)
def test_many_frames_in_one_delivery(backend: str) -> None:
    fw = Firmware(1, backend=backend)
    order = [5, 3, 12, 4, 11, 7, 6, 9, 8, 10]  # more frames than the preallocated slots
    fw.stage_frames([frame(s, speed=100 + s) for s in order])
    fw.receive_staged()
    assert fw.last_sequence[0] == 12 and fw.stale_frames[0] == 8
    ref = Firmware(1, backend="numpy")
    ref.receive(*frame(None, speed=112))
    np.testing.assert_array_equal(fw.commanded_wheel_speed, ref.commanded_wheel_speed)
