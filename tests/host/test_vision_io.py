"""SSL-Vision wire format, UDP receiver and log files."""

from __future__ import annotations

import io
import math
import socket
import struct
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from host.proto import SSL_GeometryData, SSL_WrapperPacket
from host.proto.checks import VisionDecodeError
from host.ssl_log import (
    LOG_HEADER,
    MESSAGE_SSL_REFBOX_2013,
    MESSAGE_SSL_VISION_2010,
    MESSAGE_SSL_VISION_2014,
    SSLLogFormatError,
    SSLLogReader,
    SSLLogWriter,
)
from host.vision_io import (
    VisionReceiver,
    VisionSender,
    detection_to_wrapper,
    wrapper_to_detection,
)
from host.world_state import Detection


def make_detection(rng: np.random.Generator, t: float = 12.5, frame: int = 7) -> Detection:
    """A detection with arbitrary float64 values (not float32-representable in mm)."""
    nb, ny = 5, 4
    yaw_y = rng.uniform(-math.pi, math.pi, ny)
    yaw_y[1] = math.nan  # a pattern without orientation
    return Detection(
        t_capture=t,
        t_sent=t + 0.0101,
        ball_xy=rng.uniform(-4.5, 4.5, 2),
        blue_ids=np.arange(nb),
        blue_xy=rng.uniform(-4.5, 4.5, (nb, 2)),
        blue_yaw=rng.uniform(-math.pi, math.pi, nb),
        yellow_ids=np.array([3, 0, 11, 15]),
        yellow_xy=rng.uniform(-4.5, 4.5, (ny, 2)),
        yellow_yaw=yaw_y,
        camera_id=2,
        frame_number=frame,
    )


# ----------------------------------------------------------------------------------------
# Codec
# ----------------------------------------------------------------------------------------


