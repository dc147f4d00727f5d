"""Bad input at the host's SSL-Vision inputs (issue 12): every bad datagram or log record is
counted by kind and dropped whole, nothing raises, the tracker never sees it."""

from __future__ import annotations

import gzip
import io
import math
import struct
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from host.proto import SSL_WrapperPacket
from host.proto.checks import REJECT_KINDS, VisionDecodeError
from host.ssl_log import (
    MAX_RECORD_BYTES,
    SSLLogFormatError,
    SSLLogReader,
    SSLLogWriter,
)
from host.tracker import Tracker
from host.vision_io import (
    CLOCK_RESYNC_PACKETS,
    VisionReceiver,
    VisionSender,
    detection_to_wrapper,
    wrapper_to_detection,
)
from host.world_state import Detection

T0 = 1000.0
DT = 1.0 / 60.0


def good(k: int, t0: float = T0) -> Detection:
    """Frame ``k`` of a smooth scene: the ball and two robots moving slowly."""
    t = t0 + k * DT
    return Detection(
        t_capture=t,
        t_sent=t + 0.004,
        ball_xy=np.array([0.5 + 0.01 * k, -0.2]),
        blue_ids=np.array([0, 3]),
        blue_xy=np.array([[1.0 + 0.005 * k, 0.5], [-2.0, 1.0]]),
        blue_yaw=np.array([0.1, -1.0]),
        yellow_ids=np.array([5]),
        yellow_xy=np.array([[2.0, -1.5]]),
        yellow_yaw=np.array([2.5]),
        camera_id=1,
        frame_number=k,
    )


def packet_of(det: Detection) -> SSL_WrapperPacket:
    return SSL_WrapperPacket.FromString(detection_to_wrapper(det))


def _set(path: str, value: float) -> Callable[[SSL_WrapperPacket], None]:
    def mutate(p: SSL_WrapperPacket) -> None:
        *parents, name = path.split(".")
        obj = p.detection
        for part in parents:
            obj = obj[int(part)] if part.isdigit() else getattr(obj, part)
        setattr(obj, name, value)

    return mutate


BAD = {  # name -> (mutation, kind)
    "ball_x_nan": (_set("balls.0.x", math.nan), "ball"),
    "ball_y_inf": (_set("balls.0.y", math.inf), "ball"),
    "ball_x_far": (_set("balls.0.x", 1e9), "ball"),
    "ball_confidence_2": (_set("balls.0.confidence", 2.0), "ball"),
    "ball_confidence_nan": (_set("balls.0.confidence", math.nan), "ball"),
    "ball_pixel_inf": (_set("balls.0.pixel_x", math.inf), "ball"),
    "robot_orientation_inf": (_set("robots_blue.0.orientation", math.inf), "robot"),
    "robot_orientation_nan": (_set("robots_blue.1.orientation", math.nan), "robot"),
    "robot_orientation_huge": (_set("robots_yellow.0.orientation", 1e9), "robot"),
    "robot_x_inf": (_set("robots_yellow.0.x", -math.inf), "robot"),
    "robot_y_far": (_set("robots_blue.0.y", 3e4), "robot"),
    "robot_confidence_neg": (_set("robots_blue.0.confidence", -0.5), "robot"),
    "robot_height_neg": (_set("robots_blue.0.height", -5.0), "robot"),
    "t_capture_1e15": (_set("t_capture", 1e15), "time"),
    "t_capture_nan": (_set("t_capture", math.nan), "time"),
    "t_sent_1e300": (_set("t_sent", 1e300), "time"),
    "t_sent_inf": (_set("t_sent", math.inf), "time"),
    "t_capture_negative": (_set("t_capture", -5.0), "time"),
    "t_sent_before_capture": (_set("t_sent", T0 - 10.0), "time"),
    "camera_1000": (_set("camera_id", 1000), "camera"),
}


def bad_bytes(name: str, k: int = 30) -> bytes:
    mutate, _ = BAD[name]
    p = packet_of(good(k))
    mutate(p)
    return p.SerializeToString()


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_field_raises_a_named_kind(name: str) -> None:
    with pytest.raises(VisionDecodeError) as info:
        wrapper_to_detection(bad_bytes(name))
    assert info.value.kind == BAD[name][1]
    assert info.value.kind in REJECT_KINDS
    field = BAD[name][1] if BAD[name][1] != "time" else "t_"
    assert field in str(info.value)


def test_good_frames_pass_and_round_trip() -> None:
    for k in range(5):
        det = good(k)
        assert wrapper_to_detection(detection_to_wrapper(det)).frame_number == k


def tracker_state(tracker: Tracker, t: float) -> tuple:
    w = tracker.world_arrays(t)
    return (w.ball.tolist(), w.ball_visible, w.robot_ids.tolist(), w.robots.tolist())


