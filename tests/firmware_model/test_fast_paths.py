"""The per-frame fast paths of the codec, packet, radio and action modules against their
reference formulations (the table syndrome, the NumPy quantisation, ``receive_timed``), bit
for bit; and the decode memo's premise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from firmware_model import frame as F
from firmware_model.config import RadioConfig, radio_preset
from firmware_model.frame import FrameDecoder, encode_frame
from firmware_model.packet import (
    DIRECTION_STEP_RAD,
    RobotCommand,
    _quantize,
    _quantize_one,
    encode_command,
    try_decode_command,
)
from firmware_model.radio import RadioChannel
from host.action import ActionConfig, actions_to_commands


def _table_syndrome(data: bytes) -> int:
    return int(np.bitwise_xor.reduce(F._TABLE[F._OFFSETS + np.frombuffer(data, np.uint8)]))


def test_integer_syndrome_is_the_table_syndrome_on_a_basis_and_at_random() -> None:
    # Both are GF(2)-linear in the 568 bits: equal on the unit vectors means equal everywhere.
    assert F._syndrome(bytes(F.FRAME_BYTES)) == 0
    for k in range(F.FRAME_BITS):
        b = bytearray(F.FRAME_BYTES)
        b[k >> 3] ^= 0x80 >> (k & 7)
        assert F._syndrome(bytes(b)) == _table_syndrome(bytes(b)), k
    rng = np.random.default_rng(0)
    for _ in range(2000):
        b = rng.integers(0, 256, F.FRAME_BYTES, dtype=np.uint8).tobytes()
        assert F._syndrome(b) == _table_syndrome(b)
        assert F._syndrome(b) == int(F.frame_syndromes(np.frombuffer(b, np.uint8)))


def _random_commands(rng: np.random.Generator, n: int) -> list[RobotCommand]:
    ids = rng.permutation(16)[:n]
    return [
        RobotCommand(
            int(i),
            int(rng.integers(0, 4096)),
            int(rng.integers(0, 512)),
            int(rng.integers(0, 16)),
            int(rng.integers(0, 2)),
            int(rng.integers(0, 2048)),
            int(rng.integers(0, 256)),
            int(rng.integers(0, 8)),
        )
        for i in ids
    ]


def test_decode_memo_premise_every_encoded_frame_decodes_to_its_commands() -> None:
    """What the radio queue's decode memo relies on: decode(encode_frame(cmds)) accepts the frame,
    corrects nothing, drops no slot and returns exactly ``cmds``; only ``accepted`` moves."""
    rng = np.random.default_rng(1)
    for trial in range(3000):
        n = trial % 7
        cmds = _random_commands(rng, n)
        seq, ts, team = int(rng.integers(0, 65536)), int(rng.integers(0, 2**32)), trial % 2
        data = encode_frame(cmds, sequence=seq, timestamp_ms=ts, team=team)
        dec = FrameDecoder()
        out = dec.decode(data)
        assert out is not None
        assert out.commands == tuple(cmds)
        assert (out.bad_slots, out.corrected_bit, out.slot_count) == ((), None, n)
        assert (out.team, out.sequence, out.timestamp_ms, out.common) == (team, seq, ts, 0)
        assert (dec.accepted, dec.corrected, dec.rejected, dec.bad_commands) == (1, 0, 0, 0)
        for c in cmds:
            assert out.command_for(c.robot_id) is not None
            assert try_decode_command(encode_command(c)) == c


def test_encode_frame_validation_is_unchanged() -> None:
    c = [RobotCommand(1)]
    for kw, match in (
        ({"sequence": -1}, "sequence must be in"),
        ({"sequence": 1 << 16}, "sequence must be in"),
        ({"sequence": True}, "sequence must be an integer"),
        ({"sequence": 1.0}, "sequence must be an integer"),
        ({"sequence": 0, "team": 2}, "team must be in"),
        ({"sequence": 0, "timestamp_ms": -1}, "timestamp_ms must be in"),
        ({"sequence": 0, "common": 256}, "common must be in"),
    ):
        with pytest.raises(ValueError, match=match):
            encode_frame(c, **kw)
    # NumPy integers take the checked path and give the same bytes
    a = encode_frame(c, sequence=np.uint16(7), timestamp_ms=np.int64(9), team=np.int8(1))
    assert a == encode_frame(c, sequence=7, timestamp_ms=9, team=1)


def test_quantize_one_equals_the_numpy_quantisation_on_ties_and_at_random() -> None:
    rng = np.random.default_rng(2)
    vals = [tuple(v) for v in rng.normal(0, 2, (20000, 3))]
    vals += [
        tuple(v) for v in rng.uniform(-5, 5, (5000, 3)) * 10.0 ** rng.integers(-8, 8, (5000, 3))
    ]
    # exact and near half-integer speeds (mm/s), directions (steps) and angular speeds
    for m in range(0, 4100, 7):
        for eps in (0.0, 1e-13, -1e-13, 1e-10, -1e-10):
            h = (m + 0.5 + eps) / 1000.0
            a = rng.uniform(-math.pi, math.pi)
            vals.append((h * math.cos(a), h * math.sin(a), math.radians(m + 0.5 + eps)))
            vals.append((h, 0.0, -math.radians(m + 0.5 + eps)))
    for k in range(-256, 257):
        for eps in (0.0, 1e-12, -1e-12):
            ang = (k + 0.5 + eps) * DIRECTION_STEP_RAD
            vals.append((math.cos(ang), math.sin(ang), 0.0))
    specials = [0.0, -0.0, 1e-300, -1e-300, 0.0005, 4.0955, 1e6, -1e6, 2e6, 1e308, -1e308]
    vals += [(a, b, c) for a in specials for b in specials for c in specials[:6]]
    v = np.array(vals)
    q = _quantize(v[:, 0].copy(), v[:, 1].copy(), v[:, 2].copy())
    want = np.stack([q.speed, q.direction, q.angular_speed, q.rotate_cw], axis=1).tolist()
    for (vx, vy, w), expected in zip(vals, want, strict=True):
        assert list(_quantize_one(float(vx), float(vy), float(w))) == expected, (vx, vy, w)


def test_robot_command_checks_are_unchanged() -> None:
    assert RobotCommand(np.int64(3), speed=np.int32(5)).robot_id == 3
    assert type(RobotCommand(np.int64(3)).robot_id) is int
    for kw, match in (
        ({"robot_id": 16}, "robot_id must be in 0..15"),
        ({"robot_id": 0, "speed": 4096}, "speed must be in"),
        ({"robot_id": 0, "direction": 512}, "direction must be in"),
        ({"robot_id": 0, "kick_mode": -1}, "kick_mode must be in"),
        ({"robot_id": True}, "robot_id must be an integer"),
        ({"robot_id": 0, "dribble": 1.0}, "dribble must be an integer"),
    ):
        with pytest.raises(ValueError, match=match):
            RobotCommand(**kw)


CONFIGS = [
    ActionConfig(),
    ActionConfig(forced_kick=True, max_speed_m_s=2, max_angular_speed_rad_s=30.0),
    ActionConfig(max_speed_m_s=1e308),
]


@pytest.mark.parametrize("config", CONFIGS)
def test_actions_to_commands_equals_the_numpy_quantisation(config: ActionConfig) -> None:
    """The scalar per-robot path gives the fields the vectorised NumPy quantisation gives."""
    from firmware_model.packet import quantize_si

    rng = np.random.default_rng(3)
    actions = rng.uniform(-1.5, 1.5, (500, 6))
    actions[:50, :2] = np.round(actions[:50, :2] * 8) / 8  # exact binary fractions: ties
    names = [f"blue_{i % 6}" for i in range(500)]
    cmds = actions_to_commands(actions, np.arange(500) % 16, config, names)
    s, w = config.max_speed_m_s, config.max_angular_speed_rad_s
    q = quantize_si(actions[:, 0] * s, actions[:, 1] * s, actions[:, 2] * w)
    for k, cmd in enumerate(cmds):
        assert (cmd.speed, cmd.direction, cmd.angular_speed, cmd.rotate_cw) == (
            q.speed[k],
            q.direction[k],
            q.angular_speed[k],
            q.rotate_cw[k],
        ), k


@pytest.mark.parametrize("preset", ["rc2021", "noisy"])
def test_receive_is_receive_timed_and_next_arrival_peeks(preset: str) -> None:
    cfg = radio_preset(preset)
    cfg = RadioConfig(**{**cfg.__dict__, "jitter_ms": 6.0})  # frames overtake each other
    a = RadioChannel(cfg, np.random.default_rng(4))
    b = RadioChannel(cfg, np.random.default_rng(4))
    cmds = [RobotCommand(i, speed=10 * i) for i in range(6)]
    for i in range(600):
        t = i / 60.0
        frame = encode_frame(cmds, sequence=i, timestamp_ms=i)
        a.transmit(frame, t)
        b.transmit(frame, t)
        nxt = a.next_arrival_s
        assert nxt == (min(q[0] for q in a._queue) if a._queue else None)
        for t_now in (t, t + 0.004):
            got = a.receive(t_now)
            assert got == [d.data for d in b.receive_timed(t_now)]
            assert (nxt is not None and nxt <= t_now) or not got
            nxt = a.next_arrival_s
        assert (a.delivered, a.pending, a.sent, a.lost) == (b.delivered, b.pending, b.sent, b.lost)
