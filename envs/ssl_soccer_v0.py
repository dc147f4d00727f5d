"""``ssl_soccer_v0``: the PettingZoo multi-robot env (PettingZoo's module convention).

``parallel_env(...)`` builds the :class:`pettingzoo.ParallelEnv`
(:class:`envs.views.soccer.SSLSoccerEnv`, the one-field view of the soccer task of
:mod:`envs.tasks.soccer`); ``env(...)`` wraps it with
:func:`pettingzoo.utils.conversions.parallel_to_aec`. The spec (agents, spaces,
scenarios, rewards, termination, keywords, version history) is the docstring of
:class:`~envs.views.soccer.SSLSoccerEnv`.
"""

from __future__ import annotations

from typing import Any

from pettingzoo import AECEnv
from pettingzoo.utils.conversions import parallel_to_aec

from envs.tasks.referee import RESTART_BALL_GAP_M
from envs.tasks.soccer_config import GOAL_MODES, REWARD_TERMS, SCENARIOS
from envs.views.soccer import SSLSoccerEnv

__all__ = [
    "GOAL_MODES",
    "RESTART_BALL_GAP_M",
    "REWARD_TERMS",
    "SCENARIOS",
    "SSLSoccerEnv",
    "env",
    "parallel_env",
]


def parallel_env(scenario: str = "throw_in", **kwargs: Any) -> SSLSoccerEnv:
    """The parallel env (:class:`SSLSoccerEnv`; its docstring lists every keyword).

    Raises:
        TypeError: an unknown keyword, named in the message.
        ValueError: a value out of its domain or range (keyword, value and range named).
    """
    return SSLSoccerEnv(scenario, **kwargs)


def env(scenario: str = "throw_in", **kwargs: Any) -> AECEnv:
    """The AEC form: :func:`parallel_env` wrapped with ``parallel_to_aec`` (PettingZoo's
    convention; ``OrderEnforcingWrapper`` included)."""
    return parallel_to_aec(parallel_env(scenario, **kwargs))
