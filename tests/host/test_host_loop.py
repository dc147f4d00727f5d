"""The host program over real UDP on 127.0.0.1 (ephemeral ports): the simulator in-process
(``realtime=False``, one server frame then one host frame, in this thread) and once as a
``dragons sim --serve`` subprocess."""

from __future__ import annotations

import math
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from envs.sim_config import SimConfig
from envs.sim_server import ServerConfig, SimServer
from envs.tasks.circle_pass import default_config, sample_start
from firmware_model.frame import FrameDecoder
from host.host_loop import HostLoop
from host.referee import Command, Strategy
from host.referee_script import RefereeSender, ScriptCommand, TeamDefaults, build_message
from host.rserver import Rserver
from host.soccer import Role, Soccer, SoccerConfig
from host.udp import free_port

LOOPBACK = "127.0.0.1"
BLUE_INFO = TeamDefaults("Blue", goalkeeper=9)  # no goalkeeper on these fields


class Field:
    """A SimServer and a host (Rserver + Soccer) wired over loopback, plus a referee."""

    def __init__(self, n_blue: int = 3, n_yellow: int = 1, seed: int = 0, config=None):
        port = free_port()
        self.server = SimServer(
            SimConfig(n_blue=n_blue, n_yellow=n_yellow),
            ServerConfig(vision=(LOOPBACK, port), radio=(LOOPBACK, 0)),
            seed=seed,
            realtime=False,
        )
        self.rserver = Rserver(
            "blue",
            vision=(LOOPBACK, port),
            radio=(LOOPBACK, self.server.radio_port),
            referee=(LOOPBACK, 0),
            clock=self.server.now,
        )
        self.sender = RefereeSender(LOOPBACK, self.rserver.referee.port)
        self.soccer = Soccer(config or SoccerConfig())
        self.loop = HostLoop(self.rserver, self.soccer, log=None)
        self.counter = 0

    def referee(self, command: Command) -> None:
        us = round(self.server.now() * 1e6)
        msg = build_message(ScriptCommand(0.0, command), self.counter, us, us, blue=BLUE_INFO)
        self.counter += 1
        self.sender.send(msg)

    def frames(self, n: int, host: bool = True) -> None:
        for _ in range(n):
            self.server.step()
            if host:
                self.loop.step()

    def truth(self):
        t = self.server.core.true_state()
        return t.robots[0], t.ball[0]

    def speeds(self) -> np.ndarray:
        robots, _ = self.truth()
        return np.hypot(robots[:, 3], robots[:, 4])

    def close(self) -> None:
        self.sender.close()
        self.rserver.close()
        self.server.close()


@pytest.fixture
def field():
    f = Field()
    yield f
    f.close()


def _decoded_speeds(frame: bytes) -> list[int]:
    decoded = FrameDecoder().decode(frame)
    assert decoded is not None
    return [c.speed for c in decoded.commands]


def test_halt_stops_every_robot(field):
    field.referee(Command.FORCE_START)
    field.frames(60)
    assert field.loop.last_strategy is Strategy.NORMAL_PLAY
    assert field.speeds()[:3].max() > 0.2  # the attacker runs for the ball
    accepted = int(field.server.radio_accepted[0])
    field.referee(Command.HALT)
    field.frames(2)
    # the first host frame after the message already sends zeros; the server took them
    assert field.loop.last_strategy is Strategy.HALT
    assert _decoded_speeds(field.rserver.radio.last_frame) == [0, 0, 0]
    assert all(c.kick_power == 0 and c.dribble == 0 for c in field.loop.last_commands)
    assert int(field.server.radio_accepted[0]) >= accepted + 1
    stopped_at = None
    for k in range(60):
        field.frames(1)
        if stopped_at is None and field.speeds().max() < 0.02:
            stopped_at = k + 3
    print(f"HALT: zero commands sent from frame 1; robots below 0.02 m/s at frame {stopped_at}")
    assert stopped_at is not None


def test_stop_keeps_robots_away_from_the_ball(field):
    poses = np.array([[0.2, 0.0, math.pi], [-0.25, 0.2, 0.0], [0.0, -0.35, 1.0], [3.0, 0.0, 0.0]])
    field.server.reset(poses, (0.0, 0.0))
    field.referee(Command.STOP)
    field.frames(150)  # settling time: 2.5 s
    for _ in range(60):
        field.frames(1)
        robots, ball = field.truth()
        d = np.hypot(robots[:3, 0] - ball[0], robots[:3, 1] - ball[1])
        assert d.min() >= 0.5, d
        assert field.speeds()[:3].max() < 1.5


