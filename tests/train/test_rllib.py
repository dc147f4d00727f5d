"""``dragons train --engine rllib``: a local Ray cluster of 2 env runners trains the
throw-in's shared PPO a few iterations, the run resumes from its checkpoint, and the
checkpoint exports to what the host runs (ONNX and NumPy against the RLModule itself).
Needs the ``scale`` extra (``make test`` installs it)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

ray = pytest.importorskip("ray", reason="the scale extra (pip install -e .[scale])")

ENV_ID = "ssl_soccer_v0-throw_in"
CP = "RoboDragons/CirclePass-v0"
RUNNERS = 2
# a rollout: 32 steps x 2 fields x 2 runners = 128 env steps = 384 learner samples
BLOCK = {
    "n_envs": 2,
    "n_timesteps": 768,
    "prior": "circle_pass",
    "residual_scale": [0.3, 0.3, 0.3, 2.0, 0.0, 0.5],
    "log_std_init": -1.0,
    "env_kwargs": {"reward_time_weight": -0.1, "max_frames": 120},
    "policy_kwargs": {"net_arch": {"pi": [32, 32], "vf": [32, 32]}, "activation_fn": "tanh"},
    "normalize": {"norm_obs": True, "norm_reward": True, "clip_obs": 10.0},
    "n_steps": 32,
    "batch_size": 128,
    "n_epochs": 2,
    "learning_rate": 1.0e-3,
    "target_kl": 0.02,
    "eval_freq": 100_000,
    "eval_episodes": 2,
    "checkpoint_freq": 384,
    "rllib": {"target_kl": None, "normalize": {"norm_obs": True, "norm_reward": False}},
}


def _ray_processes(temp_dir: str) -> list[int]:
    """Processes whose command line names this test's Ray temp dir."""
    out = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        if temp_dir in cmd:
            out.append(int(pid))
    return out


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory):
    """A local Ray instance of RUNNERS + 1 logical CPUs, its temp dir under pytest's; no Ray
    process is left at the end. Ray's unix sockets live in its temp dir, 64 characters
    below it at most (``session_<date>_<time>_<us>_<pid>/sockets/plasma_store``), and a
    socket path must stay under 108: a longer pytest dir is reached through a short
    symlink in /tmp (removed at the end; the files stay under pytest's dir)."""
    temp = tmp_path_factory.mktemp("r")
    link = None
    if len(str(temp)) + 64 > 100:
        link = f"/tmp/rt{os.getpid()}_{temp.name}"
        os.symlink(temp, link)
    where = link or str(temp)
    ray.init(
        num_cpus=RUNNERS + 1,
        include_dashboard=False,
        object_store_memory=128 * 1024**2,
        _temp_dir=where,
        log_to_driver=False,
        logging_level="ERROR",
    )
    try:
        yield where
    finally:
        ray.shutdown()
        deadline = time.monotonic() + 60
        while _ray_processes(where) and time.monotonic() < deadline:
            time.sleep(0.2)
        left = _ray_processes(where)
        if link is not None:
            os.unlink(link)
        assert left == [], f"Ray processes left running: {left}"


def _pushes(run_policy: Path) -> int:
    from train.rllib_policy import load_rllib_policy

    state = load_rllib_policy(run_policy).filter_state
    return int(state[None]["running_stats"][0]["num_pushes"])


