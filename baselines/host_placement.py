"""Ball placement through the host, lock-step over loopback UDP.

``python -m baselines.host_placement [N] [SEED] [--json PATH]``: for each of N seeds (default
10 from 0) a start drawn on the field (three blue robots, the ball, a designated position
1-3 m from it), played twice on a :class:`envs.sim_server.SimServer` (``realtime=False``,
loopback UDP, the host's :mod:`host.host_loop` with the referee's message over UDP):

* ``BALL_PLACEMENT_BLUE`` (ours): placed when the true ball lies within the rules' 0.15 m of
  the designated position, nearly still (< 0.05 m/s), with every robot of ours at least
  0.05 m from it, within ``max_s`` (the rules give 30 s);
* ``BALL_PLACEMENT_YELLOW`` (theirs): the ball is carried to the designated position at
  0.5 m/s by teleports (the other team's placer, not simulated), and every robot of ours
  must keep 0.5 m from the segment ball -> designated position, and under 1.5 m/s, from
  ``grace_s`` after the command on (the time to leave a corridor it stood in).

Prints each start and the totals; ``--json`` writes them.
"""

from __future__ import annotations

import socket
import sys
from dataclasses import dataclass

import numpy as np

LOOPBACK = "127.0.0.1"


@dataclass
class PlacementResult:
    placed: bool
    time_s: float | None
    ball_error_m: float
    min_line_m: float  # theirs: our robots' smallest distance to the segment after the grace
    max_speed_m_s: float  # theirs: our robots' largest speed after the grace


