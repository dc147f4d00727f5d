"""The host's end of the View module: one state datagram a frame out, operator control in.

The View module (``dragons view``, :mod:`host.view_server`) runs in a process of its own;
the host only publishes. :class:`ViewLink` sends, once a frame, one UDP datagram holding a
compact JSON snapshot (:func:`snapshot`) to the view's address, on a non-blocking socket:
a datagram the socket would block on, or that no one receives, is dropped and counted
(:attr:`ViewLink.dropped`), never retried, so the view can never slow the host's loop
(``dragons bench --only host``: the frame with the view attached, paired with the frame
without). Once a second, and whenever the host heard new SSL-Vision geometry, it also
sends a geometry datagram (:func:`geometry_message`).

The snapshot is binary where it is large (:func:`encode_snapshot`: float32 rows of the
ball, robots and path points, the radio frame's bytes) with a short JSON tail for the rest,
kept from the frame before while it is unchanged: its encoding costs about 10 us, the whole
view stage about 25 us on this machine. Its fields as :func:`decode_snapshot` gives them
(metres, radians, seconds):

=============  ==========================================================================
``n``          the host's frame number
``t``          the tracker's time (SSL-Vision's clock)
``team``       our colour
``ball``       ``[x, y, z, vx, vy, visible]`` as the tracker estimates it
``robots``     ``[[team, id, x, y, yaw, vx, vy, omega, visible], ...]`` (team 0 blue, 1 yellow)
``roles``      our robot id -> role (:class:`~host.soccer.Role`)
``skills``     the Soccer module's skill per role key (``free_kick``, ``attack``)
``choices``    the skills each role key may be given (``"policy"``: the exported residual)
``paths``      our robot id -> planned path ``[[x, y], ...]`` (from the robot to its goal)
``frame``      the last 71-byte radio frame sent (the view decodes it with
               :mod:`firmware_model.frame`: speed, direction, spin, kick, dribble per robot)
``radio``      ``[sent, refused, next sequence]`` of the radio sender
``strategy``   the Soccer module's strategy
``ref``        the referee's state ``{"command", "stage", "counter", "blue", "yellow"}``
               (scores), or null without a referee message
``ms``         this frame's split in ms: tracker, soccer, policy, encode, and the view's
               publishing of the frame before (the frame-time budget plot)
``ctl``        control datagrams ``[accepted, rejected]``
=============  ==========================================================================

**Control in** (optional, :attr:`ViewLink.control_port`): a UDP datagram of JSON
``{"skill": {"role": "attack" | "free_kick", "name": NAME}}`` sets the Soccer module's skill
of that role key (:meth:`host.soccer.Soccer.set_skill`). The port is read every
:data:`CONTROL_EVERY` frames (10 Hz), at most :data:`MAX_CONTROL` datagrams at a time; one
that is not such JSON, or names an unknown role or skill, is rejected and counted
(:attr:`ViewLink.rejected`, the reason in :attr:`ViewLink.last_error`).
"""

from __future__ import annotations

import json
import struct
import sys
from array import array
from typing import TYPE_CHECKING

import numpy as np

from host.udp import receiver_socket, sender_socket
from host.world_state import WorldArrays

if TYPE_CHECKING:
    from host.host_loop import HostLoop
    from host.proto.ssl_vision_geometry_pb2 import SSL_GeometryData

__all__ = [
    "HEADER",
    "MAX_CONTROL",
    "ViewLink",
    "decode_snapshot",
    "encode_snapshot",
    "geometry_message",
    "parse_control",
]

MAX_CONTROL = 16
"""The most control datagrams the host reads a frame."""
CONTROL_EVERY = 6
"""Frames between reads of the control port (10 Hz: an operator's choice takes effect
within 0.1 s; a read that finds nothing still costs a system call)."""
GEOMETRY_EVERY = 60
"""Frames between geometry datagrams (and one whenever new geometry arrived)."""