def _free_kick_episode(seed: int, max_frames: int = 360) -> tuple[bool, bool]:
    """One throw-in restart: CirclePass-v0's start, a blue free kick; (success, kicked)."""
    f = Field(n_blue=2, n_yellow=0, seed=seed)
    try:
        cfg = default_config()
        rng = np.random.default_rng(seed)
        poses, ball, _, target, _ = sample_start(rng, cfg.starts, 3.0, cfg.ball_inset_m)
        f.server.reset(poses, tuple(ball))
        f.referee(Command.DIRECT_FREE_BLUE)
        kicked = False
        for _ in range(max_frames):
            f.frames(1)
            robots, b = f.truth()
            kicked |= bool(np.hypot(*(b[:2] - ball)) > 0.05)
            if np.hypot(*(b[:2] - target)) < cfg.receive_radius_m:
                return True, True
            if kicked and np.hypot(b[3], b[4]) < 0.05:
                break
        return False, kicked
    finally:
        f.close()


def test_free_kick_passes_to_the_receiver():
    results = [_free_kick_episode(seed) for seed in range(5)]
    print("free kick (success, kicked):", results)
    assert all(k for _, k in results)
    assert sum(s for s, _ in results) >= 3


def test_roles_of_a_free_kick(field):
    field.referee(Command.DIRECT_FREE_BLUE)
    field.frames(3)
    roles = sorted(field.soccer.roles.values(), key=lambda r: r.value)
    assert Role.KICKER in roles and Role.RECEIVER in roles


def test_killing_the_host_stops_the_robots(field):
    field.referee(Command.FORCE_START)
    field.frames(60)
    assert field.speeds()[:3].max() > 0.2
    field.frames(60, host=False)  # the host is gone: the watchdog stops every robot
    assert field.speeds().max() < 0.02


def test_garbage_datagrams_are_counted_and_skipped(field):
    field.frames(10)
    rng = np.random.default_rng(1)
    vision = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    good = field.loop.sent
    n = 10_000
    try:
        for k in range(n):
            data = rng.bytes(int(rng.integers(0, 200)))
            if k % 3 == 0:  # truncated real packets
                data = field.rserver.radio.last_frame[: int(rng.integers(0, 71))]
            vision.sendto(data, (LOOPBACK, field.rserver.vision.port))
            field.sender.send_bytes(data)
            if k % 200 == 199:
                field.frames(1)
    finally:
        vision.close()
    field.frames(5)
    bad = field.rserver.malformed()
    print("malformed after 10^4 garbage datagrams per port:", bad)
    v, r = field.rserver.vision, field.rserver.referee
    assert v.received >= n and r.received >= n  # none lost on loopback between frames
    assert bad["vision"] >= 0.9 * n and bad["referee"] >= 0.9 * n
    assert field.loop.sent == good + n // 200 + 5  # still sending every frame


def test_vision_dropout_keeps_robots_tracked(field):
    field.referee(Command.FORCE_START)
    field.frames(60)
    vision = field.rserver.vision
    real_poll = vision.poll
    vision.poll = lambda max_packets=None: (real_poll(max_packets), [])[1]
    try:
        field.frames(30)  # 0.5 s without vision
    finally:
        vision.poll = real_poll
    world = field.rserver.world()
    robots, _ = field.truth()
    assert len(world.robot_ids) == 4
    err = np.hypot(*(world.robots[:, :2] - robots[:, :2]).T)
    assert err.max() < 0.3, err
    assert field.loop.sent == field.loop.frames  # still commanding through the dropout


def test_host_against_dragons_sim_subprocess(tmp_path: Path):
    vport = free_port()
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[2]))
    cmd = [sys.executable, "-m", "baselines.cli", "sim", "--serve", "--vision",
           f"{LOOPBACK}:{vport}", "--radio", f"{LOOPBACK}:0", "--blue", "2", "--yellow", "0",
           "--seconds", "6"]  # fmt: skip
    rserver = None
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          env=env, cwd=tmp_path) as proc:  # fmt: skip
        try:
            rserver = Rserver("blue", vision=(LOOPBACK, vport), radio=(LOOPBACK, 1), referee=None)
            line = proc.stdout.readline()
            match = re.search(r"radio on [\d.]+:(\d+)", line)
            assert match, line
            rserver.radio.destination = (LOOPBACK, int(match.group(1)))
            loop = HostLoop(rserver, Soccer(SoccerConfig()), log=None)
            deadline = time.monotonic() + 3.0
            while rserver.world() is None and time.monotonic() < deadline:
                loop.run(1 / 60)
            first = rserver.world()
            assert first is not None
            loop.run(2.0)
            last = rserver.world()
            moved = np.hypot(*(last.robots[:, :2] - first.robots[:, :2]).T)
            print("moved under the host's commands (m):", moved, "sent", loop.sent)
            assert moved.max() > 0.1
            assert loop.sent > 60
        finally:
            if rserver is not None:
                rserver.close()
            proc.terminate()
            proc.wait(timeout=10)