def draw_start(seed: int, n_blue: int = 3) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robot poses (n, 3), ball (2,) and designated position (2,) of one start: the ball
    anywhere 0.5 m inside the field, the position 1-3 m from it (inside too), the robots
    anywhere 0.3 m inside the field and 0.3 m from the ball and each other."""
    from classical.field import FieldConfig

    f = FieldConfig()
    rng = np.random.default_rng(seed)
    hl, hw = f.half_length_m, f.half_width_m
    ball = rng.uniform([-hl + 0.5, -hw + 0.5], [hl - 0.5, hw - 0.5])
    while True:
        a, d = rng.uniform(-np.pi, np.pi), rng.uniform(1.0, 3.0)
        dest = ball + d * np.array([np.cos(a), np.sin(a)])
        if abs(dest[0]) < hl - 0.5 and abs(dest[1]) < hw - 0.5:
            break
    poses: list[np.ndarray] = []
    while len(poses) < n_blue:
        p = rng.uniform([-hl + 0.3, -hw + 0.3], [hl - 0.3, hw - 0.3])
        if np.hypot(*(p - ball)) < 0.3 or any(np.hypot(*(p - q[:2])) < 0.3 for q in poses):
            continue
        poses.append(np.array([p[0], p[1], rng.uniform(-np.pi, np.pi)]))
    return np.array(poses), ball, dest


def placement_episode(
    seed: int, ours: bool = True, max_s: float = 15.0, grace_s: float = 2.0,
    start: tuple | None = None, carry_speed_m_s: float = 0.5,
) -> PlacementResult:  # fmt: skip
    """One placement through the host (module docstring)."""
    from envs.sim_config import SimConfig
    from envs.sim_server import ServerConfig, SimServer
    from host.host_loop import HostLoop
    from host.referee import Command
    from host.referee_script import RefereeSender, ScriptCommand, TeamDefaults, build_message
    from host.rserver import Rserver
    from host.soccer import Soccer, segment_distance

    poses, ball, dest = draw_start(seed) if start is None else start
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((LOOPBACK, 0))
    port = s.getsockname()[1]
    s.close()
    sim = SimConfig(n_blue=len(poses), n_yellow=0)
    server = SimServer(sim, ServerConfig(vision=(LOOPBACK, port), radio=(LOOPBACK, 0)),
                       seed=seed, realtime=False)  # fmt: skip
    rs = Rserver("blue", vision=(LOOPBACK, port), radio=(LOOPBACK, server.radio_port),
                 referee=(LOOPBACK, 0), clock=server.now)  # fmt: skip
    sender = RefereeSender(LOOPBACK, rs.referee.port)
    command = Command.BALL_PLACEMENT_BLUE if ours else Command.BALL_PLACEMENT_YELLOW
    try:
        server.reset(poses, tuple(ball))
        loop = HostLoop(rs, Soccer(), log=None)
        frames = round(max_s * 60)
        grace = round(grace_s * 60)
        msg = ScriptCommand(0.0, command, (1000.0 * dest[0], 1000.0 * dest[1]))
        min_line, max_speed = np.inf, 0.0
        carried = np.asarray(ball, dtype=np.float64).copy()
        for k in range(frames):
            if k % 6 == 0:  # the game controller's 10 Hz
                us = round(server.now() * 1e6)
                sender.send(build_message(msg, 1, us, us, blue=TeamDefaults("Blue", goalkeeper=9)))
            if not ours:  # their placer: the ball carried along the segment at a steady speed
                step = dest - carried
                n = float(np.hypot(*step))
                if n > 1e-9:
                    carried = carried + step * min(1.0, carry_speed_m_s / 60.0 / n)
                    server.teleport(ball=(float(carried[0]), float(carried[1])))
            server.step()
            loop.step()
            truth = server.core.true_state()
            b = truth.ball[0]
            robots = truth.robots[0]
            err = float(np.hypot(*(b[:2] - dest)))
            if ours:
                near = float(np.min(np.hypot(*(robots[:, :2] - b[:2]).T)))
                if err < 0.15 and np.hypot(b[3], b[4]) < 0.05 and near >= 0.05:
                    return PlacementResult(True, (k + 1) / 60.0, err, np.nan, np.nan)
            elif k >= grace:
                d = min(segment_distance(r[:2], b[:2], dest) for r in robots)
                min_line = min(min_line, d)
                max_speed = max(max_speed, float(np.max(np.hypot(robots[:, 3], robots[:, 4]))))
        b = server.core.true_state().ball[0]
        err = float(np.hypot(*(b[:2] - dest)))
        if ours:
            return PlacementResult(False, None, err, np.nan, np.nan)
        return PlacementResult(True, None, err, float(min_line), float(max_speed))
    finally:
        sender.close()
        rs.close()
        server.close()


def main(argv: list[str]) -> int:
    args = list(argv)
    out = None
    if "--json" in args:
        i = args.index("--json")
        out = args[i + 1]
        del args[i : i + 2]
    n = int(args[0]) if args else 10
    seed = int(args[1]) if len(args) > 1 else 0
    rows = []
    for k in range(n):
        o = placement_episode(seed + k, ours=True)
        t = placement_episode(seed + k, ours=False)
        rows.append({"seed": seed + k, "ours_placed": o.placed, "ours_time_s": o.time_s,
                     "ours_ball_error_m": round(o.ball_error_m, 4),
                     "theirs_min_line_m": round(t.min_line_m, 3),
                     "theirs_max_speed_m_s": round(t.max_speed_m_s, 3)})  # fmt: skip
        print(rows[-1])
    placed = sum(r["ours_placed"] for r in rows)
    times = [r["ours_time_s"] for r in rows if r["ours_time_s"] is not None]
    line = min(r["theirs_min_line_m"] for r in rows)
    speed = max(r["theirs_max_speed_m_s"] for r in rows)
    print(f"ours: {placed}/{n} placed within 0.15 m (median {np.median(times) if times else 0:.1f}"
          f" s); theirs: our robots' closest to the segment {line:.2f} m (>= 0.5), fastest "
          f"{speed:.2f} m/s (< 1.5)")  # fmt: skip
    if out is not None:
        import json
        from pathlib import Path

        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps({"n": n, "seed": seed, "ours_placed": placed,
                                         "theirs_min_line_m": line, "theirs_max_speed_m_s": speed,
                                         "per_start": rows}, indent=2) + "\n")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
