"""The View module without a browser: the host's snapshot datagram, the control port, the
view's state from the host and from a recorded log, its operator commands, and the
simulator's truth, pause and step (real UDP on 127.0.0.1, real protobuf)."""

from __future__ import annotations

import asyncio
import base64
import json
import os
import socket
import time

import numpy as np
import pytest

from envs.sim_config import SimConfig
from envs.sim_server import ServerConfig, SimServer
from firmware_model.frame import FrameDecoder
from host.host_loop import HostLoop
from host.proto.ssl_simulation_control_pb2 import SimulatorCommand, SimulatorResponse
from host.referee import Strategy
from host.rserver import Rserver
from host.soccer import Soccer
from host.ssl_log import SSLLogWriter
from host.udp import free_port
from host.view_link import ViewLink, decode_snapshot, encode_snapshot, parse_control
from host.view_server import LogReplay, ViewServer, decode_commands
from host.world_state import Detection

LOOPBACK = "127.0.0.1"


class Rig:
    """An in-process SimServer (truth and sim-control ports), a host with a ViewLink and
    a ViewServer listening to both, over loopback."""

    def __init__(self) -> None:
        vport, view_port, truth_port = free_port(), free_port(), free_port()
        self.server = SimServer(
            SimConfig(n_blue=3, n_yellow=1),
            ServerConfig(vision=(LOOPBACK, vport), radio=(LOOPBACK, 0),
                         sim_control=(LOOPBACK, 0), truth=(LOOPBACK, truth_port)),
            realtime=False,
        )  # fmt: skip
        self.rserver = Rserver("blue", vision=(LOOPBACK, vport),
                               radio=(LOOPBACK, self.server.radio_port),
                               referee=(LOOPBACK, 0), clock=self.server.now)  # fmt: skip
        self.link = ViewLink((LOOPBACK, view_port), (LOOPBACK, 0))
        self.loop = HostLoop(self.rserver, Soccer(), log=None, view=self.link)
        self.view = ViewServer(
            host=(LOOPBACK, view_port), truth=(LOOPBACK, truth_port),
            referee=(LOOPBACK, self.rserver.referee.port),
            control=(LOOPBACK, self.link.control_port),
            sim_control=(LOOPBACK, self.server.protocol.ports["sim_control"]),
        )  # fmt: skip

    def frames(self, n: int) -> None:
        for _ in range(n):
            self.server.step()
            self.loop.step()
            self.view.poll()

    def close(self) -> None:
        self.view.close()
        self.link.close()
        self.rserver.close()
        self.server.close()


@pytest.fixture
def rig():
    r = Rig()
    yield r
    r.close()


def test_snapshot_round_trip_holds_the_hosts_frame(rig):
    rig.frames(30)
    world = rig.rserver.world()
    snap = decode_snapshot(encode_snapshot(rig.loop, world, rig.link))
    robots = np.array([r[2:8] for r in snap["robots"]])
    np.testing.assert_allclose(robots, world.robots, rtol=1e-6, atol=1e-5)
    ids = np.column_stack((world.robot_team, world.robot_ids)).tolist()
    assert [r[:2] for r in snap["robots"]] == ids
    assert snap["frame"] == rig.rserver.radio.last_frame
    assert set(snap["roles"]) == {"0", "1", "2"}
    assert snap["skills"] == {"free_kick": "circle_pass", "attack": "dynamic_kick"}
    assert len(snap["ms"]) == 5 and snap["ms"][0] > 0
    for rid, pts in snap["paths"].items():  # each path starts at its robot
        row = int(np.flatnonzero((world.robot_team == 0) & (world.robot_ids == rid))[0])
        assert np.hypot(*(np.array(pts[0]) - world.robots[row, :2])) < 1e-4
    with pytest.raises(ValueError, match="magic"):
        decode_snapshot(b"XXXX" + encode_snapshot(rig.loop, world)[4:])
    with pytest.raises(ValueError, match="header says"):
        decode_snapshot(encode_snapshot(rig.loop, world)[:-1])


def test_commands_decode_with_the_robots_codec(rig):
    rig.frames(30)
    decoded = FrameDecoder().decode(rig.rserver.radio.last_frame)
    rows = decode_commands(rig.rserver.radio.last_frame)
    assert [r[0] for r in rows] == [c.robot_id for c in decoded.commands] == [0, 1, 2]
    for r, c in zip(rows, rig.loop.last_commands, strict=True):
        assert r[1] == pytest.approx(c.speed / 1000) and r[4] == c.kick_power
    assert decode_commands(b"\0" * 71) == []