def geometry_message(geo: SSL_GeometryData) -> dict:
    """SSL-Vision geometry as the view's JSON (mm, as on the wire): the field's sizes, its
    lines ``[name, x1, y1, x2, y2, thickness]`` and arcs ``[name, cx, cy, r, a1, a2,
    thickness]``."""
    f = geo.field
    return {
        "k": "geometry",
        "field_length": f.field_length,
        "field_width": f.field_width,
        "goal_width": f.goal_width,
        "goal_depth": f.goal_depth,
        "boundary_width": f.boundary_width,
        "center_circle_radius": f.center_circle_radius if f.HasField("center_circle_radius")
        else 500,
        "ball_radius": f.ball_radius if f.HasField("ball_radius") else 21.5,
        "robot_radius": f.max_robot_radius if f.HasField("max_robot_radius") else 90.0,
        "lines": [[s.name, s.p1.x, s.p1.y, s.p2.x, s.p2.y, s.thickness] for s in f.field_lines],
        "arcs": [[a.name, a.center.x, a.center.y, a.radius, a.a1, a.a2, a.thickness]
                 for a in f.field_arcs],
    }  # fmt: skip


HEADER = struct.Struct("<4sIdIIIHHH")
"""A snapshot's header: magic, frame number, tracker time, the radio sender's frames sent,
refused and next sequence number, robots, path points, JSON tail's bytes."""
MAGIC = b"DVW1"
_BALL, _ROBOT, _POINT, _MS = 6, 9, 3, 5  # float32 values per ball, robot, path point, split
_FRAME_BYTES = 71


def world_rows_json(world: WorldArrays) -> tuple[list, list]:
    """``(ball, robots)`` of a world in the snapshot's layout for JSON (rounded to 0.1 mm;
    the view's own tracker's world)."""
    ball = np.round(np.nan_to_num(world.ball[:5]), 4).tolist() + [bool(world.ball_visible)]
    robots = [
        [int(t), int(i), *np.round(np.nan_to_num(r), 4).tolist(), bool(v)]
        for t, i, r, v in zip(world.robot_team, world.robot_ids, world.robots,
                              world.robot_visible, strict=True)
    ]  # fmt: skip
    return ball, robots


