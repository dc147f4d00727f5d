"""Game-controller referee input: protobuf checks, UDP receiver, state and strategy.

The wire format is the official ``Referee`` message of RoboCup-SSL/ssl-game-controller
(our own ``.proto`` in :mod:`host.proto`, written from the official field numbers): every
UDP datagram the game controller multicasts (224.5.23.1:10003 by default) is one serialised
``Referee``, sent on every new command and repeated in between with the same
``command_counter``. Times on the wire are microseconds, the designated position
millimetres; :class:`RefereeState` holds seconds and metres (this module is the only place
that converts them).

Nothing that arrives is trusted: a datagram is checked whole (:func:`parse_referee`) and
dropped and counted by kind (:data:`REJECT_KINDS`) when anything is wrong. The receiver
also drops datagrams that arrive out of order (a ``command_counter`` older than the
latest accepted one) or that reuse a counter for another command.

:class:`RefereeTracker` follows the commands in order and :func:`strategy_of` maps the
referee state to the :class:`Strategy` the team plays: a ``NORMAL_START`` starts the
kick-off or penalty the previous ``PREPARE_*`` command announced, so the strategy depends
on the command before the current one too.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from google.protobuf import unknown_fields
from google.protobuf.message import DecodeError, Message

from host.proto.ssl_gc_referee_message_pb2 import Referee
from host.udp import DatagramEnd, DatagramRejected, is_multicast, receiver_socket
from host.vision_io import MAX_DATAGRAM

__all__ = [
    "DEFAULT_REFEREE_GROUP",
    "DEFAULT_REFEREE_LIMITS",
    "DEFAULT_REFEREE_PORT",
    "REJECT_KINDS",
    "Command",
    "RefereeDecodeError",
    "RefereeLimits",
    "RefereeReceiver",
    "RefereeState",
    "RefereeTracker",
    "Stage",
    "Strategy",
    "Team",
    "TeamInfo",
    "parse_referee",
    "state_from_message",
    "strategy_of",
]

DEFAULT_REFEREE_GROUP = "224.5.23.1"
"""The game controller's default multicast group."""
DEFAULT_REFEREE_PORT = 10003
"""The game controller's default referee port."""

US_TO_S = 1e-6
MM_TO_M = 1e-3

Command = enum.IntEnum("Command", dict(Referee.Command.items()))
"""``Referee.Command`` of the official message, as a Python enum (values are the wire's)."""
Stage = enum.IntEnum("Stage", dict(Referee.Stage.items()))
"""``Referee.Stage`` of the official message, as a Python enum (values are the wire's)."""


class Team(enum.Enum):
    """A team by its colour."""

    BLUE = "blue"
    YELLOW = "yellow"


class Strategy(enum.Enum):
    """What the team plays, from the referee's point of view."""

    HALT = "halt"
    STOP = "stop"
    KICKOFF_OURS = "kickoff_ours"
    KICKOFF_THEIRS = "kickoff_theirs"
    FREE_KICK_OURS = "free_kick_ours"
    FREE_KICK_THEIRS = "free_kick_theirs"
    PENALTY_OURS = "penalty_ours"
    PENALTY_THEIRS = "penalty_theirs"
    BALL_PLACEMENT_OURS = "ball_placement_ours"
    BALL_PLACEMENT_THEIRS = "ball_placement_theirs"
    NORMAL_PLAY = "normal_play"
    TIMEOUT = "timeout"


REJECT_KINDS = (
    "oversize",  # longer than RefereeLimits.max_bytes
    "decode",  # not protobuf wire format (random or truncated bytes)
    "type",  # a known field with the wrong wire type or an unknown enum value
    "missing_fields",  # a required field is absent
    "value",  # a field out of range (designated position, robot id, timestamps)
    "stale",  # command_counter older than the latest accepted (RefereeReceiver only)
    "duplicate",  # command_counter reused for another command (RefereeReceiver only)
)
"""Why a datagram was dropped; the keys of :attr:`RefereeReceiver.rejected`."""


