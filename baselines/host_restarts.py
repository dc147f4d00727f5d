"""Kick-offs and penalties through the host, lock-step over loopback UDP.

:func:`referee_episode` plays a referee script (``(seconds, Command)`` pairs, each message
sent over UDP at 10 Hz as the game controller does) against the host (:mod:`host.host_loop`,
blue) on a :class:`envs.sim_server.SimServer` (``realtime=False``) and calls ``watch(frame,
truth, loop)`` every frame with the ground truth. The yellow robots, when any, get no
commands (they stand where they were put: a goalkeeper for our penalty).

``python -m baselines.host_restarts [N] [--json PATH]``: N penalties of ours (default 5; the
kicker's start drawn per seed, a yellow goalie on their goal line), our kick-off (a pass)
and one of each of their penalty and kick-off; prints goals scored, the pass and the
position checks.
"""

from __future__ import annotations

import socket
import sys
from collections.abc import Callable, Sequence

import numpy as np

LOOPBACK = "127.0.0.1"


def referee_episode(
    poses: np.ndarray, ball: Sequence[float], script: Sequence[tuple[float, object]],
    seconds: float, n_blue: int, watch: Callable | None = None, seed: int = 0,
    goalkeeper: int = 0,
) -> None:  # fmt: skip
    """The script against the host from the start ``poses`` ((n, 3), blue then yellow)
    and ``ball`` (module docstring); ``watch(frame, truth, loop)`` may return True to stop."""
    from envs.sim_config import SimConfig
    from envs.sim_server import ServerConfig, SimServer
    from host.host_loop import HostLoop
    from host.referee_script import RefereeSender, ScriptCommand, TeamDefaults, build_message
    from host.rserver import Rserver
    from host.soccer import Soccer

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((LOOPBACK, 0))
    port = s.getsockname()[1]
    s.close()
    sim = SimConfig(n_blue=n_blue, n_yellow=len(poses) - n_blue)
    server = SimServer(sim, ServerConfig(vision=(LOOPBACK, port), radio=(LOOPBACK, 0)),
                       seed=seed, realtime=False)  # fmt: skip
    rs = Rserver("blue", vision=(LOOPBACK, port), radio=(LOOPBACK, server.radio_port),
                 referee=(LOOPBACK, 0), clock=server.now)  # fmt: skip
    sender = RefereeSender(LOOPBACK, rs.referee.port)
    try:
        server.reset(np.asarray(poses, dtype=np.float64), tuple(ball))
        loop = HostLoop(rs, Soccer(), log=None)
        current, counter = None, 0
        for k in range(round(seconds * 60)):
            t = k / 60.0
            due = [c for ts, c in script if ts <= t + 1e-9]
            if due and due[-1] is not current:
                current, counter = due[-1], counter + 1
                issued = round(server.now() * 1e6)
            if current is not None and k % 6 == 0:
                us = round(server.now() * 1e6)
                blue = TeamDefaults("Blue", goalkeeper=goalkeeper)
                msg = build_message(ScriptCommand(t, current), counter, us, issued, blue=blue)
                sender.send(msg)
            server.step()
            loop.step()
            if watch is not None and watch(k, server.core.true_state(), loop):
                return
    finally:
        sender.close()
        rs.close()
        server.close()


def penalty_ours(seed: int, seconds: float = 6.0) -> dict:
    """Our penalty: ball 1 m in front of their goal (+x, blue attacks +x), a yellow goalie
    standing on its goal line, our kicker and another robot drawn in our half;
    PREPARE_PENALTY_BLUE, NORMAL_START after 2 s. Returns whether it scored, whether the
    ball stayed put before NORMAL_START and the other robot's distance behind the ball
    then."""
    from classical.field import FieldConfig
    from host.referee import Command

    f = FieldConfig()
    rng = np.random.default_rng(seed)
    ball = np.array([f.half_length_m - 1.0, 0.0])
    keeper_y = rng.uniform(-0.3, 0.3)
    poses = np.array([
        [-f.half_length_m + 0.2, 0.0, 0.0],  # blue 0: our goalie
        [rng.uniform(-2.0, 0.0), rng.uniform(-2.0, 2.0), rng.uniform(-3.0, 3.0)],  # blue 1
        [rng.uniform(-2.0, 0.0), rng.uniform(-2.0, 2.0), rng.uniform(-3.0, 3.0)],  # blue 2
        [f.half_length_m - 0.1, keeper_y, np.pi],  # yellow 0: their goalie
    ])  # fmt: skip
    start = 2.0
    out = {"seed": seed, "scored": False, "still_before_start": True, "behind_m": np.inf}

    def watch(k, truth, loop):
        b = truth.ball[0]
        if k / 60.0 < start - 1e-9:
            out["still_before_start"] &= bool(np.hypot(*(b[:2] - ball)) < 0.05)
        if abs(k / 60.0 - (start - 1 / 60.0)) < 1e-9:  # the last frame before NORMAL_START
            kicker = loop.soccer._kicker_id
            others = [r for r in range(3) if r != 0 and r != kicker]
            out["behind_m"] = float(min(ball[0] - truth.robots[0][r, 0] for r in others))
        if b[0] > f.half_length_m and abs(b[1]) < f.goal_width_m / 2:
            out["scored"] = True
            out["time_s"] = round(k / 60.0 - start, 3)
            return True
        return False

    script = [(0.0, Command.PREPARE_PENALTY_BLUE), (start, Command.NORMAL_START)]
    referee_episode(poses, ball, script, seconds, n_blue=3, watch=watch, seed=seed)
    return out


