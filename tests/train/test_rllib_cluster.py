"""``dragons train --engine rllib --address``: a real two-node Ray cluster on this machine
(``ray start --head`` and ``ray start --address``, one logical CPU each, separate
processes), joined by ``dragons train`` in a fresh process, trains the throw-in block of
:mod:`tests.train.test_rllib` two iterations with 2 env runners. The run's metadata shows
the runners on the two nodes, each importing the project from the code the driver shipped
(Ray's ``runtime_env`` ``py_modules``, unpacked in the node's ``runtime_resources``) and
its C hot paths built there from the shipped sources. The nodes' processes are stopped by
pid at the end (``ray stop`` would stop every Ray process on the machine, not only this
test's) and none may be left; nothing may land in ``~/.ray`` or ``~/ray_results``.

Ray resolves ``--node-ip-address 127.0.0.1`` to the machine's own address
(``services.resolve_ip_for_localhost``: a node must be reachable from others), so the
nodes talk over that address; every process runs on this machine."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest
import yaml

pytest.importorskip("ray", reason="the scale extra (pip install -e .[scale])")

from tests.train.test_rllib import BLOCK, ENV_ID  # noqa: E402
from train.rllib_trainer import PACKAGES  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
RAY = Path(sys.executable).with_name("ray")
HOME_DIRS = (Path.home() / ".ray", Path.home() / "ray_results")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _in_sessions(sids: set[int]) -> list[int]:
    """Live (not zombie) processes of these sessions. Each ``ray start`` runs in a session
    of its own, which every process of its node (gcs, raylet, agents, workers) inherits;
    Ray's processes rename themselves (``ray::IDLE``, over their command line and
    environment), so neither identifies them."""
    out = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[3]) in sids and fields[0] != "Z":
            out.append(int(pid))
    return out


def _stop(sids: set[int], grace: float = 8.0) -> list[int]:
    """SIGTERM, then SIGKILL (Ray's agents ignore SIGTERM), these sessions' processes;
    returns those still alive."""
    for sig, wait in ((signal.SIGTERM, grace), (signal.SIGKILL, 10.0)):
        for pid in _in_sessions(sids):
            try:
                os.kill(pid, sig)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + wait
        while _in_sessions(sids) and time.monotonic() < deadline:
            time.sleep(0.2)
        if not _in_sessions(sids):
            break
    return _in_sessions(sids)


def _home_state() -> list[tuple[str, float | None]]:
    return [(str(d), d.stat().st_mtime if d.exists() else None) for d in HOME_DIRS]


@pytest.fixture
def cluster(tmp_path):
    """Two Ray nodes of 1 CPU each; yields (address, temp dir, env of the nodes, the set of
    session ids whose processes the teardown stops: add the driver's)."""
    temp = tmp_path / "r"
    temp.mkdir()
    link = None
    if len(str(temp)) + 64 > 100:  # Ray's unix sockets under the temp dir (test_rllib.py)
        link = f"/tmp/rc{os.getpid()}_{uuid.uuid4().hex[:6]}"
        os.symlink(temp, link)
    where = link or str(temp)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # the nodes: no checkout
    env.update(
        {
            "RAY_AUTH_MODE": "disabled",
            "RAY_worker_niceness": "0",
            "XDG_CACHE_HOME": str(tmp_path / "cache"),  # a C library cache of the test's own
        }
    )
    port = _free_port()
    common = ["--num-cpus", "1", "--node-ip-address", "127.0.0.1", "--temp-dir", where]
    common += ["--disable-usage-stats", "--object-store-memory", str(80 * 1024**2)]
    head = ["start", "--head", "--port", str(port), "--include-dashboard=false"]
    head += ["--dashboard-port", str(_free_port())]
    head += ["--ray-client-server-port", str(_free_port())]
    worker = ["start", "--address", f"127.0.0.1:{port}"]
    home_before = _home_state()
    sids: set[int] = set()
    try:
        for args in (head, worker):
            args = [*args, *common, "--dashboard-agent-listen-port", str(_free_port())]
            proc = subprocess.Popen(
                [str(RAY), *args],
                env=env,
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                start_new_session=True,
            )
            sids.add(proc.pid)
            _, err = proc.communicate(timeout=60)
            assert proc.returncode == 0, f"ray {' '.join(args)}:\n{err[-3000:]}"
        assert len(_in_sessions(sids)) >= 4  # gcs, 2 raylets, ...: the final check can fail
        yield f"127.0.0.1:{port}", where, env, sids
    finally:
        left = _stop(sids)
        if link is not None:
            os.unlink(link)
        assert left == [], f"Ray processes of this test left running: {left}"
        assert _home_state() == home_before, "Ray wrote to ~/.ray or ~/ray_results"


def test_rllib_trains_on_a_two_node_cluster(tmp_path, cluster):
    address, where, node_env, sids = cluster
    cfg = tmp_path / "ppo.yml"
    cfg.write_text(yaml.safe_dump({ENV_ID: {**BLOCK, "checkpoint_freq": 100_000}}))
    run = tmp_path / "run"
    env = {**node_env, "PYTHONPATH": str(ROOT)}  # the driver runs this checkout
    argv = [sys.executable, "-m", "baselines.cli", "train", "--engine", "rllib"]
    argv += ["--config", str(cfg), "--env", ENV_ID, "--address", address]
    argv += ["--env-runners", "2", "--out", str(run), "--no-progress"]
    done = subprocess.run(argv, env=env, cwd=tmp_path, capture_output=True, text=True, timeout=150)
    assert done.returncode == 0, done.stderr[-4000:]
    meta = json.loads((run / "metadata.json").read_text())
    assert meta["status"] == "done" and meta["steps"] >= 768
    assert (run / "final" / "algorithm").is_dir()
    placement = meta["ray"]
    assert placement["address"] == address and placement["code_shipped"] is True
    nodes = placement["nodes"]
    assert len(nodes) == 2 and placement["driver_node_id"] in nodes
    runners = placement["env_runners"]
    assert len(runners) == 2 and placement["env_runners_unprobed"] == 0
    # one runner per node: each node has 1 CPU, each runner takes one
    assert sorted(r["node_id"] for r in runners) == nodes
    owner = {"firmware": "firmware_model", "frame": "envs", "host": "host"}
    for r in runners:
        assert sorted(r["code"]) == sorted(PACKAGES)
        for pkg, folder in r["code"].items():
            # the node imported the shipped copy, not this checkout nor the venv's install
            rel = Path(folder).resolve().relative_to(Path(where).resolve())
            assert rel.parts[1:3] == ("runtime_resources", "py_modules_files"), (pkg, folder)
            assert Path(folder).name == pkg
        for name, lib in r["native"].items():
            assert not lib.startswith("numpy:"), (name, lib)
            # compiled on the node from the shipped C sources, into the shipped copy
            built = Path(lib).resolve().parent
            assert built == Path(r["code"][owner[name]]).resolve() / "_build", (name, lib)


def test_no_ship_code_needs_address_and_a_dead_address_is_refused(capsys):
    from baselines.cli import main

    assert main(["train", "--engine", "rllib", "--no-ship-code", "--out", "x"]) == 2
    assert "--no-ship-code: only with --address" in capsys.readouterr().err
    argv = ["train", "--engine", "rllib", "--env", ENV_ID, "--out", "x", "--address"]
    dead = f"127.0.0.1:{_free_port()}"  # nothing listens there: refused at once
    for address, why in ((dead, "no Ray cluster there"), ("localhost", "give auto, HOST:PORT")):
        t0 = time.monotonic()
        assert main([*argv, address]) == 2
        err = capsys.readouterr().err
        assert why in err and len(err.strip().splitlines()) == 1, err
        assert time.monotonic() - t0 < 30
    assert not Path("x").exists()