class RefereeDecodeError(DatagramRejected):
    """Bytes that are not a usable referee message; the message says why and ``kind`` is
    one of :data:`REJECT_KINDS`."""


@dataclass(frozen=True, slots=True)
class RefereeLimits:
    """What a referee message may hold.

    Attributes:
        max_bytes: the longest datagram accepted (the game controller's messages are a few
            hundred bytes, more with game events).
        max_abs_x_mm: ``|x|`` of the designated position (along the field length).
        max_abs_y_mm: ``|y|`` of the designated position (along the width).
        max_robot_id: the largest goalkeeper id.
        max_timestamp_us: ``packet_timestamp`` and ``command_timestamp`` lie in
            ``[0, max_timestamp_us]`` (1e16 us: the year 2286 in UNIX time).
    """

    max_bytes: int = 16384
    max_abs_x_mm: float = 8000.0
    max_abs_y_mm: float = 6500.0
    max_robot_id: int = 15
    max_timestamp_us: int = 10**16


DEFAULT_REFEREE_LIMITS = RefereeLimits()
"""The limits the receiver uses unless given others."""

_BALL_PLACEMENT = (Command.BALL_PLACEMENT_BLUE, Command.BALL_PLACEMENT_YELLOW)


def _wrong_types(msg: Message, path: str) -> list[str]:
    """Known fields that protobuf kept as unknown (wrong wire type, unknown enum value)."""
    known = msg.DESCRIPTOR.fields_by_number
    bad = [
        f"{path}{known[f.field_number].name} (wire type {f.wire_type})"
        for f in unknown_fields.UnknownFieldSet(msg)
        if f.field_number in known
    ]
    for fd, value in msg.ListFields():
        if fd.message_type is not None and not fd.is_repeated:
            bad.extend(_wrong_types(value, f"{path}{fd.name}."))
    return bad


def parse_referee(data: bytes, limits: RefereeLimits = DEFAULT_REFEREE_LIMITS) -> Referee:
    """Parse and check one referee datagram.

    Raises:
        RefereeDecodeError: the bytes are too long, not protobuf, carry a known field with
            the wrong type, lack a required field or hold an out-of-range value; its
            ``kind`` says which (:data:`REJECT_KINDS`).
    """
    if len(data) > limits.max_bytes:
        raise RefereeDecodeError(
            f"referee datagram of {len(data)} bytes > {limits.max_bytes}", "oversize"
        )
    msg = Referee()
    try:
        msg.ParseFromString(data)
    except DecodeError as exc:
        raise RefereeDecodeError(
            f"not a Referee message ({len(data)} bytes): corrupt protobuf wire format"
        ) from exc
    wrong = _wrong_types(msg, "")
    if wrong:
        raise RefereeDecodeError(
            f"Referee has fields of the wrong type: {', '.join(wrong)}", "type"
        )
    if not msg.IsInitialized():
        missing = ", ".join(msg.FindInitializationErrors())
        raise RefereeDecodeError(f"Referee is missing required fields: {missing}", "missing_fields")
    check_referee(msg, limits)
    return msg


def check_referee(msg: Referee, limits: RefereeLimits = DEFAULT_REFEREE_LIMITS) -> None:
    """Check the values of a parsed, initialised referee message.

    Raises:
        RefereeDecodeError: of kind "value".
    """
    for name in ("packet_timestamp", "command_timestamp"):
        if getattr(msg, name) > limits.max_timestamp_us:
            raise RefereeDecodeError(f"Referee {name} {getattr(msg, name)} us", "value")
    for team in ("blue", "yellow"):
        gk = getattr(msg, team).goalkeeper
        if gk > limits.max_robot_id:
            raise RefereeDecodeError(f"{team} goalkeeper id {gk} > {limits.max_robot_id}", "value")
    if msg.HasField("designated_position"):
        x, y = msg.designated_position.x, msg.designated_position.y
        if not (abs(x) <= limits.max_abs_x_mm and abs(y) <= limits.max_abs_y_mm):
            what = "non-finite" if not (math.isfinite(x) and math.isfinite(y)) else "out-of-range"
            raise RefereeDecodeError(f"{what} designated position ({x!r}, {y!r}) mm", "value")
    elif msg.command in _BALL_PLACEMENT:
        raise RefereeDecodeError(
            f"{Referee.Command.Name(msg.command)} without a designated position", "value"
        )


