"""Throw-in free kicks through the wire formats alone, against the in-process env, from the
same starts.

``python -m baselines.host_freekick [N] [SEED] [--policy EXPORT_DIR] [--processes]
[--json PATH]``: for
each of N seeds (default 20 from 0) the in-process ``RoboDragons/CirclePass-v0`` episode (the
``circle_pass`` prior with a zero residual, or with ``--policy`` the exported residual run
by :mod:`host.policy_runtime`), then the same start (robot poses, ball, receiver point read
from that env after its reset) on a :class:`envs.sim_server.SimServer` (``realtime=False``,
loopback UDP) with the host (:mod:`host.host_loop`, the same policy on the kicker) playing a
blue free kick from a referee message; success as CirclePass-v0 counts it (the ball within
``receive_radius_m`` of the receiver's point, within the 6 s horizon). Prints both rates
and on how many starts the two agree; ``--json`` writes them with every start's outcome.

``--processes``: the host side as two processes on 127.0.0.1 instead
(:func:`two_process_episodes`): one ``dragons sim --serve`` (real time, 2 blue, 0 yellow)
and one ``dragons host``; each start is teleported by ``SimulatorCommand`` under HALT, then
a DIRECT_FREE_BLUE referee message starts the kick, and success is judged from the
SSL-Vision packets alone (this process relays them to the host's vision port).
"""

from __future__ import annotations

import socket
import sys
from dataclasses import dataclass

import numpy as np

from host.udp import free_port

LOOPBACK = "127.0.0.1"


def hidden_latency_s() -> float:
    """The simulator's vision latency that its packets' stamps do not show (its vision
    model's transport delay: ``t_sent`` is ``t_capture`` plus the processing delay, the
    packet leaves that much later), which the host adds to its tracker's prediction
    (``dragons host --vision-latency-ms``): the host then predicts its world to the time the
    env's tracker does, the simulated present."""
    from envs.sim_config import SimConfig

    return float(SimConfig().vision.transport_delay_s)


@dataclass(frozen=True)
class Perturbation:
    """Real-time effects put into the lock-step loop (:func:`host_episode`), to find which
    of them the two-process run's results come from (:func:`perturbation_table`).

    Attributes:
        vision_extra_ms: added to the vision model's transport delay (45 ms in all).
        predict_ms: the host's world predicted this much further than its clock (a host
            frame that runs this long after the simulator's frame began).
        predict_jitter_ms: plus a uniform draw in ``[0, predict_jitter_ms)`` each frame
            (a host frame's phase against the simulator's).
        late_p: each frame, the probability that the host's frame reaches the simulator
            only after its next frame began: that simulator frame takes no command (the
            firmware keeps the last one) and the next takes the newer of two (the late one
            dropped), as a host frame near the simulator's frame boundary does.
        judge_every: the pass judged every this many frames only (1: every frame, as
            the env does; 6: the two-process check's first judge, which looked at the
            latest ball once every 0.1 s).
        timing_log: a directory for both sides' timing logs (``sim.log``, ``host.log``).
    """

    vision_extra_ms: float = 0.0
    predict_ms: float = 0.0
    predict_jitter_ms: float = 0.0
    late_p: float = 0.0
    judge_every: int = 1
    timing_log: str | None = None

    def label(self) -> str:
        parts = [f"{k} {v:g}" for k, v in self.__dict__.items()
                 if k != "timing_log" and v and not (k == "judge_every" and v == 1)]  # fmt: skip
        return ", ".join(parts) or "none"


