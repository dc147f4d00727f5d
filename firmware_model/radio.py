"""The host-to-robot radio channel: frame loss, burst bit errors and latency.

Each transmitted frame is, in this order:

1. lost whole with probability ``loss_probability``;
2. otherwise corrupted bit by bit by a Gilbert–Elliott channel: a two-state Markov chain
   (good, bad) that steps once per on-air bit, bits in the good state flip with
   probability ``ber_good`` and bits in the bad state with ``ber_bad``. After each bit the
   chain leaves the good state with probability ``p_good_to_bad`` and the bad one with
   ``p_bad_to_good``. The state carries over from the last bit of one frame to the first bit
   of the next, as if frames followed each other back to back; it also steps through the
   bits of a lost frame, which were on the air too;
3. delivered after ``latency_ms + N(0, jitter_ms)``, that normal resampled until the delay
   is not negative (a normal truncated at 0), so frames can overtake each other.

The chain is simulated by run lengths, not per bit: the number of bits the chain stays in
its current state is geometric with the leave probability (memoryless, so a run cut by the
end of a frame just continues in the next), and the number of flips in the bits of each
state is binomial, placed uniformly without replacement. With both bit error rates 0 no
bit work is done at all.

All randomness comes from the ``numpy.random.Generator`` the caller passes.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, fields

import numpy as np

from firmware_model.config import RadioConfig, radio_preset

__all__ = ["BatchRadio", "Delivery", "RadioChannel", "flip_bits", "radio_preset"]

GOOD = 0
BAD = 1


@dataclass(frozen=True, slots=True)
class Delivery:
    """One frame that came through the channel.

    Attributes:
        t_arrival_s: when it reached the robots.
        t_send_s: when the host sent it.
        data: the bytes received (bit errors included).
    """

    t_arrival_s: float
    t_send_s: float
    data: bytes


def flip_bits(frame: bytes, positions: np.ndarray) -> bytes:
    """``frame`` with the bits at ``positions`` flipped (bit ``j`` is bit ``7 - j % 8`` of
    byte ``j // 8``, most significant first, as sent on the air)."""
    buf = np.frombuffer(frame, dtype=np.uint8).copy()
    positions = np.asarray(positions, dtype=np.int64)
    np.bitwise_xor.at(buf, positions >> 3, (0x80 >> (positions & 7)).astype(np.uint8))
    return buf.tobytes()


def _check_config(config: RadioConfig) -> None:
    for f in fields(config):
        value = getattr(config, f.name)
        if not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"RadioConfig.{f.name} must be a finite number, got {value!r}")
        if f.name.endswith("_ms"):
            if value < 0:
                raise ValueError(f"RadioConfig.{f.name} must be >= 0, got {value}")
        elif not 0.0 <= value <= 1.0:
            raise ValueError(f"RadioConfig.{f.name} must be a probability in [0, 1], got {value}")