def test_round_trip_is_bit_exact_and_bytes_are_stable() -> None:
    det = make_detection(np.random.default_rng(0))
    wire = detection_to_wrapper(det)
    decoded = wrapper_to_detection(wire)
    # What came off the wire encodes to the very same bytes and decodes to itself.
    assert detection_to_wrapper(decoded) == wire
    assert wrapper_to_detection(detection_to_wrapper(decoded)) == decoded
    # Encoding is deterministic.
    assert detection_to_wrapper(det) == wire
    # The float64 input survives to float32-in-mm precision; times and ids exactly.
    assert decoded.t_capture == det.t_capture and decoded.t_sent == det.t_sent
    assert decoded.camera_id == 2 and decoded.frame_number == 7
    np.testing.assert_allclose(decoded.ball_xy, det.ball_xy, rtol=1e-7, atol=1e-9)
    np.testing.assert_array_equal(decoded.yellow_ids, det.yellow_ids)
    np.testing.assert_allclose(decoded.blue_xy, det.blue_xy, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(decoded.yellow_yaw, det.yellow_yaw, rtol=1e-6, atol=1e-7)
    assert math.isnan(decoded.yellow_yaw[1])


finite = st.floats(-6.0, 6.0, allow_nan=False, allow_infinity=False)


@settings(max_examples=60, deadline=None)
@given(
    xy=st.lists(st.tuples(finite, finite), min_size=0, max_size=12),
    ball=st.one_of(st.none(), st.tuples(finite, finite)),
    t=st.floats(0.0, 1e9, allow_nan=False),
    frame=st.integers(0, 2**32 - 1),
)
def test_round_trip_property(
    xy: list[tuple[float, float]], ball: tuple[float, float] | None, t: float, frame: int
) -> None:
    n = len(xy)
    det = Detection(
        t_capture=t,
        t_sent=t,
        ball_xy=None if ball is None else np.array(ball),
        blue_ids=np.arange(n),
        blue_xy=np.array(xy, dtype=float).reshape(n, 2),
        blue_yaw=np.linspace(-3.0, 3.0, n),
        frame_number=frame,
    )
    wire = detection_to_wrapper(det)
    once = wrapper_to_detection(wire)
    assert detection_to_wrapper(once) == wire
    assert wrapper_to_detection(wire) == once
    assert (once.ball_xy is None) == (ball is None)
    assert once.t_capture == t and once.frame_number == frame


def test_hand_built_packet_decodes_to_expected_detection() -> None:
    packet = SSL_WrapperPacket()
    frame = packet.detection
    frame.frame_number = 4242
    frame.t_capture = 100.25
    frame.t_sent = 100.26
    frame.camera_id = 1
    for conf, x, y in ((0.3, -4400.0, 2900.0), (0.9, 1500.0, -250.0)):
        ball = frame.balls.add()
        ball.confidence, ball.x, ball.y, ball.pixel_x, ball.pixel_y = conf, x, y, 10.0, 20.0
    rows = ((3, 1000.0, 2000.0, 0.5), (7, -4000.0, 125.0, None), (None, 0.0, 0.0, 0.0))
    for rid, x, y, orientation in rows:
        robot = frame.robots_blue.add()
        robot.confidence, robot.x, robot.y, robot.pixel_x, robot.pixel_y = 1.0, x, y, 0.0, 0.0
        if rid is not None:
            robot.robot_id = rid
        if orientation is not None:
            robot.orientation = orientation
    robot = frame.robots_yellow.add()
    robot.confidence, robot.robot_id, robot.x, robot.y = 0.8, 15, -1.0, 3000.0
    robot.orientation, robot.pixel_x, robot.pixel_y = -3.0, 0.0, 0.0

    det = wrapper_to_detection(packet.SerializeToString(), t_received=101.0)

    assert det.t_capture == 100.25 and det.t_sent == 100.26
    assert det.camera_id == 1 and det.frame_number == 4242 and det.t_received == 101.0
    np.testing.assert_allclose(det.ball_xy, [1.5, -0.25], rtol=1e-12)  # most confident
    np.testing.assert_array_equal(det.blue_ids, [3, 7])  # the id-less robot is dropped
    np.testing.assert_allclose(det.blue_xy, [[1.0, 2.0], [-4.0, 0.125]], rtol=1e-12)
    assert det.blue_yaw[0] == np.float32(0.5) and math.isnan(det.blue_yaw[1])
    np.testing.assert_array_equal(det.yellow_ids, [15])
    np.testing.assert_allclose(det.yellow_xy, [[-0.001, 3.0]], rtol=1e-7)
    assert det.yellow_yaw[0] == np.float32(-3.0)


def test_encoder_writes_official_fields_in_mm() -> None:
    det = Detection(
        t_capture=1.0,
        t_sent=1.01,
        ball_xy=np.array([0.5, -1.25]),
        yellow_ids=np.array([9]),
        yellow_xy=np.array([[2.0, 0.25]]),
        yellow_yaw=np.array([1.5]),
        camera_id=3,
        frame_number=11,
    )
    packet = SSL_WrapperPacket.FromString(detection_to_wrapper(det))
    frame = packet.detection
    assert not packet.HasField("geometry")
    assert (frame.camera_id, frame.frame_number, frame.t_capture) == (3, 11, 1.0)
    assert (frame.balls[0].x, frame.balls[0].y) == (500.0, -1250.0)
    assert len(frame.robots_blue) == 0
    robot = frame.robots_yellow[0]
    assert (robot.robot_id, robot.x, robot.y) == (9, 2000.0, 250.0)
    assert robot.orientation == np.float32(1.5) and robot.height == pytest.approx(125.0)


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"\xff\xff\xff\xff", "corrupt"),
        (bytes(range(40)), "corrupt"),
        (b"", "neither detection nor geometry"),
        (b"\x18\x05", "neither detection nor geometry"),  # a valid unknown field 3
        (b"\n\x02\x08\x03", "missing required fields: detection.t_capture"),
    ],
)
def test_malformed_bytes_raise_a_named_error(data: bytes, reason: str) -> None:
    with pytest.raises(VisionDecodeError, match=reason):
        wrapper_to_detection(data)


def test_geometry_only_packet_is_not_a_detection() -> None:
    with pytest.raises(VisionDecodeError, match="geometry only"):
        wrapper_to_detection(geometry_packet())


