"""The View module (paper sec. 3.1): the soccer state for the team operator, and the
operator's commands, in a browser page served by a process of its own (``dragons view``).

The process never touches the host's loop: it listens to what the host, the simulator or a
log file gives it and serves one page (:data:`STATIC`, shipped in the package: no file is
fetched from outside the machine) over HTTP, and the state to the page over a WebSocket
(:mod:`host.websocket`) at 60 Hz. A page that is slow gets the latest state only: while
the bytes of the frame before still wait in its connection the frame is dropped for it
(counted, ``ws_dropped``), never queued.

**Sources** (:class:`ViewServer`'s arguments; any together):

* ``host``: the host's snapshot datagrams (:mod:`host.view_link`; ``dragons host --view``):
  the tracker's estimates, roles, skills, paths, the last radio frame (decoded here with
  :class:`firmware_model.frame.FrameDecoder`), the radio sender's counters, the referee
  state and the frame-time split.
* ``vision``: SSL-Vision (``dragons sim --serve`` or a real field): the detections through
  a tracker of the view's own, and the geometry.
* ``truth``: the simulator's ground truth (``dragons sim --truth``): drawn beside the
  estimates, with the radio's counters (sent, lost, corrected, rejected).
* ``log``: an ``SSL_LOG_FILE`` replayed with a timeline (:class:`LogReplay`: play, pause,
  seek, speed from the page).

**Operator commands** (JSON text messages from the page; a bad one is refused, counted
in ``commands_rejected`` and its reason shown):

=========================================  ===============================================
``{"op": "referee", "command": C}``         C one of HALT, STOP, FORCE_START: an official
                                            ``Referee`` message to ``referee`` (the
                                            host's referee address), repeated at 10 Hz, as
                                            a local game controller when none runs
``{"op": "skill", "role": R, "name": S}``   a control datagram to the host's ``control``
                                            port (:func:`host.view_link.parse_control`)
``{"op": "place", "ball": [x, y]}``         a ``SimulatorCommand`` teleport to the
``{"op": "place", "robot": [T, id, x, y,    simulator's ``sim_control`` port (T "blue" or
yaw]}``                                     "yellow"; m, rad)
``{"op": "sim", "speed": v}``               ``simulation_speed`` v: 0 pause, 1 run, -1 one
                                            step (:meth:`envs.sim_server.SimServer.
                                            set_speed`)
``{"op": "replay", ...}``                   ``"play": bool``, ``"seek": s``, ``"speed": x``
                                            (0.1-10) of the log replay
=========================================  ===============================================
"""

from __future__ import annotations

import asyncio
import bisect
import json
import math
import time
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from firmware_model.frame import FrameDecoder
from host.proto.ssl_gc_common_pb2 import Team as PbTeam
from host.proto.ssl_simulation_control_pb2 import SimulatorCommand
from host.proto.ssl_vision_geometry_pb2 import SSL_GeometryData
from host.referee import Command
from host.referee_script import RefereeSender, ScriptCommand, build_message
from host.ssl_log import VISION_MESSAGE_TYPES, SSLLogReader
from host.tracker import Tracker
from host.udp import receiver_socket, sender_socket
from host.view_link import decode_snapshot, geometry_message, world_rows_json
from host.vision_io import MAX_DATAGRAM, VisionReceiver, checked_frame_to_detection, parse_wrapper
from host.websocket import ProtocolError, WebSocket, handshake_response

__all__ = [
    "DEFAULT_PORT",
    "STATIC",
    "LogReplay",
    "ViewServer",
    "check_geometry",
    "check_truth",
    "decode_commands",
]

DEFAULT_PORT = 8080
"""The page's port unless told."""
TICK_S = 1.0 / 60.0
STATIC = ("index.html", "view.js", "view.css")
"""The page's files (``host/view_static/``)."""
_TYPES = {".html": "text/html; charset=utf-8", ".js": "text/javascript; charset=utf-8",
          ".css": "text/css; charset=utf-8", ".png": "image/png"}  # fmt: skip
