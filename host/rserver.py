"""The host's Rserver (Fig. 6): vision and referee in, the world, radio frames out.

:class:`Rserver` owns the host's three network ends and its world model:

* **vision in.** A :class:`~host.vision_io.VisionReceiver` (SSL-Vision's multicast group
  224.5.23.2:10006 by default, or any unicast address) whose detections feed the one-field
  :class:`~host.tracker.Tracker` (Kalman: our robots, theirs and the ball; a robot missing
  from the frames is predicted until the tracker's timeout).
* **referee in** (optional). A :class:`~host.referee.RefereeReceiver` (224.5.23.1:10003 by
  default); without one the strategy is the configured default (``Soccer``'s).
* **radio out.** A :class:`RadioSender`: one UDP datagram per frame to the radio's address,
  the team's 71-byte frame exactly as :func:`firmware_model.frame.encode_frame` builds it
  (what the envs' radio queue encodes: the team flag bit, a uint16 sequence number that
  starts at 0 and grows by one per frame sent, wrapping at 65536, and the host's time in ms
  modulo 2^32 as the timestamp).

Bad input never raises: each receiver drops a bad datagram whole and counts it by kind
(:meth:`Rserver.malformed`); the tracker counts and ignores bad detections.

Times: the tracker runs on SSL-Vision's clock (``t_capture``). "Now" on that clock is the
host clock minus the receiver's :attr:`~host.vision_io.VisionReceiver.clock_offset_s` (the
smallest ``t_received - t_sent`` seen), so that :meth:`Rserver.world` predicts every track
to the present and compensates the vision latency (plus ``latency_s``, the part of it the
stamps do not show).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

from firmware_model.frame import FRAME_BYTES, encode_frame
from firmware_model.packet import RobotCommand
from host.referee import DEFAULT_REFEREE_GROUP, DEFAULT_REFEREE_PORT, RefereeReceiver, Team
from host.tracker import Tracker, TrackerConfig
from host.udp import parse_address, sender_socket
from host.vision_io import DEFAULT_VISION_GROUP, DEFAULT_VISION_PORT, VisionReceiver
from host.vision_replay import RecordingVision
from host.world_state import BLUE, YELLOW, WorldArrays

__all__ = [
    "DEFAULT_RADIO",
    "MAX_DATAGRAMS_PER_FRAME",
    "RadioSender",
    "Rserver",
    "parse_address",
]

MAX_DATAGRAMS_PER_FRAME = 256
"""The most datagrams the host reads from each receiver in one frame (SSL-Vision sends one
per camera and frame, the game controller about ten a second): a flood's cost per frame is
bounded by it (``dragons bench --only host``: the flood row)."""

DEFAULT_RADIO = ("127.0.0.1", 10010)
"""The radio's address unless given (the simulator's default port, on this machine; on a
real field give the radio base station's address)."""


def team_code(team: Team | str) -> int:
    """The frame's team flag: blue 0, yellow 1."""
    t = team if isinstance(team, Team) else Team(str(team).lower())
    return BLUE if t is Team.BLUE else YELLOW


class RadioSender:
    """Sends one team's 71-byte command frames over UDP.

    Attributes:
        destination: ``(host, port)`` of the radio.
        team: 0 blue, 1 yellow.
        sequence: the next frame's sequence number (0 first, +1 per frame, mod 65536).
        sent: frames sent.
        send_errors: frames the socket refused (no one listening, buffer full).
        last_frame: the bytes of the latest frame built (sent or not).
    """

    def __init__(
        self,
        destination: tuple[str, int],
        team: Team | str,
        clock: Callable[[], float] = time.time,
        ttl: int = 1,
    ) -> None:
        self.destination = (str(destination[0]), int(destination[1]))
        self.team = team_code(team)
        self.sequence = 0
        self.sent = 0
        self.send_errors = 0
        self.last_frame = b""
        self._clock = clock
        self._sock = sender_socket(self.destination[0], ttl, blocking=False)

    def frame(self, commands: Sequence[RobotCommand]) -> bytes:
        """The next frame for ``commands`` (at most six, distinct ids); advances the
        sequence."""
        data = encode_frame(
            list(commands),
            sequence=self.sequence,
            timestamp_ms=int(self._clock() * 1000.0) & 0xFFFFFFFF,
            team=self.team,
        )
        assert len(data) == FRAME_BYTES
        self.sequence = (self.sequence + 1) & 0xFFFF
        self.last_frame = data
        return data

    def send(self, commands: Sequence[RobotCommand]) -> bool:
        """Build and send the next frame; False when the socket refused it (counted)."""
        data = self.frame(commands)
        try:
            self._sock.sendto(data, self.destination)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            self.send_errors += 1
            return False
        self.sent += 1
        return True

    def close(self) -> None:
        self._sock.close()


