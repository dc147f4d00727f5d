"""The batched core under its old name: :class:`envs.core.Core` over K fields.

Kept so that ``from envs.batch import BatchCore, field_generators`` goes on working until
the views import :mod:`envs.core` directly.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from envs.core import Core

__all__ = ["BatchCore", "field_generators"]

BatchCore = Core


def field_generators(
    core: Core, seed: int | Sequence[int], n_fields: int
) -> list[np.random.Generator]:
    """The seeding of the batched facades' ``reset(seed=...)``: field ``i``'s episode
    generator is Gymnasium's ``np_random(seed + i)`` (or ``np_random(seed[i])`` for a
    sequence), as the scalar env's ``reset(seed=seed + i)`` would make it, and the core's
    noise generator is reseeded with the first field's seed.

    Raises:
        ValueError: a sequence of the wrong length.
    """
    from gymnasium.utils import seeding

    if isinstance(seed, (list, tuple, np.ndarray)):
        seeds = [int(s) for s in seed]
    else:
        seeds = [int(seed) + i for i in range(n_fields)]
    if len(seeds) != n_fields:
        raise ValueError(f"expected {n_fields} seeds, got {len(seeds)}")
    core.seed(seeds[0])
    return [seeding.np_random(s)[0] for s in seeds]
