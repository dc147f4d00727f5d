"""The pipeline's timing as the host and the simulator log it (``--timing-log``,
:mod:`baselines.host_timing`), lock-step over loopback: one command a simulator frame, the
host's world predicted to within a frame of the time its command applies (its
``latency_s`` set to the simulator's hidden transport delay), as the env's tracker does."""

from __future__ import annotations

import pytest


def test_lockstep_timing_logs_match_the_env_pipeline(tmp_path):
    from baselines.host_freekick import Perturbation, host_episode
    from baselines.host_timing import analyse

    host_episode(0, max_frames=90, perturb=Perturbation(timing_log=str(tmp_path)))
    m = analyse(tmp_path / "host.log", tmp_path / "sim.log")
    hist = m["frames_per_sim_frame"]
    assert hist["1"] >= 0.95 * m["sim_frames_while_host_sent"], hist
    assert hist["2"] == hist["3+"] == 0
    pred = m["prediction_minus_applied"]
    assert pred["n"] >= 15 and abs(pred["p50"]) <= 6.0, pred  # the env: 0
    assert 40.0 <= m["vision_age_at_prediction"]["p50"] <= 55.0  # the env: 50 ms

    # without the hidden latency the host looks 40 ms short of when its command acts
    host_episode(0, max_frames=90, perturb=Perturbation(timing_log=str(tmp_path / "b"),
                                                        predict_ms=-35.0))  # fmt: skip
    m = analyse(tmp_path / "b" / "host.log", tmp_path / "b" / "sim.log")
    assert m["prediction_minus_applied"]["p50"] == pytest.approx(-40.0, abs=1.0)


def test_rserver_refuses_a_bad_latency():
    from host.rserver import Rserver

    for bad in (-0.01, float("nan"), 2.0):
        with pytest.raises(ValueError, match="latency_s"):
            Rserver("blue", vision=("127.0.0.1", 0), radio=("127.0.0.1", 9), referee=None,
                    latency_s=bad)  # fmt: skip


def test_dragons_host_refuses_a_bad_latency(capsys):
    from baselines.cli import main

    assert main(["host", "--team", "blue", "--vision-latency-ms", "-5"]) != 0
    err = capsys.readouterr().err
    assert "--vision-latency-ms" in err and len(err.strip().splitlines()) == 1


def test_vision_synced_loop_keeps_sending_without_vision():
    """``HostLoop.run(sync="vision")`` without a single vision datagram still paces its
    frames (the fallback 1.25 frames apart: neither a busy loop nor a stall)."""
    from host.host_loop import FRAME_DT, VISION_SYNC_MAX, HostLoop
    from host.rserver import Rserver
    from host.soccer import Soccer

    with Rserver("blue", vision=("127.0.0.1", 0), radio=("127.0.0.1", 9), referee=None) as rs:
        loop = HostLoop(rs, Soccer(), log=None)
        n = loop.run(0.5, sync="vision")
    assert 0.5 / (VISION_SYNC_MAX * FRAME_DT) * 0.4 <= n <= 0.5 / (VISION_SYNC_MAX * FRAME_DT) + 2
    with pytest.raises(ValueError, match="sync"):
        HostLoop(None, None, log=None).run(0.1, sync="camera")
