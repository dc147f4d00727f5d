"""The SSL simulation protocol on the simulator as a network peer (:mod:`envs.sim_server`).

What grSim and the ER-Force simulator accept (RoboCup-SSL/ssl-simulation-protocol; our
messages: :mod:`host.proto`), so that other teams' software can drive our simulator:

* **robot control**, one UDP port per team (grSim's defaults: blue 10301, yellow 10302):
  each datagram is one ``RobotControl``. Every ``RobotCommand`` in it becomes the command
  row of the robot of that team and id, the same row a radio frame gives
  (:data:`host.action.COMMAND_ROW_FIELDS`), and enters :meth:`Core.step
  <envs.core.Core.step>` as the radio frames' rows do, so the radio model and the
  firmware (sequence check, watchdog, PID, kicker, dribbler) act on it. Of the commands
  drained in one frame the latest per robot is taken; a team that sent commands this frame
  (by radio or here) is on the air, its robots without a command get none (``valid`` 0:
  they keep the command in force until the watchdog stops them), as with radio frames. A
  radio frame and a ``RobotControl`` for the same team in one frame: the radio frame's
  rows, then the ``RobotControl``'s on top. The conversion (:func:`command_row`):

  ========================  ==================================================================
  field                     becomes
  ========================  ==================================================================
  ``local_velocity``        ``forward``/``left`` m/s, ``angular`` rad/s: the robot-frame
                            velocity, quantised as the radio's (:meth:`RobotCommand.from_si
                            <firmware_model.packet.RobotCommand.from_si>`: speed to 4.095 m/s,
                            direction in 2*pi/512 steps, whole deg/s to 2047)
  ``global_velocity``       ``vel_x``/``vel_y`` in the field frame, turned into the robot's
                            frame with its true yaw at the time of the command
  ``wheel_velocity``        wheel surface speeds (m/s, positive along each wheel's
                            counter-clockwise tangent, as :mod:`firmware_model.kinematics`),
                            to the body velocity by its least squares (:func:`~firmware_model.
                            kinematics.body_velocity`); the firmware turns that back into
                            wheel speeds (it takes no wheel speeds itself)
  no ``move_command``       stand still
  ``kick_speed`` > 0        arm the kicker in normal mode (fires when the ball sensor sees the
                            ball, as grSim's and ER-Force's kickers do): ``kick_angle`` 0 is
                            the straight kicker, any other angle the chip kicker, which flies
                            at its one angle (``KickerConfig.chip_angle_deg``); the power is
                            the smallest whose modelled speed (:mod:`firmware_model.params`)
                            reaches ``kick_speed``, at most 255
  ``dribbler_speed``        rpm to the 4-bit level, ``round(15 * rpm / max_rpm)`` with
                            ``max_rpm`` the roller's speed at level 15 (``DribblerConfig``),
                            at least 1 for any rpm > 0; clamped to 0..15
  ========================  ==================================================================

  The answer, ``RobotControlResponse`` to the sender's address from the same port, holds
  one ``RobotFeedback`` per commanded robot (``dribbler_ball_contact``: the ball sensor's
  geometry, :func:`envs.ball.ball_sensor`, on the true state now) and a ``SimulatorError``
  per command for a robot not on the field (:data:`ERROR_UNKNOWN_ROBOT`).
* **simulator control** (grSim's default port 10300): each datagram is one
  ``SimulatorCommand``; its ``control`` teleports the ball (``teleport_ball``: ``x``,
  ``y``, ``z`` in m, unset ones where the ball is; ``vx``, ``vy``, ``vz`` in m/s, unset ones
  0) and robots (``teleport_robot``: ``id`` (team and number), ``x``, ``y``,
  ``orientation`` in rad, unset ones where the robot is), between frames, the rest of the
  field untouched (:meth:`SimServer.teleport <envs.sim_server.SimServer.teleport>`). A
  teleported robot is placed at rest. ``by_force``, ``teleport_safely`` and ``roll`` are
  ignored (the teleport is done directly). What the simulator cannot do is answered with a
  ``SimulatorResponse`` error and otherwise skipped: robot velocities (``v_x``, ``v_y``,
  ``v_angular`` not 0), ``present = false`` (the robots are fixed by the
  :class:`~envs.sim_config.SimConfig`), a robot not on the field, a ``simulation_speed``
  other than 0 (pause), 1 (run) or our extension -n (step n frames while paused;
  :meth:`SimServer.set_speed <envs.sim_server.SimServer.set_speed>`), and ``config``.
  The response goes back only when it holds an error.

A datagram that is not a message of its port's type (``"decode"``: not protobuf, or a
required field missing) or holds a NaN or infinite number (``"value"``) is skipped whole
and counted by kind (:data:`PROTOCOL_REJECT_KINDS`) per port. The ports are off unless a
:class:`~envs.sim_server.ServerConfig` names them; ``dragons sim --serve --ssl-sim`` opens
all three on grSim's ports. The simulator-control port can move everything on the field:
in a tournament bind it to 127.0.0.1 (``--sim-control 127.0.0.1:10300``), as the protocol
recommends.
"""