def encode_snapshot(loop: HostLoop, world: WorldArrays, link: ViewLink | None = None) -> bytes:
    """The host's state of this frame as one datagram (module docstring's table): a
    :data:`HEADER`, the ball, robots and path points as little-endian float32 rows, the
    radio frame's 71 bytes, the split, and a short JSON tail with the rest."""
    soccer, rserver = loop.soccer, loop.rserver
    ids = world.robot_ids
    n = len(ids)
    rows = np.empty((n, _ROBOT), dtype="<f4")
    rows[:, 0] = world.robot_team
    rows[:, 1] = ids
    rows[:, 2:8] = world.robots
    rows[:, 8] = world.robot_visible
    ball = np.empty(_BALL, dtype="<f4")
    ball[:5] = world.ball[:5]
    ball[5] = world.ball_visible
    paths = soccer.paths
    trip: list[float] = []
    for k, p in paths.items():
        for j in range(0, len(p) - 1, 2):
            trip += (k, p[j], p[j + 1])
    points = array("f", trip)
    if sys.byteorder == "big":
        points.byteswap()
    ref = rserver.referee
    state = None if ref is None else ref.state
    radio = rserver.radio
    ctl = None if link is None else (link.accepted, link.rejected)
    key = (ids.tobytes(), tuple(soccer.roles.items()), soccer.strategy, id(state), ctl,
           tuple(soccer.skill_names.values()))  # fmt: skip
    cache = None if link is None else link._tail
    if cache is not None and cache[0] == key:
        text = cache[1]
    else:
        text = _tail(soccer, rserver, ids, state, ctl)
        if link is not None:
            link._tail = (key, text)
    frame = radio.last_frame.ljust(_FRAME_BYTES, b"\0")[:_FRAME_BYTES]
    return b"".join((
        HEADER.pack(MAGIC, loop.frames, world.t, radio.sent, radio.send_errors,
                    radio.sequence, n, len(points) // _POINT, len(text)),
        ball.tobytes(), rows.tobytes(), points.tobytes(), frame,
        np.asarray(loop.last_split, dtype="<f4").tobytes(), text,
    ))  # fmt: skip


def _tail(soccer, rserver, ids, state, ctl) -> bytes:
    """The snapshot's JSON tail (what changes seldom: a ViewLink keeps the last one)."""
    tail = {
        "team": rserver.team.value,
        "roles": {int(ids[r]): role.value for r, role in soccer.roles.items()},
        "skills": soccer.skill_names,
        "strategy": None if soccer.strategy is None else soccer.strategy.value,
        "ref": None
        if state is None
        else [state.command.name, state.stage.name, state.command_counter,
              state.blue.score, state.yellow.score],
    }  # fmt: skip
    if ctl is not None:
        tail["ctl"] = list(ctl)
    return json.dumps(tail, separators=(",", ":")).encode()


def decode_snapshot(data: bytes) -> dict:
    """A snapshot datagram as the view's dict (the module docstring's table; ``paths`` by
    robot id, ``frame`` the 71 bytes, ``ms`` the split in ms).

    Raises:
        ValueError: not a snapshot (the one-line reason).
    """
    if len(data) < HEADER.size:
        raise ValueError(f"{len(data)} bytes, shorter than a snapshot's header")
    magic, frame_no, t, sent, refused, seq, n, n_points, n_text = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise ValueError(f"magic {magic!r} is not {MAGIC!r}")
    sizes = (_BALL * 4, n * _ROBOT * 4, n_points * _POINT * 4, _FRAME_BYTES, _MS * 4, n_text)
    if len(data) != HEADER.size + sum(sizes):
        raise ValueError(f"{len(data)} bytes, not the {HEADER.size + sum(sizes)} its header says")
    at = HEADER.size
    parts = []
    for size in sizes:
        parts.append(data[at : at + size])
        at += size
    ball = np.frombuffer(parts[0], "<f4").astype(np.float64)
    robots = np.frombuffer(parts[1], "<f4").reshape(n, _ROBOT).astype(np.float64)
    points = np.frombuffer(parts[2], "<f4").reshape(n_points, _POINT).astype(np.float64)
    ms = np.frombuffer(parts[4], "<f4") * 1e3
    try:
        tail = json.loads(parts[5].decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise ValueError("the JSON tail is not JSON") from None
    if not isinstance(tail, dict):
        raise ValueError("the JSON tail is not an object")
    kinds = {"team": str, "roles": dict, "skills": dict, "strategy": (str, type(None)),
             "ref": (list, type(None))}  # fmt: skip
    for key, kind in kinds.items():
        if not isinstance(tail.get(key), kind):
            raise ValueError(f"the JSON tail's {key!r} is missing or of the wrong type")
    paths: dict[int, list] = {}
    for rid, x, y in points.tolist():
        paths.setdefault(int(rid), []).append([x, y])
    out = {
        "k": "host",
        "n": frame_no,
        "t": t,
        "ball": ball[:5].tolist() + [bool(ball[5])],
        "robots": [[int(r[0]), int(r[1]), *r[2:8], bool(r[8])] for r in robots.tolist()],
        "paths": paths,
        "frame": parts[3],
        "ms": ms.tolist(),
        "radio": [sent, refused, seq],
    }
    out.update(tail)
    return out


def parse_control(data: bytes, roles: dict[str, list[str]]) -> tuple[str, str]:
    """A control datagram's ``(role, skill)``.

    Args:
        roles: role key -> the skills it may be given.

    Raises:
        ValueError: not such a datagram (the one-line reason).
    """
    try:
        msg = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, ValueError):
        raise ValueError("not JSON text") from None
    if not isinstance(msg, dict) or set(msg) != {"skill"} or not isinstance(msg["skill"], dict):
        raise ValueError('expected {"skill": {"role": ..., "name": ...}}')
    body = msg["skill"]
    role, name = body.get("role"), body.get("name")
    if set(body) != {"role", "name"} or not isinstance(role, str) or not isinstance(name, str):
        raise ValueError('expected {"skill": {"role": ..., "name": ...}}')
    if role not in roles:
        raise ValueError(f"unknown role {role!r} (one of {sorted(roles)})")
    if name not in roles[role]:
        raise ValueError(f"role {role!r} cannot play {name!r} (one of {roles[role]})")
    return role, name


class ViewLink:
    """The host's state datagrams to the view and its control port (module docstring).

    Args:
        view: ``(host, port)`` the snapshots go to.
        control: ``(address, port)`` to receive control datagrams on (port 0: an ephemeral
            one), or None for none.

    Attributes:
        sent: snapshots sent; dropped: snapshots the socket refused (dropped, not retried;
            on this connected socket also those after the system heard that no one
            listens).
        accepted, rejected: control datagrams applied and refused.
        last_error: why the latest control datagram was refused.
        control_port: the bound control port (None without one).
    """

    def __init__(self, view: tuple[str, int], control: tuple[str, int] | None = None) -> None:
        self.destination = (str(view[0]), int(view[1]))
        self._sock = sender_socket(self.destination[0], blocking=False)
        try:  # connected: send() without an address to resolve each frame
            self._sock.connect(self.destination)
        except OSError:
            self._sock.close()
            raise
        self._control = None
        self.control_port: int | None = None
        if control is not None:
            try:
                self._control = receiver_socket(control[0], control[1])
            except OSError:
                self._sock.close()
                raise
            self.control_port = self._control.getsockname()[1]
        self.sent = self.dropped = 0
        self.accepted = self.rejected = 0
        self.last_error: str | None = None
        self._geometry_seen = -1
        self._frames = 0
        self._tail: tuple | None = None  # (key, JSON tail) of the last snapshot

    def _send(self, data: bytes) -> bool:
        try:
            self._sock.send(data)
        except (BlockingIOError, InterruptedError, ConnectionRefusedError, OSError):
            self.dropped += 1
            return False
        self.sent += 1
        return True

    def poll_control(self, soccer) -> int:
        """Apply the control datagrams waiting (at most :data:`MAX_CONTROL`)."""
        if self._control is None:
            return 0
        applied = 0
        for _ in range(MAX_CONTROL):
            try:
                data = self._control.recv(4096)
            except (BlockingIOError, InterruptedError, ConnectionRefusedError):
                break
            try:
                role, name = parse_control(data, soccer.skill_choices())
                soccer.set_skill(role, name)
            except ValueError as exc:
                self.rejected += 1
                self.last_error = str(exc)
                continue
            self.accepted += 1
            applied += 1
        return applied

    def publish(self, loop: HostLoop, world: WorldArrays | None) -> None:
        """This frame's snapshot out (and the geometry when due); every
        :data:`CONTROL_EVERY` frames the control datagrams in."""
        if self._frames % CONTROL_EVERY == 0:
            self.poll_control(loop.soccer)
        self._frames += 1
        vision = loop.rserver.vision
        geo = getattr(vision, "geometry", None)
        seen = getattr(vision, "geometry_packets", 0)
        if geo is not None and (seen != self._geometry_seen or self._frames % GEOMETRY_EVERY == 0):
            self._geometry_seen = seen
            msg = geometry_message(geo)
            msg["choices"] = loop.soccer.skill_choices()
            self._send(json.dumps(msg).encode())
        if world is None:
            return
        self._send(encode_snapshot(loop, world, self))

    def close(self) -> None:
        self._sock.close()
        if self._control is not None:
            self._control.close()
