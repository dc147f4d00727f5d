"""SSL-Vision input and output: protobuf codec, UDP receiver and sender.

The wire format is the official SSL-Vision protobuf (our own ``.proto`` files in
:mod:`host.proto`, written from the official field numbers): every UDP datagram is one
``SSL_WrapperPacket`` holding a ``SSL_DetectionFrame`` (one camera image) and/or a
``SSL_GeometryData``. Positions on the wire are millimetres, angles radians, times seconds;
this module is the only place that converts millimetres to metres and back. SSL log files
(the same packets with receive timestamps) are read and written by :mod:`host.ssl_log`.

Nothing that arrives is trusted: every field of every detection frame is checked where it
enters (:mod:`host.proto.checks`); a bad datagram is dropped whole and counted by kind.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from google.protobuf.message import DecodeError, EncodeError

from firmware_model.config import GeometryConfig
from host.proto.checks import (
    DEFAULT_LIMITS,
    REJECT_KINDS,
    VisionDecodeError,
    VisionLimits,
    check_frame,
    check_geometry,
)
from host.proto.ssl_vision_detection_pb2 import SSL_DetectionFrame, SSL_DetectionRobot
from host.proto.ssl_vision_geometry_pb2 import SSL_GeometryData
from host.proto.ssl_vision_wrapper_pb2 import SSL_WrapperPacket
from host.udp import DatagramEnd, DatagramSender, is_multicast, receiver_socket
from host.world_state import Detection

if TYPE_CHECKING:
    from google.protobuf.internal.containers import RepeatedCompositeFieldContainer

DEFAULT_VISION_GROUP = "224.5.23.2"
"""SSL-Vision's default multicast group."""
DEFAULT_VISION_PORT = 10006
"""SSL-Vision's default detection/geometry port."""
MAX_DATAGRAM = 65535

M_TO_MM = 1000.0
MM_TO_M = 1.0 / M_TO_MM

_ROBOT_HEIGHT_MM = GeometryConfig().height_m * M_TO_MM


# ----------------------------------------------------------------------------------------
# Protobuf codec
# ----------------------------------------------------------------------------------------


def detection_to_frame(
    det: Detection, frame: SSL_DetectionFrame | None = None
) -> SSL_DetectionFrame:
    """Fill a ``SSL_DetectionFrame`` (mm, rad) from a :class:`Detection` (m, rad).

    Confidence is written as 1, pixel coordinates as 0 (we have no camera model), the robot
    height as the robot's (``GeometryConfig.height_m``). A NaN yaw leaves ``orientation``
    unset.

    Args:
        det: the detection.
        frame: a message to fill (cleared first); a new one when None.

    Returns:
        The filled frame.
    """
    if frame is None:
        frame = SSL_DetectionFrame()
    else:
        frame.Clear()
    frame.frame_number = int(det.frame_number)
    frame.t_capture = float(det.t_capture)
    frame.t_sent = float(det.t_sent)
    frame.camera_id = int(det.camera_id)
    if det.ball_xy is not None:
        ball = frame.balls.add()
        ball.confidence = 1.0
        ball.x = float(det.ball_xy[0]) * M_TO_MM
        ball.y = float(det.ball_xy[1]) * M_TO_MM
        ball.pixel_x = 0.0
        ball.pixel_y = 0.0
    _fill_robots(frame.robots_blue, det.blue_ids, det.blue_xy, det.blue_yaw)
    _fill_robots(frame.robots_yellow, det.yellow_ids, det.yellow_xy, det.yellow_yaw)
    return frame


def _fill_robots(
    field: RepeatedCompositeFieldContainer[SSL_DetectionRobot],
    ids: np.ndarray,
    xy: np.ndarray,
    yaw: np.ndarray,
) -> None:
    xy_mm = (xy * M_TO_MM).tolist()
    for rid, (x, y), th in zip(ids.tolist(), xy_mm, yaw.tolist(), strict=True):
        robot: SSL_DetectionRobot = field.add()
        robot.confidence = 1.0
        robot.robot_id = rid
        robot.x = x
        robot.y = y
        if not math.isnan(th):
            robot.orientation = th
        robot.pixel_x = 0.0
        robot.pixel_y = 0.0
        robot.height = _ROBOT_HEIGHT_MM