class RadioChannel:
    """A seeded broadcast channel from the host to the robots.

    Args:
        config: loss, bit error and latency figures; see :func:`radio_preset`.
        rng: the generator every random draw comes from.

    Attributes:
        sent: frames passed to :meth:`transmit`.
        lost: frames lost whole.
        bits_flipped: bits flipped in the frames that were not lost.
        delivered: frames handed out by :meth:`receive` / :meth:`receive_timed`.
        state: the Gilbert–Elliott state for the next on-air bit (0 good, 1 bad).
    """

    def __init__(self, config: RadioConfig, rng: np.random.Generator) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        _check_config(config)
        self.config = config
        self._rng = rng
        self.sent = 0
        self.lost = 0
        self.bits_flipped = 0
        self.delivered = 0
        self.state = GOOD
        self._queue: list[tuple[float, int, float, bytes]] = []
        self._bit_errors = config.ber_good > 0.0 or config.ber_bad > 0.0
        self._leave = (config.p_good_to_bad, config.p_bad_to_good)
        self._ber = (config.ber_good, config.ber_bad)

    @property
    def pending(self) -> int:
        """Frames in flight (sent, not lost, not yet received)."""
        return len(self._queue)

    @property
    def next_arrival_s(self) -> float | None:
        """Arrival time of the earliest frame in flight (what :meth:`receive` hands out
        first), or None when nothing is in flight. A peek: nothing is received."""
        queue = self._queue
        return queue[0][0] if queue else None

    def _runs(self, n_bits: int) -> tuple[np.ndarray, int]:
        """Advance the chain over ``n_bits`` bits.

        Returns:
            The state of each bit (uint8 array), drawn run by run, and the state of the bit
            after the last one.
        """
        rng = self._rng
        states = np.empty(n_bits, dtype=np.uint8)
        pos = 0
        state = self.state
        while pos < n_bits:
            p_leave = self._leave[state]
            # Draw a batch of alternating run lengths (memoryless: only the state carries).
            remaining = n_bits - pos
            if p_leave <= 0.0:
                states[pos:] = state
                return states, state
            other = 1 - state
            p_other = self._leave[other]
            expected = 1.0 / p_leave + (1.0 / p_other if p_other > 0 else remaining)
            pairs = max(1, min(remaining, int(2 * remaining / expected) + 1))
            first = rng.geometric(p_leave, size=pairs)
            second = (
                rng.geometric(p_other, size=pairs)
                if p_other > 0
                else np.full(pairs, remaining + 1, dtype=np.int64)
            )
            # A run longer than what is left of the frame behaves like one just longer;
            # capping keeps the cumulative sum clear of int64 overflow for tiny p.
            lengths = np.empty(2 * pairs, dtype=np.int64)
            lengths[0::2] = np.minimum(first, remaining + 1)
            lengths[1::2] = np.minimum(second, remaining + 1)
            ends = pos + np.cumsum(lengths)
            k = int(np.searchsorted(ends, n_bits))  # run k reaches or passes the end
            if k == len(ends):  # batch too short: lay it down and draw again
                run_states = ((np.arange(2 * pairs) % 2) ^ state).astype(np.uint8)
                states[pos : ends[-1]] = np.repeat(run_states, lengths)
                pos = int(ends[-1])
                continue
            run_states = ((np.arange(k + 1) % 2) ^ state).astype(np.uint8)
            cut = lengths[: k + 1].copy()
            cut[k] = n_bits - (int(ends[k - 1]) if k else pos)
            states[pos:] = np.repeat(run_states, cut)
            last = int(run_states[k])
            # The run ends exactly on the last bit: the next bit starts the other state.
            state = 1 - last if int(ends[k]) == n_bits else last
            return states, state
        return states, state

    def _corrupt(self, frame: bytes) -> tuple[bytes, int]:
        """Flip the bits of one frame following the chain; returns (bytes, flips)."""
        n_bits = 8 * len(frame)
        if n_bits == 0:
            return frame, 0
        positions = self.flip_positions(n_bits)
        if positions is None:
            return frame, 0
        return flip_bits(frame, positions), int(positions.size)

    def flip_positions(self, n_bits: int) -> np.ndarray | None:
        """Advance the chain over the ``n_bits`` bits of one frame that is not lost and draw
        which of them flip (bit ``j`` is bit ``7 - j % 8`` of byte ``j // 8``).

        Returns:
            The flipped bit positions (int64, unsorted), or None when none flips.
        """
        states, self.state = self._runs(n_bits)
        rng = self._rng
        flips = []
        for s in (GOOD, BAD):
            ber = self._ber[s]
            if ber <= 0.0:
                continue
            where = np.flatnonzero(states == s)
            if where.size == 0:
                continue
            count = int(rng.binomial(where.size, ber))
            if count:
                flips.append(where[rng.choice(where.size, size=count, replace=False)])
        if not flips:
            return None
        return np.concatenate(flips)

    def advance_lost(self, n_bits: int) -> None:
        """Advance the chain over the bits of a lost frame (they were on the air too)."""
        if self._bit_errors and n_bits:
            _, self.state = self._runs(n_bits)

    def _delay_s(self) -> float:
        latency = self.config.latency_ms
        jitter = self.config.jitter_ms
        if jitter <= 0.0:
            return latency / 1000.0
        while True:
            delay = latency + jitter * float(self._rng.standard_normal())
            if delay >= 0.0:
                return delay / 1000.0

    def transmit(self, frame: bytes | bytearray | memoryview, t_send_s: float) -> None:
        """Put one frame on the air.

        Args:
            frame: the on-air bytes (any length; the 71-byte frame in practice).
            t_send_s: the host's send time in seconds.

        Raises:
            TypeError: ``frame`` is not bytes-like.
            ValueError: ``t_send_s`` is not finite.
        """
        if not isinstance(frame, (bytes, bytearray, memoryview)):
            raise TypeError(f"a frame is bytes, got {type(frame).__name__}")
        if not math.isfinite(t_send_s):
            raise ValueError(f"t_send_s must be finite, got {t_send_s!r}")
        frame = bytes(frame)
        self.sent += 1
        lost = float(self._rng.random()) < self.config.loss_probability
        if lost:
            self.lost += 1
            self.advance_lost(8 * len(frame))
            return
        if self._bit_errors:
            frame, flipped = self._corrupt(frame)
            self.bits_flipped += flipped
        t_arrival = t_send_s + self._delay_s()
        heapq.heappush(self._queue, (t_arrival, self.sent, t_send_s, frame))

    def receive_timed(self, t_now_s: float) -> list[Delivery]:
        """Frames that have arrived by ``t_now_s``, in arrival order, with their times.

        Ties in arrival time keep the send order.
        """
        out = []
        queue = self._queue
        while queue and queue[0][0] <= t_now_s:
            t_arrival, _, t_send, data = heapq.heappop(queue)
            out.append(Delivery(t_arrival, t_send, data))
        self.delivered += len(out)
        return out

    def receive(self, t_now_s: float) -> list[bytes]:
        """Frames that have arrived by ``t_now_s``, in arrival order.

        Args:
            t_now_s: the receiver's clock, seconds.

        Returns:
            The received bytes; each frame comes out once.
        """
        queue = self._queue
        if not queue or queue[0][0] > t_now_s:
            return []
        out = []
        pop = heapq.heappop
        while queue and queue[0][0] <= t_now_s:
            out.append(pop(queue)[3])
        self.delivered += len(out)
        return out


