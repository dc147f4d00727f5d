"""SSL-Vision input and output: protobuf codec, UDP receiver and sender, log files.

The wire format is the official SSL-Vision protobuf (our own ``.proto`` files in
:mod:`host.proto`, written from the official field numbers): every UDP datagram is one
``SSL_WrapperPacket`` holding a ``SSL_DetectionFrame`` (one camera image) and/or a
``SSL_GeometryData``. Positions on the wire are millimetres, angles radians, times seconds;
this module is the only place that converts millimetres to metres and back.

Log files use the SSL log format that SSL-Vision, the game controller and ``ssl-logtools``
write: the 12 ASCII bytes ``SSL_LOG_FILE``, a big-endian int32 version (1), then records of
big-endian int64 receive timestamp in ns, int32 message type, int32 payload size and the
payload. Vision packets are type :data:`MESSAGE_SSL_VISION_2014` (4), which is what current
SSL-Vision and the official logs use; type :data:`MESSAGE_SSL_VISION_2010` (2) is the legacy
format, whose detection messages are identical (only its geometry differs), so the reader
decodes detections from both. Gzip-compressed logs (``.log.gz``, recognised by their magic
bytes) are read and written natively.

Nothing that arrives is trusted: every field of every detection frame is checked where it
enters (:mod:`host.proto.checks`); a bad datagram or log payload is dropped whole and
counted by kind, and a log record's size is checked against :data:`MAX_RECORD_BYTES` and
against what the file holds before anything is allocated.
"""

from __future__ import annotations

import gzip
import ipaddress
import math
import os
import socket
import struct
import time
import zlib
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, BinaryIO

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
    return _to_detection(frame, t_received)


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
    return _to_detection(packet.detection, t_received)


def _to_detection(frame: SSL_DetectionFrame, t_received: float | None) -> Detection:
    """:func:`frame_to_detection` of a frame :func:`parse_wrapper` has checked."""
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


def _is_multicast(address: str) -> bool:
    try:
        return ipaddress.ip_address(address).is_multicast
    except ValueError:
        return False


CLOCK_STEP_S = 1.0
"""How far a packet's ``t_received - t_sent`` may fall below the receiver's
``clock_offset_s`` (a sender clock ahead of the ones seen before) before it is rejected."""
MAX_DELAY_S = 10.0
"""How far it may lie above (a packet that took this long, or a sender clock behind)."""
CLOCK_RESYNC_PACKETS = 10
"""Consecutive packets that agree with each other (within ``CLOCK_STEP_S``) but not with
``clock_offset_s`` after which the receiver takes their offset as the new one (the sender's
clock was stepped, or the first packet was the bad one)."""


class VisionReceiver:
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
        self.multicast = _is_multicast(address)
        self._clock = clock
        self.limits = limits
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        try:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            if self.multicast and hasattr(socket, "SO_REUSEPORT"):
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, recv_buffer_bytes)
            if self.multicast:
                sock.bind(("", port))
                mreq = struct.pack("=4s4s", socket.inet_aton(address), socket.inet_aton(interface))
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, mreq)
            else:
                sock.bind((address, port))
            sock.setblocking(False)
        except OSError:
            sock.close()
            raise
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
                out.append(_to_detection(packet.detection, t_rx))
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

    def fileno(self) -> int:
        """The socket's file descriptor (for ``select``)."""
        return self._sock.fileno()

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()

    def __enter__(self) -> VisionReceiver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class VisionSender:
    """Sends wrapper packets over UDP, for tests and for replaying the simulator or logs.

    A multicast destination gets the given TTL and multicast loopback (so a receiver on the
    same machine hears it).
    """

    def __init__(
        self,
        address: str = DEFAULT_VISION_GROUP,
        port: int = DEFAULT_VISION_PORT,
        ttl: int = 1,
        interface: str | None = None,
    ) -> None:
        """Open the socket.

        Args:
            address: destination (multicast group or unicast address).
            port: destination port.
            ttl: multicast time-to-live.
            interface: local interface address for multicast (None: the system's choice).
        """
        self.destination = (address, port)
        self.sent = 0
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
        if _is_multicast(address):
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, ttl)
            sock.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_LOOP, 1)
            if interface is not None:
                sock.setsockopt(
                    socket.IPPROTO_IP, socket.IP_MULTICAST_IF, socket.inet_aton(interface)
                )
        self._sock = sock

    def send(self, det: Detection) -> int:
        """Encode and send one detection; returns the bytes sent."""
        return self.send_bytes(detection_to_wrapper(det))

    def send_bytes(self, data: bytes) -> int:
        """Send one raw datagram (any bytes; tests use this for garbage)."""
        n = self._sock.sendto(data, self.destination)
        self.sent += 1
        return n

    def close(self) -> None:
        """Close the socket."""
        self._sock.close()

    def __enter__(self) -> VisionSender:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# ----------------------------------------------------------------------------------------
