"""The host installs alone: a fresh virtual environment with the package's base install
(numpy, protobuf, onnxruntime; no MuJoCo, torch, SB3, gymnasium) imports every host module,
runs an exported policy with onnxruntime, replays a recorded SSL log through the host's
tracker, serves the View module's page from the installed package data, runs ``dragons
host`` on that log with the policy (71-byte radio frames out), and its ``dragons`` lists
every command and names the extra a simulator or training command needs.

Slow-ish (a venv and a pip install from the package index or its cache, ~15-60 s), so one
test does it all. Everything it writes lies under ``tmp_path``: the package is copied there
first so that pip's in-tree build leaves nothing in the checkout."""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from firmware_model.frame import FRAME_BYTES

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("firmware_model", "classical", "host", "envs", "train", "baselines")
BANNED = ("torch", "mujoco", "gymnasium", "stable_baselines3", "pettingzoo", "envs", "train")

HOST_SCRIPT = r"""
import importlib, json, pkgutil, sys
import numpy as np
import host
names = [m.name for m in pkgutil.walk_packages(host.__path__, "host.")]
for name in names:
    importlib.import_module(name)
from host.policy_runtime import load_exported
from host.ssl_log import SSLLogReader
from host.tracker import Tracker

policy = load_exported(sys.argv[1])  # onnxruntime
obs = np.load(sys.argv[2])
actions = policy.act(obs)

tracker = Tracker()
n = 0
with SSLLogReader(sys.argv[3]) as log:
    for _, det in log.detections():
        tracker.update(det)
        n += 1
import asyncio
from host.view_server import ViewServer

async def page():  # the View module's page served from the installed package data
    view = ViewServer(log=sys.argv[3], http=("127.0.0.1", 0))
    await view.start()
    got = {{}}
    for name in ("/", "/view.js", "/view.css"):
        r, w = await asyncio.open_connection("127.0.0.1", view.port)
        w.write(f"GET {{name}} HTTP/1.1\r\nHost: here\r\n\r\n".encode())
        reply = await r.read()
        got[name] = [reply.split(b"\r\n", 1)[0].decode(), len(reply)]
        w.close()
    view._server.close()
    view.close()
    return got

pages = asyncio.run(page())
missing = []
for mod in ("mujoco", "torch", "gymnasium", "stable_baselines3"):
    try:
        importlib.import_module(mod)
    except ImportError:
        missing.append(mod)
banned = {banned!r}
print(json.dumps({{
    "modules": names,
    "loaded": sorted(k for k in sys.modules if k.split(".")[0] in banned),
    "missing": missing,
    "actions": actions.tolist(),
    "frames": n,
    "pages": pages,
}}))
"""


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    return subprocess.run(cmd, capture_output=True, text=True, env=env, **kw)


@pytest.mark.slow
def test_the_host_installs_and_runs_without_the_simulator_or_trainer(tmp_path):
    from host.ssl_log import SSLLogWriter
    from host.world_state import Detection
    from train.export import export_policy

    src = tmp_path / "src"
    src.mkdir()
    ignore = shutil.ignore_patterns("_build", "__pycache__", "*.so")
    for name in PACKAGES:
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    for name in ("pyproject.toml", "README.md", "constraints.txt"):
        shutil.copy(ROOT / name, src / name)

    venv = tmp_path / "venv"
    done = _run([sys.executable, "-m", "venv", str(venv)], timeout=300)
    assert done.returncode == 0, done.stderr
    py = venv / "bin" / "python"
    done = _run(
        [str(py), "-m", "pip", "install", "--quiet", "-c", str(src / "constraints.txt"), str(src)],
        timeout=900,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr[-3000:]

    # an exported shipped policy, observations to feed it, and a recorded vision log
    export = tmp_path / "export"
    export_policy(ROOT / "policies" / "CirclePass-v0", export)
    size = json.loads((export / "policy.json").read_text())["observation_size"]
    obs = np.random.default_rng(0).normal(0.0, 1.0, (5, size)).astype(np.float32)
    np.save(tmp_path / "obs.npy", obs)
    log = tmp_path / "vision.log.gz"
    with SSLLogWriter(log) as writer:  # a throw-in: blue 0 at the ball on the touch line
        for i in range(30):
            t = i / 60.0
            det = Detection(
                t_capture=t,
                t_sent=t + 0.004,
                ball_xy=np.array([0.0, 2.9]),
                blue_ids=np.array([0, 1, 2]),
                blue_xy=np.array([[-0.15, 2.9 - 0.1 * t], [1.5, 1.5], [0.5, -1.0]]),
                blue_yaw=np.zeros(3),
                yellow_ids=np.array([0, 1]),
                yellow_xy=np.array([[1.0, 2.0], [2.0, 0.0]]),
                yellow_yaw=np.zeros(2),
                camera_id=0,
                frame_number=i,
            )
            writer.write_detection(det, timestamp_ns=int(t * 1e9))

    script = tmp_path / "host_check.py"
    script.write_text(HOST_SCRIPT.format(banned=BANNED))
    done = _run([str(py), str(script), str(export), str(tmp_path / "obs.npy"), str(log)],
                timeout=300, cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    res = json.loads(done.stdout.strip().splitlines()[-1])
    assert res["loaded"] == [] and "host.policy_runtime" in res["modules"]
    assert set(res["missing"]) == {"mujoco", "torch", "gymnasium", "stable_baselines3"}
    assert res["frames"] == 30
    for name, (status, size) in res["pages"].items():  # the view's page ships in the package
        assert status == "HTTP/1.1 200 OK" and size > 500, (name, status, size)
    from host.policy_runtime import load_exported

    want = load_exported(export).act(obs)  # this venv's onnxruntime: the same numbers
    np.testing.assert_allclose(np.asarray(res["actions"]), want, atol=1e-6)

    dragons = venv / "bin" / "dragons"
    done = _run([str(dragons), "--help"], timeout=120, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    for command in ("sim", "train", "evaluate", "export", "bench"):
        assert command in done.stdout
    # the host program itself, on the recorded log with the exported policy: frames out
    radio = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    radio.bind(("127.0.0.1", 0))
    radio.settimeout(0.0)
    try:
        done = _run(
            [str(dragons), "host", "--team", "blue", "--no-referee", "--strategy",
             "free_kick_ours", "--replay", str(log), "--policy", str(export), "--log-every",
             "10", "--radio", f"127.0.0.1:{radio.getsockname()[1]}"],
            timeout=120,
            cwd=tmp_path,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr[-3000:]
        frames = []
        while True:
            try:
                frames.append(radio.recv(4096))
            except BlockingIOError:
                break
    finally:
        radio.close()
    assert "30 frames, 30 sent" in done.stdout and "policy" in done.stdout
    assert len(frames) == 30 and {len(f) for f in frames} == {FRAME_BYTES}

    done = _run([str(dragons), "sim", "--serve"], timeout=120, cwd=tmp_path)
    assert done.returncode == 2
    assert "dragons sim: error: this command needs the 'sim' extra" in done.stderr
    assert "pip install 'robodragons-rl[sim]'" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