def test_rllib_trains_resumes_and_exports(tmp_path, local_ray):
    import onnxruntime as ort

    from baselines.cli import main
    from baselines.evaluate_soccer import evaluate_soccer
    from host.policy_runtime import load_exported
    from train.rllib_policy import load_rllib_policy

    cfg = tmp_path / "ppo.yml"
    cfg.write_text(yaml.safe_dump({ENV_ID: BLOCK}))
    run = tmp_path / "run"
    argv = ["train", "--engine", "rllib", "--config", str(cfg), "--env", ENV_ID]
    # Ray is up (the fixture): the CLI joins it, as --address auto would a cluster
    assert main([*argv, "--env-runners", str(RUNNERS), "--out", str(run), "--no-progress"]) == 0
    meta = json.loads((run / "metadata.json").read_text())
    assert meta["engine"] == "rllib" and meta["status"] == "done"
    assert meta["steps"] >= 768 and meta["learners"] == ["blue_0", "blue_1", "blue_2"]
    # a local Ray: nothing shipped, both runners import this checkout (PYTHONPATH)
    placement = meta["ray"]
    assert placement["address"] is None and placement["code_shipped"] is False
    here = str(Path(__file__).resolve().parents[2] / "train")
    assert [r["code"]["train"] for r in placement["env_runners"]] == [here, here]
    rows = (run / "eval.csv").read_text().splitlines()
    head = rows[0].split(",")
    first = dict(zip(head, rows[1].split(","), strict=True))
    # step 0 is the classical line-up: the zeroed residual, evaluated on the same seeds
    assert first["steps"] == "0" and first["success_rate"] == first["classical_success_rate"]
    assert first["return"] == first["classical_return"]
    assert len(rows) == 3  # step 0 and the end
    assert list((run / "tb" / "RLlib_PPO").glob("events.out.tfevents.*"))
    steps = sorted(int(d.name[5:]) for d in (run / "checkpoints").glob("step_*"))
    assert steps[0] == 0 and steps[-1] == meta["steps"] and len(steps) >= 3
    # the filter's statistics: every learner sample of both runners, merged
    before = _pushes(run / "final")
    assert before >= meta["steps"]

    # resume: the counters, the filter and the weights continue from the last checkpoint
    last = run / "checkpoints" / f"step_{steps[-1]}"
    w_before = load_rllib_policy(last).module.pi.net.mlp[0].weight.detach().numpy().copy()
    assert np.abs(w_before).max() > 0  # it learnt away from the zeroed residual
    resume = ["train", "--resume", str(run), "--steps", "1152", "--no-progress"]
    assert main(resume) == 0
    meta2 = json.loads((run / "metadata.json").read_text())
    assert meta2["status"] == "done" and meta2["steps"] >= 1152
    assert meta2["steps"] - meta["steps"] < 768  # continued, not restarted
    assert _pushes(run / "final") > before
    w_after = load_rllib_policy(run / "final").module.pi.net.mlp[0].weight.detach().numpy()
    assert not np.array_equal(w_after, w_before)

    # export: the RLlib checkpoint -> the host's files; the RLModule against ONNX / NumPy
    out = tmp_path / "export"
    assert main(["export", str(run / "final"), "--out", str(out)]) == 0
    exported = json.loads((out / "policy.json").read_text())
    assert exported["engine"] == "rllib" and exported["env_id"] == ENV_ID
    assert exported["normalization"]["kind"] == "RLlib SharedMeanStdFilter"
    assert exported["network"]["layers"] == [[55, 32, "tanh"], [32, 32, "tanh"], [32, 6, "none"]]
    policy = load_rllib_policy(run / "final")
    rng = np.random.default_rng(0)
    from train.rllib_env import filter_arrays

    mean, std, _ = filter_arrays(policy.filter_state)
    z = rng.normal(0.0, 3.0, (4000, mean.size))
    z[:400][rng.random((400, mean.size)) < 0.1] *= 10.0  # past the clip
    obs = (mean + std * z).astype(np.float32)
    want = policy.predict(obs)
    assert want.std() > 1e-3
    got = ort.InferenceSession(str(out / "policy.onnx")).run(None, {"obs": obs})[0]
    assert np.abs(got - want).max() <= 1e-5
    for runtime in ("onnx", "numpy"):
        host = load_exported(out, runtime=runtime)
        host.check(55, "circle_pass", exported["residual_scale"], env_id=ENV_ID)
        assert np.abs(host.act(obs) - want).max() <= 1e-5
    # dragons evaluate: the export through the host's runtime plays the RLModule's episodes
    kw = {"max_frames": 90}
    res = evaluate_soccer([f"blue={run / 'final'}", f"blue={out}"], 2, 3, kw, progress=False)
    a, b = res.values()
    assert a["per_episode"] == b["per_episode"]


def test_rllib_refuses_what_it_cannot_map(tmp_path):
    from train.config import ConfigError, load_config
    from train.rllib_trainer import ppo_config

    cfg = load_config(None, ENV_ID, "ppo")
    ppo_config(cfg, 1)  # the shipped block maps (its rllib mapping)
    bare = {**cfg, "rllib": {}}
    with pytest.raises(ConfigError, match="'target_kl'"):
        ppo_config(bare, 1)
    with pytest.raises(ConfigError, match="'normalize.norm_reward'"):
        ppo_config({**bare, "target_kl": None}, 1)
    with pytest.raises(ConfigError, match="'policy_kwargs.ortho_init'"):
        ppo_config({**cfg, "policy_kwargs": {"ortho_init": True}}, 1)
    ppo_config(load_config(None, CP, "ppo"), 1)  # the skill envs' blocks map too
    lin = ppo_config({**cfg, "learning_rate": "lin_3e-4", "n_timesteps": 3000}, 1)
    assert lin.lr == [[0, 3e-4], [1000, 0.0]]  # to 0 at n_timesteps (env steps x 3 learners)
    with pytest.raises(ConfigError, match="not supported"):
        ppo_config(load_config(None, CP, "sac"), 1)
    with pytest.raises(ConfigError, match="unknown key 'buffer_size'"):
        ppo_config({**cfg, "rllib": {"buffer_size": 10}}, 1)


