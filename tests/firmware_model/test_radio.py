"""Tests of the seeded radio channel: loss, Gilbert–Elliott bit errors, latency."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from firmware_model.config import RadioConfig, radio_preset
from firmware_model.frame import FrameDecoder, encode_frame
from firmware_model.packet import RobotCommand
from firmware_model.radio import RadioChannel

DT = 1.0 / 60.0


def frames(n: int) -> list[bytes]:
    cmds = [RobotCommand(i, speed=100 * i) for i in range(6)]
    return [encode_frame(cmds, sequence=i % 65536, timestamp_ms=i) for i in range(n)]


def run(channel: RadioChannel, data: list[bytes]) -> list[tuple[float, float, bytes]]:
    out = []
    for i, f in enumerate(data):
        channel.transmit(f, i * DT)
        out += [(d.t_arrival_s, d.t_send_s, d.data) for d in channel.receive_timed(i * DT)]
    out += [(d.t_arrival_s, d.t_send_s, d.data) for d in channel.receive_timed(math.inf)]
    return out


def runs_of_ones(bits: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lengths of the runs of ones and of the gaps between them (inner ones only)."""
    edges = np.diff(np.r_[0, bits, 0])
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    return (ends - starts)[1:-1], (starts[1:] - ends[:-1])[1:-1]


def test_same_seed_same_deliveries() -> None:
    data = frames(2000)
    a = RadioChannel(radio_preset("noisy"), np.random.default_rng(7))
    b = RadioChannel(radio_preset("noisy"), np.random.default_rng(7))
    out_a, out_b = run(a, data), run(b, data)
    assert out_a == out_b
    assert (a.sent, a.lost, a.bits_flipped, a.delivered) == (
        b.sent,
        b.lost,
        b.bits_flipped,
        b.delivered,
    )
    assert a.bits_flipped > 0 and a.lost > 0
    c = RadioChannel(radio_preset("noisy"), np.random.default_rng(8))
    assert run(c, data) != out_a


def test_counters_add_up_and_flips_are_counted_exactly() -> None:
    data = frames(3000)
    ch = RadioChannel(radio_preset("noisy"), np.random.default_rng(3))
    out = run(ch, data)
    assert ch.sent == 3000 and ch.delivered == len(out) == ch.sent - ch.lost
    assert ch.pending == 0
    flipped = 0
    for _, t_send, got in out:
        original = np.frombuffer(data[round(t_send / DT)], np.uint8)
        flipped += int(np.unpackbits(np.frombuffer(got, np.uint8) ^ original).sum())
    assert flipped == ch.bits_flipped > 0


def test_loss_rate_rc2021() -> None:
    ch = RadioChannel(radio_preset("rc2021"), np.random.default_rng(11))
    f = frames(1)[0]
    for i in range(10_000):
        ch.transmit(f, i * DT)
    rate = ch.lost / ch.sent
    # 3 % nominal; binomial sd over 10^4 frames is 0.17 %, tolerance about 3.5 sd.
    assert abs(rate - 0.03) < 0.006
    assert ch.bits_flipped == 0  # no bit errors in this preset
    assert all(d == f for d in ch.receive(math.inf))


def test_ideal_channel_is_transparent_and_instant() -> None:
    ch = RadioChannel(radio_preset("ideal"), np.random.default_rng(0))
    data = frames(50)
    for i, f in enumerate(data):
        ch.transmit(f, i * DT)
        assert ch.receive(i * DT) == [f]
    assert (ch.lost, ch.bits_flipped, ch.delivered) == (0, 0, 50)


def test_gilbert_elliott_burst_statistics() -> None:
    # Every bad-state bit flips, no good-state bit does: the flips are the bad state.
    p_gb, p_bg = 0.01, 0.1
    cfg = RadioConfig(
        loss_probability=0.0,
        ber_good=0.0,
        ber_bad=1.0,
        p_good_to_bad=p_gb,
        p_bad_to_good=p_bg,
        latency_ms=0.0,
        jitter_ms=0.0,
    )
    ch = RadioChannel(cfg, np.random.default_rng(5))
    zero = bytes(71)
    for i in range(3000):  # 1.7 M bits, about 15 000 bursts, crossing frame boundaries
        ch.transmit(zero, i * DT)
    got = ch.receive(math.inf)
    bits = np.unpackbits(np.frombuffer(b"".join(got), np.uint8)).astype(np.int64)
    assert bits.sum() == ch.bits_flipped
    bursts, gaps = runs_of_ones(bits)
    assert bursts.size > 10_000
    assert abs(bursts.mean() - 1 / p_bg) < 0.04 / p_bg  # mean burst 1/p_bad_to_good
    assert abs(gaps.mean() - 1 / p_gb) < 0.04 / p_gb  # mean gap 1/p_good_to_bad
    assert abs(bits.mean() - p_gb / (p_gb + p_bg)) < 0.005  # stationary bad fraction
    # Geometric run lengths: P(L = 1) = p, P(L > 20) = (1 - p)**20.
    assert abs(np.mean(bursts == 1) - p_bg) < 0.01
    assert abs(np.mean(bursts > 20) - (1 - p_bg) ** 20) < 0.015
    # Memoryless across frames: bursts cross frame boundaries as often as anywhere else.
    boundary = bits.reshape(-1, 568)
    crossing = np.mean(boundary[:-1, -1] & boundary[1:, 0])
    assert abs(crossing - p_gb / (p_gb + p_bg) * (1 - p_bg)) < 0.02


