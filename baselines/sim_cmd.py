"""``dragons sim --serve``: the MuJoCo simulator as a network peer (:mod:`envs.sim_server`).

It publishes SSL-Vision wrapper packets (detections through the vision model, geometry once
a second) to ``--vision`` and drives its robots from the 71-byte radio frames it receives on
``--radio``, in real time, until Ctrl-C or ``--seconds``; once a second it prints a status
line (frames, radio frames taken and rejected by kind, vision packets sent, real-time lag).

``--ssl-sim`` also opens the SSL simulation protocol's ports on grSim's and the ER-Force
simulator's defaults (``RobotControl`` on 0.0.0.0:10301 blue and 0.0.0.0:10302 yellow,
``SimulatorCommand`` on 0.0.0.0:10300; :mod:`envs.sim_protocol`); ``--control-blue``,
``--control-yellow`` and ``--sim-control HOST:PORT`` open one of them elsewhere (with or
without ``--ssl-sim``). ``--referee-script FILE`` plays a script of referee commands
(:mod:`host.referee_script`) to ``--referee`` (default the game controller's multicast
224.5.23.1:10003) on the simulated clock; a bad script is refused before the server starts,
naming ``file:line``. ``--truth HOST:PORT`` sends the ground truth every frame for
``dragons view``; ``SimulatorControl.simulation_speed`` pauses (0), runs (1) and steps (-n)
the simulation.
"""

from __future__ import annotations

import argparse
import sys

from envs.sim_protocol import (
    DEFAULT_BLUE_CONTROL_PORT,
    DEFAULT_SIM_CONTROL_PORT,
    DEFAULT_YELLOW_CONTROL_PORT,
)
from envs.sim_server import DEFAULT_RADIO_ADDRESS, DEFAULT_RADIO_PORT
from host.referee import DEFAULT_REFEREE_GROUP, DEFAULT_REFEREE_PORT
from host.udp import address_arg
from host.vision_io import DEFAULT_VISION_GROUP, DEFAULT_VISION_PORT