def test_rllib_skill_policy_runs_in_the_host(tmp_path, local_ray):
    """A skill env (one robot per field) trains on RLlib too, here with the sampling in the
    driver (0 env runners); its export drives the host's ResidualSkill (the free kick)."""
    from baselines.cli import main
    from baselines.host_freekick import host_episode
    from host.policy_runtime import load_exported
    from host.soccer import ResidualSkill, Soccer
    from train.rllib_policy import load_rllib_policy

    block = {
        "n_envs": 4,
        "n_timesteps": 128,
        "prior": "circle_pass",
        "residual_scale": [0.3, 0.3, 0.3, 2.0, 0.0, 0.0],
        "policy_kwargs": {"net_arch": [16, 16]},
        "normalize": {"norm_obs": True, "norm_reward": False},
        "n_steps": 32,
        "batch_size": 64,
        "n_epochs": 1,
        "eval_freq": 100_000,
        "eval_episodes": 2,
        "checkpoint_freq": 100_000,
        "env_kwargs": {"max_episode_seconds": 0.5},
    }
    cfg = tmp_path / "ppo.yml"
    cfg.write_text(yaml.safe_dump({CP: block}))
    run, out = tmp_path / "run", tmp_path / "export"
    argv = ["train", "--engine", "rllib", "--config", str(cfg), "--env-runners", "0"]
    assert main([*argv, "--out", str(run), "--no-progress"]) == 0
    assert main(["export", str(run), "--out", str(out)]) == 0
    exported = load_exported(out)
    assert exported.metadata["observation_blocks"][-1] == ["prior", 6]
    obs = np.random.default_rng(1).normal(0.0, 1.0, (500, exported.size)).astype(np.float32)
    want = load_rllib_policy(run).predict(obs)
    assert np.abs(exported.act(obs) - want).max() <= 1e-5
    assert isinstance(Soccer(policy=exported).residual, ResidualSkill)  # checks the fit

    class Counting:  # the export, counting the host's decisions
        def __init__(self, inner):
            self.inner, self.calls = inner, 0

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def act(self, o):
            self.calls += 1
            return self.inner.act(o)

    counted = Counting(exported)
    host_episode(3, 60, policy=counted)  # the free kick over loopback, the host's loop
    assert counted.calls > 0


def test_fields_env_ends_each_field_apart_and_restarts_it_a_step_later():
    """SoccerFieldsVectorEnv (no Ray needed): a field's episode ends with its flags and
    final observation, the other fields play on; the next step gives that field its new
    episode's first observation (reward 0, no flags), the prior alone having played it."""
    from train.rllib_env import SoccerFieldsVectorEnv

    ec = {
        "env_id": ENV_ID,
        "env_kwargs": {"max_frames": 30},
        "prior": "circle_pass",
        "residual_scale": 0.5,
    }
    env = SoccerFieldsVectorEnv(2, ec)
    agents = ["blue_0", "blue_1", "blue_2"]
    assert env.num_envs == 2 and env.agents == agents
    obs, infos = env.reset(seed=3)
    assert [sorted(o) for o in obs] == [agents, agents]
    zero = {a: np.zeros(6, np.float32) for a in agents}
    frames, ended = 0, [False, False]
    while not any(ended) and frames < 40:
        obs, rew, term, trunc, infos = env.step([zero, zero])
        ended = [t["__all__"] or u["__all__"] for t, u in zip(term, trunc, strict=True)]
        frames += 1
    assert any(ended) and frames <= 31
    i = ended.index(True)
    assert trunc[i]["__all__"] != term[i]["__all__"]
    assert all(trunc[i][a] == trunc[i]["__all__"] for a in agents)
    assert "success" in infos[i]["blue_0"]
    final = obs[i]["blue_0"].copy()
    obs, rew, term, trunc, infos = env.step([{} if e else zero for e in ended])  # as RLlib
    assert rew[i] == dict.fromkeys(agents, 0.0)
    assert not term[i]["__all__"] and not trunc[i]["__all__"]
    assert not np.array_equal(obs[i]["blue_0"], final)  # a new episode's observation
    env.close()