@dataclass(frozen=True, slots=True)
class TeamInfo:
    """What the host reads of one team's ``TeamInfo``.

    Attributes:
        name: the team's name ("" when the operator typed none).
        score: goals.
        goalkeeper: the goalkeeper's robot id.
        red_cards: red cards so far.
        yellow_cards: yellow cards so far.
        yellow_card_times_s: seconds left on each running yellow card.
        timeouts: timeouts left.
        timeout_time_s: timeout time left, seconds.
        can_place_ball: whether the team may place the ball (None: not sent).
        max_allowed_bots: robots allowed on the field (None: not sent).
    """

    name: str
    score: int
    goalkeeper: int
    red_cards: int = 0
    yellow_cards: int = 0
    yellow_card_times_s: tuple[float, ...] = ()
    timeouts: int = 0
    timeout_time_s: float = 0.0
    can_place_ball: bool | None = None
    max_allowed_bots: int | None = None


@dataclass(frozen=True, slots=True)
class RefereeState:
    """One referee message in host units (seconds, metres).

    Attributes:
        packet_timestamp_s: UNIX time the message was sent.
        stage: the stage of the match.
        command: the current command.
        command_counter: commands issued since the game controller started (mod 2^32).
        command_timestamp_s: UNIX time the command was issued.
        blue: the blue team.
        yellow: the yellow team.
        designated_position: ``(x, y)`` in metres, field coordinates (ball placement), or
            None.
        next_command: the command that follows the current stoppage, or None.
        stage_time_left_s: seconds left in the stage, or None.
        blue_team_on_positive_half: whether blue defends the goal on +x, or None.
        current_action_time_remaining_s: time left for the current action, or None.
        source_identifier: the sender's UUID, or None.
    """

    packet_timestamp_s: float
    stage: Stage
    command: Command
    command_counter: int
    command_timestamp_s: float
    blue: TeamInfo
    yellow: TeamInfo
    designated_position: tuple[float, float] | None = None
    next_command: Command | None = None
    stage_time_left_s: float | None = None
    blue_team_on_positive_half: bool | None = None
    current_action_time_remaining_s: float | None = None
    source_identifier: str | None = None

    def team(self, team: Team) -> TeamInfo:
        """The info of ``team``."""
        return self.blue if team is Team.BLUE else self.yellow


def _team_info(t: Referee.TeamInfo) -> TeamInfo:
    return TeamInfo(
        name=t.name,
        score=t.score,
        goalkeeper=t.goalkeeper,
        red_cards=t.red_cards,
        yellow_cards=t.yellow_cards,
        yellow_card_times_s=tuple(v * US_TO_S for v in t.yellow_card_times),
        timeouts=t.timeouts,
        timeout_time_s=t.timeout_time * US_TO_S,
        can_place_ball=t.can_place_ball if t.HasField("can_place_ball") else None,
        max_allowed_bots=t.max_allowed_bots if t.HasField("max_allowed_bots") else None,
    )


def _opt(msg: Message, name: str, scale: float = 1.0) -> float | None:
    return getattr(msg, name) * scale if msg.HasField(name) else None