def test_bit_error_rate_in_each_state() -> None:
    # Always in the good state: flips are Bernoulli(ber_good) per bit.
    cfg = RadioConfig(loss_probability=0.0, ber_good=0.01, ber_bad=0.5, p_good_to_bad=0.0)
    ch = RadioChannel(cfg, np.random.default_rng(9))
    for i in range(2000):
        ch.transmit(bytes(71), i * DT)
    rate = ch.bits_flipped / (2000 * 568)
    assert abs(rate - 0.01) < 0.001
    # Stuck in the bad state from the first burst on.
    cfg = dataclasses.replace(cfg, p_good_to_bad=1.0, p_bad_to_good=0.0)
    ch = RadioChannel(cfg, np.random.default_rng(9))
    for i in range(500):
        ch.transmit(bytes(71), i * DT)
    assert abs(ch.bits_flipped / (500 * 568) - 0.5) < 0.01
    assert ch.state == 1


def test_latency_jitter_and_arrival_order() -> None:
    cfg = dataclasses.replace(
        radio_preset("noisy"), loss_probability=0.0, ber_good=0.0, ber_bad=0.0
    )
    ch = RadioChannel(cfg, np.random.default_rng(2))
    out = run(ch, frames(5000))
    arrival = np.array([o[0] for o in out])
    send = np.array([o[1] for o in out])
    delay_ms = (arrival - send) * 1000.0
    assert (delay_ms >= 0).all()
    assert abs(delay_ms.mean() - cfg.latency_ms) < 0.1
    assert abs(delay_ms.std() - cfg.jitter_ms) < 0.1
    assert (np.diff(arrival) >= 0).all()  # handed out in arrival order

    # Frames 1 ms apart with 20 ms jitter overtake each other; receive keeps arrival order.
    cfg = RadioConfig(loss_probability=0.0, latency_ms=30.0, jitter_ms=20.0)
    ch = RadioChannel(cfg, np.random.default_rng(4))
    data = frames(400)
    for i, f in enumerate(data):
        ch.transmit(f, i * 0.001)
    seen = []
    for t in np.arange(0.0, 1.0, 0.0005):
        for d in ch.receive_timed(float(t)):
            assert d.t_arrival_s <= t and d.t_arrival_s >= d.t_send_s
            seen.append(d)
    assert len(seen) == 400 and ch.pending == 0
    assert all(a.t_arrival_s <= b.t_arrival_s for a, b in itertools.pairwise(seen))
    order = [d.t_send_s for d in seen]
    assert order != sorted(order)  # reordered by jitter


def test_receive_waits_for_latency() -> None:
    cfg = RadioConfig(loss_probability=0.0, latency_ms=5.0, jitter_ms=0.0)
    ch = RadioChannel(cfg, np.random.default_rng(0))
    f = frames(1)[0]
    ch.transmit(f, 1.0)
    assert ch.receive(1.0049) == [] and ch.pending == 1
    assert ch.receive(1.005) == [f]
    assert ch.receive(2.0) == []


def test_noisy_channel_through_the_decoder() -> None:
    # End to end: the decoder never hands a robot a command the host did not send.
    ch = RadioChannel(radio_preset("noisy"), np.random.default_rng(12))
    data = frames(3000)
    dec = FrameDecoder()
    sent = {RobotCommand(i, speed=100 * i) for i in range(6)}
    for _, _, got in run(ch, data):
        out = dec.decode(got)
        if out is not None:
            assert set(out.commands) <= sent
    assert dec.accepted + dec.rejected == ch.delivered
    assert dec.accepted > 0.9 * ch.sent


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("loss_probability", 1.5),
        ("ber_bad", -0.1),
        ("p_good_to_bad", math.nan),
        ("latency_ms", -1.0),
        ("jitter_ms", math.inf),
    ],
)
def test_config_is_validated(field: str, value: float) -> None:
    cfg = dataclasses.replace(RadioConfig(), **{field: value})
    with pytest.raises(ValueError, match=field):
        RadioChannel(cfg, np.random.default_rng(0))