from __future__ import annotations

import math
import socket
from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np
from google.protobuf.message import DecodeError, Message

from envs.ball import ball_sensor
from firmware_model.config import DRIBBLE_MAX, KICK_POWER_MAX, RobotConfig
from firmware_model.kinematics import body_velocity
from firmware_model.packet import KICK_ARM, KICK_CHIP, RobotCommand
from firmware_model.params import chip_kick_speed, straight_kick_speed
from host.action import command_to_row
from host.proto.ssl_gc_common_pb2 import Team
from host.proto.ssl_simulation_control_pb2 import SimulatorCommand, SimulatorResponse
from host.proto.ssl_simulation_robot_control_pb2 import RobotCommand as PbRobotCommand
from host.proto.ssl_simulation_robot_control_pb2 import RobotControl
from host.proto.ssl_simulation_robot_feedback_pb2 import RobotControlResponse
from host.udp import receiver_socket
from host.vision_io import MAX_DATAGRAM
from host.world_state import BLUE, YELLOW

if TYPE_CHECKING:
    from envs.sim_server import SimServer

__all__ = [
    "DEFAULT_BLUE_CONTROL_PORT",
    "DEFAULT_SIM_CONTROL_PORT",
    "DEFAULT_YELLOW_CONTROL_PORT",
    "ERROR_UNKNOWN_ROBOT",
    "PORT_NAMES",
    "PROTOCOL_REJECT_KINDS",
    "SimProtocol",
    "command_row",
    "dribbler_level",
    "kick_power",
    "local_velocity",
]

DEFAULT_SIM_CONTROL_PORT = 10300
"""The simulator-control port of grSim and the ER-Force simulator."""
DEFAULT_BLUE_CONTROL_PORT = 10301
"""The blue team's robot-control port of grSim and the ER-Force simulator."""
DEFAULT_YELLOW_CONTROL_PORT = 10302
"""The yellow team's robot-control port of grSim and the ER-Force simulator."""
PORT_NAMES = ("control_blue", "control_yellow", "sim_control")
"""The protocol's ports, as the counters name them."""
PROTOCOL_REJECT_KINDS = ("decode", "value")
"""Why a protocol datagram was skipped: not a message of its port's type (or a required
field missing), or a NaN or infinite number in it."""

ERROR_UNKNOWN_ROBOT = "UNKNOWN_ROBOT"
"""Error code: a command or teleport for a robot not on the field."""
ERROR_ROBOT_VELOCITY = "TELEPORT_ROBOT_VELOCITY"
"""Error code: a teleport with a robot velocity (robots are placed at rest)."""
ERROR_PRESENT = "TELEPORT_ROBOT_PRESENT"
"""Error code: ``present = false`` (the robots on the field are fixed by the config)."""
ERROR_TEAM = "TELEPORT_ROBOT_TEAM"
"""Error code: a teleport whose robot id names no team."""
ERROR_SIMULATION_SPEED = "SIMULATION_SPEED"
"""Error code: a ``simulation_speed`` other than 0 (pause), 1 (run) or -n (step n frames
while paused)."""
ERROR_CONFIG = "SIMULATOR_CONFIG"
"""Error code: ``config`` (not supported: the configuration is the server's SimConfig)."""

_TEAM_OF_PB = {Team.Value("BLUE"): BLUE, Team.Value("YELLOW"): YELLOW}
_PB_OF_TEAM = {BLUE: Team.Value("BLUE"), YELLOW: Team.Value("YELLOW")}