REFEREE_COMMANDS = ("HALT", "STOP", "FORCE_START")
"""The referee commands the page may give."""
REFEREE_RESEND_TICKS = 6
"""Ticks between repeats of the operator's referee command (10 Hz)."""
DEFAULT_GEOMETRY = {
    "k": "geometry", "field_length": 9000, "field_width": 6000, "goal_width": 1000,
    "goal_depth": 180, "boundary_width": 700, "center_circle_radius": 500,
    "ball_radius": 21.5, "robot_radius": 89.0, "lines": [], "arcs": [], "default": True,
}  # fmt: skip
"""What the page draws until SSL-Vision geometry arrives (the 2015 field)."""
MAX_DRAIN = 256


def decode_commands(frame: bytes) -> list[list]:
    """The radio frame's commands, decoded with the robots' own decoder: ``[[id, speed
    m/s, direction rad, spin rad/s (counter-clockwise positive), kick power, kick mode,
    dribble], ...]``; [] for a frame that does not decode."""
    decoded = FrameDecoder().decode(frame)
    if decoded is None:
        return []
    out = []
    for c in decoded.commands:
        spin = math.radians(c.angular_speed) * (-1.0 if c.rotate_cw else 1.0)
        out.append([c.robot_id, c.speed / 1000.0, c.direction * 2.0 * math.pi / 512.0,
                    spin, c.kick_power, c.kick_mode, c.dribble])  # fmt: skip
    return out


def _numbers(values, n: int, what: str) -> None:
    if not isinstance(values, list) or len(values) != n:
        raise ValueError(f"{what}: not a list of {n}")
    for v in values:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ValueError(f"{what}: {v!r} is not a finite number")


def check_truth(msg: object) -> dict:
    """A ground-truth message (:meth:`envs.sim_server.SimServer.truth_message`) checked
    field by field before the page draws it.

    Raises:
        ValueError: a field missing or of the wrong shape (the one-line reason).
    """
    if not isinstance(msg, dict) or msg.get("k") != "truth":
        raise ValueError("not a truth message")
    _numbers([msg.get("t"), msg.get("frame")], 2, "t, frame")
    _numbers(msg.get("ball"), 5, "ball")
    robots = msg.get("robots")
    if not isinstance(robots, list) or len(robots) > 32:
        raise ValueError("robots: not a list of at most 32")
    for r in robots:
        _numbers(r, 8, "robot")
    radio = msg.get("radio")
    if not isinstance(radio, dict):
        raise ValueError("radio: not an object")
    _numbers([radio.get(k) for k in ("sent", "lost", "corrected", "rejected")], 4, "radio")
    if not isinstance(msg.get("paused"), bool):
        raise ValueError("paused: not a boolean")
    return msg


def check_geometry(msg: object) -> dict:
    """A geometry message (:func:`host.view_link.geometry_message`) checked before the page
    draws it (sizes positive, lines and arcs of numbers).

    Raises:
        ValueError: a field missing or of the wrong shape.
    """
    if not isinstance(msg, dict) or msg.get("k") != "geometry":
        raise ValueError("not a geometry message")
    sizes = [msg.get(k) for k in ("field_length", "field_width", "goal_width", "goal_depth",
                                  "boundary_width", "center_circle_radius", "ball_radius",
                                  "robot_radius")]  # fmt: skip
    _numbers(sizes, 8, "sizes")
    if not all(0 <= v <= 1e5 for v in sizes) or min(sizes[:2]) <= 0:
        raise ValueError(f"sizes {sizes} out of range (mm)")
    for key, n in (("lines", 5), ("arcs", 6)):
        items = msg.get(key)
        if not isinstance(items, list) or len(items) > 64:
            raise ValueError(f"{key}: not a list of at most 64")
        for item in items:
            if not isinstance(item, list) or len(item) != n + 1 or not isinstance(item[0], str):
                raise ValueError(f"{key}: {item!r} is not [name, {n} numbers]")
            _numbers(item[1:], n, key)
    return msg


def _static_dir() -> Path:
    return Path(str(resources.files("host") / "view_static"))


