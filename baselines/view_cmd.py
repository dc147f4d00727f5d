"""``dragons view``: the View module (:mod:`host.view_server`) in a process of its own.

It serves a page on 127.0.0.1 (``--port``, 8080 unless told) that draws what it receives:

* ``--host HOST:PORT``: the host's state datagrams (``dragons host --view HOST:PORT``);
* ``--sim HOST:PORT``: SSL-Vision from the simulator (or a field), tracked by the view;
* ``--truth HOST:PORT``: the simulator's ground truth (``dragons sim --truth HOST:PORT``);
* ``--log FILE``: an ``SSL_LOG_FILE`` replayed with a timeline.

Operator commands from the page go to ``--referee`` (the host's referee address: halt,
stop, force start as a local game controller), ``--control`` (the host's control port:
skill per role) and ``--sim-control`` (the simulator's ``SimulatorCommand`` port: place the
ball and robots, pause and step). ``--screenshot PNG`` instead runs the simulator, the host
and the view on loopback, opens the page in headless Chromium and writes its screenshot
(:mod:`baselines.view_demo`).
"""

from __future__ import annotations

import argparse

from host.udp import address_arg


def add_arguments(parser: argparse.ArgumentParser) -> None:
    for flag, what in (
        ("--host", "receive the host's state datagrams here (dragons host --view)"),
        ("--sim", "receive SSL-Vision here (a multicast group is joined)"),
        ("--truth", "receive the simulator's ground truth here (dragons sim --truth)"),
        ("--referee", "send the page's halt / stop / force start to this referee address"),
        ("--control", "send the page's skill choices to the host's control port here"),
        ("--sim-control", "send the page's placements and pause / step to this "
         "SimulatorCommand port"),
    ):  # fmt: skip
        parser.add_argument(flag, type=address_arg(flag), default=None, metavar="HOST:PORT",
                            help=what)  # fmt: skip
    parser.add_argument("--log", default=None, metavar="FILE", help="replay this SSL log file")
    parser.add_argument("--port", type=int, default=8080, help="the page's port (default 8080)")
    parser.add_argument("--bind", default="127.0.0.1", help="the page's address (127.0.0.1)")
    parser.add_argument("--seconds", type=float, default=None, help="stop after this long")
    parser.add_argument("--screenshot", default=None, metavar="PNG",
                        help="instead: run sim + host + view, write the page's "
                        "screenshot")  # fmt: skip


def run(args: argparse.Namespace) -> int:
    import asyncio

    from baselines.cli import UsageError

    if not 0 <= args.port <= 65535:
        raise UsageError(f"--port: {args.port} is not in 0..65535")
    if args.screenshot is not None:
        from baselines.view_demo import screenshot

        path = screenshot(args.screenshot)
        print(f"dragons view: wrote {path}")
        return 0
    if args.host is None and args.sim is None and args.truth is None and args.log is None:
        raise UsageError("give a source: --host, --sim, --truth or --log")
    from host.ssl_log import SSLLogFormatError
    from host.view_server import ViewServer

    try:
        server = ViewServer(host=args.host, vision=args.sim, truth=args.truth, log=args.log,
                            referee=args.referee, control=args.control,
                            sim_control=args.sim_control, http=(args.bind, args.port))  # fmt: skip
    except (SSLLogFormatError, ValueError) as exc:
        raise UsageError(f"--log: {exc}") from None
    except OSError as exc:
        raise UsageError(f"cannot open the view's sockets or --log: {exc}") from None

    def ready(s) -> None:
        print(f"dragons view: http://{args.bind}:{s.port}/ ; sources "
              + ", ".join(f"{k} port {v}" for k, v in s.ports.items())
              + (" ; log" if args.log else ""), flush=True)  # fmt: skip

    try:
        asyncio.run(server.serve(args.seconds, ready))
    except OSError as exc:
        raise UsageError(f"--port: cannot serve on {args.bind}:{args.port}: {exc}") from None
    return 0