def _finite(msg: Message) -> bool:
    """Every float set in ``msg`` (and its sub-messages) is finite."""
    for field, value in msg.ListFields():
        if field.type == field.TYPE_MESSAGE:
            items = value if field.is_repeated else (value,)
            if not all(_finite(m) for m in items):
                return False
        elif field.type in (field.TYPE_FLOAT, field.TYPE_DOUBLE):
            items = value if field.is_repeated else (value,)
            if not all(math.isfinite(v) for v in items):
                return False
    return True


def _wheel_order(robot: RobotConfig) -> list[int]:
    """Our wheel index of the protocol's front_right, back_right, back_left, front_left."""
    slots = {}
    for j, a in enumerate(robot.geometry.wheel_angles_deg):
        front, left = math.cos(math.radians(a)) > 0.0, math.sin(math.radians(a)) > 0.0
        slots[(front, left)] = j
    order = [(True, False), (False, False), (False, True), (True, True)]
    if set(slots) != set(order):
        raise ValueError(
            f"wheel_angles_deg {robot.geometry.wheel_angles_deg} do not put one wheel in "
            "each quadrant: the protocol's wheel names do not apply"
        )
    return [slots[s] for s in order]


def local_velocity(cmd: PbRobotCommand, yaw: float, robot: RobotConfig) -> tuple[float, ...]:
    """The robot-frame velocity ``(forward m/s, left m/s, yaw rate rad/s)`` of a command's
    ``move_command`` (zeros without one); ``yaw`` is the robot's heading in the field."""
    if not cmd.HasField("move_command"):
        return 0.0, 0.0, 0.0
    move = cmd.move_command
    kind = move.WhichOneof("command")
    if kind == "local_velocity":
        v = move.local_velocity
        return v.forward, v.left, v.angular
    if kind == "global_velocity":
        v = move.global_velocity
        c, s = math.cos(yaw), math.sin(yaw)
        return c * v.vel_x + s * v.vel_y, -s * v.vel_x + c * v.vel_y, v.vel_angular
    if kind == "wheel_velocity":
        w = move.wheel_velocity
        speeds = np.zeros(4)
        speeds[_wheel_order(robot)] = (w.front_right, w.back_right, w.back_left, w.front_left)
        vx, vy, omega = body_velocity(speeds, robot.geometry)
        return float(vx), float(vy), float(omega)
    return 0.0, 0.0, 0.0


def kick_power(speed: float, angle_deg: float, robot: RobotConfig) -> tuple[int, int]:
    """``(kick_power, kick_mode)`` of a kick at ``speed`` m/s and ``angle_deg`` above the
    floor (0: straight; else chip), armed in normal mode; ``(0, 0)`` for no kick."""
    if not speed > 0.0:
        return 0, 0
    powers = np.arange(KICK_POWER_MAX + 1)
    chip = angle_deg != 0.0
    table = chip_kick_speed(powers, robot) if chip else straight_kick_speed(powers, robot)
    power = int(np.clip(np.searchsorted(table, speed), 1, KICK_POWER_MAX))
    return power, int(KICK_ARM | KICK_CHIP) if chip else int(KICK_ARM)


def dribbler_level(rpm: float, robot: RobotConfig) -> int:
    """The 4-bit dribbler level of a roller speed in rpm (module docstring)."""
    if not rpm > 0.0:
        return 0
    max_rpm = robot.dribbler.max_roller_speed_rad_s * 60.0 / (2.0 * math.pi)
    return int(min(DRIBBLE_MAX, max(1, round(DRIBBLE_MAX * rpm / max_rpm))))


def command_row(cmd: PbRobotCommand, yaw: float, robot: RobotConfig) -> list[int]:
    """One protocol ``RobotCommand`` as a valid command row (the module docstring's
    table); ``yaw`` is the robot's heading for ``global_velocity``."""
    vx, vy, omega = local_velocity(cmd, yaw, robot)
    power, mode = kick_power(cmd.kick_speed, cmd.kick_angle, robot)
    wire = RobotCommand.from_si(
        0,
        vx,
        vy,
        omega,
        dribble=dribbler_level(cmd.dribbler_speed, robot),
        kick_power=power,
        kick_mode=mode,
    )
    return command_to_row(wire)


def _error(errors, code: str, message: str) -> None:
    e = errors.add()
    e.code = code
    e.message = message