def host_episode(
    seed: int, max_frames: int = 360, start: tuple | None = None, policy=None,
    perturb: Perturbation | None = None,
) -> tuple[bool, bool]:  # fmt: skip
    """One free kick through the host: (received, kicked). ``start``: ``(poses (n, 3),
    ball (2,), target (2,))`` (default: drawn from CirclePass-v0's start ranges with
    ``seed``); ``policy``: an exported residual for the kicker (default: classical);
    ``perturb``: real-time effects to put in (:class:`Perturbation`; default none)."""
    from envs.sim_config import SimConfig
    from envs.sim_server import ServerConfig, SimServer
    from envs.tasks.circle_pass import default_config, sample_start
    from host.host_loop import HostLoop
    from host.referee import Command
    from host.referee_script import RefereeSender, ScriptCommand, TeamDefaults, build_message
    from host.rserver import Rserver
    from host.soccer import Soccer

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((LOOPBACK, 0))
    port = s.getsockname()[1]
    s.close()
    pt = perturb or Perturbation()
    sim = SimConfig(n_blue=2, n_yellow=0)
    if pt.vision_extra_ms:
        from dataclasses import replace

        delay = sim.vision.transport_delay_s + 1e-3 * pt.vision_extra_ms
        sim = replace(sim, vision=replace(sim.vision, transport_delay_s=delay))
    logs = (None, None)
    if pt.timing_log is not None:
        from pathlib import Path

        Path(pt.timing_log).mkdir(parents=True, exist_ok=True)
        logs = (str(Path(pt.timing_log) / "sim.log"), str(Path(pt.timing_log) / "host.log"))
    server = SimServer(sim, ServerConfig(vision=(LOOPBACK, port), radio=(LOOPBACK, 0)),
                       seed=seed, realtime=False, timing_log=logs[0])  # fmt: skip
    rs = Rserver("blue", vision=(LOOPBACK, port), radio=(LOOPBACK, server.radio_port),
                 referee=(LOOPBACK, 0), clock=server.now, timing_log=logs[1],
                 latency_s=hidden_latency_s())  # fmt: skip
    rng = np.random.default_rng(10_000 + seed)
    if pt.predict_ms or pt.predict_jitter_ms:
        now = rs.now

        def shifted() -> float | None:
            t = now()
            if t is None:
                return None
            return t + 1e-3 * (pt.predict_ms + pt.predict_jitter_ms * rng.random())

        rs.now = shifted
    sender = RefereeSender(LOOPBACK, rs.referee.port)
    try:
        cfg = default_config()
        if start is None:
            poses, ball, _, target, _ = sample_start(
                np.random.default_rng(seed), cfg.starts, sim.field.half_width_m, cfg.ball_inset_m
            )
        else:
            poses, ball, target = (np.asarray(v, dtype=np.float64) for v in start)
        server.reset(poses, tuple(ball))
        us = round(server.now() * 1e6)
        sender.send(build_message(ScriptCommand(0.0, Command.DIRECT_FREE_BLUE), 0, us, us,
                                  blue=TeamDefaults("Blue", goalkeeper=9)))  # fmt: skip
        loop = HostLoop(rs, Soccer(policy=policy), log=None)
        kicked = False
        late = False
        for frame in range(max_frames):
            server.step()  # drains the host's frames sent before it (none after a late one)
            if late:
                loop.step()  # the late frame, now arriving with the next
            late = bool(pt.late_p and rng.random() < pt.late_p)
            if not late:
                loop.step()
            b = server.core.true_state().ball[0]
            kicked |= bool(np.hypot(*(b[:2] - ball)) > 0.05)
            judged = frame % pt.judge_every == pt.judge_every - 1
            if judged and np.hypot(*(b[:2] - target)) < cfg.receive_radius_m:
                return True, True
            if kicked and np.hypot(b[3], b[4]) < 0.05:
                break
        return False, kicked
    finally:
        sender.close()
        rs.close()
        server.close()


FACTORS = (
    Perturbation(),
    Perturbation(judge_every=6),
    Perturbation(vision_extra_ms=15.0),
    Perturbation(vision_extra_ms=30.0),
    Perturbation(predict_ms=40.0),
    Perturbation(predict_ms=-1000.0 / 60.0),
    Perturbation(predict_ms=8.0),
    Perturbation(predict_jitter_ms=1000.0 / 60.0),
    Perturbation(late_p=0.05),
    Perturbation(late_p=0.25),
)
"""The factors :func:`perturbation_table` tries, each alone (module docstring of
:class:`Perturbation`)."""


