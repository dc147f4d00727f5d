"""The simulator as a network peer: SSL-Vision out, radio frames in, over UDP.

:class:`SimServer` runs one field (K = 1) of the one :class:`~envs.core.Core` in real time
(or as fast as it can, ``realtime=False``) and talks to a host as the real field does:

* **radio in.** The server listens on a UDP socket (default ``0.0.0.0:10010``) for the
  host's 71-byte broadcast frames, one team's frame per datagram, exactly as
  :func:`firmware_model.frame.encode_frame` builds them (the team is the frame's flag bit,
  blue 0, yellow 1). Every frame it drains the socket without blocking; each datagram goes
  through the robots' :class:`~firmware_model.frame.FrameDecoder` (wrong size, ECC,
  sync, version, reserved bits, slot count, padding, duplicate ids are rejected and counted
  by kind, :data:`RADIO_REJECT_KINDS`), then two checks of the server's: a frame for a team
  with no robots on the field is rejected as ``"team"``, and one whose sequence number is
  not newer than the last frame taken for its team (:func:`~firmware_model.sequence.
  sequence_is_stale`, the firmware's rule; any sequence is taken again after the watchdog's
  silence, as a stopped robot does) as ``"stale"``. Of a team's frames drained in one frame
  the newest is taken: each robot's command row is the command its id holds in the frame
  (``valid`` 0 where the frame has none for it) and the rows enter :meth:`Core.step
  <envs.core.Core.step>` in place of the host-side encoding, so the radio model (loss,
  latency, bit errors) and the firmware (sequence check, watchdog, PID, kicker) act on them
  as in every env. A team that sent nothing this frame puts nothing on its channel
  (``Core.step``'s ``sent``): its robots keep the command in force until the firmware's
  watchdog (``CommunicationConfig.watchdog_frames``) stops them; killing the host stops
  the robots.
* **vision out.** Every vision frame that reaches the host in the model (noise, latency,
  missed balls and robots: :class:`~envs.vision_batch.BatchVision`) is sent as an
  ``SSL_WrapperPacket`` with its detection (frame number, ``t_capture``, ``t_sent``,
  camera id, ball, blue and yellow robots in mm and rad: :func:`host.vision_io.
  detection_to_wrapper`) to the vision address (default SSL-Vision's multicast
  224.5.23.2:10006), and every ``geometry_every`` frames (default once a second) a packet
  with the geometry (:func:`geometry_packet`: the field's size, lines and arcs from
  :class:`~envs.field_config.FieldConfig`, ball radius, robot radius and the ball's
  two-phase model). No camera calibration is sent: the vision model has no pinhole camera.
  Times are the server's wall clock: ``t = epoch + simulated time``, with ``epoch`` the
  clock at the start (:meth:`SimServer.now`), so that in real time they are wall-clock
  times as SSL-Vision's are.

* **SSL simulation protocol** (optional, off unless :class:`ServerConfig` names its ports):
  ``RobotControl`` on a blue and a yellow control port, ``SimulatorCommand`` (teleports)
  on a simulator-control port, as grSim and the ER-Force simulator take them
  (:mod:`envs.sim_protocol`). Robot commands enter the core as the radio frames' rows do.
* **referee** (optional): a script of referee commands (:func:`host.referee_script.
  load_script`) played as a game controller would, each ``Referee`` message sent to the
  referee address (default the game controller's multicast 224.5.23.1:10003) once the
  simulated time since the server's start (frames stepped times 1/60 s; :meth:`SimServer.
  reset` does not restart it) reaches the command's time, and the command in force sent
  again every ``referee_resend_frames`` frames (10 Hz by default), stamped with
  :meth:`SimServer.now` (``packet_timestamp`` at each send, ``command_timestamp`` at the
  command's first).

* **ground truth** (optional, ``ServerConfig.truth``): every frame one small JSON datagram
  of the true ball and robots and the radio's counters (:meth:`SimServer.truth_message`),
  for the View module (``dragons view``) to draw beside the host's estimates.
* **pause and step**: ``SimulatorControl.simulation_speed`` 0 pauses, 1 runs, and our
  extension -n steps n frames while paused (:meth:`SimServer.set_speed`).

Pacing: in real time each frame waits until ``start + frame * 1/60 s`` on a monotonic clock
(:attr:`SimServer.lag_s`: how far the last frame ended behind that schedule). Order within
a frame: simulator commands (teleports), radio frames and robot control, the core's step,
vision out, referee out.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from envs.core import Core
from envs.scene import home_poses
from envs.sim_config import SimConfig
from envs.sim_protocol import SimProtocol
from firmware_model.frame import FRAME_BYTES, REJECT_REASONS, DecodedFrame, FrameDecoder
from firmware_model.native import CMD_FIELDS
from firmware_model.sequence import sequence_is_stale
from host.action import command_to_row
from host.proto.ssl_gc_referee_message_pb2 import Referee
from host.proto.ssl_vision_wrapper_pb2 import SSL_WrapperPacket
from host.referee import DEFAULT_REFEREE_GROUP, DEFAULT_REFEREE_PORT
from host.referee_script import S_TO_US, RefereeSender, ScriptCommand, script_messages
from host.udp import parse_address, receiver_socket, sender_socket
from host.vision_io import (
    DEFAULT_VISION_GROUP,
    DEFAULT_VISION_PORT,
    M_TO_MM,
    MAX_DATAGRAM,
    detection_to_wrapper,
)
from host.world_state import BLUE, YELLOW, Detection

__all__ = [
    "DEFAULT_RADIO_ADDRESS",
    "DEFAULT_RADIO_PORT",
    "RADIO_REJECT_KINDS",
    "ServerConfig",
    "SimServer",
    "geometry_packet",
    "parse_address",
]

DEFAULT_RADIO_ADDRESS = "0.0.0.0"
"""Where the server listens for the host's radio frames (every interface)."""
DEFAULT_RADIO_PORT = 10010
"""The radio frames' UDP port (ours: the project's host sends its frames here)."""
RADIO_REJECT_KINDS = (*REJECT_REASONS, "team", "stale")
"""Why a radio datagram was dropped: the decoder's :data:`~firmware_model.frame.
REJECT_REASONS` (``"length"``: not 71 bytes), a team without robots on the field, or a
sequence number not newer than the last frame taken for its team."""