# SSL log files
# ----------------------------------------------------------------------------------------

LOG_HEADER = b"SSL_LOG_FILE"
LOG_VERSION = 1
MESSAGE_BLANK = 0
MESSAGE_UNKNOWN = 1
MESSAGE_SSL_VISION_2010 = 2
"""Legacy vision packets (2010 geometry); detections decode the same as 2014."""
MESSAGE_SSL_REFBOX_2013 = 3
MESSAGE_SSL_VISION_2014 = 4
"""Current vision packets; what :class:`SSLLogWriter` writes by default."""
MESSAGE_SSL_VISION_TRACKER_2020 = 5
MESSAGE_SSL_INDEX_2021 = 6
VISION_MESSAGE_TYPES = (MESSAGE_SSL_VISION_2010, MESSAGE_SSL_VISION_2014)

_FILE_HEADER = struct.Struct(">12si")
_RECORD_HEADER = struct.Struct(">qii")
_GZIP_MAGIC = b"\x1f\x8b"

MAX_RECORD_BYTES = 1 << 24
"""The largest log record payload read (16 MiB): a vision packet is at most a UDP datagram
(64 KiB) and an index message 8 bytes per record. A larger size field ends the reading as a
corrupt record instead of allocating it."""
_READ_CHUNK = 1 << 20


class SSLLogFormatError(ValueError):
    """The file is not an SSL log file (bad magic, unsupported version, corrupt gzip)."""


@dataclass(frozen=True, slots=True)
class LogRecord:
    """One log record.

    Attributes:
        timestamp_ns: receive time in ns.
        message_type: one of the ``MESSAGE_*`` constants.
        payload: the message bytes.
    """

    timestamp_ns: int
    message_type: int
    payload: bytes


def _open(target: str | os.PathLike[str] | BinaryIO, mode: str) -> tuple[BinaryIO, bool]:
    """A binary file for ``target``; a path ending in ``.gz`` is written gzip-compressed."""
    if isinstance(target, (str, os.PathLike)):
        if mode == "wb" and os.fspath(target).endswith(".gz"):
            return gzip.open(target, "wb"), True  # type: ignore[return-value]
        return open(target, mode), True
    return target, False


def _open_log(source: str | os.PathLike[str] | BinaryIO) -> tuple[BinaryIO, BinaryIO, bool]:
    """Open a log for reading, through ``gzip`` when it starts with gzip's magic bytes
    (a file object that cannot seek is read as it is).

    Returns:
        The stream to read, the underlying file, whether this reader opened that file.
    """
    raw, owned = _open(source, "rb")
    try:
        seekable = raw.seekable()
    except (AttributeError, ValueError):
        seekable = False
    if seekable:
        start = raw.tell()
        magic = raw.read(2)
        raw.seek(start)
        if magic == _GZIP_MAGIC:
            return gzip.GzipFile(fileobj=raw, mode="rb"), raw, owned  # type: ignore[return-value]
    return raw, raw, owned


