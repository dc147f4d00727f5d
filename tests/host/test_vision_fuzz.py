"""Fuzz the host's SSL-Vision inputs (issue 12): 10^5 random and mutated datagrams through
the UDP receiver and the tracker, 10^3 mutated log files through the log reader. No
exception escapes, memory stays bounded, every datagram is accounted for."""

from __future__ import annotations

import gzip
import io
import math
import resource
import time

import numpy as np

from host.proto import SSL_WrapperPacket
from host.ssl_log import (
    SSLLogFormatError,
    SSLLogReader,
    SSLLogWriter,
)
from host.tracker import Tracker
from host.vision_io import (
    VisionReceiver,
    VisionSender,
    detection_to_wrapper,
)
from host.world_state import Detection

N_DATAGRAMS = 100_000
N_LOGS = 1_000
SPECIAL = (math.nan, math.inf, -math.inf, 1e300, -1e300, 1e15, -1.0, 0.0, 2.0, 3.5e38)
FLOAT_FIELDS = (
    ("t_capture",),
    ("t_sent",),
    ("balls", "x"),
    ("balls", "y"),
    ("balls", "confidence"),
    ("robots_blue", "x"),
    ("robots_blue", "orientation"),
    ("robots_blue", "confidence"),
    ("robots_yellow", "y"),
    ("robots_yellow", "height"),
)


def scene(rng: np.random.Generator, k: int) -> Detection:
    t = 50.0 + k / 60.0
    n = int(rng.integers(0, 7))
    return Detection(
        t_capture=t,
        t_sent=t + 0.003,
        ball_xy=rng.uniform(-4.0, 4.0, 2) if rng.random() < 0.9 else None,
        blue_ids=np.arange(n),
        blue_xy=rng.uniform(-4.0, 4.0, (n, 2)),
        blue_yaw=rng.uniform(-3.0, 3.0, n),
        yellow_ids=np.array([1, 2]),
        yellow_xy=rng.uniform(-4.0, 4.0, (2, 2)),
        yellow_yaw=rng.uniform(-3.0, 3.0, 2),
        camera_id=int(rng.integers(0, 4)),
        frame_number=k,
    )


def mutate(rng: np.random.Generator, data: bytes) -> bytes:
    """One of: random bytes, bit flips, byte overwrites, truncation, a special float in a
    field, or the packet unchanged."""
    choice = int(rng.integers(0, 6))
    if choice == 0:
        return rng.bytes(int(rng.integers(0, 300)))
    buf = bytearray(data)
    if choice == 1 and buf:
        for j in rng.integers(0, 8 * len(buf), int(rng.integers(1, 6))).tolist():
            buf[j >> 3] ^= 0x80 >> (j & 7)
        return bytes(buf)
    if choice == 2 and buf:
        for j in rng.integers(0, len(buf), int(rng.integers(1, 4))).tolist():
            buf[j] = int(rng.integers(0, 256))
        return bytes(buf)
    if choice == 3:
        return bytes(buf[: int(rng.integers(0, len(buf) + 1))])
    if choice == 4:
        p = SSL_WrapperPacket.FromString(data)
        path = FLOAT_FIELDS[int(rng.integers(0, len(FLOAT_FIELDS)))]
        obj = p.detection
        if len(path) == 2:
            items = getattr(obj, path[0])
            if not len(items):
                return data
            obj = items[int(rng.integers(0, len(items)))]
        setattr(obj, path[-1], SPECIAL[int(rng.integers(0, len(SPECIAL)))])
        return p.SerializeToString()
    return data


def max_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def test_fuzz_datagrams_through_receiver_and_tracker() -> None:
    rng = np.random.default_rng(12)
    base = [detection_to_wrapper(scene(rng, k)) for k in range(500)]
    tracker = Tracker()
    rss0 = max_rss_mb()
    applied = 0
    with (
        VisionReceiver("127.0.0.1", 0, recv_buffer_bytes=1 << 22) as rx,
        VisionSender("127.0.0.1", rx.port) as tx,
    ):
        sent = 0
        while sent < N_DATAGRAMS:
            batch = min(200, N_DATAGRAMS - sent)
            for _ in range(batch):
                tx.send_bytes(mutate(rng, base[sent % len(base)]))
                sent += 1
            deadline = time.monotonic() + 2.0
            while rx.received < sent and time.monotonic() < deadline:
                for det in rx.poll():
                    applied += tracker.update(det)
                    world = tracker.world_arrays(det.t_capture)
                    assert np.isfinite(world.robots).all() and np.isfinite(world.ball).all()
        assert rx.received == N_DATAGRAMS  # loopback drops nothing at this pace
        assert rx.malformed == sum(rx.rejected.values())
        assert rx.detections + rx.malformed + rx.geometry_packets >= rx.received
        assert rx.malformed > N_DATAGRAMS // 3 and rx.detections > N_DATAGRAMS // 4
        assert rx.rejected["time"] > 0 and rx.rejected["robot"] > 0 and rx.rejected["ball"] > 0
    assert applied > 0
    assert max_rss_mb() - rss0 < 100.0


def _log(rng: np.random.Generator, n: int) -> bytes:
    buf = io.BytesIO()
    with SSLLogWriter(buf) as w:
        for k in range(n):
            w.write_detection(scene(rng, k))
    return buf.getvalue()


def test_fuzz_log_files() -> None:
    rng = np.random.default_rng(13)
    logs = [_log(rng, 30) for _ in range(10)]
    rss0 = max_rss_mb()
    refused = stopped = read = 0
    for i in range(N_LOGS):
        data = bytearray(logs[i % len(logs)])
        if i % 2:
            data = bytearray(gzip.compress(bytes(data)))
        for j in rng.integers(0, len(data), int(rng.integers(1, 6))).tolist():
            data[j] = int(rng.integers(0, 256))
        if rng.random() < 0.3:
            data = data[: int(rng.integers(0, len(data) + 1))]
        if rng.random() < 0.2 and len(data) > 32:  # a size field of 2^31 - 1
            data[28:32] = b"\x7f\xff\xff\xff"
        try:
            reader = SSLLogReader(io.BytesIO(bytes(data)))
        except SSLLogFormatError:
            refused += 1
            continue
        dets = list(reader.detections())
        read += len(dets)
        assert reader.malformed == sum(reader.rejected.values())
        assert reader.errors in (0, 1) and (reader.errors == 1) == (reader.error is not None)
        stopped += reader.errors
    assert refused > 0 and stopped > 0 and read > 0
    assert max_rss_mb() - rss0 < 100.0