def test_non_finite_positions_are_rejected() -> None:
    packet = SSL_WrapperPacket()
    frame = packet.detection
    frame.frame_number, frame.t_capture, frame.t_sent, frame.camera_id = 0, 1.0, 1.0, 0
    ball = frame.balls.add()
    ball.confidence, ball.x, ball.y, ball.pixel_x, ball.pixel_y = 1.0, math.nan, 0.0, 0.0, 0.0
    with pytest.raises(VisionDecodeError, match="non-finite ball"):
        wrapper_to_detection(packet.SerializeToString())


def geometry_packet() -> bytes:
    """A 2015 field (9 m x 6 m, 1 m goals) as a geometry-only wrapper."""
    packet = SSL_WrapperPacket()
    field = packet.geometry.field
    field.field_length, field.field_width = 9000, 6000
    field.goal_width, field.goal_depth, field.boundary_width = 1000, 180, 700
    line = field.field_lines.add()
    line.name, line.thickness = "TopTouchLine", 10.0
    line.p1.x, line.p1.y, line.p2.x, line.p2.y = -4500.0, 3000.0, 4500.0, 3000.0
    return packet.SerializeToString()


# ----------------------------------------------------------------------------------------
# UDP
# ----------------------------------------------------------------------------------------


def drain(receiver: VisionReceiver, datagrams: int, timeout_s: float = 2.0) -> list[Detection]:
    """Poll until ``datagrams`` datagrams have arrived (or the timeout)."""
    out: list[Detection] = []
    deadline = time.monotonic() + timeout_s
    while receiver.received < datagrams and time.monotonic() < deadline:
        out.extend(receiver.poll())
        time.sleep(0.001)
    out.extend(receiver.poll())
    return out