def _remaining_bytes(fh: BinaryIO) -> int | None:
    """Bytes left in a plain seekable file (None when unknown: gzip, pipes)."""
    if isinstance(fh, gzip.GzipFile):
        return None
    try:
        if not fh.seekable():
            return None
        here = fh.tell()
        end = fh.seek(0, os.SEEK_END)
        fh.seek(here)
    except (AttributeError, OSError, ValueError):
        return None
    return end - here


class SSLLogWriter:
    """Writes an SSL log file (header ``SSL_LOG_FILE``, version 1, big-endian records).

    Attributes:
        records: records written.
    """

    def __init__(self, target: str | os.PathLike[str] | BinaryIO, version: int = LOG_VERSION):
        """Create the file and write its header.

        Args:
            target: a path (created or truncated) or a binary file object.
            version: format version to write.
        """
        self._fh, self._owned = _open(target, "wb")
        self._fh.write(_FILE_HEADER.pack(LOG_HEADER, version))
        self.records = 0

    def write(
        self, payload: bytes, timestamp_ns: int, message_type: int = MESSAGE_SSL_VISION_2014
    ) -> None:
        """Append one record."""
        self._fh.write(_RECORD_HEADER.pack(int(timestamp_ns), int(message_type), len(payload)))
        self._fh.write(payload)
        self.records += 1

    def write_detection(self, det: Detection, timestamp_ns: int | None = None) -> None:
        """Append a detection as a vision 2014 wrapper packet.

        Args:
            det: the detection.
            timestamp_ns: receive time in ns; default ``det.t_received``, else ``det.t_sent``.
        """
        if timestamp_ns is None:
            t = det.t_received if det.t_received is not None else det.t_sent
            timestamp_ns = round(t * 1e9)
        self.write(detection_to_wrapper(det), timestamp_ns, MESSAGE_SSL_VISION_2014)

    def close(self) -> None:
        """Flush, and close the file if this writer opened it."""
        self._fh.flush()
        if self._owned:
            self._fh.close()

    def __enter__(self) -> SSLLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SSLLogReader:
    """Reads an SSL log file (plain or gzip-compressed) record by record.

    The header is checked on construction. Iteration stops cleanly at the end of the file.
    It also stops, counting the reason in :attr:`errors` (kind in :attr:`error_kind`,
    message in :attr:`error`), at a truncated record, a negative size, a size above
    :data:`MAX_RECORD_BYTES` or above what the file holds, and at truncated or corrupt
    compressed data. Payloads are read in chunks, so a lying size field allocates no more
    than the file holds.

    Attributes:
        version: the file's format version.
        compressed: whether the file is gzip-compressed.
        records: records read.
        errors: truncated or corrupt records met (0 or 1: reading stops at the first).
        error: description of that error, or None.
        error_kind: "truncated", "negative_size", "oversized" or "corrupt_gzip", or None.
        malformed: vision payloads that :meth:`detections` rejected (all kinds).
        rejected: those per kind (:data:`~host.proto.checks.REJECT_KINDS`).
    """

    def __init__(
        self, source: str | os.PathLike[str] | BinaryIO, limits: VisionLimits = DEFAULT_LIMITS
    ) -> None:
        """Open the file and check its header.

        Args:
            source: a path or a binary file object.
            limits: what a detection frame may hold (for :meth:`detections`).

        Raises:
            SSLLogFormatError: the file does not start with ``SSL_LOG_FILE`` and version 1,
                or is gzip data too corrupt or short to hold that header.
        """
        self._fh, self._raw, self._owned = _open_log(source)
        self.compressed = self._fh is not self._raw
        self.limits = limits
        try:
            head = self._fh.read(_FILE_HEADER.size)
        except (EOFError, OSError, zlib.error) as exc:
            self.close()
            raise SSLLogFormatError(f"not an SSL log file: corrupt gzip data ({exc})") from exc
        if len(head) < _FILE_HEADER.size or not head.startswith(LOG_HEADER):
            self.close()
            raise SSLLogFormatError(
                f"not an SSL log file: expected header {LOG_HEADER!r}, got {head[:12]!r}"
            )
        _, self.version = _FILE_HEADER.unpack(head)
        if self.version != LOG_VERSION:
            self.close()
            raise SSLLogFormatError(
                f"unsupported SSL log version {self.version} (supported: {LOG_VERSION})"
            )
        self.records = 0
        self.errors = 0
        self.error: str | None = None
        self.error_kind: str | None = None
        self.malformed = 0
        self.rejected: dict[str, int] = dict.fromkeys(REJECT_KINDS, 0)
        self._done = False

    def __iter__(self) -> Iterator[LogRecord]:
        while not self._done:
            try:
                record = self._next_record()
            except (EOFError, OSError, zlib.error) as exc:
                # gzip: EOFError when truncated, BadGzipFile (an OSError) or zlib.error
                # when corrupt; a plain file's read errors end it the same way
                kind = "truncated" if isinstance(exc, EOFError) else "corrupt_gzip"
                self._fail(kind, f"{type(exc).__name__} after {self.records} records: {exc}")
                return
            if record is None:
                return
            yield record

    def _next_record(self) -> LogRecord | None:
        """The next record, or None at the end (clean, or counted by :meth:`_fail`)."""
        head = self._fh.read(_RECORD_HEADER.size)
        if not head:
            self._done = True
            return None
        if len(head) < _RECORD_HEADER.size:
            return self._fail("truncated", f"truncated record header after {self.records} records")
        timestamp_ns, message_type, size = _RECORD_HEADER.unpack(head)
        if size < 0:
            return self._fail(
                "negative_size", f"negative record size {size} after {self.records} records"
            )
        if size > MAX_RECORD_BYTES:
            return self._fail(
                "oversized",
                f"record {self.records} claims {size} bytes, more than MAX_RECORD_BYTES "
                f"({MAX_RECORD_BYTES})",
            )
        # a big record: check what the file holds first (small ones are read at once)
        left = _remaining_bytes(self._fh) if size > _READ_CHUNK else None
        if left is not None and size > left:
            return self._fail(
                "truncated", f"truncated record {self.records}: {left} of {size} payload bytes"
            )
        payload = self._read(size)
        if len(payload) < size:
            return self._fail(
                "truncated",
                f"truncated record {self.records}: {len(payload)} of {size} payload bytes",
            )
        self.records += 1
        return LogRecord(timestamp_ns, message_type, payload)

    def _read(self, size: int) -> bytes:
        """Up to ``size`` bytes, read in chunks (stops short at the end of the file)."""
        if size <= _READ_CHUNK:
            return self._fh.read(size)
        parts = []
        left = size
        while left > 0:
            part = self._fh.read(min(left, _READ_CHUNK))
            if not part:
                break
            parts.append(part)
            left -= len(part)
        return b"".join(parts)

    def detections(self) -> Iterator[tuple[int, Detection]]:
        """Iterate the vision detection frames as ``(timestamp_ns, Detection)``.

        Geometry-only packets and other message types are skipped; vision payloads that
        do not decode or fail a check are dropped and counted in :attr:`malformed` and
        :attr:`rejected`. ``t_received`` is the record timestamp.
        """
        for record in self:
            if record.message_type not in VISION_MESSAGE_TYPES:
                continue
            try:
                packet = parse_wrapper(record.payload, self.limits)
            except VisionDecodeError as exc:
                self.malformed += 1
                self.rejected[exc.kind] += 1
                continue
            if packet.HasField("detection"):
                yield (
                    record.timestamp_ns,
                    _to_detection(packet.detection, record.timestamp_ns * 1e-9),
                )

    def _fail(self, kind: str, message: str) -> None:
        self.errors += 1
        self.error = message
        self.error_kind = kind
        self._done = True

    def close(self) -> None:
        """Close the file if this reader opened it (and the gzip stream over it)."""
        if self._fh is not self._raw:
            self._fh.close()
        if self._owned:
            self._raw.close()

    def __enter__(self) -> SSLLogReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