def test_control_datagrams_are_validated_and_counted():
    roles = Soccer().skill_choices()
    assert parse_control(b'{"skill": {"role": "attack", "name": "circle_pass"}}', roles) == (
        "attack", "circle_pass")  # fmt: skip
    for bad, why in ((b"\xff", "JSON"), (b"[1]", "expected"),
                     (b'{"skill": {"role": "goalie", "name": "dynamic_kick"}}', "unknown role"),
                     (b'{"skill": {"role": "attack", "name": "policy"}}', "cannot play"),
                     (b'{"skill": {"role": "attack", "name": "x", "y": 1}}',
                      "expected")):  # fmt: skip
        with pytest.raises(ValueError, match=why):
            parse_control(bad, roles)


def test_view_state_and_operator_commands_reach_host_and_sim(rig):
    rig.frames(20)
    st = rig.view.state()
    assert st["host"]["n"] == rig.loop.frames and st["truth"]["frame"] == rig.server.frames
    assert st["geometry"]["field_length"] == 9000 and st["geometry"]["lines"]
    assert st["choices"]["attack"]
    truth = rig.server.core.true_state().robots[0]
    drawn = np.array([r[2:4] for r in st["host"]["robots"]])
    assert np.hypot(*(drawn - truth[:, :2]).T).max() < 0.1
    assert set(st["truth"]["radio"]) == {"sent", "lost", "corrected", "rejected"}
    assert st["truth"]["radio"]["sent"] > 0
    json.dumps(st)  # what the page gets is JSON

    assert rig.view.command('{"op": "skill", "role": "attack", "name": "circle_pass"}') is None
    assert rig.view.command('{"op": "referee", "command": "HALT"}') is None
    rig.frames(7)  # the host reads its control port every 6 frames
    assert rig.loop.soccer.skill_names["attack"] == "circle_pass" and rig.link.accepted == 1
    assert rig.loop.last_strategy is Strategy.HALT
    assert rig.view.state()["host"]["ref"][0] == "HALT"

    assert rig.view.command('{"op": "place", "ball": [1.0, -0.5]}') is None
    assert rig.view.command('{"op": "place", "robot": ["yellow", 0, -2.0, 1.0, 0.5]}') is None
    rig.frames(2)
    t = rig.server.core.true_state()
    assert np.allclose(t.ball[0, :2], [1.0, -0.5], atol=0.02)
    assert np.allclose(t.robots[0, 3, :2], [-2.0, 1.0], atol=0.02)

    for bad in ('{"op": "referee", "command": "GOAL"}', '{"op": "warp"}', "nope",
                '{"op": "sim", "speed": 3}', '{"op": "place", "ball": [1e999, 0]}',
                '{"op": "replay", "play": true}'):  # fmt: skip
        assert rig.view.command(bad) is not None
    assert rig.view.counters["commands_rejected"] == 6


def test_bad_datagrams_to_the_view_are_counted_and_skipped(rig):
    rig.frames(3)
    good = rig.view.state()
    send = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        bad_truth = [b"nope", b"[]", json.dumps({"k": "truth", "t": 1, "frame": 2}).encode(),
                     json.dumps({**good["truth"], "ball": [0, 0, "x", 0, 0]}).encode()]  # fmt: skip
        for data in bad_truth:
            send.sendto(data, (LOOPBACK, rig.view.ports["truth"]))
        bad_host = [b"", b"DVW1" + b"\0" * 40, b'{"k": "geometry"}', b"{[",
                    json.dumps({**good["geometry"], "field_length": -1}).encode()]  # fmt: skip
        for data in bad_host:
            send.sendto(data, (LOOPBACK, rig.view.ports["host"]))
        time.sleep(0.05)
        rig.view.poll()
    finally:
        send.close()
    c = rig.view.counters
    assert c["truth_rejected"] == len(bad_truth) and c["host_rejected"] == len(bad_host)
    st = rig.view.state()
    assert st["truth"] == good["truth"] and st["geometry"] == good["geometry"]