def detection_to_wrapper(det: Detection) -> bytes:
    """Serialise a :class:`Detection` as an ``SSL_WrapperPacket`` datagram.

    Positions are converted to millimetres and stored as float32, the wire type; a
    detection that came from :func:`wrapper_to_detection` therefore encodes back to the
    same bytes.

    Raises:
        ValueError: the detection holds values the wire cannot carry (negative ids...).
    """
    packet = SSL_WrapperPacket()
    try:
        detection_to_frame(det, packet.detection)
        return packet.SerializeToString()
    except (EncodeError, ValueError, TypeError) as exc:
        raise ValueError(f"cannot encode detection: {exc}") from exc


def parse_wrapper(data: bytes, limits: VisionLimits = DEFAULT_LIMITS) -> SSL_WrapperPacket:
    """Parse and validate one wrapper datagram.

    The detection frame (if any) is checked by :func:`~host.proto.checks.check_frame` and the
    geometry (if any) by :func:`~host.proto.checks.check_geometry`: one bad field rejects the
    whole packet.

    Raises:
        VisionDecodeError: the bytes are not a wrapper packet, lack required fields, carry
            neither a detection frame nor geometry, or hold an implausible value; its
            ``kind`` says which (:data:`~host.proto.checks.REJECT_KINDS`).
    """
    packet = SSL_WrapperPacket()
    try:
        packet.ParseFromString(data)
    except DecodeError as exc:
        raise VisionDecodeError(
            f"not an SSL_WrapperPacket ({len(data)} bytes): corrupt protobuf wire format"
        ) from exc
    if not packet.IsInitialized():
        missing = ", ".join(packet.FindInitializationErrors())
        raise VisionDecodeError(
            f"SSL_WrapperPacket is missing required fields: {missing}", "missing_fields"
        )
    has_detection = packet.HasField("detection")
    has_geometry = packet.HasField("geometry")
    if not has_detection and not has_geometry:
        raise VisionDecodeError(
            f"SSL_WrapperPacket ({len(data)} bytes) carries neither detection nor geometry",
            "empty",
        )
    if has_detection:
        check_frame(packet.detection, limits)
    if has_geometry:
        check_geometry(packet.geometry, limits)
    return packet


def frame_to_detection(
    frame: SSL_DetectionFrame,
    t_received: float | None = None,
    limits: VisionLimits = DEFAULT_LIMITS,
) -> Detection:
    """Convert a parsed ``SSL_DetectionFrame`` (mm) to a :class:`Detection` (m).

    Of several balls the most confident one is kept. Robots without ``robot_id`` are
    dropped (they cannot be tracked); robots without ``orientation`` get a NaN yaw.

    Raises:
        VisionDecodeError: a field fails :func:`~host.proto.checks.check_frame`.
    """
    check_frame(frame, limits)
    return checked_frame_to_detection(frame, t_received)


