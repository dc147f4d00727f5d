"""Issue 11: the throw-in free kick through two processes on 127.0.0.1 alone.

``dragons sim --serve`` and ``dragons host`` as subprocesses (:func:`baselines.host_freekick.
two_process_episodes`): each of CirclePass-v0's starts is teleported by ``SimulatorCommand``
under HALT, a DIRECT_FREE_BLUE referee message starts the kick and the pass is judged from
the SSL-Vision packets, every packet of them (as the env judges every frame). The check is
behavioural: the host receives at least as many passes as the in-process env on the same
starts, less one (real time, so a restart's outcome can differ from the env's by the vision
noise; no timing is asserted), classical and with the exported residual. (The residual's
earlier 12 of 20 was the judge's: it looked at the latest ball once every 0.1 s and missed
passes that reached the receiver and bounced off; ``results/host/freekick_factors.md``.)
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
N = 4


def _world(kicker_xy, other_xy, t: float):
    import numpy as np

    from host.world_state import WorldArrays

    rows = np.array([[*kicker_xy, 0.0, 0.0, 0.0, 0.0], [*other_xy, 0.0, 0.0, 0.0, 0.0]])
    return WorldArrays(t=t, ball=np.array([0.0, 0.0, 0.0215, 0.0, 0.0, 0.0]), ball_visible=True,
                       robot_ids=np.array([0, 1]), robot_team=np.zeros(2, dtype=np.int8),
                       robots=rows, robot_visible=np.ones(2, dtype=bool))  # fmt: skip


def test_a_free_kick_after_halt_assigns_its_roles_anew():
    """Roles from normal play before a HALT (robot 1 nearest the ball: the kicker) are not
    latched into the free kick after it, whose robot 0 now lies nearest (the teleported
    start of the two-process check)."""
    from host.referee import Strategy
    from host.soccer import Role, Soccer

    soccer = Soccer()
    soccer.step(_world((-4.0, 0.0), (-0.5, 0.0), 0.0), Strategy.NORMAL_PLAY)
    assert soccer.roles[1] is Role.KICKER
    soccer.step(_world((-4.0, 0.0), (-0.5, 0.0), 0.1), Strategy.HALT)
    soccer.step(_world((-0.2, 0.0), (-2.0, 1.0), 0.2), Strategy.FREE_KICK_OURS)
    assert soccer.roles == {0: Role.KICKER, 1: Role.RECEIVER}


@pytest.mark.slow
@pytest.mark.parametrize("residual", [False, True], ids=["classical", "residual"])
def test_two_process_free_kicks_pass_about_as_often_as_the_env(tmp_path, residual):
    from baselines.host_freekick import env_episodes, two_process_episodes

    policy = policy_dir = None
    if residual:
        from host.policy_runtime import load_exported
        from train.export import export_policy

        policy_dir = tmp_path / "export"
        export_policy(ROOT / "policies" / "CirclePass-v0", policy_dir)
        policy = load_exported(policy_dir)
    env = env_episodes(N, 0, policy)
    host = two_process_episodes([start for _, start in env], policy_dir, log=None)
    wins = sum(s for s, _ in env)
    got = sum(s for s, _ in host)
    assert len(host) == N
    assert sum(k for _, k in host) >= N - 1, f"host kicked: {host}"
    assert got >= wins - 1, f"host {got}/{N} vs env {wins}/{N}: {host}"