class FakeClock:
    """The receiver's clock: the host is 7 s ahead of the sender, 2 ms network."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def drain(rx: VisionReceiver, datagrams: int, timeout_s: float = 2.0) -> list[Detection]:
    out: list[Detection] = []
    deadline = time.monotonic() + timeout_s
    while rx.received < datagrams and time.monotonic() < deadline:
        out.extend(rx.poll())
        time.sleep(0.0005)
    out.extend(rx.poll())
    return out


def send_one(
    rx: VisionReceiver, tx: VisionSender, clock: FakeClock, data: bytes, t_sent: float
) -> list[Detection]:
    clock.t = t_sent + 7.002
    before = rx.received
    tx.send_bytes(data)
    return drain(rx, before + 1)


def test_every_bad_packet_over_udp_is_counted_and_leaves_the_tracker_alone() -> None:
    """One bad packet of each kind among 60 good frames over loopback UDP: each is counted
    by kind, none reaches the tracker, whose state equals that of a run without them."""
    clock = FakeClock()
    names = sorted(BAD)
    clean, dirty = Tracker(), Tracker()
    with (
        VisionReceiver("127.0.0.1", 0, clock=clock) as rx,
        VisionSender("127.0.0.1", rx.port) as tx,
    ):
        for k in range(60 + len(names)):
            if k >= 30 and k - 30 < len(names):
                got = send_one(rx, tx, clock, bad_bytes(names[k - 30], k), good(k).t_sent)
                assert got == []
                continue
            det = good(k)
            got = send_one(rx, tx, clock, detection_to_wrapper(det), det.t_sent)
            assert len(got) == 1
            clean.update(wrapper_to_detection(detection_to_wrapper(det)))
            dirty.update(got[0])
        expected = dict.fromkeys(REJECT_KINDS, 0)
        for name in names:
            expected[BAD[name][1]] += 1
        assert rx.rejected == expected
        assert rx.malformed == len(names) and rx.detections == 60
        assert rx.clock_offset_s == pytest.approx(7.002, abs=1e-6)
    t_end = good(60 + len(names)).t_capture
    assert tracker_state(dirty, t_end) == tracker_state(clean, t_end)
    assert all(map(math.isfinite, np.ravel(dirty.world_arrays(t_end).robots)))


def test_t_sent_1e300_does_not_move_the_clock_offset() -> None:
    clock = FakeClock()
    with (
        VisionReceiver("127.0.0.1", 0, clock=clock) as rx,
        VisionSender("127.0.0.1", rx.port) as tx,
    ):
        det = good(0)
        send_one(rx, tx, clock, detection_to_wrapper(det), det.t_sent)
        offset = rx.clock_offset_s
        assert send_one(rx, tx, clock, bad_bytes("t_sent_1e300", 1), det.t_sent) == []
        assert rx.clock_offset_s == offset and rx.rejected["time"] == 1
        # plausible on its own but 1e9 s ahead of this sender's clock: "clock"
        ahead = packet_of(good(2))
        ahead.detection.t_capture += 1e9
        ahead.detection.t_sent += 1e9
        assert send_one(rx, tx, clock, ahead.SerializeToString(), good(2).t_sent) == []
        assert rx.clock_offset_s == offset and rx.rejected["clock"] == 1
        assert "clock offset" in rx.last_error


def test_a_stepped_sender_clock_is_adopted_after_agreeing_packets() -> None:
    """The first packet was the odd one (or the sender's clock was stepped): after
    CLOCK_RESYNC_PACKETS consistent packets the receiver takes the new offset."""
    clock = FakeClock()
    with (
        VisionReceiver("127.0.0.1", 0, clock=clock) as rx,
        VisionSender("127.0.0.1", rx.port) as tx,
    ):
        det = good(0, t0=T0 + 3600.0)  # one frame from a sender clock an hour ahead
        clock.t = good(0).t_sent + 7.002
        tx.send_bytes(detection_to_wrapper(det))
        assert len(drain(rx, 1)) == 1
        accepted = []
        for k in range(1, CLOCK_RESYNC_PACKETS + 3):
            det = good(k)
            accepted += send_one(rx, tx, clock, detection_to_wrapper(det), det.t_sent)
        assert rx.rejected["clock"] == CLOCK_RESYNC_PACKETS - 1
        assert rx.clock_resyncs == 1
        assert rx.clock_offset_s == pytest.approx(7.002, abs=1e-6)
        assert [d.frame_number for d in accepted] == list(
            range(CLOCK_RESYNC_PACKETS, CLOCK_RESYNC_PACKETS + 3)
        )


def test_bad_geometry_is_rejected() -> None:
    p = SSL_WrapperPacket()
    f = p.geometry.field
    f.field_length, f.field_width = 9000, -6000
    f.goal_width, f.goal_depth, f.boundary_width = 1000, 180, 700
    with pytest.raises(VisionDecodeError) as info:
        wrapper_to_detection(p.SerializeToString())
    assert info.value.kind == "geometry"
    f.field_width = 6000
    line = f.field_lines.add()
    line.name, line.thickness = "TopTouchLine", 10.0
    line.p1.x, line.p1.y, line.p2.x, line.p2.y = -4500.0, math.nan, 4500.0, 3000.0
    with pytest.raises(VisionDecodeError, match="TopTouchLine") as info:
        wrapper_to_detection(p.SerializeToString())
    assert info.value.kind == "geometry"


# ----------------------------------------------------------------------------------------
# Log files
# ----------------------------------------------------------------------------------------


def log_bytes(n: int, bad: tuple[str, ...] = ()) -> bytes:
    buf = io.BytesIO()
    with SSLLogWriter(buf) as w:
        for k in range(n):
            w.write_detection(good(k))
        for name in bad:
            w.write(bad_bytes(name), 1)
    return buf.getvalue()


class Stream(io.RawIOBase):
    """A file object that cannot seek (a pipe)."""

    def __init__(self, data: bytes) -> None:
        self._buf = io.BytesIO(data)

    def readable(self) -> bool:
        return True

    def readinto(self, b: bytearray) -> int:  # type: ignore[override]
        chunk = self._buf.read(len(b))
        b[: len(chunk)] = chunk
        return len(chunk)


def huge_size_log(size: int) -> bytes:
    return b"SSL_LOG_FILE" + struct.pack(">i", 1) + struct.pack(">qii", 1, 4, size) + b"012345"


@pytest.mark.parametrize(
    ("size", "seekable", "kind"),
    [
        (2**31 - 1, True, "oversized"),
        (2**31 - 1, False, "oversized"),
        (MAX_RECORD_BYTES, True, "truncated"),  # bigger than the file: seen before reading
        (MAX_RECORD_BYTES, False, "truncated"),  # read in chunks until the end
    ],
)
def test_a_lying_record_size_allocates_nothing(size: int, seekable: bool, kind: str) -> None:
    data = huge_size_log(size)
    assert len(data) == 38
    src = io.BytesIO(data) if seekable else io.BufferedReader(Stream(data))
    tracemalloc.start()
    try:
        reader = SSLLogReader(src)
        assert list(reader) == []
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert reader.errors == 1 and reader.error_kind == kind
    assert str(size) in reader.error
    assert peak < 4 * 2**20  # at most one read chunk (1 MiB) plus change


def test_gzip_log_round_trip(tmp_path: Path) -> None:
    path = tmp_path / "vision.log.gz"
    with SSLLogWriter(path) as w:
        for k in range(20):
            w.write_detection(good(k))
    assert path.read_bytes()[:2] == b"\x1f\x8b"
    with SSLLogReader(path) as reader:
        got = list(reader.detections())
    assert reader.compressed and reader.errors == 0 and len(got) == 20
    assert [d.frame_number for _, d in got] == list(range(20))
    plain = tmp_path / "vision.log"
    plain.write_bytes(gzip.decompress(path.read_bytes()))
    with SSLLogReader(plain) as reader:
        assert not reader.compressed
        assert [d for _, d in reader.detections()] == [d for _, d in got]


def test_truncated_gzip_log_stops_cleanly(tmp_path: Path) -> None:
    data = gzip.compress(log_bytes(200))
    path = tmp_path / "cut.log.gz"
    path.write_bytes(data[: len(data) * 2 // 3])
    with SSLLogReader(path) as reader:
        got = list(reader.detections())
    assert 0 < len(got) < 200
    assert reader.errors == 1 and reader.error_kind == "truncated"
    assert "EOFError" in reader.error


def test_garbage_gzip_log_gives_one_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "garbage.log.gz"
    path.write_bytes(b"\x1f\x8b" + bytes(range(256)) * 4)
    with pytest.raises(SSLLogFormatError, match="not an SSL log file: corrupt gzip"):
        SSLLogReader(path)
    # gzip of something else: the header check speaks
    path.write_bytes(gzip.compress(b"hello world, not a log at all"))
    with pytest.raises(SSLLogFormatError, match="expected header"):
        SSLLogReader(path)
    # a good start, then corrupt compressed data: counted, stops
    data = bytearray(gzip.compress(log_bytes(300)))
    data[len(data) // 2 : len(data) // 2 + 64] = bytes(64)
    path.write_bytes(bytes(data))
    with SSLLogReader(path) as reader:
        got = list(reader.detections())
    assert len(got) < 300 and reader.errors == 1
    assert reader.error_kind in ("corrupt_gzip", "truncated", "oversized", "negative_size")


def test_bad_payloads_in_a_log_are_counted_by_kind() -> None:
    names = ("ball_x_nan", "t_sent_1e300", "robot_orientation_inf", "camera_1000")
    reader = SSLLogReader(io.BytesIO(log_bytes(10, names)))
    got = list(reader.detections())
    assert len(got) == 10 and reader.malformed == 4 and reader.errors == 0
    assert reader.rejected["ball"] == 1 and reader.rejected["time"] == 1
    assert reader.rejected["robot"] == 1 and reader.rejected["camera"] == 1