def perturbation_table(
    n: int, seed: int, policy, factors=FACTORS, log=print
) -> list[dict]:  # fmt: skip
    """Lock-step free kicks on the env's ``n`` starts from ``seed`` under each factor,
    classical and with the exported residual ``policy``: one row per factor, the passes
    received of each."""
    starts = {"classical": env_episodes(n, seed, None), "residual": env_episodes(n, seed, policy)}
    rows = []
    for f in factors:
        row = {"factor": f.label(), **{k: v for k, v in f.__dict__.items() if k != "timing_log"}}
        for name, pol in (("classical", None), ("residual", policy)):
            env = starts[name]
            res = [host_episode(seed + k, start=st, policy=pol, perturb=f)
                   for k, (_, st) in enumerate(env)]  # fmt: skip
            row[name] = sum(r for r, _ in res)
            row[f"{name}_kicked"] = sum(k for _, k in res)
            row[f"{name}_env"] = sum(s for s, _ in env)
            row[f"{name}_per_start"] = [bool(r) for r, _ in res]
        rows.append(row)
        if log is not None:
            log(f"{row['factor']}: classical {row['classical']}/{n}, residual "
                f"{row['residual']}/{n}")  # fmt: skip
    return rows


def perturbation_markdown(rows: list[dict], n: int) -> str:
    lines = ["| factor (lock-step, host over loopback UDP) | circle_pass | + exported residual |",
             "| --- | --- | --- |"]  # fmt: skip
    for r in rows:
        lines.append(f"| {r['factor']} | {r['classical']} / {n} | {r['residual']} / {n} |")
    return "\n".join(lines) + "\n"


def env_episodes(n: int, seed: int, policy=None) -> list[tuple[bool, tuple]]:
    """The in-process CirclePass-v0 episodes of seeds ``seed .. seed + n - 1``: (success,
    start) each, ``start`` = (poses, ball, target) after the reset."""
    import gymnasium as gym

    import envs  # noqa: F401  (registers the env ids)

    kw = {"prior": "circle_pass"}
    if policy is not None:
        kw["residual_scale"] = policy.residual_scale
    env = gym.make("RoboDragons/CirclePass-v0", **kw)
    out = []
    for k in range(n):
        obs, _ = env.reset(seed=seed + k)
        base = env.unwrapped
        truth = base.core.true_state()
        start = (truth.robots[0][:, :3].copy(), truth.ball[0][:2].copy(), base.target.copy())
        while True:
            act = np.zeros(6, np.float32) if policy is None else policy.act(obs)
            obs, _, term, trunc, info = env.step(act)
            if term or trunc:
                out.append((bool(info.get("success", False)), start))
                break
    env.close()
    return out


# ---------------------------------------------------------------- two processes


def _dragons(*args: str):
    """``dragons ARGS`` as a subprocess (stdout piped, one line at a time)."""
    import os
    import subprocess
    from pathlib import Path

    env = dict(os.environ)
    root = str(Path(__file__).resolve().parents[1])
    env["PYTHONPATH"] = root + os.pathsep + env.get("PYTHONPATH", "")
    env["PYTHONUNBUFFERED"] = "1"
    return subprocess.Popen(
        [sys.executable, "-m", "baselines.cli", *args], stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT, text=True, env=env, cwd=root,
    )  # fmt: skip