def state_from_message(msg: Referee) -> RefereeState:
    """Convert a checked ``Referee`` (see :func:`parse_referee`) to a :class:`RefereeState`."""
    pos = None
    if msg.HasField("designated_position"):
        pos = (msg.designated_position.x * MM_TO_M, msg.designated_position.y * MM_TO_M)
    return RefereeState(
        packet_timestamp_s=msg.packet_timestamp * US_TO_S,
        stage=Stage(msg.stage),
        command=Command(msg.command),
        command_counter=msg.command_counter,
        command_timestamp_s=msg.command_timestamp * US_TO_S,
        blue=_team_info(msg.blue),
        yellow=_team_info(msg.yellow),
        designated_position=pos,
        next_command=Command(msg.next_command) if msg.HasField("next_command") else None,
        stage_time_left_s=_opt(msg, "stage_time_left", US_TO_S),
        blue_team_on_positive_half=(
            msg.blue_team_on_positive_half if msg.HasField("blue_team_on_positive_half") else None
        ),
        current_action_time_remaining_s=_opt(msg, "current_action_time_remaining", US_TO_S),
        source_identifier=msg.source_identifier if msg.HasField("source_identifier") else None,
    )


# ----------------------------------------------------------------------------------------
# Strategy
# ----------------------------------------------------------------------------------------

_PREPARE = {
    Command.PREPARE_KICKOFF_BLUE: (Team.BLUE, Strategy.KICKOFF_OURS, Strategy.KICKOFF_THEIRS),
    Command.PREPARE_KICKOFF_YELLOW: (Team.YELLOW, Strategy.KICKOFF_OURS, Strategy.KICKOFF_THEIRS),
    Command.PREPARE_PENALTY_BLUE: (Team.BLUE, Strategy.PENALTY_OURS, Strategy.PENALTY_THEIRS),
    Command.PREPARE_PENALTY_YELLOW: (Team.YELLOW, Strategy.PENALTY_OURS, Strategy.PENALTY_THEIRS),
}
_TEAM_COMMANDS = {
    **_PREPARE,
    Command.DIRECT_FREE_BLUE: (Team.BLUE, Strategy.FREE_KICK_OURS, Strategy.FREE_KICK_THEIRS),
    Command.DIRECT_FREE_YELLOW: (Team.YELLOW, Strategy.FREE_KICK_OURS, Strategy.FREE_KICK_THEIRS),
    Command.INDIRECT_FREE_BLUE: (Team.BLUE, Strategy.FREE_KICK_OURS, Strategy.FREE_KICK_THEIRS),
    Command.INDIRECT_FREE_YELLOW: (
        Team.YELLOW,
        Strategy.FREE_KICK_OURS,
        Strategy.FREE_KICK_THEIRS,
    ),
    Command.BALL_PLACEMENT_BLUE: (
        Team.BLUE,
        Strategy.BALL_PLACEMENT_OURS,
        Strategy.BALL_PLACEMENT_THEIRS,
    ),
    Command.BALL_PLACEMENT_YELLOW: (
        Team.YELLOW,
        Strategy.BALL_PLACEMENT_OURS,
        Strategy.BALL_PLACEMENT_THEIRS,
    ),
}
_PLAIN = {
    Command.HALT: Strategy.HALT,
    Command.STOP: Strategy.STOP,
    Command.GOAL_BLUE: Strategy.STOP,  # deprecated, information only: the game is stopped
    Command.GOAL_YELLOW: Strategy.STOP,
    Command.TIMEOUT_BLUE: Strategy.TIMEOUT,
    Command.TIMEOUT_YELLOW: Strategy.TIMEOUT,
    Command.FORCE_START: Strategy.NORMAL_PLAY,
}


def _team(team: Team | str) -> Team:
    return team if isinstance(team, Team) else Team(str(team).lower())


