"""Plausibility checks of parsed SSL-Vision messages, where they enter the host.

A parsed message is well formed protobuf, but any float in it may be NaN, infinite or
absurd. :func:`check_frame` and :func:`check_geometry` look at every field the host reads
(and the other numeric ones) and raise :class:`VisionDecodeError` with a ``kind`` (one of
:data:`REJECT_KINDS`) naming what was wrong, so that the receiver and the log reader can drop
the packet whole and count it by kind. The limits are :class:`VisionLimits`; the defaults
hold for every SSL field to date (division A, 12 m x 9 m, plus its run-off area) with room
to spare, and for SSL-Vision's clocks (seconds since the Unix epoch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from host.proto.ssl_vision_detection_pb2 import SSL_DetectionFrame, SSL_DetectionRobot
from host.proto.ssl_vision_geometry_pb2 import SSL_GeometryData
from host.udp import DatagramRejected

__all__ = [
    "DEFAULT_LIMITS",
    "REJECT_KINDS",
    "VisionDecodeError",
    "VisionLimits",
    "check_frame",
    "check_geometry",
]

REJECT_KINDS = (
    "decode",  # not protobuf wire format
    "missing_fields",  # a required field is absent
    "empty",  # neither detection nor geometry
    "time",  # t_capture / t_sent not finite or implausible
    "clock",  # t_sent inconsistent with the receiver's clock (VisionReceiver only)
    "camera",  # camera_id out of range
    "ball",  # a ball with a bad position, confidence or pixel coordinate
    "robot",  # a robot with a bad position, orientation, confidence, height or pixel
    "geometry",  # field sizes out of range, non-finite lines or arcs
)
"""Why a datagram or log payload was dropped; the keys of the ``rejected`` counters."""


class VisionDecodeError(DatagramRejected):
    """Bytes that are not a usable SSL-Vision wrapper packet; the message says why and
    ``kind`` is one of :data:`REJECT_KINDS`."""


@dataclass(frozen=True, slots=True)
class VisionLimits:
    """What a detection frame may hold.

    Attributes:
        max_abs_x_mm: ``|x|`` of any ball or robot (along the field length).
        max_abs_y_mm: ``|y|`` of any ball or robot (along the width).
        max_timestamp_s: ``t_capture`` and ``t_sent`` lie in ``[0, max_timestamp_s]``
            (1e10 s: the year 2286 in Unix time).
        max_send_delay_s: ``t_sent - t_capture`` lies in ``[0, max_send_delay_s]``.
        max_camera_id: the largest camera id.
        max_abs_orientation_rad: ``|orientation|`` of a robot (SSL-Vision sends [-pi, pi]).
        max_height_mm: robot pattern height, and ``|z|`` of a ball.
        max_field_mm: the largest field size (length, width, goal and boundary sizes).
    """

    max_abs_x_mm: float = 8000.0
    max_abs_y_mm: float = 6500.0
    max_timestamp_s: float = 1e10
    max_send_delay_s: float = 1.0
    max_camera_id: int = 31
    max_abs_orientation_rad: float = 2.0 * math.pi
    max_height_mm: float = 1000.0
    max_field_mm: int = 30000


DEFAULT_LIMITS = VisionLimits()
"""The limits the receiver and the log reader use unless given others."""


def _fail(kind: str, message: str) -> VisionDecodeError:
    return VisionDecodeError(f"detection frame rejected: {message}", kind)


def _finite(*values: float) -> bool:
    return all(map(math.isfinite, values))


def check_frame(frame: SSL_DetectionFrame, limits: VisionLimits = DEFAULT_LIMITS) -> None:
    """Check every field of one detection frame.

    Raises:
        VisionDecodeError: with ``kind`` "time", "camera", "ball" or "robot" (a comparison
            with NaN is false, so NaN fails every range check).
    """
    tc, ts = frame.t_capture, frame.t_sent
    if not 0.0 <= tc <= limits.max_timestamp_s or not 0.0 <= ts <= limits.max_timestamp_s:
        kind = "non-finite" if not _finite(tc, ts) else "implausible"
        raise _fail("time", f"{kind} t_capture {tc!r} or t_sent {ts!r}")
    if not 0.0 <= ts - tc <= limits.max_send_delay_s:
        raise _fail("time", f"t_sent - t_capture = {ts - tc!r} s is outside [0, "
                    f"{limits.max_send_delay_s}]")  # fmt: skip
    if frame.camera_id > limits.max_camera_id:
        raise _fail("camera", f"camera_id {frame.camera_id} > {limits.max_camera_id}")
    mx, my, mh = limits.max_abs_x_mm, limits.max_abs_y_mm, limits.max_height_mm
    for k, b in enumerate(frame.balls):
        if not (abs(b.x) <= mx and abs(b.y) <= my):
            what = "non-finite" if not _finite(b.x, b.y) else "out-of-range"
            raise _fail("ball", f"{what} ball position ({b.x!r}, {b.y!r}) mm (ball {k})")
        if not 0.0 <= b.confidence <= 1.0 or not _finite(b.pixel_x, b.pixel_y):
            raise _fail("ball", f"ball {k} has confidence {b.confidence!r} or a non-finite pixel")
        if b.HasField("z") and not abs(b.z) <= mh:
            raise _fail("ball", f"ball {k} has z = {b.z!r} mm")
    for team, robots in (("blue", frame.robots_blue), ("yellow", frame.robots_yellow)):
        for k, r in enumerate(robots):
            _check_robot(r, team, k, limits)


def _check_robot(r: SSL_DetectionRobot, team: str, k: int, limits: VisionLimits) -> None:
    x, y = r.x, r.y
    if not (abs(x) <= limits.max_abs_x_mm and abs(y) <= limits.max_abs_y_mm):
        what = "non-finite" if not _finite(x, y) else "out-of-range"
        raise _fail("robot", f"{what} {team} robot position ({x!r}, {y!r}) mm (robot {k})")
    if r.HasField("orientation"):
        th = r.orientation
        if not abs(th) <= limits.max_abs_orientation_rad:
            raise _fail("robot", f"{team} robot {k} has orientation {th!r} rad")
    conf = r.confidence
    if not 0.0 <= conf <= 1.0 or not _finite(r.pixel_x, r.pixel_y):
        raise _fail("robot", f"{team} robot {k} has confidence {conf!r} or a non-finite pixel")
    if r.HasField("height") and not 0.0 <= r.height <= limits.max_height_mm:
        raise _fail("robot", f"{team} robot {k} has height {r.height!r} mm")


def check_geometry(geometry: SSL_GeometryData, limits: VisionLimits = DEFAULT_LIMITS) -> None:
    """Check a geometry packet's field sizes (``(0, max_field_mm]`` for length and width,
    ``[0, max_field_mm]`` for the others) and that its lines and arcs are finite.

    Raises:
        VisionDecodeError: with ``kind`` "geometry".
    """
    f = geometry.field
    top = limits.max_field_mm
    if not (0 < f.field_length <= top and 0 < f.field_width <= top):
        raise VisionDecodeError(
            f"geometry rejected: field {f.field_length} x {f.field_width} mm", "geometry"
        )
    for name in ("goal_width", "goal_depth", "boundary_width"):
        if not 0 <= getattr(f, name) <= top:
            raise VisionDecodeError(
                f"geometry rejected: {name} = {getattr(f, name)} mm", "geometry"
            )
    for line in f.field_lines:
        if not _finite(line.p1.x, line.p1.y, line.p2.x, line.p2.y, line.thickness):
            raise VisionDecodeError(f"geometry rejected: line {line.name!r}", "geometry")
    for arc in f.field_arcs:
        if not _finite(arc.center.x, arc.center.y, arc.radius, arc.a1, arc.a2, arc.thickness):
            raise VisionDecodeError(f"geometry rejected: arc {arc.name!r}", "geometry")
