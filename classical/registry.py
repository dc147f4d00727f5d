"""The named registry of classical skills.

Every skill is a class whose instances are priors/drivers for the envs (``envs.priors``):
``skill.reset(target)`` at the start of an episode (``target``: the point G to kick to, or
the receiver's position for a pass), then ``skill(world, row) -> RobotCommand`` once a frame,
reading only the tracker's world (:class:`classical.world_state.WorldArrays`) and the shared
configs. The same objects run on the host.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def _dynamic_kick(**kwargs: Any):
    from classical.dynamic_kick import DynamicKick

    return DynamicKick(**kwargs)


def _circle_pass(**kwargs: Any):
    from classical.circle_pass import CirclePass

    return CirclePass(**kwargs)


def _traditional_throw_in(**kwargs: Any):
    from classical.throw_in import TraditionalThrowIn

    return TraditionalThrowIn(**kwargs)


SKILLS: dict[str, Callable[..., Any]] = {
    "dynamic_kick": _dynamic_kick,
    "circle_pass": _circle_pass,
    "traditional_throw_in": _traditional_throw_in,
}
"""Skill name -> factory (keyword arguments go to the skill's constructor)."""