class LogReplay:
    """An SSL log's vision, replayed on a timeline through a tracker of its own.

    Args:
        path: the log (plain or .gz).

    Attributes:
        duration: seconds from the first vision record to the last.
        position: the timeline's position, s; playing, speed: its state.
        geometry: the latest geometry at or before the position's, as the view's JSON.

    Raises:
        OSError, host.ssl_log.SSLLogFormatError: the file cannot be read as an SSL log.
    """

    def __init__(self, path: str | Path) -> None:
        self.times: list[float] = []
        self.frames: list = []
        self.geometries: list[tuple[float, dict]] = []
        t0 = None
        with SSLLogReader(path) as reader:
            for rec in reader:
                if rec.message_type not in VISION_MESSAGE_TYPES:
                    continue
                try:
                    packet = parse_wrapper(rec.payload)
                except ValueError:
                    continue
                t0 = rec.timestamp_ns if t0 is None else t0
                t = (rec.timestamp_ns - t0) * 1e-9
                if packet.HasField("geometry"):
                    geo = SSL_GeometryData()
                    geo.CopyFrom(packet.geometry)
                    self.geometries.append((t, geometry_message(geo)))
                if packet.HasField("detection"):
                    self.times.append(t)
                    self.frames.append(checked_frame_to_detection(packet.detection, t))
        if not self.frames:
            raise ValueError(f"{path}: no vision detection frames in the log")
        self._geometry_times = [t for t, _ in self.geometries]
        self.duration = self.times[-1]
        self.position = 0.0
        self.playing = True
        self.speed = 1.0
        self.tracker = Tracker()
        self._fed = 0  # frames fed to the tracker
        self.geometry: dict | None = None
        self.seek(0.0)

    def seek(self, t: float) -> None:
        """Jump to ``t`` (clipped to the log): the tracker starts anew half a second
        before it."""
        self.position = min(max(0.0, float(t)), self.duration)
        self.tracker = Tracker()
        self._fed = int(np.searchsorted(self.times, self.position - 0.5, side="left"))
        self._feed()

    def _feed(self) -> None:
        end = int(np.searchsorted(self.times, self.position, side="right"))
        if end > self._fed:
            self.tracker.update_all(self.frames[self._fed : end])
            self._fed = end
        k = bisect.bisect_right(self._geometry_times, self.position)
        self.geometry = self.geometries[k - 1][1] if k else None

    def advance(self, dt: float) -> None:
        """Move the timeline by ``dt`` wall seconds (times the speed) when playing."""
        if self.playing and self.position < self.duration:
            self.position = min(self.duration, self.position + dt * self.speed)
            self._feed()
        if self.position >= self.duration:
            self.playing = False

    def world(self):
        """The tracker's world at the position (None before the first frame)."""
        if self._fed == 0:
            return None
        last = self.frames[self._fed - 1]
        return self.tracker.world_arrays(last.t_capture + self.position - self.times[self._fed - 1])

    def state(self) -> dict:
        return {"t": self.position, "duration": self.duration, "playing": self.playing,
                "speed": self.speed, "frame": self._fed}  # fmt: skip


@dataclass
class _Ends:
    """The view's UDP ends."""

    host: object = None
    truth: object = None
    vision: VisionReceiver | None = None
    referee: RefereeSender | None = None
    control: object = None
    sim_control: object = None