def test_loopback_udp_counts_garbage_as_malformed() -> None:
    rng = np.random.default_rng(1)
    n = 25
    sent = [make_detection(rng, t=10.0 + k / 60.0, frame=k) for k in range(n)]
    garbage = [b"\xff\xff\xff", b"", b"not a protobuf at all \x00\xff", bytes(300)]
    with VisionReceiver("127.0.0.1", 0) as rx, VisionSender("127.0.0.1", rx.port) as tx:
        assert rx.poll() == []  # non-blocking on an empty socket
        for k, det in enumerate(sent):
            tx.send(det)
            if k % 6 == 0:
                tx.send_bytes(garbage[(k // 6) % len(garbage)])
        tx.send_bytes(geometry_packet())
        n_garbage = len(range(0, n, 6))
        got = drain(rx, n + n_garbage + 1)
        assert rx.received == n + n_garbage + 1
        assert rx.malformed == n_garbage
        assert rx.detections == n and rx.geometry_packets == 1
        assert rx.last_error is not None
        assert isinstance(rx.geometry, SSL_GeometryData)
        assert rx.geometry.field.field_length == 9000
        assert rx.clock_offset_s == min(d.t_received - d.t_sent for d in got)
        assert rx.clock_offset_s == pytest.approx(time.time() - sent[-1].t_sent, abs=5.0)
    assert len(got) == n
    for det, back in zip(sent, got, strict=True):
        assert back == wrapper_to_detection(detection_to_wrapper(det))
        assert back.t_received is not None


def test_multicast_default_group_loopback() -> None:
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("", 0))
    port = probe.getsockname()[1]
    probe.close()
    try:
        rx = VisionReceiver(port=port)  # joins 224.5.23.2
    except OSError as exc:
        pytest.skip(f"no multicast on this host: {exc}")
    with rx, VisionSender(port=port) as tx:
        assert rx.multicast
        det = make_detection(np.random.default_rng(2))
        tx.send(det)
        got = drain(rx, 1, timeout_s=1.0)
        if not got:
            pytest.skip("multicast loopback is not routed on this host")
        assert got[0] == wrapper_to_detection(detection_to_wrapper(det))


# ----------------------------------------------------------------------------------------
# Log files
# ----------------------------------------------------------------------------------------


def write_log(n: int) -> tuple[bytes, list[Detection]]:
    rng = np.random.default_rng(3)
    dets = [make_detection(rng, t=5.0 + k / 60.0, frame=k) for k in range(n)]
    buf = io.BytesIO()
    with SSLLogWriter(buf) as writer:
        writer.write(geometry_packet(), 4_000_000_000, MESSAGE_SSL_VISION_2014)
        writer.write(b"\x01\x02refbox", 4_500_000_000, MESSAGE_SSL_REFBOX_2013)
        for k, det in enumerate(dets):
            ts = 5_000_000_000 + k * 16_666_667
            if k == 1:  # a legacy record: detections decode the same
                writer.write(detection_to_wrapper(det), ts, MESSAGE_SSL_VISION_2010)
            else:
                writer.write_detection(det, ts)
        assert writer.records == n + 2
    return buf.getvalue(), dets


def test_log_file_header_and_record_layout_are_big_endian() -> None:
    data, dets = write_log(3)
    assert data[:12] == LOG_HEADER == b"SSL_LOG_FILE"
    assert data[12:16] == b"\x00\x00\x00\x01"
    ts, mtype, size = struct.unpack(">qii", data[16:32])
    assert (ts, mtype) == (4_000_000_000, 4)
    assert data[32 : 32 + size] == geometry_packet()


def test_log_file_round_trip(tmp_path: Path) -> None:
    data, dets = write_log(10)
    path = tmp_path / "vision.log"
    path.write_bytes(data)
    with SSLLogReader(path) as reader:
        records = list(reader)
    assert reader.version == 1 and reader.errors == 0 and reader.error is None
    assert len(records) == 12
    assert records[0].payload == geometry_packet()
    assert (records[1].message_type, records[1].payload) == (3, b"\x01\x02refbox")
    assert [r.message_type for r in records[2:]] == [4, 2] + [4] * 8
    assert records[3].timestamp_ns == 5_016_666_667

    with SSLLogReader(path) as reader:
        got = list(reader.detections())
    assert reader.malformed == 0
    assert [ts for ts, _ in got] == [5_000_000_000 + k * 16_666_667 for k in range(10)]
    for det, (ts, back) in zip(dets, got, strict=True):
        assert back == wrapper_to_detection(detection_to_wrapper(det))
        assert back.t_received == pytest.approx(ts * 1e-9)


@pytest.mark.parametrize("cut", [5, 15])
def test_truncated_log_stops_cleanly_with_a_counted_error(cut: int) -> None:
    data, _ = write_log(6)
    reader = SSLLogReader(io.BytesIO(data[:-cut]))  # inside the last payload / header
    records = list(reader)
    assert len(records) == 7  # geometry, refbox and 5 of the 6 detections
    assert reader.errors == 1
    assert "truncated record" in reader.error
    assert list(reader) == []  # stays at the end


def test_log_truncated_inside_a_record_header() -> None:
    data, _ = write_log(6)
    full = list(SSLLogReader(io.BytesIO(data)))
    last_start = len(data) - 16 - len(full[-1].payload)
    reader = SSLLogReader(io.BytesIO(data[: last_start + 5]))
    assert len(list(reader)) == 7 and reader.errors == 1
    assert "truncated record header" in reader.error


def test_bad_log_header_raises() -> None:
    with pytest.raises(SSLLogFormatError, match="not an SSL log file"):
        SSLLogReader(io.BytesIO(b"SSL_LOG_FILX\x00\x00\x00\x01"))
    with pytest.raises(SSLLogFormatError, match="not an SSL log file"):
        SSLLogReader(io.BytesIO(b"SSL_LOG"))
    with pytest.raises(SSLLogFormatError, match="unsupported SSL log version 2"):
        SSLLogReader(io.BytesIO(b"SSL_LOG_FILE\x00\x00\x00\x02"))


def test_log_with_corrupt_vision_payload_counts_malformed() -> None:
    buf = io.BytesIO()
    writer = SSLLogWriter(buf)
    writer.write(b"\xff\xff\xff", 1, MESSAGE_SSL_VISION_2014)
    writer.write_detection(Detection(t_capture=2.0, t_sent=2.01, ball_xy=np.zeros(2)))
    writer.close()
    reader = SSLLogReader(io.BytesIO(buf.getvalue()))
    got = list(reader.detections())
    assert reader.malformed == 1 and len(got) == 1
    assert got[0][0] == 2_010_000_000  # default timestamp: t_sent in ns