@dataclass(frozen=True)
class ServerConfig:
    """Where the server listens and publishes, and how often.

    Attributes:
        vision: the vision packets' destination (SSL-Vision's multicast group by default).
        radio: the address the radio socket binds (port 0: an ephemeral one).
        geometry_every: frames between geometry packets (60: once a second; the first
            frame sends one).
        multicast_ttl: TTL of multicast vision (and referee) packets (1: the local network).
        multicast_interface: local interface address for multicast (None: the system's).
        control_blue, control_yellow, sim_control: the SSL simulation protocol's ports
            (:mod:`envs.sim_protocol`; grSim's are 10301, 10302 and 10300); None: closed.
        referee: where a referee script's messages go (the game controller's multicast
            group by default); used only when the server is given a script.
        referee_resend_frames: frames between sends of the referee command in force.
        truth: where the ground-truth datagram goes every frame (:meth:`SimServer.
            truth_message`, for the View module), or None: not sent.
    """

    vision: tuple[str, int] = (DEFAULT_VISION_GROUP, DEFAULT_VISION_PORT)
    radio: tuple[str, int] = (DEFAULT_RADIO_ADDRESS, DEFAULT_RADIO_PORT)
    geometry_every: int = 60
    multicast_ttl: int = 1
    multicast_interface: str | None = None
    control_blue: tuple[str, int] | None = None
    control_yellow: tuple[str, int] | None = None
    sim_control: tuple[str, int] | None = None
    referee: tuple[str, int] = (DEFAULT_REFEREE_GROUP, DEFAULT_REFEREE_PORT)
    referee_resend_frames: int = 6
    truth: tuple[str, int] | None = None

    def __post_init__(self) -> None:
        for name in ("geometry_every", "referee_resend_frames"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")


def _line(geo, name: str, x1: float, y1: float, x2: float, y2: float, t: float) -> None:
    line = geo.field.field_lines.add()
    line.name = name
    line.p1.x, line.p1.y = x1, y1
    line.p2.x, line.p2.y = x2, y2
    line.thickness = t


def _arc(geo, name: str, cx: float, cy: float, r: float, a1: float, a2: float, t: float) -> None:
    arc = geo.field.field_arcs.add()
    arc.name = name
    arc.center.x, arc.center.y = cx, cy
    arc.radius, arc.a1, arc.a2, arc.thickness = r, a1, a2, t


def geometry_packet(config: SimConfig) -> bytes:
    """The field's ``SSL_GeometryData`` as a wrapper datagram (mm).

    From :class:`~envs.field_config.FieldConfig`: playing area, goal, boundary, line width,
    centre circle and goal height; the lines (touch, goal, halfway and centre lines, the
    defense areas' stretches) and arcs (centre circle, the defense areas' quarter circles
    about the stretch's ends) on their centre lines (the field lines lie inside the
    playing area, their outer edges on its border); the ball radius, the robot radius and
    the ball's two-phase model (:class:`~classical.field.BallConfig`). Names are
    SSL-Vision's."""
    f, b = config.field, config.ball
    mm = M_TO_MM
    packet = SSL_WrapperPacket()
    geo = packet.geometry
    fs = geo.field
    fs.field_length = round(f.length_m * mm)
    fs.field_width = round(f.width_m * mm)
    fs.goal_width = round(f.goal_width_m * mm)
    fs.goal_depth = round(f.goal_depth_m * mm)
    fs.boundary_width = round(f.boundary_width_m * mm)
    fs.center_circle_radius = round(f.center_circle_radius_m * mm)
    fs.line_thickness = round(f.line_width_m * mm)
    fs.goal_height = round(f.goal_height_m * mm)
    fs.ball_radius = b.radius_m * mm
    fs.max_robot_radius = config.robot.geometry.radius_m * mm
    t = f.line_width_m * mm
    hl, hw = f.half_length_m * mm - t / 2, f.half_width_m * mm - t / 2
    _line(geo, "TopTouchLine", -hl, hw, hl, hw, t)
    _line(geo, "BottomTouchLine", -hl, -hw, hl, -hw, t)
    _line(geo, "LeftGoalLine", -hl, -hw, -hl, hw, t)
    _line(geo, "RightGoalLine", hl, -hw, hl, hw, t)
    _line(geo, "HalfwayLine", 0.0, -hw, 0.0, hw, t)
    _line(geo, "CenterLine", -hl, 0.0, hl, 0.0, t)
    r, s = f.defense_radius_m * mm - t / 2, f.defense_stretch_m * mm / 2
    _line(geo, "LeftPenaltyStretch", -hl + r, -s, -hl + r, s, t)
    _line(geo, "RightPenaltyStretch", hl - r, -s, hl - r, s, t)
    _arc(geo, "CenterCircle", 0.0, 0.0, f.center_circle_radius_m * mm - t / 2, 0.0, 2 * math.pi, t)
    half = math.pi / 2
    _arc(geo, "LeftFieldLeftPenaltyArc", -hl, s, r, 0.0, half, t)
    _arc(geo, "LeftFieldRightPenaltyArc", -hl, -s, r, -half, 0.0, t)
    _arc(geo, "RightFieldLeftPenaltyArc", hl, -s, r, math.pi, 3 * half, t)
    _arc(geo, "RightFieldRightPenaltyArc", hl, s, r, half, math.pi, t)
    model = geo.models.straight_two_phase
    model.acc_slide = -b.slide_deceleration_m_s2
    model.acc_roll = -b.roll_deceleration_m_s2
    model.k_switch = b.switch_ratio
    chip = geo.models.chip_fixed_loss
    chip.damping_xy_first_hop = b.chip_damping_xy_first_hop
    chip.damping_xy_other_hops = b.chip_damping_xy_other_hops
    chip.damping_z = b.chip_damping_z
    return packet.SerializeToString()


class SimServer:
    """One simulated field served over UDP (module docstring).

    Attributes:
        core: the one-field :class:`~envs.core.Core` (its ``record_vision`` on).
        config: the :class:`ServerConfig`.
        radio_port: the bound radio port (the ephemeral one when 0 was asked for).
        frames: frames stepped.
        radio_received: radio datagrams received, good or bad.
        radio_accepted: (2,) frames taken per team code (blue 0, yellow 1).
        radio_superseded: good frames dropped for a newer one of their team in the same
            drain.
        radio_rejected: datagrams dropped per kind (:data:`RADIO_REJECT_KINDS`).
        unknown_ids: commands in taken frames for robot ids not on the field (ignored).
        vision_sent, geometry_sent: vision packets sent (detection, geometry).
        vision_dropped: packets the socket refused (its buffer full, no one listening).
        lag_s: how far the last frame ended behind the real-time schedule (0 when
            ``realtime`` is off).
        epoch: the wall-clock time of simulated time 0 (:meth:`now`).
        protocol: the SSL simulation protocol's sockets and counters
            (:class:`~envs.sim_protocol.SimProtocol`; no port open unless configured).
        referee_sent: referee datagrams sent; referee_dropped: those the socket refused.

    Args:
        sim: the field (defaults: ``SimConfig``'s, one blue robot).
        config: addresses and rates.
        seed: the core's noise seed and nothing else.
        realtime: pace the frames at 60 Hz on a monotonic clock (False: as fast as
            possible, for tests).
        clock: the wall clock of the packets' times (``time.time``).
        backend: the core's backend.
        referee_script: referee commands to play (:func:`host.referee_script.load_script`;
            None: no referee stream).
        timing_log: a text file to write one line per frame to (None: none):
            ``S t_wall t_sim blue_frames blue_sequence yellow_frames yellow_sequence lag``
            at the radio's drain (``t_wall`` the clock, ``t_sim`` :meth:`now`, both s,
            before the core's step; per team the good frames drained and the sequence of the
            one taken, -1 without; ``lag`` s), for ``baselines.host_timing``. Flushed once
            a second.
    """

    def __init__(
        self,
        sim: SimConfig | None = None,
        config: ServerConfig | None = None,
        seed: int | None = 0,
        realtime: bool = True,
        clock: Callable[[], float] = time.time,
        backend: str = "auto",
        referee_script: Sequence[ScriptCommand] | None = None,
        timing_log: str | None = None,
    ) -> None:
        self.sim = SimConfig() if sim is None else sim
        self.config = cfg = ServerConfig() if config is None else config
        self.realtime = bool(realtime)
        self.core = core = Core(self.sim, 1, np.random.default_rng(seed), backend)
        core.record_vision = True
        self._geometry = geometry_packet(self.sim)
        self._teams = [BLUE, YELLOW]
        self._rows = {t: np.flatnonzero(core.robot_team == t) for t in self._teams}
        self._ids = {t: core.robot_ids[self._rows[t]].tolist() for t in self._teams}
        self._command = np.zeros((1, core.n_robots, CMD_FIELDS), dtype=np.int32)
        self._command[..., 0] = 1  # stand still until the host speaks
        self._sent = np.zeros((1, 2), dtype=bool)
        self._last_seq = [-1, -1]
        self._silent = [0, 0]  # frames since the team's last frame taken
        self._watchdog = self.sim.robot.communication.watchdog_frames
        self.decoder = FrameDecoder()
        self.frames = 0
        self.radio_received = 0
        self.radio_accepted = np.zeros(2, dtype=np.int64)
        self.radio_superseded = 0
        self.radio_rejected = dict.fromkeys(RADIO_REJECT_KINDS, 0)
        self.unknown_ids = 0
        self.vision_sent = 0
        self.geometry_sent = 0
        self.vision_dropped = 0
        self.lag_s = 0.0
        self._clock = clock
        self._radio = self._vision = None
        self.protocol = self._referee = None
        self._timing = None
        self._drained = [0, 0]  # good frames per team in this frame's drain
        self._referee_script = script_messages(referee_script) if referee_script else []
        self._referee_next = 0  # the next script message to send
        self._referee_msg: Referee | None = None  # the command in force
        self._referee_last = 0  # frame of the last send
        self.referee_sent = 0
        self.referee_dropped = 0
        self.paused = False
        self.pending_steps = 0
        self.truth_sent = 0
        self._truth = None
        try:
            self._open_sockets(cfg)
            if timing_log is not None:
                self._timing = open(timing_log, "w", encoding="ascii")  # noqa: SIM115
            self.protocol = SimProtocol(self, cfg.control_blue, cfg.control_yellow, cfg.sim_control)
            if self._referee_script:
                self._referee = RefereeSender(
                    *cfg.referee, ttl=cfg.multicast_ttl, interface=cfg.multicast_interface
                )
        except OSError:
            self.close()
            raise
        self.reset()

    def _open_sockets(self, cfg: ServerConfig) -> None:
        radio = self._radio = receiver_socket(cfg.radio[0], cfg.radio[1])
        self.radio_port: int = radio.getsockname()[1]
        self._vision = sender_socket(
            cfg.vision[0], cfg.multicast_ttl, cfg.multicast_interface, blocking=False
        )
        if cfg.truth is not None:
            self._truth = sender_socket(cfg.truth[0], cfg.multicast_ttl, blocking=False)

    def reset(self, robot_poses: np.ndarray | None = None, ball: tuple = (0.0, 0.0)) -> None:
        """Start the field anew: robots at ``robot_poses`` ((n, 3), blue first; the
        kick-off formation by default) and the ball at rest at ``ball``; the clock's
        epoch set so that :meth:`now` is the wall clock."""
        sim = self.sim
        poses = (
            home_poses(sim.n_blue, sim.n_yellow, sim.field) if robot_poses is None else robot_poses
        )
        self.core.reset([0], np.asarray(poses)[None], np.asarray(ball, dtype=np.float64)[None])
        self.epoch = self._clock() - float(self.core.t[0])
        self._t0 = time.monotonic()
        self._frame0 = self.frames
        self._last_seq = [-1, -1]
        self._silent = [0, 0]

    def teleport(
        self,
        ball: Sequence[float] | None = None,
        ball_vel: Sequence[float] | None = None,
        robots: dict[tuple[int, int], Sequence[float]] | None = None,
        robot_rows: dict[int, Sequence[float]] | None = None,
    ) -> None:
        """Move the ball and some robots between frames, the rest of the field untouched.

        Args:
            ball: ``(x, y)`` on the floor or ``(x, y, z)``, m (None: the ball stays).
            ball_vel: the ball's velocity, 2 or 3 values, m/s (None: at rest).
            robots: ``{(team, id): (x, y, yaw)}`` (team codes of :mod:`host.world_state`,
                blue 0, yellow 1), placed at rest.
            robot_rows: the same by core row.

        Raises:
            ValueError: a robot not on the field, or a value that is not finite.
        """
        rows = dict(robot_rows or {})
        core = self.core
        for (team, rid), pose in (robots or {}).items():
            hit = np.flatnonzero((core.robot_team == team) & (core.robot_ids == rid))
            if hit.size == 0:
                raise ValueError(f"no robot of team {team} with id {rid} on the field")
            rows[int(hit[0])] = pose
        for row, pose in rows.items():
            values = [float(v) for v in pose]
            if not 0 <= int(row) < core.n_robots or len(values) != 3:
                raise ValueError(f"robot row {row}: a row 0..{core.n_robots - 1} and (x, y, yaw)")
            if not all(map(math.isfinite, values)):
                raise ValueError(f"robot row {row}: pose {values} is not finite")
            rows[row] = values
        vel = (0.0, 0.0, 0.0) if ball_vel is None else tuple(ball_vel)
        core.place(0, ball=ball, ball_vel=vel, robots=rows or None)

    def set_speed(self, speed: float) -> str | None:
        """The SSL simulation protocol's ``simulation_speed``: 0 pauses the simulation, 1
        runs it (in real time when the server does); our extension, a negative value
        ``-n``, steps ``n`` frames (rounded, 1 to 600) while paused and stays paused. A
        paused server steps nothing (no vision, no referee script time) but keeps draining
        its ports and sending the ground truth; on resuming, :attr:`epoch` is set again
        so that :meth:`now` stays the wall clock. Returns an error text for any other
        speed (nothing done), else None."""
        if speed == 0.0:
            self.paused, self.pending_steps = True, 0
            return None
        if speed == 1.0:
            if self.paused:
                self.paused, self.pending_steps = False, 0
                self._anchor()
            return None
        if speed < 0.0 and -speed <= 600.0 and round(-speed) >= 1:
            if not self.paused:
                return "a negative simulation_speed (steps) only while paused (speed 0)"
            self.pending_steps += round(-speed)
            return None
        return f"simulation_speed {speed!r}: 0 pauses, 1 runs, -n steps n frames while paused"

    def _anchor(self) -> None:
        """Restart the real-time schedule and the packets' clock from now."""
        self.epoch = self._clock() - float(self.core.t[0])
        self._t0 = time.monotonic()
        self._frame0 = self.frames

    def truth_message(self) -> bytes:
        """The ground-truth datagram (JSON): ``t`` simulated time, ``clock`` the packets'
        clock then (:meth:`now`: SSL-Vision's ``t_capture`` clock), ``frame``, ``paused``,
        ``ball`` ``[x, y, z, vx, vy]``, ``robots`` ``[[team, id, x, y, yaw, vx, vy,
        omega], ...]`` (m, rad, s; rounded to 0.1 mm) and ``radio`` ``{"sent", "lost",
        "corrected", "rejected"}``: frames the radio model carried and lost, frames whose
        bit errors the robots' ECC corrected, and frames rejected (the server's checks and
        the robots' decoders)."""
        core = self.core
        truth = core.true_state()
        rows = np.empty((core.n_robots, 8))
        rows[:, 0] = core.robot_team
        rows[:, 1] = core.robot_ids
        rows[:, 2:] = truth.robots[0]
        queue = core.radio_queue
        decoders = queue.decoders[0]
        radio = {
            "sent": int(queue.radio.sent.sum()),
            "lost": int(queue.radio.lost.sum()),
            "corrected": sum(d.corrected for d in decoders),
            "rejected": sum(d.rejected for d in decoders) + sum(self.radio_rejected.values()),
        }
        msg = {
            "k": "truth",
            "t": round(float(core.t[0]), 4),
            "clock": self.now(),
            "frame": self.frames,
            "paused": self.paused,
            "ball": np.round(truth.ball[0, :5], 4).tolist(),
            "robots": [[int(r[0]), int(r[1]), *r[2:]] for r in np.round(rows, 4).tolist()],
            "radio": radio,
        }
        return json.dumps(msg, separators=(",", ":")).encode()

    def _send_truth(self) -> None:
        try:
            self._truth.sendto(self.truth_message(), self.config.truth)
            self.truth_sent += 1
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            pass

    def now(self) -> float:
        """The packets' clock: ``epoch`` plus the simulated time (the wall clock when
        running in real time). A host-side receiver in a test may use it as its clock."""
        return self.epoch + float(self.core.t[0])

    # ------------------------------------------------------------------ radio

    def _take(self, data: bytes) -> DecodedFrame | None:
        """One datagram through the decoder and the server's checks, or None (counted)."""
        if len(data) != FRAME_BYTES:
            self.radio_rejected["length"] += 1
            return None
        before = dict(self.decoder.reasons)
        frame = self.decoder.decode(data)
        if frame is None:
            for kind, n in self.decoder.reasons.items():
                self.radio_rejected[kind] += n - before[kind]
            return None
        if self._rows[frame.team].size == 0:
            self.radio_rejected["team"] += 1
            return None
        last = self._last_seq[frame.team]
        if self._silent[frame.team] <= self._watchdog and sequence_is_stale(frame.sequence, last):
            self.radio_rejected["stale"] += 1
            return None
        return frame

    def _drain_radio(self) -> dict[int, DecodedFrame]:
        """Every datagram waiting, the newest good frame per team."""
        newest: dict[int, DecodedFrame] = {}
        self._drained = [0, 0]
        while True:
            try:
                data = self._radio.recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            self.radio_received += 1
            frame = self._take(data)
            if frame is None:
                continue
            self._drained[frame.team] += 1
            if frame.team in newest:
                self.radio_superseded += 1
            newest[frame.team] = frame
            self._last_seq[frame.team] = frame.sequence
            self._silent[frame.team] = 0
        return newest

    def _rows_of(self, frame: DecodedFrame) -> None:
        """The team's command rows from its frame (``valid`` 0 for a robot without a
        command in it)."""
        rows, ids = self._rows[frame.team], self._ids[frame.team]
        by_id = {c.robot_id: c for c in frame.commands}
        self.unknown_ids += len(set(by_id) - set(ids))
        out = self._command[0]
        for row, rid in zip(rows.tolist(), ids, strict=True):
            cmd = by_id.get(rid)
            out[row] = command_to_row(cmd) if cmd is not None else 0

    # ------------------------------------------------------------------ vision

    def _send(self, data: bytes) -> bool:
        try:
            self._vision.sendto(data, self.config.vision)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            # the socket's buffer is full, or no one listens: lost, as on a network
            self.vision_dropped += 1
            return False
        return True

    def _publish(self) -> None:
        core, epoch = self.core, self.epoch
        team = core.robot_team
        ids = core.robot_ids
        cam = self.sim.vision.camera_id
        for f in core.vision_frames:
            if not f.present[0]:
                continue
            seen = f.robot_seen[0]
            blue, yellow = seen & (team == BLUE), seen & (team == YELLOW)
            det = Detection(
                t_capture=epoch + float(f.t_capture[0]),
                t_sent=epoch + float(f.t_sent[0]),
                ball_xy=f.ball_xy[0] if f.ball_seen[0] else None,
                blue_ids=ids[blue],
                blue_xy=f.robot_xy[0][blue],
                blue_yaw=f.robot_yaw[0][blue],
                yellow_ids=ids[yellow],
                yellow_xy=f.robot_xy[0][yellow],
                yellow_yaw=f.robot_yaw[0][yellow],
                camera_id=cam,
                frame_number=int(f.frame_number[0]),
            )
            self.vision_sent += self._send(detection_to_wrapper(det))
        if (self.frames - self._frame0) % self.config.geometry_every == 0:
            self.geometry_sent += self._send(self._geometry)

    # ------------------------------------------------------------------ loop

    def _play_referee(self) -> None:
        """Send the script's messages now due, or the command in force again."""
        script = self._referee_script
        t = self.frames * self.core.frame_dt + 1e-9
        now_us = round(self.now() * S_TO_US)
        due = False
        while self._referee_next < len(script) and script[self._referee_next][0] <= t:
            msg = Referee()
            msg.CopyFrom(script[self._referee_next][1])
            msg.command_timestamp = now_us
            self._referee_msg = msg
            self._referee_next += 1
            due = True
        msg = self._referee_msg
        if msg is None:
            return
        due = due or self.frames - self._referee_last >= self.config.referee_resend_frames
        if not due:
            return
        msg.packet_timestamp = now_us
        try:
            self._referee.send(msg)
            self.referee_sent += 1
        except (BlockingIOError, InterruptedError, ConnectionRefusedError):
            self.referee_dropped += 1
        self._referee_last = self.frames

    def step(self) -> None:
        """One frame: simulator commands, the radio and robot control in, the core's step,
        the vision and the referee out; in real time, then wait for the frame's end on the
        schedule."""
        protocol = self.protocol
        if protocol.active:
            protocol.drain_sim_control()
        if self.paused and self.pending_steps == 0:
            self._drain_radio()  # read and dropped: the field stands still
            if protocol.active:
                protocol.drain_robot_control()
            if self._truth is not None:
                self._send_truth()
            if self.realtime:
                time.sleep(self.core.frame_dt)
            return
        stepping = self.paused
        if stepping:
            self.pending_steps -= 1
        t_wall, t_sim = self._clock(), self.now()
        newest = self._drain_radio()
        if self._timing is not None:
            seq = [newest[t].sequence if t in newest else -1 for t in self._teams]
            self._timing.write(
                f"S {t_wall:.6f} {t_sim:.6f} {self._drained[BLUE]} {seq[BLUE]} "
                f"{self._drained[YELLOW]} {seq[YELLOW]} {self.lag_s:.6f}\n"
            )
            if self.frames % 60 == 0:
                self._timing.flush()
        control = protocol.drain_robot_control() if protocol.active else {}
        sent = self._sent
        for t in self._teams:
            frame = newest.get(t)
            rows = control.get(t)
            sent[0, t] = frame is not None or rows is not None
            if frame is not None:
                self.radio_accepted[t] += 1
                self._rows_of(frame)
            else:
                self._silent[t] += 1
                if rows is not None:
                    self._command[0, self._rows[t]] = 0
            for row, values in (rows or {}).items():
                self._command[0, row] = values
        self.core.step(self._command, sent)
        self._publish()
        self.frames += 1
        if self._referee is not None:
            self._play_referee()
        if self._truth is not None:
            self._send_truth()
        if stepping:
            self.epoch = self._clock() - float(self.core.t[0])
            if self.realtime:
                time.sleep(self.core.frame_dt)
            return
        if self.realtime:
            due = self._t0 + (self.frames - self._frame0) * self.core.frame_dt
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
                self.lag_s = 0.0
            else:
                self.lag_s = -wait

    def run(self, frames: int | None = None, on_second: Callable[[SimServer], None] | None = None):
        """Step ``frames`` frames (None: until interrupted), calling ``on_second(self)``
        once per simulated second."""
        per_second = round(1.0 / self.core.frame_dt)
        n = 0
        while frames is None or n < frames:
            self.step()
            n += 1
            if on_second is not None and self.frames % per_second == 0:
                on_second(self)

    def status(self) -> str:
        """A one-line summary of the counters."""
        bad = ", ".join(f"{k} {v}" for k, v in self.radio_rejected.items() if v) or "none"
        extra = ""
        p = self.protocol
        if p is not None and p.active:
            skipped = sum(sum(v.values()) for v in p.rejected.values())
            extra += (
                f" | ssl-sim commands blue {p.commands[BLUE]} yellow {p.commands[YELLOW]}"
                f" teleports {p.teleports} errors {p.errors} skipped {skipped}"
            )
        if self._referee is not None:
            extra += f" | referee sent {self.referee_sent}"
        return (
            f"frame {self.frames} t {self.core.t[0]:.1f} s | radio rx {self.radio_received} "
            f"blue {self.radio_accepted[BLUE]} yellow {self.radio_accepted[YELLOW]} "
            f"rejected: {bad} | vision sent {self.vision_sent} geometry {self.geometry_sent}"
            f"{extra} | lag {1000 * self.lag_s:.1f} ms"
        )

    def counters(self) -> dict:
        """The counters as plain numbers (for JSON and tests)."""
        return {
            "frames": self.frames,
            "radio_received": self.radio_received,
            "radio_accepted": {"blue": int(self.radio_accepted[BLUE]),
                               "yellow": int(self.radio_accepted[YELLOW])},
            "radio_superseded": self.radio_superseded,
            "radio_rejected": dict(self.radio_rejected),
            "unknown_ids": self.unknown_ids,
            "vision_sent": self.vision_sent,
            "geometry_sent": self.geometry_sent,
            "vision_dropped": self.vision_dropped,
            "lag_s": self.lag_s,
            "ssl_sim": self.protocol.counters() if self.protocol is not None else None,
            "referee_sent": self.referee_sent,
            "referee_dropped": self.referee_dropped,
        }  # fmt: skip

    def close(self) -> None:
        """Close the sockets."""
        for s in (
            self._radio,
            self._vision,
            self.protocol,
            self._referee,
            self._timing,
            self._truth,
        ):
            if s is not None:
                s.close()

    def __enter__(self) -> SimServer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