class ViewServer:
    """The View module's process (module docstring).

    Args:
        host: ``(address, port)`` to receive the host's snapshots on, or None.
        vision: ``(address, port)`` of SSL-Vision to receive (a group is joined), or None.
        truth: ``(address, port)`` to receive the simulator's ground truth on, or None.
        log: an SSL log to replay, or None.
        referee: where the operator's referee commands go, or None (refused).
        control: the host's control port, or None (skill commands refused).
        sim_control: the simulator's ``SimulatorCommand`` port, or None (refused).
        http: ``(address, port)`` of the page (port 0: an ephemeral one).
    """

    def __init__(
        self,
        host: tuple[str, int] | None = None,
        vision: tuple[str, int] | None = None,
        truth: tuple[str, int] | None = None,
        log: str | Path | None = None,
        referee: tuple[str, int] | None = None,
        control: tuple[str, int] | None = None,
        sim_control: tuple[str, int] | None = None,
        http: tuple[str, int] = ("127.0.0.1", DEFAULT_PORT),
    ) -> None:
        self.http = http
        self.replay = LogReplay(log) if log is not None else None
        self.ends = e = _Ends()
        self._destinations = {"control": control, "sim_control": sim_control}
        try:
            if host is not None:
                e.host = receiver_socket(*host)
            if truth is not None:
                e.truth = receiver_socket(*truth)
            if vision is not None:
                e.vision = VisionReceiver(*vision)
            if referee is not None:
                e.referee = RefereeSender(*referee)
            if control is not None:
                e.control = sender_socket(control[0], blocking=False)
            if sim_control is not None:
                e.sim_control = sender_socket(sim_control[0], blocking=False)
        except OSError:
            self.close()
            raise
        self.ports = {
            name: sock.getsockname()[1]
            for name, sock in (("host", e.host), ("truth", e.truth))
            if sock is not None
        }
        self.tracker = Tracker() if vision is not None else None
        self._vision_frames = 0
        self.geometry: dict = dict(DEFAULT_GEOMETRY)
        self.choices: dict | None = None
        self.host_state: dict | None = None
        self.truth_state: dict | None = None
        self.counters = {"host_datagrams": 0, "host_rejected": 0, "truth_datagrams": 0,
                         "truth_rejected": 0, "ws_sent": 0, "ws_dropped": 0, "clients": 0,
                         "commands": 0, "commands_rejected": 0, "ticks": 0}  # fmt: skip
        self.last_error: str | None = None
        self._sent_key: tuple | None = None  # geometry and choices of the last broadcast
        self.clients: set[WebSocket] = set()
        self._referee_msg = None
        self._referee_counter = int(time.time()) % (1 << 31)  # above any earlier run's
        self._server: asyncio.base_events.Server | None = None
        self.port: int | None = None
        self._t_last = None

    # ------------------------------------------------------------------ sources

    def _drain(self, sock) -> list[bytes]:
        out = []
        for _ in range(MAX_DRAIN):
            try:
                out.append(sock.recv(MAX_DATAGRAM))
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                break
        return out

    def poll(self, dt: float = TICK_S) -> None:
        """Read every source once (a tick); ``dt``: wall seconds since the last tick (the
        log replay's timeline advances by it times its speed)."""
        e = self.ends
        if e.host is not None:
            for data in self._drain(e.host):
                self.counters["host_datagrams"] += 1
                try:
                    if data[:1] == b"{":
                        msg = json.loads(data)
                        choices = msg.pop("choices", None) if isinstance(msg, dict) else None
                        self.geometry = check_geometry(msg)
                        if isinstance(choices, dict):
                            self.choices = {str(k): [str(x) for x in v] for k, v in
                                            choices.items() if isinstance(v, list)}  # fmt: skip
                        continue
                    snap = decode_snapshot(data)
                except (ValueError, AttributeError) as exc:
                    self.counters["host_rejected"] += 1
                    self.last_error = f"host datagram: {exc}"
                    continue
                snap["commands"] = decode_commands(snap.pop("frame"))
                self.host_state = snap
        if e.truth is not None:
            for data in self._drain(e.truth):
                self.counters["truth_datagrams"] += 1
                try:
                    msg = check_truth(json.loads(data))
                except ValueError as exc:
                    self.counters["truth_rejected"] += 1
                    self.last_error = f"truth datagram: {exc}"
                    continue
                self.truth_state = msg
        if e.vision is not None:
            dets = e.vision.poll(MAX_DRAIN)
            if dets:
                self._vision_frames += self.tracker.update_all(dets)
            if e.vision.geometry is not None and self.geometry.get("default"):
                self.geometry = geometry_message(e.vision.geometry)
        if self.replay is not None:
            self.replay.advance(dt)
            if self.replay.geometry is not None:
                self.geometry = self.replay.geometry
        if self._referee_msg is not None and self.counters["ticks"] % REFEREE_RESEND_TICKS == 0:
            self._send_referee()
        self.counters["ticks"] += 1

    def _vision_world(self):
        if self.tracker is not None and self.ends.vision.clock_offset_s is not None:
            if self._vision_frames:
                return self.tracker.world_arrays(time.time() - self.ends.vision.clock_offset_s)
        if self.replay is not None:
            return self.replay.world()
        return None

    def state(self, full: bool = True) -> dict:
        """What the page gets this tick; ``full`` False leaves the geometry and the skill
        choices out (null: the page keeps the last it got) unless they changed since the
        last broadcast or a second has passed."""
        geometry, choices = self.geometry, self.choices
        if not full:
            key = (id(geometry), json.dumps(choices))
            if key == self._sent_key and self.counters["ticks"] % 60:
                geometry = choices = None
            self._sent_key = key
        out = {"k": "state", "geometry": geometry, "host": self.host_state,
               "truth": self.truth_state, "choices": choices,
               "counters": dict(self.counters, clients=len(self.clients)),
               "error": self.last_error,
               "can": {"referee": self.ends.referee is not None,
                       "skill": self.ends.control is not None,
                       "sim": self.ends.sim_control is not None,
                       "replay": self.replay is not None}}  # fmt: skip
        world = self._vision_world()
        if world is not None:
            ball, robots = world_rows_json(world)
            out["vision"] = {"t": world.t, "ball": ball, "robots": robots}
        if self.replay is not None:
            out["replay"] = self.replay.state()
        return out

    # ------------------------------------------------------------------ commands

    def _send_referee(self) -> None:
        msg = self._referee_msg
        msg.packet_timestamp = round(time.time() * 1e6)
        try:
            self.ends.referee.send(msg)
        except OSError as exc:
            self.last_error = f"referee: {exc}"

    def command(self, text: str) -> str | None:
        """Carry out one operator command (module docstring); returns the refusal's
        reason (counted) or None."""
        try:
            self._command(text)
        except (ValueError, KeyError, TypeError, OSError) as exc:
            self.counters["commands_rejected"] += 1
            self.last_error = f"command refused: {exc}"
            return str(exc)
        self.counters["commands"] += 1
        return None

    def _command(self, text: str) -> None:
        msg = json.loads(text)
        if not isinstance(msg, dict) or not isinstance(msg.get("op"), str):
            raise ValueError('expected {"op": ...}')
        op = msg["op"]
        e = self.ends
        if op == "referee":
            name = msg.get("command")
            if name not in REFEREE_COMMANDS:
                raise ValueError(f"referee command {name!r} is not one of {REFEREE_COMMANDS}")
            if e.referee is None:
                raise ValueError("no --referee address to send to")
            now = round(time.time() * 1e6)
            self._referee_counter = (self._referee_counter + 1) % (1 << 32)
            self._referee_msg = build_message(
                ScriptCommand(0.0, Command[name]), self._referee_counter, now, now
            )
            self._send_referee()
        elif op == "skill":
            role, name = msg.get("role"), msg.get("name")
            if not isinstance(role, str) or not isinstance(name, str):
                raise ValueError("skill: role and name must be strings")
            if self.choices is not None and name not in self.choices.get(role, ()):
                raise ValueError(f"role {role!r} cannot play {name!r}")
            if e.control is None:
                raise ValueError("no --control address of the host to send to")
            data = json.dumps({"skill": {"role": role, "name": name}}).encode()
            e.control.sendto(data, self._destinations["control"])
        elif op in ("place", "sim"):
            if e.sim_control is None:
                raise ValueError("no --sim-control address of the simulator to send to")
            cmd = SimulatorCommand()
            control = cmd.control
            if op == "sim":
                speed = float(msg.get("speed"))
                if speed not in (0.0, 1.0, -1.0):
                    raise ValueError("sim speed must be 0 (pause), 1 (run) or -1 (step)")
                control.simulation_speed = speed
            elif "ball" in msg:
                x, y = (float(v) for v in msg["ball"])
                if not (math.isfinite(x) and math.isfinite(y)):
                    raise ValueError("ball position must be finite")
                control.teleport_ball.x, control.teleport_ball.y = x, y
                control.teleport_ball.vx = control.teleport_ball.vy = 0.0
            else:
                team, rid, x, y, yaw = msg["robot"]
                if team not in ("blue", "yellow"):
                    raise ValueError(f"robot team {team!r} is not blue or yellow")
                values = [float(x), float(y), float(yaw)]
                if not all(map(math.isfinite, values)):
                    raise ValueError("robot pose must be finite")
                tp = control.teleport_robot.add()
                tp.id.id = int(rid)
                tp.id.team = PbTeam.Value(team.upper())
                tp.x, tp.y, tp.orientation = values
            e.sim_control.sendto(cmd.SerializeToString(), self._destinations["sim_control"])
        elif op == "replay":
            if self.replay is None:
                raise ValueError("no log is replayed")
            if "seek" in msg:
                self.replay.seek(float(msg["seek"]))
            if "speed" in msg:
                speed = float(msg["speed"])
                if not 0.1 <= speed <= 10.0:
                    raise ValueError("replay speed must lie in 0.1..10")
                self.replay.speed = speed
            if "play" in msg:
                self.replay.playing = bool(msg["play"])
                if self.replay.playing and self.replay.position >= self.replay.duration:
                    self.replay.seek(0.0)
        else:
            raise ValueError(f"unknown op {op!r}")

    # ------------------------------------------------------------------ HTTP + WebSocket

    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        try:
            head = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), 10.0)
        except (asyncio.IncompleteReadError, asyncio.LimitOverrunError, TimeoutError,
                ConnectionError):  # fmt: skip
            writer.close()
            return
        lines = head.decode("latin-1").split("\r\n")
        parts = lines[0].split()
        headers = {}
        for line in lines[1:]:
            name, sep, value = line.partition(":")
            if sep:
                headers[name.strip().lower()] = value.strip()
        if len(parts) != 3 or parts[0] != "GET":
            await self._reply(writer, 405, b"only GET\n", "text/plain")
            return
        path = parts[1].split("?", 1)[0]
        if path == "/ws":
            try:
                writer.write(handshake_response(headers))
            except ProtocolError as exc:
                await self._reply(writer, 400, f"{exc}\n".encode(), "text/plain")
                return
            await self._client(WebSocket(reader, writer))
            return
        name = "index.html" if path == "/" else path.lstrip("/")
        if name not in STATIC:
            await self._reply(writer, 404, b"not found\n", "text/plain")
            return
        body = (_static_dir() / name).read_bytes()
        await self._reply(writer, 200, body, _TYPES[Path(name).suffix])

    async def _reply(self, writer, status: int, body: bytes, kind: str) -> None:
        reason = {200: "OK", 400: "Bad Request", 404: "Not Found", 405: "Method Not Allowed"}
        writer.write(
            f"HTTP/1.1 {status} {reason[status]}\r\nContent-Type: {kind}\r\nContent-Length: "
            f"{len(body)}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n".encode()
            + body
        )
        try:
            await writer.drain()
        except ConnectionError:
            pass
        writer.close()

    async def _client(self, ws: WebSocket) -> None:
        self.clients.add(ws)
        try:
            ws.send_text(json.dumps(self.state()))
            async for text in ws.messages():
                reason = self.command(text)
                ws.send_text(json.dumps({"k": "ack", "ok": reason is None, "error": reason}))
        finally:
            self.clients.discard(ws)

    def broadcast(self) -> None:
        """This tick's state to every page; a page still busy with the last one is
        skipped (dropped, counted)."""
        if not self.clients:
            return
        text = json.dumps(self.state(full=False), separators=(",", ":"))
        for ws in list(self.clients):
            if ws.busy():
                ws.drop()
                self.counters["ws_dropped"] += 1
            else:
                ws.send_text(text)
                self.counters["ws_sent"] += 1

    async def start(self) -> None:
        self._server = await asyncio.start_server(self._handle, self.http[0], self.http[1])
        self.port = self._server.sockets[0].getsockname()[1]

    async def serve(self, seconds: float | None = None, ready=None) -> None:
        """Serve (60 Hz ticks) until ``seconds`` have passed (None: until cancelled);
        ``ready(self)`` is called once the page's port is bound."""
        await self.start()
        if ready is not None:
            ready(self)
        loop = asyncio.get_running_loop()
        start = last = loop.time()
        n = 0
        try:
            while seconds is None or loop.time() - start < seconds:
                now = loop.time()
                self.poll(now - last if n else 0.0)  # the log's timeline runs on the wall clock
                last = now
                self.broadcast()
                n += 1
                await asyncio.sleep(max(0.0, start + n * TICK_S - loop.time()))
        finally:
            self._server.close()
            for ws in list(self.clients):
                await ws.close(1001)
            self.close()

    def close(self) -> None:
        e = self.ends
        for part in (e.host, e.truth, e.vision, e.referee, e.control, e.sim_control):
            if part is not None:
                part.close()
        self.ends = _Ends()