SSL_SIM_DEFAULTS = {
    "control_blue": (DEFAULT_RADIO_ADDRESS, DEFAULT_BLUE_CONTROL_PORT),
    "control_yellow": (DEFAULT_RADIO_ADDRESS, DEFAULT_YELLOW_CONTROL_PORT),
    "sim_control": (DEFAULT_RADIO_ADDRESS, DEFAULT_SIM_CONTROL_PORT),
}
"""The SSL simulation protocol's ports that ``--ssl-sim`` opens (grSim's)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--serve",
        action="store_true",
        help="serve the simulator over UDP: vision out, radio frames in (required: the one mode)",
    )
    parser.add_argument(
        "--vision",
        type=address_arg("--vision"),
        default=(DEFAULT_VISION_GROUP, DEFAULT_VISION_PORT),
        metavar="HOST:PORT",
        help=f"where vision packets go (default {DEFAULT_VISION_GROUP}:{DEFAULT_VISION_PORT})",
    )
    parser.add_argument(
        "--radio",
        type=address_arg("--radio"),
        default=(DEFAULT_RADIO_ADDRESS, DEFAULT_RADIO_PORT),
        metavar="HOST:PORT",
        help=f"where radio frames are received (default {DEFAULT_RADIO_ADDRESS}:"
        f"{DEFAULT_RADIO_PORT})",
    )
    parser.add_argument(
        "--ssl-sim",
        action="store_true",
        help="open the SSL simulation protocol's ports as grSim does: RobotControl on "
        f"{DEFAULT_RADIO_ADDRESS}:{DEFAULT_BLUE_CONTROL_PORT} (blue) and "
        f":{DEFAULT_YELLOW_CONTROL_PORT} (yellow), SimulatorCommand on :"
        f"{DEFAULT_SIM_CONTROL_PORT}",
    )
    for flag, what in (
        ("--control-blue", "the blue team's RobotControl"),
        ("--control-yellow", "the yellow team's RobotControl"),
        ("--sim-control", "SimulatorCommand (teleports)"),
    ):
        parser.add_argument(
            flag,
            type=address_arg(flag),
            default=None,
            metavar="HOST:PORT",
            help=f"receive {what} here (opens that port; default with --ssl-sim: grSim's)",
        )
    parser.add_argument(
        "--referee-script",
        default=None,
        metavar="FILE",
        help="play this script of referee commands ('<s> <COMMAND> [x_mm y_mm]' a line) on "
        "the simulated clock",
    )
    parser.add_argument(
        "--referee",
        type=address_arg("--referee"),
        default=(DEFAULT_REFEREE_GROUP, DEFAULT_REFEREE_PORT),
        metavar="HOST:PORT",
        help=f"where the script's referee messages go (default {DEFAULT_REFEREE_GROUP}:"
        f"{DEFAULT_REFEREE_PORT})",
    )
    parser.add_argument(
        "--truth",
        type=address_arg("--truth"),
        default=None,
        metavar="HOST:PORT",
        help="send the ground truth (ball, robots, radio counters) here every frame, for "
        "dragons view (default: not sent)",
    )
    parser.add_argument("--blue", type=int, default=6, help="blue robots, 0-6 (default 6)")
    parser.add_argument("--yellow", type=int, default=6, help="yellow robots, 0-6 (default 6)")
    parser.add_argument(
        "--seconds", type=float, default=None, help="stop after this much time (default: Ctrl-C)"
    )
    parser.add_argument("--seed", type=int, default=0, help="the vision and radio noise seed")
    parser.add_argument("--timing-log", default=None, metavar="FILE",
                        help="write a line per frame (radio drain times, frames taken) to FILE "
                        "(baselines.host_timing reads it)")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from baselines.cli import UsageError
    from envs.sim_config import SimConfig
    from envs.sim_server import ServerConfig, SimServer
    from host.referee_script import RefereeScriptError, load_script

    if not args.serve:
        raise UsageError("--serve is required (the one mode of dragons sim so far)")
    if args.blue + args.yellow == 0:
        raise UsageError("--blue and --yellow: at least one robot")
    script = None
    if args.referee_script is not None:
        try:
            script = load_script(args.referee_script)
        except RefereeScriptError as exc:
            raise UsageError(f"--referee-script: {exc}") from None
        except OSError as exc:
            raise UsageError(
                f"--referee-script: {args.referee_script}: {exc.strerror or exc}"
            ) from None
    ports = {
        name: getattr(args, name) or (default if args.ssl_sim else None)
        for name, default in SSL_SIM_DEFAULTS.items()
    }
    sim = SimConfig(n_blue=args.blue, n_yellow=args.yellow)
    config = ServerConfig(vision=args.vision, radio=args.radio, referee=args.referee,
                          truth=args.truth, **ports)  # fmt: skip
    frames = None if args.seconds is None else max(1, round(args.seconds * 60))
    try:
        server = SimServer(sim, config, seed=args.seed, referee_script=script,
                           timing_log=args.timing_log)  # fmt: skip
    except OSError as exc:
        raise UsageError(f"cannot open the sockets or the --timing-log file: {exc}") from None
    with server:
        print(
            f"dragons sim: serving {args.blue} blue, {args.yellow} yellow; vision to "
            f"{config.vision[0]}:{config.vision[1]}, radio on {config.radio[0]}:"
            f"{server.radio_port}",
            flush=True,
        )
        opened = [
            f"{name.replace('_', '-')} on {ports[name][0]}:{port}"
            for name, port in server.protocol.ports.items()
        ]
        if opened:
            print(f"dragons sim: SSL simulation protocol: {', '.join(opened)}", flush=True)
        if script is not None:
            print(
                f"dragons sim: referee script {args.referee_script} ({len(script)} commands) "
                f"to {config.referee[0]}:{config.referee[1]}",
                flush=True,
            )
        server.run(frames, on_second=lambda s: print(s.status(), file=sys.stdout, flush=True))
        print(server.status(), flush=True)
    return 0