def strategy_of(
    state: RefereeState, our_team: Team | str, prepared: Command | None = None
) -> Strategy:
    """The strategy the referee state asks of ``our_team``.

    ``PREPARE_KICKOFF_X`` / ``PREPARE_PENALTY_X`` and the ``NORMAL_START`` that follows give
    the kick-off / penalty of team X (ours or theirs); ``DIRECT_FREE_X`` and the deprecated
    ``INDIRECT_FREE_X`` a free kick (which also serves throw-ins and corner kicks);
    ``BALL_PLACEMENT_X`` the placement at :attr:`RefereeState.designated_position`;
    ``FORCE_START`` and a ``NORMAL_START`` with nothing prepared normal play; ``TIMEOUT_X``
    a timeout; ``HALT`` halt; ``STOP`` and the deprecated ``GOAL_X`` stop. The referee never
    says when a kick-off, penalty or free kick has been taken (the ball moved): the strategy
    stays until the next command, and the skill layer switches to normal play when it sees
    the ball in play.

    Args:
        state: the current referee state.
        our_team: our colour.
        prepared: the ``PREPARE_*`` command a ``NORMAL_START`` starts (what
            :attr:`RefereeTracker.prepared` holds), or None.
    """
    ours = _team(our_team)
    command = Command(state.command)
    if command is Command.NORMAL_START:
        if prepared is None:
            return Strategy.NORMAL_PLAY
        command = Command(prepared)
        if command not in _PREPARE:
            raise ValueError(f"prepared must be a PREPARE_* command, not {command.name}")
    if command in _PLAIN:
        return _PLAIN[command]
    team, if_ours, if_theirs = _TEAM_COMMANDS[command]
    return if_ours if team is ours else if_theirs


class RefereeTracker:
    """Follows the referee's commands in order, for :func:`strategy_of`.

    Feed it every accepted message in arrival order (:class:`RefereeReceiver` does that
    with its own tracker). A message is a new command when its ``command_counter`` differs
    from the last one; repeats update the state (times, scores) but not the command history.

    Attributes:
        state: the latest state, or None before the first message.
        previous_command: the command before the current one, or None.
        prepared: the ``PREPARE_*`` command that a ``NORMAL_START`` starts: set by a
            ``PREPARE_*`` command, kept through ``HALT`` and the ``NORMAL_START`` itself,
            cleared by any other command.
        commands: new commands seen.
    """

    def __init__(self) -> None:
        self.state: RefereeState | None = None
        self.previous_command: Command | None = None
        self.prepared: Command | None = None
        self.commands = 0

    def update(self, state: RefereeState) -> bool:
        """Take one message; returns True when it carries a new command."""
        last = self.state
        self.state = state
        if last is not None and last.command_counter == state.command_counter:
            return False
        self.commands += 1
        self.previous_command = last.command if last is not None else None
        command = state.command
        if command in _PREPARE:
            self.prepared = command
        elif command not in (Command.HALT, Command.NORMAL_START):
            self.prepared = None
        return True

    def strategy(self, our_team: Team | str) -> Strategy:
        """:func:`strategy_of` the latest state (HALT before any message)."""
        if self.state is None:
            return Strategy.HALT
        return strategy_of(self.state, our_team, self.prepared)


# ----------------------------------------------------------------------------------------
# UDP
# ----------------------------------------------------------------------------------------


RESYNC_PACKETS = 10
"""Consecutive stale datagrams after which the receiver accepts the counter they carry
(the game controller was restarted and counts from 0 again)."""


def _counter_behind(new: int, last: int) -> bool:
    """Whether ``new`` is older than ``last`` in ``command_counter``'s mod 2^32 order."""
    return 0 < (last - new) % (1 << 32) < (1 << 31)