def test_view_of_ssl_vision_alone_tracks_the_simulator():
    vport = free_port()
    server = SimServer(SimConfig(n_blue=2, n_yellow=2),
                       ServerConfig(vision=(LOOPBACK, vport), radio=(LOOPBACK, 0)),
                       realtime=False, clock=time.time)  # fmt: skip
    view = ViewServer(vision=(LOOPBACK, vport))
    try:
        server.teleport(ball=(1.0, 0.5), ball_vel=(1.0, 0.0))
        for _ in range(30):
            server.step()
            view.poll()
        st = view.state()
        truth = server.core.true_state()
        robots = {(r[0], r[1]): r[2:4] for r in st["vision"]["robots"]}
        assert len(robots) == 4
        for row, (t, i) in enumerate(zip(server.core.robot_team, server.core.robot_ids,
                                         strict=True)):  # fmt: skip
            assert np.hypot(*(np.array(robots[(int(t), int(i))]) - truth.robots[0, row, :2])) < 0.05
        assert st["geometry"]["lines"] and not st["geometry"].get("default")
    finally:
        view.close()
        server.close()


def test_simulator_pause_step_and_run_by_simulation_speed(rig):
    rig.frames(5)
    ask = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ask.settimeout(1.0)
    port = rig.server.protocol.ports["sim_control"]

    def speed(v: float) -> None:
        cmd = SimulatorCommand()
        cmd.control.simulation_speed = v
        ask.sendto(cmd.SerializeToString(), (LOOPBACK, port))

    try:
        speed(-1)  # a step while running is refused
        rig.frames(1)
        response = SimulatorResponse.FromString(ask.recv(4096))
        assert [e.code for e in response.errors] == ["SIMULATION_SPEED"]
        speed(0)
        rig.frames(1)
        n, t = rig.server.frames, float(rig.server.core.t[0])
        rig.frames(10)
        assert rig.server.frames == n and float(rig.server.core.t[0]) == t
        assert rig.view.state()["truth"]["paused"] is True  # truth keeps coming
        speed(-3)
        rig.frames(10)
        assert rig.server.frames == n + 3
        speed(1)
        rig.frames(10)
        assert rig.server.frames >= n + 12 and not rig.server.paused
    finally:
        ask.close()


def _log(path, frames: int = 120, geometry: bool = False) -> None:
    """A log of a blue robot 0 crossing the field at 1 m/s, yellow 3 standing, 60 Hz (and
    the simulator's geometry packet half a second in)."""
    with SSLLogWriter(path) as w:
        for k in range(frames):
            if geometry and k == 30:
                from envs.sim_server import geometry_packet

                w.write(geometry_packet(SimConfig()), timestamp_ns=round((100.0 + k / 60) * 1e9))
            t = 100.0 + k / 60
            det = Detection(t_capture=t, t_sent=t, ball_xy=np.array([0.5, 0.0]),
                            blue_ids=np.array([0]), blue_xy=np.array([[-2.0 + k / 60, 1.0]]),
                            blue_yaw=np.array([0.0]), yellow_ids=np.array([3]),
                            yellow_xy=np.array([[2.0, -1.0]]), yellow_yaw=np.array([3.0]),
                            frame_number=k)  # fmt: skip
            w.write_detection(det, timestamp_ns=round(t * 1e9))


def test_view_of_a_recorded_log_plays_seeks_and_changes_speed(tmp_path):
    path = tmp_path / "game.log"
    _log(path, geometry=True)
    replay = LogReplay(path)
    assert replay.geometry is None  # not yet at 0 s
    assert replay.duration == pytest.approx(119 / 60)
    for _ in range(60):
        replay.advance(1 / 60)
    w = replay.world()
    assert w.robots[0, 0] == pytest.approx(-1.0, abs=0.05) and w.robots[0, 3] > 0.8
    replay.seek(0.5)
    assert replay.world().robots[0, 0] == pytest.approx(-1.5, abs=0.05)

    view = ViewServer(log=path)
    try:
        assert view.command('{"op": "replay", "seek": 1.0, "speed": 2, "play": false}') is None
        view.poll(0.5)
        st = view.state()
        assert st["replay"]["t"] == pytest.approx(1.0) and not st["replay"]["playing"]
        robots = {(r[0], r[1]): r[2:4] for r in st["vision"]["robots"]}
        assert robots[(0, 0)][0] == pytest.approx(-1.0, abs=0.05)
        assert st["geometry"]["lines"] and st["geometry"]["field_width"] == 6000  # the log's
        assert robots[(1, 3)] == pytest.approx([2.0, -1.0], abs=0.01)
        view.command('{"op": "replay", "play": true}')
        view.poll(0.25)  # at speed 2: half a second of the log
        assert view.state()["replay"]["t"] == pytest.approx(1.5)
        assert view.command('{"op": "replay", "speed": 50}') is not None
    finally:
        view.close()