class Rserver:
    """Vision + tracker + referee + radio (module docstring).

    Args:
        team: our colour.
        vision: ``(address, port)`` to receive vision on (a multicast group is joined), or a
            vision source with the receiver's interface (``poll``, ``clock_offset_s``,
            ``malformed``, ``rejected``, ``close``): a
            :class:`~host.vision_replay.LogVision` replays an SSL log instead.
        radio: ``(host, port)`` of the radio.
        referee: ``(address, port)`` of the referee, or None for no referee.
        clock: the host clock (wall clock; tests pass the simulator's).
        tracker_config: the tracker's parameters (the RC2021 defaults).
        interface: the local interface that joins multicast groups.
        record: an SSL log to write every detection frame the host accepts to
            (:class:`~host.vision_replay.RecordingVision`), or None.
        max_datagrams: the most datagrams each receiver reads a frame: a flood (of bad
            datagrams or of good ones) cannot hold the frame up; what it leaves waits in
            the socket, whose buffer the system drops from when full.
        latency_s: vision latency that the packets' stamps do not show, added to the
            tracker's prediction horizon (:meth:`world`): time before SSL-Vision stamps
            ``t_capture`` (the camera's exposure and transfer), or a sender whose ``t_sent``
            is not its send time (``dragons sim --serve`` stamps ``t_capture`` + 10 ms of
            processing and sends 35 ms later, its vision model's transport delay). Default 0:
            the stamps tell all.
        timing_log: a text file to write one line per radio frame sent to (None: none):
            ``H sequence t_send world_t newest_t_capture newest_t_received t_poll`` (s,
            the host clock and SSL-Vision's; ``baselines.host_timing`` reads it beside the
            simulator's log to measure the real-time pipeline). Flushed once a second.

    Attributes:
        vision, referee, radio, tracker: the parts (``referee`` None without one).
        detections: detection frames applied to the tracker.
    """

    def __init__(
        self,
        team: Team | str,
        vision: tuple[str, int] | object = (DEFAULT_VISION_GROUP, DEFAULT_VISION_PORT),
        radio: tuple[str, int] = DEFAULT_RADIO,
        referee: tuple[str, int] | None = (DEFAULT_REFEREE_GROUP, DEFAULT_REFEREE_PORT),
        clock: Callable[[], float] = time.time,
        tracker_config: TrackerConfig | None = None,
        interface: str = "0.0.0.0",
        record: str | None = None,
        max_datagrams: int = MAX_DATAGRAMS_PER_FRAME,
        timing_log: str | None = None,
        latency_s: float = 0.0,
    ) -> None:
        if not (latency_s >= 0.0 and latency_s < 1.0):
            raise ValueError(f"latency_s must lie in [0, 1) s, got {latency_s!r}")
        self.latency_s = float(latency_s)
        if max_datagrams < 1:
            raise ValueError(f"max_datagrams must be >= 1, got {max_datagrams!r}")
        self.max_datagrams = int(max_datagrams)
        self.team = team if isinstance(team, Team) else Team(str(team).lower())
        self.team_code = team_code(self.team)
        self._clock = clock
        self.tracker = Tracker(tracker_config)
        self.detections = 0
        self.vision = self.referee = self.radio = None
        self._timing = None
        self._newest = (float("nan"), float("nan"))  # t_capture, t_received
        self._t_poll = self._world_t = float("nan")
        try:
            if isinstance(vision, tuple):
                self.vision = VisionReceiver(vision[0], vision[1], interface=interface,
                                             clock=clock)  # fmt: skip
            else:
                self.vision = vision
            if record is not None:
                self.vision = RecordingVision(self.vision, record)
            if referee is not None:
                self.referee = RefereeReceiver(referee[0], referee[1], interface=interface)
            self.radio = RadioSender(radio, self.team, clock)
            if timing_log is not None:
                self._timing = open(timing_log, "w", encoding="ascii")  # noqa: SIM115
        except OSError:
            self.close()
            raise

    def poll(self) -> int:
        """Drain both receivers; feed the detections to the tracker in capture order.
        Returns the detection frames applied."""
        self._t_poll = self._clock()
        dets = self.vision.poll(self.max_datagrams)
        if dets:
            last = dets[-1]
            self._newest = (last.t_capture, float("nan") if last.t_received is None else
                            last.t_received)  # fmt: skip
        if self.referee is not None:
            self.referee.poll_all(self.max_datagrams)
        applied = self.tracker.update_all(dets) if dets else 0
        self.detections += applied
        return applied

    def now(self) -> float | None:
        """The present on SSL-Vision's clock (None before the first detection)."""
        offset = self.vision.clock_offset_s
        return None if offset is None else self._clock() - offset

    def world(self) -> WorldArrays | None:
        """The tracker's world predicted to :meth:`now` plus :attr:`latency_s` (None before
        the first detection)."""
        t = self.now()
        if t is None or self.detections == 0:
            return None
        t += self.latency_s
        self._world_t = t
        return self.tracker.world_arrays(t)

    def send(self, commands: Sequence[RobotCommand]) -> bool:
        """Our team's frame for ``commands`` to the radio."""
        sequence = self.radio.sequence
        ok = self.radio.send(commands)
        if self._timing is not None:
            self._log_timing(sequence)
        return ok

    def _log_timing(self, sequence: int) -> None:
        tc, tr = self._newest
        self._timing.write(f"H {sequence} {self._clock():.6f} {self._world_t:.6f} {tc:.6f} "
                           f"{tr:.6f} {self._t_poll:.6f}\n")  # fmt: skip
        if sequence % 60 == 0:
            self._timing.flush()

    def malformed(self) -> dict[str, int]:
        """Malformed datagrams so far: ``vision`` and ``referee`` totals, and per kind
        (``vision_<kind>``, ``referee_<kind>``; only kinds seen)."""
        out = {"vision": self.vision.malformed}
        out.update({f"vision_{k}": v for k, v in self.vision.rejected.items() if v})
        if self.referee is not None:
            out["referee"] = self.referee.malformed
            out.update({f"referee_{k}": v for k, v in self.referee.rejected.items() if v})
        return out

    def close(self) -> None:
        for part in (self.vision, self.referee, self.radio, self._timing):
            if part is not None:
                part.close()

    def __enter__(self) -> Rserver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