class BatchRadio:
    """``n_channels`` independent channels with :class:`RadioChannel`'s model, drawn together.

    The core (:class:`envs.core.Core`) puts one frame per channel on the air
    per command frame; this class draws, for all of them at once, what :meth:`RadioChannel.
    transmit` draws for one: whether the frame is lost, its bit flips (the Gilbert–Elliott
    chain of each channel; only when the config has bit errors, channel by channel) and its
    delay (``latency_ms`` per channel, which domain randomisation may set, plus the
    truncated normal jitter). The frames in flight are the caller's: this class hands out
    the outcome of each transmission.

    Draw order of one :meth:`transmit`: the loss uniforms of the selected channels, then each
    channel's chain in channel order (when bit errors are on), then the jitter normals of the
    frames not lost (and redraws of the negative delays, until none is left).

    Args:
        config: the channel figures (latency is the default of every channel).
        n_channels: channels (>= 1).
        rng: the generator every draw comes from.

    Attributes:
        sent, lost, bits_flipped: (n_channels,) int64 counters as in :class:`RadioChannel`.
        latency_ms: (n_channels,) mean latency per channel.
    """

    def __init__(self, config: RadioConfig, n_channels: int, rng: np.random.Generator) -> None:
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        if int(n_channels) != n_channels or n_channels < 1:
            raise ValueError(f"n_channels must be a positive integer, got {n_channels!r}")
        _check_config(config)
        self.config = config
        self._rng = rng
        n = self.n_channels = int(n_channels)
        self.latency_ms = np.full(n, float(config.latency_ms))
        self.sent = np.zeros(n, dtype=np.int64)
        self.lost = np.zeros(n, dtype=np.int64)
        self.bits_flipped = np.zeros(n, dtype=np.int64)
        self._bit_errors = config.ber_good > 0.0 or config.ber_bad > 0.0
        # the chains: one RadioChannel per channel, used for its bit-error draws only
        self._chains = [RadioChannel(config, rng) for _ in range(n)] if self._bit_errors else []

    def reset(self, channels: np.ndarray | None = None) -> None:
        """Zero the counters and put the chains back in the good state (of ``channels``)."""
        idx = slice(None) if channels is None else np.asarray(channels, dtype=np.intp)
        self.sent[idx] = 0
        self.lost[idx] = 0
        self.bits_flipped[idx] = 0
        for c in np.arange(self.n_channels)[idx].tolist() if self._chains else ():
            self._chains[c].state = GOOD

    def set_latency(self, channels: np.ndarray, latency_ms: np.ndarray) -> None:
        """Per-channel mean latency (ms, finite, >= 0)."""
        latency = np.asarray(latency_ms, dtype=np.float64)
        if not np.all(np.isfinite(latency)) or np.any(latency < 0.0):
            raise ValueError(f"latency_ms must be finite and >= 0, got {latency}")
        self.latency_ms[np.asarray(channels, dtype=np.intp)] = latency

    def transmit(
        self, t_send_s: np.ndarray, n_bits: int, channels: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, dict[int, np.ndarray]]:
        """One frame of ``n_bits`` bits on each selected channel.

        Args:
            t_send_s: (m,) send times.
            n_bits: on-air bits per frame.
            channels: (m,) channel indices; all channels (in order) when None.

        Returns:
            ``lost`` (m,) bool, ``t_arrival`` (m,) (inf where lost) and the flipped bit
            positions of the corrupted frames, keyed by their index in the selection.
        """
        idx = slice(None) if channels is None else np.asarray(channels, dtype=np.intp)
        t_send = np.asarray(t_send_s, dtype=np.float64)
        m = t_send.shape[0]
        rng = self._rng
        cfg = self.config
        lost = rng.random(m) < cfg.loss_probability
        self.sent[idx] += 1
        self.lost[idx] += lost
        flips: dict[int, np.ndarray] = {}
        if self._chains:
            chosen = np.arange(self.n_channels)[idx].tolist()
            for j, (c, is_lost) in enumerate(zip(chosen, lost.tolist(), strict=True)):
                chain = self._chains[c]
                if is_lost:
                    chain.advance_lost(n_bits)
                    continue
                positions = chain.flip_positions(n_bits)
                if positions is not None:
                    flips[j] = positions
                    self.bits_flipped[c] += positions.size
        kept = np.flatnonzero(~lost)
        latency = self.latency_ms[idx][kept]
        delay = latency.copy()
        if cfg.jitter_ms > 0.0 and kept.size:
            delay += cfg.jitter_ms * rng.standard_normal(kept.size)
            negative = np.flatnonzero(delay < 0.0)
            while negative.size:  # a normal truncated at 0, as RadioChannel._delay_s
                delay[negative] = latency[negative] + cfg.jitter_ms * rng.standard_normal(
                    negative.size
                )
                negative = negative[delay[negative] < 0.0]
        t_arrival = np.full(m, np.inf)
        t_arrival[kept] = t_send[kept] + delay / 1000.0
        return lost, t_arrival, flips

    def transmit_all(self, t_fields: np.ndarray, n_teams: int, out: np.ndarray) -> None:
        """:meth:`transmit` on every channel (field-major, ``n_teams`` channels per field
        sending at that field's time ``t_fields``), the arrival times into ``out``, for a
        config without bit errors: the same draws, counters and arrival times, with less
        overhead (scalar draws for a single channel).

        Raises:
            ValueError: the config has bit errors (use :meth:`transmit`).
        """
        if self._chains:
            raise ValueError("transmit_all draws no bit errors; this config has them")
        rng, cfg = self._rng, self.config
        if self.n_channels == 1:  # rng.random() is rng.random(1)[0], and so on
            self.sent[0] += 1
            if rng.random() < cfg.loss_probability:
                self.lost[0] += 1
                out[0] = np.inf
                return
            latency = float(self.latency_ms[0])
            delay = latency
            if cfg.jitter_ms > 0.0:
                delay = latency + cfg.jitter_ms * rng.standard_normal()
                while delay < 0.0:
                    delay = latency + cfg.jitter_ms * rng.standard_normal()
            out[0] = float(t_fields[0]) + delay / 1000.0
            return
        t_send = t_fields if n_teams == 1 else np.repeat(t_fields, n_teams)
        _, t_arrival, _ = self.transmit(t_send, 0)
        out[:] = t_arrival
