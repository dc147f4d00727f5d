"""The tasks, each written once over arrays of K fields: a frozen config (with
``default_config()`` and keyword overrides), the start sampler, the named reward terms,
the metrics and termination. The Gymnasium envs of :mod:`envs.views` are views of them.

- :mod:`envs.tasks.dynamic_kick`: ``RoboDragons/DynamicKick-v0``.
- :mod:`envs.tasks.circle_pass`: ``RoboDragons/CirclePass-v0``.
"""