def _robots_from(
    robots: RepeatedCompositeFieldContainer[SSL_DetectionRobot],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows = [
        (r.robot_id, r.x, r.y, r.orientation if r.HasField("orientation") else math.nan)
        for r in robots
        if r.HasField("robot_id")
    ]
    if not rows:
        return (
            np.zeros(0, dtype=np.int64),
            np.zeros((0, 2), dtype=np.float64),
            np.zeros(0, dtype=np.float64),
        )
    arr = np.array(rows, dtype=np.float64)
    return arr[:, 0].astype(np.int64), arr[:, 1:3] * MM_TO_M, arr[:, 3].copy()


def wrapper_to_detection(
    data: bytes, t_received: float | None = None, limits: VisionLimits = DEFAULT_LIMITS
) -> Detection:
    """Decode one wrapper datagram into a :class:`Detection` (mm to m).

    Args:
        data: the datagram.
        t_received: host receive time to record on the detection.
        limits: what the frame may hold.

    Raises:
        VisionDecodeError: malformed bytes, missing required fields, a packet with no
            detection frame (geometry only), or an implausible value.
    """
    packet = parse_wrapper(data, limits)
    if not packet.HasField("detection"):
        raise VisionDecodeError(
            "SSL_WrapperPacket carries no detection frame (geometry only)", "empty"
        )
    return checked_frame_to_detection(packet.detection, t_received)


def checked_frame_to_detection(frame: SSL_DetectionFrame, t_received: float | None) -> Detection:
    """:func:`frame_to_detection` of a frame that :func:`parse_wrapper` has already checked."""
    ball_xy = None
    if len(frame.balls) > 0:
        best = max(frame.balls, key=lambda b: b.confidence)
        ball_xy = np.array((best.x, best.y), dtype=np.float64) * MM_TO_M
    blue = _robots_from(frame.robots_blue)
    yellow = _robots_from(frame.robots_yellow)
    return Detection(
        t_capture=frame.t_capture,
        t_sent=frame.t_sent,
        ball_xy=ball_xy,
        blue_ids=blue[0],
        blue_xy=blue[1],
        blue_yaw=blue[2],
        yellow_ids=yellow[0],
        yellow_xy=yellow[1],
        yellow_yaw=yellow[2],
        camera_id=frame.camera_id,
        frame_number=frame.frame_number,
        t_received=t_received,
    )


# ----------------------------------------------------------------------------------------
# UDP
# ----------------------------------------------------------------------------------------


CLOCK_STEP_S = 1.0
"""How far a packet's ``t_received - t_sent`` may fall below the receiver's
``clock_offset_s`` (a sender clock ahead of the ones seen before) before it is rejected."""
MAX_DELAY_S = 10.0
"""How far it may lie above (a packet that took this long, or a sender clock behind)."""
CLOCK_RESYNC_PACKETS = 10
"""Consecutive packets that agree with each other (within ``CLOCK_STEP_S``) but not with
``clock_offset_s`` after which the receiver takes their offset as the new one (the sender's
clock was stepped, or the first packet was the bad one)."""


class VisionReceiver(DatagramEnd):
    """Non-blocking SSL-Vision receiver on a UDP socket.

    By default it joins SSL-Vision's multicast group 224.5.23.2 on port 10006. Any other
    address is bound as a plain unicast socket (e.g. ``"127.0.0.1"`` with ``port=0`` for an
    ephemeral loopback port in tests; the bound port is :attr:`port`).

    :meth:`poll` never raises on bad input: a bad datagram is dropped whole and counted by
    kind. Every field is checked (:func:`~host.proto.checks.check_frame`, ``limits``), and
    the timestamps against the receiver's clock: a packet whose ``t_received - t_sent`` lies
    more than :data:`CLOCK_STEP_S` below :attr:`clock_offset_s` or more than
    :data:`MAX_DELAY_S` above it is rejected as "clock", unless :data:`CLOCK_RESYNC_PACKETS`
    such packets in a row agree with each other, which then set the offset anew.

    Attributes:
        received: datagrams received, good or bad.
        malformed: datagrams rejected, of every kind (the sum of :attr:`rejected`).
        rejected: datagrams rejected per kind (:data:`~host.proto.checks.REJECT_KINDS`).
        detections: detection frames decoded.
        geometry_packets: packets that carried geometry.
        geometry: the latest ``SSL_GeometryData`` received, or None.
        last_error: the reason the latest malformed datagram was rejected.
        clock_offset_s: the smallest ``t_received - t_sent`` of the accepted packets (None
            before the first detection): the host clock minus SSL-Vision's clock, plus the
            smallest network latency. SSL-Vision stamps ``t_capture`` with its own
            machine's clock; to ask the tracker for "now" on that clock use
            ``host_time - receiver.clock_offset_s``.
        clock_resyncs: times the offset was set anew by agreeing packets.
    """

    def __init__(
        self,
        address: str = DEFAULT_VISION_GROUP,
        port: int = DEFAULT_VISION_PORT,
        interface: str = "0.0.0.0",
        clock: Callable[[], float] = time.time,
        recv_buffer_bytes: int = 1 << 20,
        limits: VisionLimits = DEFAULT_LIMITS,
    ) -> None:
        """Open and bind the socket.

        Args:
            address: multicast group to join, or a unicast address to bind.
            port: UDP port; 0 picks a free one (unicast only).
            interface: local interface address used to join the multicast group.
            clock: host clock that stamps ``Detection.t_received``.
            recv_buffer_bytes: requested kernel receive buffer.
            limits: what a detection frame may hold.
        """
        self.multicast = is_multicast(address)
        self._clock = clock
        self.limits = limits
        sock = receiver_socket(address, port, interface, recv_buffer_bytes)
        self._sock = sock
        self.address = address
        self.port: int = sock.getsockname()[1]
        self.received = 0
        self.malformed = 0
        self.rejected: dict[str, int] = dict.fromkeys(REJECT_KINDS, 0)
        self.detections = 0
        self.geometry_packets = 0
        self.geometry: SSL_GeometryData | None = None
        self.last_error: str | None = None
        self.clock_offset_s: float | None = None
        self.clock_resyncs = 0
        self._candidate: float | None = None  # offset of the disagreeing packets in a row
        self._candidate_n = 0

    def poll(self, max_packets: int | None = None) -> list[Detection]:
        """Read every datagram waiting on the socket, without blocking.

        Args:
            max_packets: stop after this many datagrams (None: drain the socket).

        Returns:
            The detection frames decoded, in arrival order.
        """
        out: list[Detection] = []
        n = 0
        while max_packets is None or n < max_packets:
            try:
                data = self._sock.recv(MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            n += 1
            self.received += 1
            t_rx = self._clock()
            try:
                packet = parse_wrapper(data, self.limits)
                has_detection = packet.HasField("detection")
                if has_detection:
                    self._check_clock(t_rx - packet.detection.t_sent)
            except VisionDecodeError as exc:
                self.malformed += 1
                self.rejected[exc.kind] += 1
                self.last_error = str(exc)
                continue
            if packet.HasField("geometry"):
                self.geometry_packets += 1
                geometry = SSL_GeometryData()
                geometry.CopyFrom(packet.geometry)
                self.geometry = geometry
            if has_detection:
                self.detections += 1
                out.append(checked_frame_to_detection(packet.detection, t_rx))
        return out

    def _check_clock(self, offset: float) -> None:
        """Accept one packet's ``t_received - t_sent`` (updating :attr:`clock_offset_s`) or
        raise :class:`VisionDecodeError` of kind "clock"."""
        current = self.clock_offset_s
        if current is None or current - CLOCK_STEP_S <= offset <= current + MAX_DELAY_S:
            if current is None or offset < current:
                self.clock_offset_s = offset
            self._candidate = None
            self._candidate_n = 0
            return
        candidate = self._candidate
        if candidate is not None and abs(offset - candidate) <= CLOCK_STEP_S:
            self._candidate = min(candidate, offset)
            self._candidate_n += 1
            if self._candidate_n >= CLOCK_RESYNC_PACKETS:
                self.clock_offset_s = self._candidate
                self.clock_resyncs += 1
                self._candidate = None
                self._candidate_n = 0
                return
        else:
            self._candidate = offset
            self._candidate_n = 1
        raise VisionDecodeError(
            f"t_received - t_sent = {offset!r} s disagrees with the clock offset {current!r} s",
            "clock",
        )


class VisionSender(DatagramSender):
    """Sends wrapper packets over UDP (to the SSL-Vision group unless told), for tests and
    for replaying the simulator or logs; see :class:`~host.udp.DatagramSender`."""

    def __init__(
        self,
        address: str = DEFAULT_VISION_GROUP,
        port: int = DEFAULT_VISION_PORT,
        ttl: int = 1,
        interface: str | None = None,
    ) -> None:
        super().__init__(address, port, ttl, interface)

    def send(self, det: Detection) -> int:
        """Encode and send one detection; returns the bytes sent."""
        return self.send_bytes(detection_to_wrapper(det))