def test_rejects_global_or_missing_generator_and_bad_input() -> None:
    with pytest.raises(TypeError):
        RadioChannel(RadioConfig(), np.random)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        RadioChannel(RadioConfig(), 1)  # type: ignore[arg-type]
    ch = RadioChannel(RadioConfig(), np.random.default_rng(0))
    with pytest.raises(TypeError):
        ch.transmit("frame", 0.0)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="t_send_s"):
        ch.transmit(b"x", math.nan)


def test_extreme_transition_probabilities() -> None:
    # p = 1 both ways: the state alternates every bit, so exactly every other bit flips.
    cfg = RadioConfig(
        loss_probability=0.0, ber_good=0.0, ber_bad=1.0, p_good_to_bad=1.0, p_bad_to_good=1.0
    )
    ch = RadioChannel(cfg, np.random.default_rng(0))
    for i in range(3):
        ch.transmit(bytes(71), i * DT)
    got = b"".join(ch.receive(math.inf))
    assert got == b"\x55" * 213  # bits 1, 3, 5, ... across frame boundaries
    # Tiny probabilities: geometric run lengths near int64 max must not overflow.
    cfg = dataclasses.replace(cfg, ber_good=0.5, p_good_to_bad=1e-300, p_bad_to_good=1e-300)
    ch = RadioChannel(cfg, np.random.default_rng(0))
    for i in range(20):
        ch.transmit(bytes(71), i * DT)
    assert ch.state == 0 and abs(ch.bits_flipped / (20 * 568) - 0.5) < 0.05


# ---------------------------------------------------------------------- BatchRadio


def test_batch_radio_matches_the_channel_statistics() -> None:
    """Loss, flips per frame and delay of BatchRadio against RadioChannel (same figures)."""
    from firmware_model.radio import BatchRadio

    cfg = radio_preset("noisy")
    n_frames, n_channels = 2000, 16
    batch = BatchRadio(cfg, n_channels, np.random.default_rng(1))
    delays, flips = [], 0
    for i in range(n_frames):
        t = np.full(n_channels, i * DT)
        lost, arrival, flipped = batch.transmit(t, 568)
        assert np.array_equal(np.isinf(arrival), lost)
        delays += (arrival[~lost] - t[~lost]).tolist()
        flips += sum(p.size for p in flipped.values())
        assert all(not lost[j] for j in flipped)
    total = n_frames * n_channels
    assert batch.sent.sum() == total and flips == batch.bits_flipped.sum()
    ref = RadioChannel(cfg, np.random.default_rng(2))
    ref_delays = []
    for i, f in enumerate(frames(total // 4)):
        ref.transmit(f, i * DT)
        ref_delays += [d.t_arrival_s - d.t_send_s for d in ref.receive_timed(math.inf)]
    p = cfg.loss_probability
    assert abs(batch.lost.sum() / total - p) < 5 * math.sqrt(p * (1 - p) / total)
    delays = np.array(delays) * 1000.0
    ref_delays = np.array(ref_delays) * 1000.0
    assert delays.min() >= 0.0
    assert abs(delays.mean() - ref_delays.mean()) < 0.05
    assert abs(delays.std() - ref_delays.std()) < 0.05
    # flips per kept frame: the same chain, so the same mean within sampling error
    per_frame = flips / (total - batch.lost.sum())
    ref_per_frame = ref.bits_flipped / (ref.sent - ref.lost)
    assert abs(per_frame - ref_per_frame) < 0.25 * ref_per_frame


def test_batch_radio_latency_per_channel_and_validation() -> None:
    from firmware_model.radio import BatchRadio

    cfg = dataclasses.replace(radio_preset("ideal"), jitter_ms=0.0)
    batch = BatchRadio(cfg, 3, np.random.default_rng(0))
    batch.set_latency(np.array([0, 2]), np.array([5.0, 12.0]))
    lost, arrival, flips = batch.transmit(np.array([1.0, 1.0, 1.0]), 568)
    assert not lost.any() and not flips
    np.testing.assert_allclose(arrival, [1.005, 1.0, 1.012])
    lost, arrival, _ = batch.transmit(np.array([2.0]), 568, channels=np.array([2]))
    np.testing.assert_allclose(arrival, [2.012])
    assert batch.sent.tolist() == [1, 1, 2]
    batch.reset(np.array([2]))
    assert batch.sent.tolist() == [1, 1, 0]
    with pytest.raises(ValueError, match="latency_ms"):
        batch.set_latency(np.array([0]), np.array([-1.0]))
    with pytest.raises(ValueError, match="n_channels"):
        BatchRadio(cfg, 0, np.random.default_rng(0))
    with pytest.raises(TypeError, match="Generator"):
        BatchRadio(cfg, 2, None)  # type: ignore[arg-type]
