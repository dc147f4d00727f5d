"""The host's 60 Hz loop: Rserver (vision, referee, tracker, radio) + Soccer, once a frame.

:meth:`HostLoop.step` is one frame: drain vision and referee and update the tracker
(``tracker``), the strategy, roles and commands (``soccer``, of which ``policy`` is the
residual policy's inference), the team's 71-byte frame built and sent (``encode``), and,
with a View module attached (:attr:`HostLoop.view`), its control datagrams read and one
state datagram sent (``view``; :mod:`host.view_link`).
:meth:`HostLoop.run` paces frames at 60 Hz on the monotonic clock (a frame that ends late
starts the next at once; the schedule is not caught up) and, every ``log_every`` frames,
prints one line: the mean time split per frame in ms and the malformed datagram counts;
``run(sync="vision")`` starts each frame when a vision datagram arrives instead.

Before the first detection nothing is sent (the robots are not known yet).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from host.referee import Strategy
from host.rserver import Rserver
from host.soccer import Soccer

__all__ = ["SYNC_MODES", "FrameTimes", "HostLoop"]

FRAME_DT = 1.0 / 60.0
SPLIT = ("tracker", "soccer", "policy", "encode", "view")
"""The stages of a frame's time split (``view``: the snapshot published to the View
module, :mod:`host.view_link`; 0 without one)."""
SYNC_MODES = ("clock", "vision")
VISION_SYNC_MIN = 0.9
"""With ``sync="vision"``, a frame begins no sooner than this many frame periods after the
previous one (a second camera's datagram does not start another frame at once)."""
VISION_SYNC_MAX = 1.25
"""... and no later than this many without a vision datagram (the tracker predicts)."""


@dataclass
class FrameTimes:
    """Seconds per stage, summed since the last log line, and the frames summed."""

    tracker: float = 0.0
    soccer: float = 0.0
    policy: float = 0.0
    encode: float = 0.0
    view: float = 0.0
    frames: int = 0
    late: int = 0

    def line(self) -> str:
        n = max(1, self.frames)
        ms = {k: 1000.0 * getattr(self, k) / n for k in SPLIT}
        return " ".join(f"{k} {v:.2f}" for k, v in ms.items()) + f" ms/frame, late {self.late}"


@dataclass
class HostLoop:
    """One Rserver and one Soccer module, stepped once a frame (module docstring).

    Attributes:
        rserver, soccer: the parts.
        view: the View module's link (:class:`~host.view_link.ViewLink`), or None: one
            snapshot datagram a frame out, the operator's control datagrams in.
        last_split: the last frame's split, s (:data:`SPLIT`; ``view`` of the frame
            before, which the snapshot reports).
        frames: frames stepped; sent: frames sent to the radio.
        times: the time split since the last log line.
        last_strategy: the strategy of the last frame.
    """

    rserver: Rserver
    soccer: Soccer
    log: Callable[[str], None] | None = print
    log_every: int = 60
    perf: Callable[[], float] = time.perf_counter
    frames: int = 0
    sent: int = 0
    times: FrameTimes = field(default_factory=FrameTimes)
    last_strategy: Strategy | None = None
    last_commands: list = field(default_factory=list)
    view: Any = None
    last_split: tuple = (0.0, 0.0, 0.0, 0.0, 0.0)

    def strategy(self) -> Strategy | None:
        """The referee's strategy for us (None without a referee or before its first
        message: the Soccer module's default)."""
        ref = self.rserver.referee
        if ref is None or ref.state is None:
            return None
        return ref.strategy(self.rserver.team)

    def step(self) -> bool:
        """One frame; True when a frame was sent."""
        perf, times = self.perf, self.times
        t0 = perf()
        self.rserver.poll()
        world = self.rserver.world()
        t1 = perf()
        self.frames += 1
        times.frames += 1
        times.tracker += t1 - t0
        if world is None:
            if self.view is not None:
                self.view.publish(self, None)
                times.view += perf() - t1
            self._maybe_log()
            return False
        ref = self.rserver.referee
        state = None if ref is None else ref.state
        strategy = self.strategy()
        commands = self.soccer.step(world, strategy, state)
        self.last_strategy = self.soccer.strategy
        self.last_commands = commands
        t2 = perf()
        ok = self.rserver.send(commands)
        t3 = perf()
        self.sent += ok
        times.policy += self.soccer.timing
        times.soccer += t2 - t1 - self.soccer.timing
        times.encode += t3 - t2
        policy = self.soccer.timing
        self.last_split = (t1 - t0, t2 - t1 - policy, policy, t3 - t2, self.last_split[4])
        if self.view is not None:
            self.view.publish(self, world)
            t4 = perf()
            times.view += t4 - t3
            self.last_split = (*self.last_split[:4], t4 - t3)
        self._maybe_log()
        return ok

    def _maybe_log(self) -> None:
        if self.log is None or self.log_every <= 0 or self.frames % self.log_every:
            return
        bad = self.rserver.malformed()
        bad_text = ", ".join(f"{k} {v}" for k, v in bad.items())
        strategy = self.last_strategy.value if self.last_strategy is not None else "-"
        self.log(
            f"frame {self.frames} sent {self.sent} seq {self.rserver.radio.sequence} "
            f"strategy {strategy} | {self.times.line()} | malformed: {bad_text}"
        )
        self.times = FrameTimes()

    def run(
        self,
        seconds: float | None = None,
        clock: Callable[[], float] = time.monotonic,
        sync: str = "clock",
    ) -> int:
        """Frames at 60 Hz until ``seconds`` have passed (None: until interrupted) or a
        replayed log (:class:`~host.vision_replay.LogVision`) is played out; returns the
        frames stepped.

        ``sync``: ``"clock"``, frames on a free-running 60 Hz schedule; ``"vision"``, a frame
        as soon as a vision datagram arrives (:data:`VISION_SYNC_MIN` to
        :data:`VISION_SYNC_MAX` frames after the previous frame began; without vision, at
        the latter), so that each frame sees the newest camera frame at once and its
        command leaves a fixed time after it, whatever the phase between the two clocks (a
        free-running host clock near the camera's frame boundary sends 0 or 2 commands in
        a simulator frame: ``baselines.host_timing``). A vision source without a socket (a
        replayed log) runs on the clock."""
        if sync not in SYNC_MODES:
            raise ValueError(f"sync must be one of {SYNC_MODES}, got {sync!r}")
        fileno = getattr(self.rserver.vision, "fileno", None)
        if sync == "vision" and fileno is not None:
            return self._run_on_vision(seconds, clock, fileno())
        start = clock()
        n = 0
        while seconds is None or n < round(seconds / FRAME_DT):
            if getattr(self.rserver.vision, "done", False):
                break
            self.step()
            n += 1
            due = start + n * FRAME_DT
            wait = due - clock()
            if wait > 0:
                time.sleep(wait)
            else:
                self.times.late += 1
        return n

    def _run_on_vision(self, seconds: float | None, clock: Callable[[], float], fd: int) -> int:
        import select

        start = clock()
        end = None if seconds is None else start + seconds
        n = 0
        began = start - VISION_SYNC_MAX * FRAME_DT
        while end is None or clock() < end:
            earliest = began + VISION_SYNC_MIN * FRAME_DT
            latest = began + VISION_SYNC_MAX * FRAME_DT
            now = clock()
            if now < earliest:
                time.sleep(earliest - now)
                now = clock()
            if now < latest:
                select.select([fd], [], [], latest - now)
            began = clock()
            if began - latest > 0.5 * FRAME_DT:
                self.times.late += 1
            self.step()
            n += 1
        return n