class RefereeReceiver(DatagramEnd):
    """Non-blocking referee receiver on a UDP socket.

    By default it joins the game controller's multicast group 224.5.23.1 on port 10003. Any
    other address is bound as a plain unicast socket (e.g. ``"127.0.0.1"`` with ``port=0``
    for an ephemeral loopback port in tests; the bound port is :attr:`port`).

    :meth:`poll` never raises on bad input: a bad datagram is dropped whole and counted by
    kind (:data:`REJECT_KINDS`). Besides :func:`parse_referee`'s checks it drops a message
    whose ``command_counter`` is older than the latest accepted one, or as old with an older
    ``packet_timestamp`` ("stale": reordered datagrams), and one that reuses the latest
    counter for another command or command time ("duplicate"). :data:`RESYNC_PACKETS`
    stale messages in a row are taken as a restarted game controller: the next is accepted.
    Every accepted message goes to :attr:`tracker` in arrival order.

    Attributes:
        received: datagrams received, good or bad.
        accepted: messages accepted.
        malformed: datagrams rejected, of every kind (the sum of :attr:`rejected`).
        rejected: datagrams rejected per kind.
        last_error: the reason the latest rejected datagram was rejected.
        resyncs: times the counter was taken anew after stale messages.
        tracker: the :class:`RefereeTracker` fed with every accepted message.
    """

    def __init__(
        self,
        address: str = DEFAULT_REFEREE_GROUP,
        port: int = DEFAULT_REFEREE_PORT,
        interface: str = "0.0.0.0",
        recv_buffer_bytes: int = 1 << 18,
        limits: RefereeLimits = DEFAULT_REFEREE_LIMITS,
    ) -> None:
        """Open and bind the socket.

        Args:
            address: multicast group to join, or a unicast address to bind.
            port: UDP port; 0 picks a free one (unicast only).
            interface: local interface address used to join the multicast group.
            recv_buffer_bytes: requested kernel receive buffer.
            limits: what a message may hold.
        """
        self.multicast = is_multicast(address)
        self.limits = limits
        sock = receiver_socket(address, port, interface, recv_buffer_bytes)
        self._sock = sock
        self.address = address
        self.port: int = sock.getsockname()[1]
        self.received = 0
        self.accepted = 0
        self.malformed = 0
        self.rejected: dict[str, int] = dict.fromkeys(REJECT_KINDS, 0)
        self.last_error: str | None = None
        self.resyncs = 0
        self.tracker = RefereeTracker()
        self._last: Referee | None = None
        self._stale_run = 0

    def poll(self, max_packets: int | None = None) -> RefereeState | None:
        """Read every datagram waiting on the socket, without blocking.

        Args:
            max_packets: stop after this many datagrams (None: drain the socket).

        Returns:
            The newest message accepted in this call, or None when none was.
        """
        states = self.poll_all(max_packets)
        return states[-1] if states else None

    def poll_all(self, max_packets: int | None = None) -> list[RefereeState]:
        """Like :meth:`poll`, returning every accepted message in arrival order."""
        out: list[RefereeState] = []
        n = 0
        while max_packets is None or n < max_packets:
            try:
                data = self._sock.recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            n += 1
            self.received += 1
            try:
                msg = parse_referee(data, self.limits)
                self._check_order(msg)
            except RefereeDecodeError as exc:
                self.malformed += 1
                self.rejected[exc.kind] += 1
                self.last_error = str(exc)
                continue
            self._last = msg
            self.accepted += 1
            state = state_from_message(msg)
            self.tracker.update(state)
            out.append(state)
        return out

    def _check_order(self, msg: Referee) -> None:
        last = self._last
        if last is None:
            return
        stale = _counter_behind(msg.command_counter, last.command_counter) or (
            msg.command_counter == last.command_counter
            and msg.packet_timestamp < last.packet_timestamp
        )
        if stale:
            self._stale_run += 1
            if self._stale_run <= RESYNC_PACKETS:
                raise RefereeDecodeError(
                    f"stale command_counter {msg.command_counter} (packet_timestamp "
                    f"{msg.packet_timestamp} us) after {last.command_counter} "
                    f"({last.packet_timestamp} us)",
                    "stale",
                )
            self.resyncs += 1
        elif msg.command_counter == last.command_counter and (
            msg.command != last.command or msg.command_timestamp != last.command_timestamp
        ):
            raise RefereeDecodeError(
                f"command_counter {msg.command_counter} reused for "
                f"{Referee.Command.Name(msg.command)} at {msg.command_timestamp} us (was "
                f"{Referee.Command.Name(last.command)} at {last.command_timestamp} us)",
                "duplicate",
            )
        self._stale_run = 0

    @property
    def state(self) -> RefereeState | None:
        """The latest accepted state, or None."""
        return self.tracker.state

    def strategy(self, our_team: Team | str) -> Strategy:
        """The tracker's strategy for ``our_team`` (HALT before any message)."""
        return self.tracker.strategy(our_team)