def _read_ports(proc, want: tuple[str, ...], timeout_s: float = 60.0) -> dict[str, int]:
    """The ports named on ``dragons sim``'s opening lines (``radio on H:P``, ``sim-control
    on H:P``)."""
    import re
    import time

    found: dict[str, int] = {}
    lines = []
    end = time.monotonic() + timeout_s
    while len(found) < len(want) and time.monotonic() < end:
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line)
        for name in want:
            m = re.search(rf"{name} on [\d.]+:(\d+)", line)
            if m:
                found[name] = int(m.group(1))
    if len(found) < len(want):
        raise RuntimeError(f"dragons sim did not name its ports {want}: {''.join(lines)!r}")
    return found


def _drain(proc) -> None:
    """Read ``proc``'s remaining output in a thread (its pipe never fills)."""
    import threading

    threading.Thread(target=lambda: [None for _ in proc.stdout], daemon=True).start()


def _stop(proc) -> None:
    import subprocess

    if proc is None:
        return
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    if proc.stdout is not None:
        proc.stdout.close()


class _Judge:
    """Receives the simulator's vision, forwards every datagram to the host's vision port
    (a loopback relay: one unicast port cannot be read by two processes) and keeps the ball
    as SSL-Vision saw it last (m, and its capture time)."""

    def __init__(self, host_vision_port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOOPBACK, 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.dest = (LOOPBACK, host_vision_port)
        self.ball: np.ndarray | None = None
        self.t = 0.0
        self.frames = 0
        self.target: np.ndarray | None = None
        self.radius = 0.0
        self.hit = False

    def watch(self, target: np.ndarray | None, radius: float = 0.0) -> None:
        """From now on, :attr:`hit` is set when any ball seen lies within ``radius`` of
        ``target`` (every packet is judged, as the env judges every frame: a pass that
        reaches the receiver and bounces off is in the circle for a few frames only)."""
        self.target = None if target is None else np.asarray(target, dtype=np.float64)
        self.radius = float(radius)
        self.hit = False

    def pump(self, until: float) -> None:
        """Relay and read vision until the monotonic time ``until``."""
        import select
        import time

        from host.vision_io import parse_wrapper

        while True:
            left = until - time.monotonic()
            if left <= 0:
                return
            ready, _, _ = select.select([self.sock], [], [], left)
            if not ready:
                continue
            while True:
                try:
                    data = self.sock.recv(65536)
                except BlockingIOError:
                    break
                self.out.sendto(data, self.dest)
                try:
                    pkt = parse_wrapper(data)
                except Exception:  # noqa: BLE001  (the host counts malformed ones)
                    continue
                if pkt.HasField("detection") and len(pkt.detection.balls):
                    b = pkt.detection.balls[0]
                    self.ball = np.array([b.x, b.y]) / 1000.0
                    self.t = pkt.detection.t_capture
                    self.frames += 1
                    if self.target is not None:
                        self.hit |= bool(np.hypot(*(self.ball - self.target)) < self.radius)

    def close(self) -> None:
        self.sock.close()
        self.out.close()


def two_process_episodes(
    starts: list[tuple], policy_dir: str | None = None, horizon_s: float = 6.0,
    settle_s: float = 0.5, recharge_s: float = 2.0, log=print, timing_dir=None,
    host_args: tuple[str, ...] = (),
) -> list[tuple[bool, bool]]:  # fmt: skip
    """Each start played through ``dragons sim --serve`` and ``dragons host`` as two
    processes on 127.0.0.1: per start the robots and ball teleported there
    (``SimulatorCommand`` on the sim-control port) under HALT, ``settle_s`` of HALT, then
    DIRECT_FREE_BLUE, after ``recharge_s`` of HALT before the teleport (the previous kick's
    capacitor recharges: a restart right after a kick kicked short); (received, kicked)
    judged from the SSL-Vision packets, the ball within ``receive_radius_m`` of the start's
    receiver point within ``horizon_s``. ``timing_dir``: both processes write their timing
    logs there (``sim.log``, ``host.log``: :mod:`baselines.host_timing`); ``host_args``:
    more ``dragons host`` arguments."""
    import time
    from pathlib import Path

    from envs.tasks.circle_pass import default_config
    from host.proto.ssl_gc_common_pb2 import Team
    from host.proto.ssl_simulation_control_pb2 import SimulatorCommand
    from host.referee import Command
    from host.referee_script import RefereeSender, ScriptCommand, TeamDefaults, build_message

    cfg = default_config()
    if timing_dir is not None:
        Path(timing_dir).mkdir(parents=True, exist_ok=True)
    host_vision, referee_port = free_port(), free_port()
    judge = _Judge(host_vision)
    sim = host = sender = ctl = None
    counter = issued = 0

    def send(command) -> None:  # the game controller repeats the command, same counter
        us = round(time.time() * 1e6)
        sender.send(build_message(ScriptCommand(0.0, command), counter, us, issued,
                                  blue=TeamDefaults("Blue", goalkeeper=9)))  # fmt: skip

    def referee(command) -> None:
        nonlocal counter, issued
        counter += 1
        issued = round(time.time() * 1e6)
        send(command)

    def hold(command, seconds: float) -> None:  # the command, repeated at 10 Hz
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            send(command)
            judge.pump(min(end, time.monotonic() + 0.1))

    out = []
    try:
        sim = _dragons("sim", "--serve", "--blue", "2", "--yellow", "0",
                       "--vision", f"{LOOPBACK}:{judge.port}", "--radio", f"{LOOPBACK}:0",
                       "--sim-control", f"{LOOPBACK}:0",
                       *(() if timing_dir is None else
                         ("--timing-log", str(Path(timing_dir) / "sim.log"))))  # fmt: skip
        ports = _read_ports(sim, ("radio", "sim-control"))
        _drain(sim)
        args = ["host", "--team", "blue", "--vision", f"{LOOPBACK}:{host_vision}",
                "--radio", f"{LOOPBACK}:{ports['radio']}",
                "--referee", f"{LOOPBACK}:{referee_port}", "--log-every", "100000",
                "--vision-latency-ms", f"{1000.0 * hidden_latency_s():g}"]  # fmt: skip
        if policy_dir is not None:
            args += ["--policy", str(policy_dir)]
        if timing_dir is not None:
            args += ["--timing-log", str(Path(timing_dir) / "host.log")]
        host = _dragons(*args, *host_args)
        sender = RefereeSender(LOOPBACK, referee_port)
        ctl = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        referee(Command.HALT)
        hold(Command.HALT, 1.0)
        line = host.stdout.readline()  # the host's opening line: its sockets are open
        if host.poll() is not None:
            raise RuntimeError(f"dragons host exited: {line}{host.stdout.read()}")
        _drain(host)
        for k, (poses, ball, target) in enumerate(starts):
            poses, ball, target = (np.asarray(v, dtype=np.float64) for v in (poses, ball, target))
            referee(Command.HALT)
            hold(Command.HALT, recharge_s if k else 0.2)
            msg = SimulatorCommand()
            tb = msg.control.teleport_ball
            tb.x, tb.y = float(ball[0]), float(ball[1])  # on the floor, at rest
            for rid, (x, y, yaw) in enumerate(poses):
                tr = msg.control.teleport_robot.add()
                tr.id.id, tr.id.team = rid, Team.Value("BLUE")
                tr.x, tr.y, tr.orientation = float(x), float(y), float(yaw)
            ctl.sendto(msg.SerializeToString(), (LOOPBACK, ports["sim-control"]))
            hold(Command.HALT, settle_s)
            judge.watch(target, cfg.receive_radius_m)
            referee(Command.DIRECT_FREE_BLUE)
            end = time.monotonic() + horizon_s
            kicked = received = False
            seen: list[tuple[float, np.ndarray]] = []
            while time.monotonic() < end and not received:
                send(Command.DIRECT_FREE_BLUE)
                judge.pump(min(end, time.monotonic() + 0.1))
                b = judge.ball
                if b is None:
                    continue
                seen.append((judge.t, b))
                kicked |= bool(np.hypot(*(b - ball)) > 0.05)
                received = judge.hit
                old = [p for t, p in seen if judge.t - t >= 0.2]
                if kicked and old and np.hypot(*(b - old[-1])) / 0.2 < 0.05 and not received:
                    break  # the ball came to rest elsewhere
            judge.watch(None)
            kicked |= received
            out.append((received, kicked))
            if log is not None:
                log(f"start {k}: received {received}, kicked {kicked}")
        return out
    finally:
        for p in (host, sim):
            _stop(p)
        for s in (sender, ctl, judge):
            if s is not None:
                s.close()


def main(argv: list[str]) -> int:
    args = list(argv)
    policy = policy_dir = None
    processes = "--processes" in args
    if processes:
        args.remove("--processes")
    factors = "--factors" in args
    if factors:
        args.remove("--factors")
    if "--policy" in args:
        from host.policy_runtime import load_exported

        i = args.index("--policy")
        policy_dir = args[i + 1]
        policy = load_exported(policy_dir)
        del args[i : i + 2]
    timing_dir = None
    if "--timing-dir" in args:
        i = args.index("--timing-dir")
        timing_dir = args[i + 1]
        del args[i : i + 2]
        from pathlib import Path

        Path(timing_dir).mkdir(parents=True, exist_ok=True)
    out = None
    if "--json" in args:
        i = args.index("--json")
        out = args[i + 1]
        del args[i : i + 2]
    n = int(args[0]) if args else 20
    seed = int(args[1]) if len(args) > 1 else 0
    if factors:
        import json
        from pathlib import Path

        if policy is None:
            print("--factors needs --policy EXPORT_DIR (classical and residual are both run)")
            return 2
        rows = perturbation_table(n, seed, policy)
        md = perturbation_markdown(rows, n)
        print(md)
        if out is not None:
            Path(out).parent.mkdir(parents=True, exist_ok=True)
            Path(out).write_text(json.dumps({"n": n, "seed": seed, "policy": str(policy.path),
                                             "rows": rows}, indent=2) + "\n")  # fmt: skip
            Path(out).with_suffix(".md").write_text(md)
            print(f"wrote {out}")
        return 0
    what = "circle_pass" if policy is None else f"circle_pass + {policy.path}"
    env = env_episodes(n, seed, policy)
    if processes:
        host = two_process_episodes([start for _, start in env], policy_dir,
                                    timing_dir=timing_dir)  # fmt: skip
    else:
        host = [host_episode(seed + k, start=start, policy=policy)
                for k, (_, start) in enumerate(env)]  # fmt: skip
    got = sum(s for s, _ in host)
    mode = "two processes (dragons sim --serve, dragons host)" if processes else "in-process"
    print(f"{what}, {n} starts from seed {seed}; host {mode}")
    print(f"host over the wire: {got}/{n} passes received ({100 * got / n:.0f} %), kicked "
          f"{sum(k for _, k in host)}/{n}")  # fmt: skip
    wins = sum(s for s, _ in env)
    agree = sum(a == b for (a, _), (b, _) in zip(env, host, strict=True))
    print(f"in-process CirclePass-v0, the same starts: {wins}/{n} ({100 * wins / n:.0f} %); "
          f"the two agree on {agree}/{n} starts")  # fmt: skip
    if out is not None:
        import json
        from pathlib import Path

        record = {
            "skill": what, "mode": mode, "n": n, "seed": seed, "host_received": got,
            "host_kicked": sum(k for _, k in host), "env_success": wins, "agree": agree,
            "per_start": [{"seed": seed + k, "env": a, "host_received": b, "host_kicked": c}
                          for k, ((a, _), (b, c)) in enumerate(zip(env, host, strict=True))],
        }  # fmt: skip
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps(record, indent=2) + "\n")
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
