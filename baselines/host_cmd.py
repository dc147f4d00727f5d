"""``dragons host``: the host program (:mod:`host.host_loop`) against a field or the simulator.

It receives SSL-Vision on ``--vision`` (SSL-Vision's multicast group by default), the
referee on ``--referee`` (the game controller's group by default; ``--no-referee``: play
``--strategy``), sends our team's 71-byte frames to ``--radio`` at 60 Hz, and prints a line
every ``--log-every`` frames (time split, malformed datagrams). ``--policy DIR``: an export
folder (``dragons export``) whose residual policy runs on our free kick's kicker.
``--view HOST:PORT``: one state datagram a frame to ``dragons view`` (:mod:`host.view_link`);
``--control HOST:PORT``: the view's skill-per-role datagrams are taken there.
"""

from __future__ import annotations

import argparse

from host.referee import DEFAULT_REFEREE_GROUP, DEFAULT_REFEREE_PORT, Strategy
from host.rserver import DEFAULT_RADIO
from host.udp import address_arg
from host.vision_io import DEFAULT_VISION_GROUP, DEFAULT_VISION_PORT


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--vision",
        type=address_arg("--vision"),
        default=(DEFAULT_VISION_GROUP, DEFAULT_VISION_PORT),
        metavar="HOST:PORT",
        help=f"where vision is received (default {DEFAULT_VISION_GROUP}:{DEFAULT_VISION_PORT})",
    )
    parser.add_argument(
        "--referee",
        type=address_arg("--referee"),
        default=(DEFAULT_REFEREE_GROUP, DEFAULT_REFEREE_PORT),
        metavar="HOST:PORT",
        help=f"where the referee is received (default {DEFAULT_REFEREE_GROUP}:"
        f"{DEFAULT_REFEREE_PORT})",
    )
    parser.add_argument(
        "--no-referee", action="store_true", help="no referee: play --strategy throughout"
    )
    parser.add_argument(
        "--radio",
        type=address_arg("--radio"),
        default=DEFAULT_RADIO,
        metavar="HOST:PORT",
        help=f"the radio's address (default {DEFAULT_RADIO[0]}:{DEFAULT_RADIO[1]})",
    )
    parser.add_argument("--team", choices=("blue", "yellow"), required=True, help="our colour")
    parser.add_argument(
        "--strategy",
        choices=[s.value for s in Strategy],
        default=Strategy.NORMAL_PLAY.value,
        help="the strategy without a referee message (default normal_play)",
    )
    parser.add_argument("--goalie", type=int, default=None, help="our goalkeeper's id "
                        "(default: the referee's)")  # fmt: skip
    parser.add_argument("--policy", default=None, metavar="DIR", help="an export folder")
    parser.add_argument("--replay", default=None, metavar="LOG",
                        help="an SSL log file (plain or .gz) played in place of live vision "
                        "(the run ends with the log)")  # fmt: skip
    parser.add_argument("--record", default=None, metavar="LOG",
                        help="write every detection frame the host accepts to this SSL log "
                        "(.gz: gzip)")  # fmt: skip
    parser.add_argument("--view", type=address_arg("--view"), default=None, metavar="HOST:PORT",
                        help="send one state datagram a frame to dragons view here (dropped, "
                        "never waited on, when the view is slow or absent)")  # fmt: skip
    parser.add_argument("--control", type=address_arg("--control"), default=None,
                        metavar="HOST:PORT", help="receive the view's control datagrams "
                        "(skill per role) here (needs --view)")  # fmt: skip
    parser.add_argument("--seconds", type=float, default=None, help="stop after this long")
    parser.add_argument("--log-every", type=int, default=60, help="frames per log line")
    parser.add_argument("--vision-latency-ms", type=float, default=0.0,
                        help="vision latency the packets' stamps do not show, added to the "
                        "tracker's prediction (dragons sim --serve: 35)")  # fmt: skip
    parser.add_argument("--sync", choices=("vision", "clock"), default="vision",
                        help="start each frame when a vision datagram arrives (default; 0.9-1.25 "
                        "frames apart) or on a free-running 60 Hz clock")  # fmt: skip
    parser.add_argument("--timing-log", default=None, metavar="FILE",
                        help="write a line per radio frame sent (its times) to FILE "
                        "(baselines.host_timing reads it)")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from baselines.cli import UsageError
    from host.host_loop import HostLoop
    from host.policy_runtime import PolicyMismatch, load_exported
    from host.referee import Team
    from host.rserver import Rserver
    from host.soccer import Soccer, SoccerConfig

    policy = None
    if args.policy is not None:
        try:
            policy = load_exported(args.policy)
        except PolicyMismatch as exc:
            raise UsageError(f"--policy: {exc}") from None
    config = SoccerConfig(
        team=Team(args.team), default_strategy=Strategy(args.strategy), goalie_id=args.goalie
    )
    try:
        soccer = Soccer(config, policy=policy)
    except PolicyMismatch as exc:
        raise UsageError(f"--policy: {exc}") from None
    referee = None if args.no_referee else args.referee
    vision, where = args.vision, f"{args.vision[0]}:{args.vision[1]}"
    if args.replay is not None:
        from host.ssl_log import SSLLogFormatError
        from host.vision_replay import LogVision

        try:
            vision, where = LogVision(args.replay), f"replay of {args.replay}"
        except (OSError, SSLLogFormatError) as exc:
            raise UsageError(f"--replay: {exc}") from None
    if not 0.0 <= args.vision_latency_ms < 1000.0:
        raise UsageError(f"--vision-latency-ms must lie in [0, 1000), got {args.vision_latency_ms}")
    try:
        rserver = Rserver(config.team, vision=vision, radio=args.radio, referee=referee,
                          record=args.record, timing_log=args.timing_log,
                          latency_s=args.vision_latency_ms / 1000.0)  # fmt: skip
    except OSError as exc:
        if args.replay is not None:
            vision.close()
        raise UsageError(
            f"cannot open the sockets, the --record or the --timing-log file: {exc}"
        ) from None
    with rserver:
        print(
            f"dragons host: {args.team}; vision {where}, referee "
            f"{'none' if referee is None else f'{referee[0]}:{referee[1]}'}, radio "
            f"{args.radio[0]}:{args.radio[1]}",
            flush=True,
        )
        view = None
        if args.view is not None:
            from host.view_link import ViewLink

            try:
                view = ViewLink(args.view, args.control)
            except OSError as exc:
                raise UsageError(f"--control: cannot open {args.control}: {exc}") from None
            print(f"dragons host: view to {args.view[0]}:{args.view[1]}"
                  + (f", control on {args.control[0]}:{view.control_port}" if args.control
                     else ""), flush=True)  # fmt: skip
        elif args.control is not None:
            raise UsageError("--control needs --view")
        loop = HostLoop(rserver, soccer, log=lambda s: print(s, flush=True),
                        log_every=args.log_every, view=view)  # fmt: skip
        try:
            loop.run(args.seconds, sync=args.sync)
        finally:
            if view is not None:
                view.close()
        print(f"dragons host: {loop.frames} frames, {loop.sent} sent; malformed "
              f"{rserver.malformed()}", flush=True)  # fmt: skip
    return 0
