"""Former home of :class:`SoccerVectorEnv`, now :mod:`envs.views.soccer` (re-exported here
until the callers import it from there; delete at integration)."""

from envs.views.soccer import SoccerVectorEnv

__all__ = ["SoccerVectorEnv"]
