"""What every task shares: start-condition keywords with physical limits, typed configs.

A *start keyword* is a value or a ``(low, high)`` range sampled uniformly per episode
(:func:`sample_range`); every one has a physical range (:class:`Limit`), and a value or
range end outside it is refused with a ``ValueError`` naming the keyword, the value and the
range (:func:`check_start`).

A task config is a frozen dataclass with its reward weights nested in a frozen weights
dataclass; :func:`override` builds a new one from keyword overrides, where a reward weight
is named either ``weights=<Weights>`` or flat as ``reward_<term>_weight`` (the envs'
keywords since v0).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar, TypeVar

import numpy as np

from classical.field import BallConfig
from firmware_model.config import FRAME_RATE_HZ, GeometryConfig

ROBOT_BALL_CLEARANCE_M = math.ceil(1e3 * (GeometryConfig().radius_m + BallConfig().radius_m)) / 1e3
"""A ball centre closer to a robot's centre than this (hull radius + ball radius, up to the
next mm: 0.111 m) is inside the robot: the least start distance of a robot from the ball."""

BALL_AT_FRONT_M = math.ceil(1e3 * (GeometryConfig().front_distance_m + BallConfig().radius_m)) / 1e3
"""The robot centre to a ball touching its flat front (up to the next mm: 0.103 m)."""

Range = float | tuple[float, float]
"""A start keyword: a value, or a ``(low, high)`` range sampled uniformly per episode."""

C = TypeVar("C")

TWO_PI = 2.0 * math.pi


@dataclass(frozen=True)
class Limit:
    """The physical range of a start keyword (both ends allowed).

    Attributes:
        low, high: the range.
        unit: the unit, for messages and the docs.
        why: what makes it the range.
    """

    low: float
    high: float
    unit: str
    why: str

    def __str__(self) -> str:
        return f"[{self.low:g}, {self.high:g}] {self.unit} ({self.why})"


class TaskConfig:
    """What the task configs (frozen dataclasses) share; ``limits`` names their start
    keywords, in the order they are drawn, with their physical ranges."""

    limits: ClassVar[dict[str, Limit]]
    max_episode_seconds: float
    weights: Any

    def _check_starts(self) -> None:
        """Check every start keyword (in ``__post_init__``), keeping its normal form."""
        for name, limit in self.limits.items():
            object.__setattr__(self, name, check_start(name, getattr(self, name), limit))

    def _check_horizon_and_weights(self) -> None:
        """Check ``max_episode_seconds`` (keeping it as a float) and every reward weight
        (in ``__post_init__``, after the task's own figures)."""
        object.__setattr__(self, "max_episode_seconds", check_horizon(self.max_episode_seconds))
        check_weights(self.weights)

    @property
    def starts(self) -> dict[str, Range]:
        """The start keywords, in the order they are drawn."""
        return {name: getattr(self, name) for name in self.limits}

    @property
    def max_frames(self) -> int:
        """The horizon in frames."""
        return int(round(self.max_episode_seconds * FRAME_RATE_HZ))

    def replace(self: C, **overrides: Any) -> C:
        """This config with keyword overrides (weights also as ``reward_<term>_weight``)."""
        return override(self, overrides)


def sample_range(rng: np.random.Generator, value: Range, name: str) -> float:
    """A start-condition keyword: a value, or a ``(low, high)`` range sampled uniformly."""
    if isinstance(value, (tuple, list)):
        if len(value) != 2:
            raise ValueError(f"{name} must be a number or a (low, high) pair, got {value!r}")
        low, high = float(value[0]), float(value[1])
        if not (np.isfinite(low) and np.isfinite(high) and low <= high):
            raise ValueError(f"{name} must satisfy low <= high, got {value!r}")
        return float(rng.uniform(low, high)) if high > low else low
    v = float(value)
    if not np.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def check_start(name: str, value: Any, limit: Limit) -> Range:
    """``value`` as a float or a ``(low, high)`` tuple, checked against ``limit``.

    Raises:
        ValueError: not a number or a pair, not finite, ``low > high`` (the messages of
            :func:`sample_range`), or outside ``limit`` (naming the keyword, the value and
            the range).
    """
    if isinstance(value, (tuple, list)):
        sample_range(np.random.default_rng(0), value, name)  # shape and order
        ends: tuple[float, ...] = (float(value[0]), float(value[1]))
        out: Range = (ends[0], ends[1])
    elif isinstance(value, str) or value is None:
        raise ValueError(f"{name} must be a number or a (low, high) pair, got {value!r}")
    else:
        out = sample_range(np.random.default_rng(0), value, name)
        ends = (out,)
    if any(not limit.low <= v <= limit.high for v in ends):
        raise ValueError(f"{name}={value!r} is outside its physical range {limit}")
    return out


def check_number(name: str, value: Any, low: float, high: float, what: str) -> float:
    """A finite number in ``[low, high]`` (``what`` says the range in words).

    Raises:
        ValueError: naming the keyword, the value and the range.
    """
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number {what}, got {value!r}") from None
    if not (math.isfinite(v) and low <= v <= high):
        raise ValueError(f"{name} must be a number {what}, got {value!r}")
    return v


def check_horizon(value: Any) -> float:
    """``max_episode_seconds``: a finite number > 0."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"max_episode_seconds must be > 0, got {value!r}") from None
    if not (v > 0 and math.isfinite(v)):
        raise ValueError(f"max_episode_seconds must be > 0, got {value!r}")
    return v


def check_weights(weights: Any) -> None:
    """Every reward weight finite."""
    for f in dataclasses.fields(weights):
        check_number(f"reward_{f.name}_weight", getattr(weights, f.name), -math.inf,
                     math.inf, "(finite)")  # fmt: skip


def override(config: C, overrides: Mapping[str, Any]) -> C:
    """``config`` with keyword overrides (``dataclasses.replace``), reward weights also by
    their flat names ``reward_<term>_weight``.

    Raises:
        TypeError: an unknown keyword (naming it and the known ones).
        ValueError: a value the config refuses.
    """
    fields = {f.name for f in dataclasses.fields(config)}
    weights = config.weights
    weight_names = {f"reward_{f.name}_weight": f.name for f in dataclasses.fields(weights)}
    plain, flat = {}, {}
    for key, value in overrides.items():
        if key in weight_names:
            flat[weight_names[key]] = value
        elif key in fields:
            plain[key] = value
        else:
            known = sorted(fields | set(weight_names))
            raise TypeError(
                f"{type(config).__name__} got an unknown keyword {key!r}; known: {known}"
            )
    if flat:
        base = plain.get("weights", weights)
        plain["weights"] = dataclasses.replace(base, **flat)
    return dataclasses.replace(config, **plain) if plain else config


def const(value: float) -> np.ndarray:
    """A 0-d float64 array: NumPy combines it with an array in about a third of the time
    it takes for a Python float (same result, bit for bit)."""
    return np.array(value, dtype=np.float64)


_PI, _TWO_PI = const(math.pi), const(TWO_PI)


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to ``[-pi, pi)`` (the scalar envs' ``(a + pi) % 2pi - pi``, bit for bit)."""
    return np.mod(angle + _PI, _TWO_PI) - _PI


def unit(angle: float) -> np.ndarray:
    """The unit vector at ``angle``."""
    return np.array([math.cos(angle), math.sin(angle)])