class SimProtocol:
    """The protocol's sockets on a :class:`~envs.sim_server.SimServer` (module docstring).

    Attributes:
        ports: the bound port of each open socket, by :data:`PORT_NAMES` name.
        received: datagrams received per port name.
        rejected: per port name, datagrams skipped per kind (:data:`PROTOCOL_REJECT_KINDS`).
        commands: robot commands taken per team code (blue 0, yellow 1).
        unknown_ids: robot commands for robots not on the field.
        teleports: ball and robot teleports done.
        errors: errors answered (unsupported requests and unknown robots).
        replies_dropped: answers the socket refused.
    """

    def __init__(
        self,
        server: SimServer,
        control_blue: tuple[str, int] | None = None,
        control_yellow: tuple[str, int] | None = None,
        sim_control: tuple[str, int] | None = None,
    ) -> None:
        self.server = server
        self.robot = server.sim.robot
        if control_blue is not None or control_yellow is not None:
            _wheel_order(self.robot)  # refuse a robot the wheel names do not fit, up front
        self._socks: dict[str, socket.socket] = {}
        self.ports: dict[str, int] = {}
        addresses = dict(zip(PORT_NAMES, (control_blue, control_yellow, sim_control), strict=True))
        try:
            for name, addr in addresses.items():
                if addr is None:
                    continue
                sock = self._socks[name] = receiver_socket(addr[0], addr[1])
                self.ports[name] = sock.getsockname()[1]
        except OSError:
            self.close()
            raise
        self.received = dict.fromkeys(PORT_NAMES, 0)
        self.rejected = {name: dict.fromkeys(PROTOCOL_REJECT_KINDS, 0) for name in PORT_NAMES}
        self.commands = np.zeros(2, dtype=np.int64)
        self.unknown_ids = 0
        self.teleports = 0
        self.errors = 0
        self.replies_dropped = 0
        core = server.core
        self._row_of = {
            (int(t), int(i)): r
            for r, (t, i) in enumerate(zip(core.robot_team, core.robot_ids, strict=True))
        }

    @property
    def active(self) -> bool:
        """Whether any port is open."""
        return bool(self._socks)

    def _datagrams(self, name: str) -> Iterable[tuple[bytes, tuple]]:
        sock = self._socks.get(name)
        if sock is None:
            return
        while True:
            try:
                data, addr = sock.recvfrom(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                return
            except ConnectionRefusedError:  # an earlier answer's ICMP: nothing to read
                continue
            self.received[name] += 1
            yield data, addr

    def _parse(self, name: str, data: bytes, kind: type[Message]) -> Message | None:
        msg = kind()
        try:
            msg.ParseFromString(data)
        except (DecodeError, RuntimeError, ValueError):
            self.rejected[name]["decode"] += 1
            return None
        if not msg.IsInitialized():  # a required field missing in a sub-message
            self.rejected[name]["decode"] += 1
            return None
        if not _finite(msg):
            self.rejected[name]["value"] += 1
            return None
        return msg

    def _reply(self, name: str, msg: Message, addr: tuple) -> None:
        data = msg.SerializeToString()
        if not data:
            return
        try:
            self._socks[name].sendto(data, addr)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError, OSError):
            self.replies_dropped += 1

    # ------------------------------------------------------------------ robot control

    def drain_robot_control(self) -> dict[int, dict[int, list[int]]]:
        """Every ``RobotControl`` waiting on the team ports, answered; returns per team
        code the command row of each commanded robot's row (the latest per robot)."""
        out: dict[int, dict[int, list[int]]] = {}
        for team, name in ((BLUE, "control_blue"), (YELLOW, "control_yellow")):
            for data, addr in self._datagrams(name):
                msg = self._parse(name, data, RobotControl)
                if msg is None:
                    continue
                rows = self._robot_control(team, msg, addr, name)
                if rows:
                    out.setdefault(team, {}).update(rows)
        return out

    def _robot_control(self, team: int, msg: RobotControl, addr: tuple, name: str) -> dict:
        core = self.server.core
        truth = core.true_state()
        cfg = core.fields[0].config
        robots = truth.robots[0]
        sensor = ball_sensor(
            robots[:, :2], robots[:, 2], truth.ball[0, :3], cfg.robot.geometry, cfg.ball
        )
        response = RobotControlResponse()
        rows: dict[int, list[int]] = {}
        for cmd in msg.robot_commands:
            row = self._row_of.get((team, cmd.id))
            if row is None:
                self.unknown_ids += 1
                self.errors += 1
                _error(
                    response.errors,
                    ERROR_UNKNOWN_ROBOT,
                    f"no {'blue' if team == BLUE else 'yellow'} robot {cmd.id} on the field",
                )
                continue
            rows[row] = command_row(cmd, float(truth.robots[0, row, 2]), self.robot)
            self.commands[team] += 1
            fb = response.feedback.add()
            fb.id.id = cmd.id
            fb.id.team = _PB_OF_TEAM[team]
            fb.dribbler_ball_contact = bool(sensor[row])
        self._reply(name, response, addr)
        return rows

    # ------------------------------------------------------------------ simulator control

    def drain_sim_control(self) -> None:
        """Every ``SimulatorCommand`` waiting on the simulator-control port, done and
        answered (when there is an error to answer)."""
        name = "sim_control"
        for data, addr in self._datagrams(name):
            msg = self._parse(name, data, SimulatorCommand)
            if msg is None:
                continue
            response = SimulatorResponse()
            self._simulator_command(msg, response.errors)
            self.errors += len(response.errors)
            self._reply(name, response, addr)

    def _simulator_command(self, msg: SimulatorCommand, errors) -> None:
        if msg.HasField("config"):
            _error(errors, ERROR_CONFIG, "simulator configuration is not taken over the network")
        if not msg.HasField("control"):
            return
        control = msg.control
        if control.HasField("simulation_speed"):
            problem = self.server.set_speed(float(control.simulation_speed))
            if problem is not None:
                _error(errors, ERROR_SIMULATION_SPEED, problem)
        truth = self.server.core.true_state()
        robots: dict[int, tuple[float, float, float]] = {}
        for tp in control.teleport_robot:
            team = _TEAM_OF_PB.get(tp.id.team)
            if team is None:
                _error(errors, ERROR_TEAM, f"robot {tp.id.id}: the id names no team")
                continue
            row = self._row_of.get((team, tp.id.id))
            who = f"{'blue' if team == BLUE else 'yellow'} robot {tp.id.id}"
            if row is None:
                _error(errors, ERROR_UNKNOWN_ROBOT, f"no {who} on the field")
                continue
            if tp.HasField("present") and not tp.present:
                _error(errors, ERROR_PRESENT, f"{who} cannot be taken off the field")
                continue
            if tp.v_x or tp.v_y or tp.v_angular:
                _error(
                    errors,
                    ERROR_ROBOT_VELOCITY,
                    f"{who}: robots are teleported at rest; the velocity is ignored",
                )
            x, y, yaw = (float(v) for v in truth.robots[0, row, :3])
            robots[row] = (
                tp.x if tp.HasField("x") else x,
                tp.y if tp.HasField("y") else y,
                tp.orientation if tp.HasField("orientation") else yaw,
            )
        ball = ball_vel = None
        if control.HasField("teleport_ball"):
            tb = control.teleport_ball
            now = truth.ball[0, :3]
            ball = tuple(
                float(getattr(tb, k)) if tb.HasField(k) else float(now[j])
                for j, k in enumerate("xyz")
            )
            if not tb.HasField("z"):
                ball = ball[:2]  # resting on the floor
            ball_vel = tuple(float(getattr(tb, k)) for k in ("vx", "vy", "vz"))
        if ball is not None or robots:
            self.server.teleport(ball=ball, ball_vel=ball_vel, robot_rows=robots)
            self.teleports += len(robots) + (ball is not None)

    # ------------------------------------------------------------------ counters

    def counters(self) -> dict:
        """The counters as plain numbers."""
        return {
            "ports": dict(self.ports),
            "received": dict(self.received),
            "rejected": {k: dict(v) for k, v in self.rejected.items()},
            "commands": {"blue": int(self.commands[BLUE]), "yellow": int(self.commands[YELLOW])},
            "unknown_ids": self.unknown_ids,
            "teleports": self.teleports,
            "errors": self.errors,
            "replies_dropped": self.replies_dropped,
        }

    def close(self) -> None:
        """Close the sockets."""
        for sock in self._socks.values():
            sock.close()