def test_a_view_that_is_absent_or_full_never_holds_the_host_up():
    """No one listens on the view's port, or the view's socket buffer is full: every
    snapshot leaves the host's socket at once (UDP: the system drops what no one takes),
    nothing raises, nothing waits."""
    full = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    full.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1024)
    full.bind((LOOPBACK, 0))
    link = ViewLink((LOOPBACK, free_port()))
    link2 = ViewLink(full.getsockname())
    try:
        for _ in range(200):
            link._send(b"x" * 1300)
            link2._send(b"x" * 1300)
        assert link.sent + link.dropped == 200 and link2.sent + link2.dropped == 200
        got = 0
        full.setblocking(False)
        try:
            while True:
                full.recv(2048)
                got += 1
        except BlockingIOError:
            pass
        assert got < 200  # the full view lost frames; the host did not wait for it
    finally:
        full.close()
        link.close()
        link2.close()


@pytest.mark.parametrize(
    "argv, shown",
    [
        (["view"], "dragons view: error: give a source: --host, --sim, --truth or --log"),
        (["view", "--log", "/nope/game.log"], "dragons view: error:"),
        (["view", "--host", "127.0.0.1:99999"], "--host"),
        (["view", "--host", "127.0.0.1:0", "--port", "70000"], "--port: 70000"),
        (["host", "--team", "blue", "--control", "127.0.0.1:0", "--no-referee",
          "--vision", "127.0.0.1:0", "--seconds", "0.01"], "--control needs --view"),
    ],
)  # fmt: skip
def test_bad_view_arguments_are_one_line(argv, shown, capsys):
    from baselines.cli import main

    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and shown in err[0], err


def test_view_of_a_log_file_that_is_not_one(tmp_path, capsys):
    from baselines.cli import main

    bad = tmp_path / "bad.log"
    bad.write_bytes(b"not a log")
    assert main(["view", "--log", str(bad)]) == 2
    assert "not an SSL log file" in capsys.readouterr().err


def test_a_page_that_does_not_read_gets_frames_dropped_never_queued(tmp_path):
    """A page that stops reading: once its connection's kernel buffers are full, every
    frame for it is dropped (counted) and the view's buffer for it never holds more than
    the one frame it was writing; the view's ticks go on."""
    path = tmp_path / "game.log"
    _log(path)

    async def go():
        view = ViewServer(log=path, http=(LOOPBACK, 0))
        serving = asyncio.create_task(view.serve(2.5))
        while view.port is None:
            await asyncio.sleep(0.01)
        loop = asyncio.get_running_loop()
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
        sock.setblocking(False)
        await loop.sock_connect(sock, (LOOPBACK, view.port))
        await loop.sock_sendall(sock, (
            f"GET /ws HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {base64.b64encode(os.urandom(16)).decode()}\r\n"
            "Sec-WebSocket-Version: 13\r\n\r\n").encode())  # fmt: skip
        while not view.clients:
            await asyncio.sleep(0.01)
        (ws,) = view.clients
        ws.writer.get_extra_info("socket").setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4096)
        biggest, ticks0 = 0, view.counters["ticks"]
        size = len(json.dumps(view.state(), separators=(",", ":"))) + 16
        while view.counters["ws_dropped"] < 30 and not serving.done():
            await asyncio.sleep(1 / 60)
            biggest = max(biggest, ws.writer.transport.get_write_buffer_size())
        counters = dict(view.counters)
        sock.close()
        await serving
        return counters, biggest, size, view.counters["ticks"] - ticks0

    counters, biggest, size, ticks = asyncio.run(go())
    print("slow page:", counters, "largest buffer", biggest, "message", size, "ticks", ticks)
    assert counters["ws_dropped"] >= 30
    assert biggest <= 2 * size  # the frame being written, never a queue of them
    assert ticks >= 100  # 60 Hz ticks went on (2.5 s served)
