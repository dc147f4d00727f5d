"""A referee stream from a script file, for when no game controller runs.

A script is plain text, one command a line::

    # seconds  command                [x_mm y_mm]
    0.0        HALT
    1.0        STOP
    2.5        PREPARE_KICKOFF_BLUE
    4.0        NORMAL_START
    9.0        BALL_PLACEMENT_YELLOW  -1500 800

``seconds`` (from the start of play, non-decreasing) and the command name (one of the
official ``Referee.Command`` names) are required; ``BALL_PLACEMENT_*`` takes the designated
position in millimetres, SSL-Vision field coordinates, and no other command takes one.
``#`` starts a comment; blank lines are skipped. Every line is checked and a bad one is
refused with :class:`RefereeScriptError` naming the file, the line and what is wrong.

:func:`script_messages` turns the commands into official ``Referee`` messages (stage
``NORMAL_FIRST_HALF``, ``command_counter`` counting up, the team infos from
:class:`TeamDefaults`), and :class:`RefereeSender` sends them over UDP at their times, by
default to the game controller's multicast group 224.5.23.1:10003.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from host.proto.ssl_gc_referee_message_pb2 import Referee
from host.referee import (
    DEFAULT_REFEREE_GROUP,
    DEFAULT_REFEREE_LIMITS,
    DEFAULT_REFEREE_PORT,
    Command,
    RefereeLimits,
    Stage,
)
from host.udp import DatagramSender

__all__ = [
    "DEFAULT_BLUE",
    "DEFAULT_YELLOW",
    "RefereeScriptError",
    "RefereeSender",
    "ScriptCommand",
    "TeamDefaults",
    "build_message",
    "load_script",
    "parse_script",
    "script_messages",
]

S_TO_US = 1_000_000
_PLACEMENT = (Command.BALL_PLACEMENT_BLUE, Command.BALL_PLACEMENT_YELLOW)


class RefereeScriptError(ValueError):
    """A script line that cannot be played: ``"<file>:<line>: <reason>"``.

    Attributes:
        source: the file name.
        line: the 1-based line number (0: the script as a whole).
        reason: what is wrong.
    """

    def __init__(self, source: str, line: int, reason: str) -> None:
        super().__init__(f"{source}:{line}: {reason}")
        self.source = source
        self.line = line
        self.reason = reason


@dataclass(frozen=True, slots=True)
class ScriptCommand:
    """One script line.

    Attributes:
        t_s: seconds from the start of play.
        command: the command.
        designated_position_mm: ``(x, y)`` for ``BALL_PLACEMENT_*``, else None.
        line: the line number in the script.
    """

    t_s: float
    command: Command
    designated_position_mm: tuple[float, float] | None = None
    line: int = 0


def _number(token: str, what: str, source: str, line: int) -> float:
    try:
        value = float(token)
    except ValueError:
        raise RefereeScriptError(source, line, f"{what} {token!r} is not a number") from None
    if not math.isfinite(value):
        raise RefereeScriptError(source, line, f"{what} {token!r} is not finite")
    return value


def parse_script(
    text: str, source: str = "<script>", limits: RefereeLimits = DEFAULT_REFEREE_LIMITS
) -> list[ScriptCommand]:
    """Parse a script's text.

    Args:
        text: the script.
        source: the name used in error messages (the file's path).
        limits: the field the designated positions must lie in.

    Raises:
        RefereeScriptError: a bad line, or a script without commands.
    """
    out: list[ScriptCommand] = []
    last_t = 0.0
    for number, raw in enumerate(text.splitlines(), start=1):
        tokens = raw.split("#", 1)[0].split()
        if not tokens:
            continue
        if len(tokens) < 2:
            raise RefereeScriptError(source, number, "expected '<seconds> <COMMAND> [x_mm y_mm]'")
        t = _number(tokens[0], "time", source, number)
        if t < 0.0:
            raise RefereeScriptError(source, number, f"time {tokens[0]} s is negative")
        if t < last_t:
            raise RefereeScriptError(
                source, number, f"time {tokens[0]} s is before the previous line's {last_t!r} s"
            )
        name = tokens[1]
        if name not in Command.__members__:
            raise RefereeScriptError(
                source,
                number,
                f"unknown command {name!r} (one of {', '.join(Command.__members__)})",
            )
        command = Command[name]
        args = tokens[2:]
        position = None
        if command in _PLACEMENT:
            if len(args) != 2:
                raise RefereeScriptError(
                    source, number, f"{name} needs the designated position 'x_mm y_mm'"
                )
            x = _number(args[0], "x_mm", source, number)
            y = _number(args[1], "y_mm", source, number)
            if abs(x) > limits.max_abs_x_mm or abs(y) > limits.max_abs_y_mm:
                raise RefereeScriptError(
                    source,
                    number,
                    f"designated position ({x}, {y}) mm is outside |x| <= "
                    f"{limits.max_abs_x_mm}, |y| <= {limits.max_abs_y_mm}",
                )
            position = (x, y)
        elif args:
            raise RefereeScriptError(
                source, number, f"{name} takes no arguments, got {' '.join(args)!r}"
            )
        out.append(ScriptCommand(t, command, position, number))
        last_t = t
    if not out:
        raise RefereeScriptError(source, 0, "the script holds no commands")
    return out


def load_script(
    path: str | Path, limits: RefereeLimits = DEFAULT_REFEREE_LIMITS
) -> list[ScriptCommand]:
    """Read and parse a script file (UTF-8).

    Raises:
        RefereeScriptError: a bad line (or bytes that are not UTF-8).
        OSError: the file cannot be read.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise RefereeScriptError(str(path), 0, f"not UTF-8 text ({exc.reason})") from None
    return parse_script(text, str(path), limits)


@dataclass(frozen=True, slots=True)
class TeamDefaults:
    """The ``TeamInfo`` a script sends for one team.

    Attributes:
        name: the team's name.
        goalkeeper: the goalkeeper's robot id.
        timeouts: timeouts left (4 per match in the rules).
        timeout_time_s: timeout time left (5 minutes in the rules).
    """

    name: str = ""
    goalkeeper: int = 0
    timeouts: int = 4
    timeout_time_s: float = 300.0


DEFAULT_BLUE = TeamDefaults("Blue")
"""The blue team's info a script sends unless told otherwise."""
DEFAULT_YELLOW = TeamDefaults("Yellow")
"""The yellow team's info a script sends unless told otherwise."""


def _fill_team(info: Referee.TeamInfo, team: TeamDefaults) -> None:
    info.name = team.name
    info.score = 0
    info.red_cards = 0
    info.yellow_cards = 0
    info.timeouts = team.timeouts
    info.timeout_time = round(team.timeout_time_s * S_TO_US)
    info.goalkeeper = team.goalkeeper


def build_message(
    command: ScriptCommand,
    command_counter: int,
    packet_timestamp_us: int,
    command_timestamp_us: int,
    stage: Stage = Stage.NORMAL_FIRST_HALF,
    blue: TeamDefaults = DEFAULT_BLUE,
    yellow: TeamDefaults = DEFAULT_YELLOW,
) -> Referee:
    """One official ``Referee`` message for a script command."""
    msg = Referee()
    msg.packet_timestamp = packet_timestamp_us
    msg.stage = int(stage)
    msg.command = int(command.command)
    msg.command_counter = command_counter % (1 << 32)
    msg.command_timestamp = command_timestamp_us
    _fill_team(msg.blue, blue)
    _fill_team(msg.yellow, yellow)
    if command.designated_position_mm is not None:
        msg.designated_position.x, msg.designated_position.y = command.designated_position_mm
    return msg


def script_messages(
    commands: Sequence[ScriptCommand],
    start_us: int = 0,
    first_counter: int = 0,
    stage: Stage = Stage.NORMAL_FIRST_HALF,
    blue: TeamDefaults = DEFAULT_BLUE,
    yellow: TeamDefaults = DEFAULT_YELLOW,
) -> list[tuple[float, Referee]]:
    """The script's messages with their times: ``(t_s, message)`` in order.

    Each command gets the next ``command_counter`` (from ``first_counter``) and, as packet
    and command timestamp, ``start_us`` plus its time. :meth:`RefereeSender.play`
    stamps them anew with the wall clock when it sends them.
    """
    out = []
    for k, cmd in enumerate(commands):
        stamp = start_us + round(cmd.t_s * S_TO_US)
        out.append(
            (cmd.t_s, build_message(cmd, first_counter + k, stamp, stamp, stage, blue, yellow))
        )
    return out


def _now_us(wall_clock: Callable[[], float]) -> int:
    return round(wall_clock() * S_TO_US)


class RefereeSender(DatagramSender):
    """Sends referee messages over UDP (to the game controller's group unless told), as a
    game controller would; see :class:`~host.udp.DatagramSender`."""

    def __init__(
        self,
        address: str = DEFAULT_REFEREE_GROUP,
        port: int = DEFAULT_REFEREE_PORT,
        ttl: int = 1,
        interface: str | None = None,
    ) -> None:
        super().__init__(address, port, ttl, interface)

    def send(self, msg: Referee) -> int:
        """Serialise and send one message; returns the bytes sent."""
        return self.send_bytes(msg.SerializeToString())

    def play(
        self,
        messages: Sequence[tuple[float, Referee]],
        resend_period_s: float | None = None,
        clock: Callable[[], float] = time.monotonic,
        wall_clock: Callable[[], float] = time.time,
        sleep: Callable[[float], None] = time.sleep,
    ) -> int:
        """Send each message at its time from now, stamped with the wall clock.

        ``packet_timestamp`` is the wall-clock time of each send and ``command_timestamp``
        that of the command's first send (in microseconds, as the game controller does).
        With ``resend_period_s`` the current message is sent again at that period until
        the next command is due (a game controller repeats its state, 10 Hz and more).

        Returns:
            The datagrams sent.
        """
        if resend_period_s is not None and not resend_period_s > 0.0:
            raise ValueError(f"resend_period_s must be > 0, got {resend_period_s!r}")
        start = clock()
        sent = 0
        for k, (t_s, template) in enumerate(messages):
            while (wait := start + t_s - clock()) > 0.0:
                sleep(wait)
            msg = Referee()
            msg.CopyFrom(template)
            msg.command_timestamp = msg.packet_timestamp = _now_us(wall_clock)
            self.send(msg)
            sent += 1
            if resend_period_s is None or k + 1 == len(messages):
                continue
            t_next = start + messages[k + 1][0]
            t_resend = clock() + resend_period_s
            while t_resend < t_next:
                while (wait := t_resend - clock()) > 0.0:
                    sleep(wait)
                msg.packet_timestamp = _now_us(wall_clock)
                self.send(msg)
                sent += 1
                t_resend += resend_period_s
        return sent