def kickoff_ours(start: float = 3.0, seconds: float = 8.0) -> dict:
    """Our kick-off: PREPARE_KICKOFF_BLUE (the formation) and NORMAL_START after ``start``
    s; whether the pass reached the receiver's point (0.15 m), and whether the kicker came
    back to the ball (0.12 m) after leaving it (0.2 m) before that (a double touch)."""
    from host.referee import Command

    poses = np.array([[-4.2, 0.0, 0.0], [-1.5, -0.5, 0.0], [-2.0, 1.5, 0.0]])
    seen = {"received": False, "double": False, "kicked_by": None, "time_s": None}

    def watch(k, truth, loop):
        s = loop.soccer
        b = truth.ball[0][:2]
        d = np.hypot(*(truth.robots[0][:, :2] - b).T)
        if s._kicked_at is not None and seen["kicked_by"] is None:
            seen["kicked_by"] = s._kicker_id
            seen["point"] = s._receive_point.copy()
            seen["away"] = False
        if seen["kicked_by"] is not None and not seen["received"]:
            kicker = seen["kicked_by"]
            seen["away"] |= bool(d[kicker] > 0.2)
            seen["double"] |= bool(seen["away"] and d[kicker] < 0.12)
            if np.hypot(*(b - seen["point"])) < 0.15:
                seen["received"] = True
                seen["time_s"] = round(k / 60.0 - start, 3)
        return seen["received"] and k / 60.0 > start + 1.0

    script = [(0.0, Command.PREPARE_KICKOFF_BLUE), (start, Command.NORMAL_START)]
    referee_episode(poses, (0.0, 0.0), script, seconds, n_blue=3, watch=watch)
    seen.pop("away", None)
    if "point" in seen:
        seen["point"] = seen["point"].tolist()
    return seen


def positions_under(command, ball, seed: int = 0, seconds: float = 4.0) -> dict:
    """Three robots of ours drawn over the whole field (robot 0 our goalie) under
    ``command`` for ``seconds``; their final true positions and the ball's."""
    from classical.field import FieldConfig

    f = FieldConfig()
    rng = np.random.default_rng(seed)
    poses = np.array([[rng.uniform(-f.half_length_m + 0.3, f.half_length_m - 0.3),
                       rng.uniform(-f.half_width_m + 0.3, f.half_width_m - 0.3),
                       rng.uniform(-3.0, 3.0)] for _ in range(3)])  # fmt: skip
    while any(np.hypot(*(p[:2] - ball)) < 0.3 for p in poses):
        poses[:, 0] += 0.35
    last = {}

    def watch(k, truth, loop):
        last["robots"] = truth.robots[0][:, :2].copy()
        last["ball"] = truth.ball[0][:2].copy()
        last["strategy"] = loop.soccer.strategy
        return False

    referee_episode(poses, ball, [(0.0, command)], seconds, n_blue=3, watch=watch, seed=seed)
    return last


def main(argv: list[str]) -> int:
    from host.referee import Command

    args = list(argv)
    out = None
    if "--json" in args:
        i = args.index("--json")
        out = args[i + 1]
        del args[i : i + 2]
    n = int(args[0]) if args else 5
    rows = [penalty_ours(k) for k in range(n)]
    for r in rows:
        print(r)
    scored = sum(r["scored"] for r in rows)
    print(f"our penalties: {scored}/{n} scored against a standing goalie")
    kickoff = kickoff_ours()
    print(f"our kick-off: pass received {kickoff['received']} ({kickoff['time_s']} s after "
          f"NORMAL_START), double touch {kickoff['double']}")  # fmt: skip
    theirs = positions_under(Command.PREPARE_PENALTY_YELLOW, np.array([-3.5, 0.0]), seconds=8.0)
    kick = positions_under(Command.PREPARE_KICKOFF_YELLOW, np.array([0.0, 0.0]))
    print(f"their penalty: goalie at x {theirs['robots'][0, 0]:.2f}, the others' x "
          f"{np.round(theirs['robots'][1:, 0], 2).tolist()} (ball x -3.5)")  # fmt: skip
    print(f"their kick-off: x {np.round(kick['robots'][:, 0], 2).tolist()}, from the centre "
          f"{np.round(np.hypot(*kick['robots'].T), 2).tolist()}")  # fmt: skip
    if out is not None:
        import json
        from pathlib import Path

        Path(out).parent.mkdir(parents=True, exist_ok=True)
        record = {
            "penalties_ours": rows, "scored": scored, "n": n, "kickoff_ours": kickoff,
            "penalty_theirs_x": theirs["robots"][:, 0].tolist(),
            "kickoff_theirs_xy": kick["robots"].tolist(),
        }  # fmt: skip
        Path(out).write_text(json.dumps(record, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
