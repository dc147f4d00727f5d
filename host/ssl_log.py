"""SSL log files: the reader and writer of the format SSL-Vision and the game controller log.

The format is what SSL-Vision, the game controller and ``ssl-logtools`` write: the 12 ASCII
bytes ``SSL_LOG_FILE``, a big-endian int32 version (1), then records of big-endian int64
receive timestamp in ns, int32 message type, int32 payload size and the payload. Vision
packets are type :data:`MESSAGE_SSL_VISION_2014` (4), which is what current SSL-Vision and
the official logs use; type :data:`MESSAGE_SSL_VISION_2010` (2) is the older format, whose
detection messages are identical (only its geometry differs), so the reader decodes
detections from both. Gzip-compressed logs (``.log.gz``, recognised by their magic bytes)
are read and written natively. The vision payloads are decoded and checked by
:mod:`host.vision_io`; a log record's size is checked against :data:`MAX_RECORD_BYTES` and
against what the file holds before anything is allocated.
"""

from __future__ import annotations

import gzip
import os
import struct
import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import BinaryIO

from host.proto.checks import DEFAULT_LIMITS, REJECT_KINDS, VisionDecodeError, VisionLimits
from host.vision_io import checked_frame_to_detection, detection_to_wrapper, parse_wrapper
from host.world_state import Detection

__all__ = [
    "LOG_HEADER",
    "LOG_VERSION",
    "MAX_RECORD_BYTES",
    "MESSAGE_BLANK",
    "MESSAGE_SSL_INDEX_2021",
    "MESSAGE_SSL_REFBOX_2013",
    "MESSAGE_SSL_VISION_2010",
    "MESSAGE_SSL_VISION_2014",
    "MESSAGE_SSL_VISION_TRACKER_2020",
    "MESSAGE_UNKNOWN",
    "VISION_MESSAGE_TYPES",
    "LogRecord",
    "SSLLogFormatError",
    "SSLLogReader",
    "SSLLogWriter",
]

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
                    checked_frame_to_detection(packet.detection, record.timestamp_ns * 1e-9),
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
