"""Thin Gymnasium views of the tasks (:mod:`envs.tasks`) over one core.

- :mod:`envs.views.skill`: the skill envs, a ``VectorEnv`` over K fields and the
  ``gym.Env`` that is its one-field view.
"""
