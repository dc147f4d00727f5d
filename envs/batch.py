"""The batched core under its old name: :class:`envs.core.Core` over K fields.

Kept so that ``from envs.batch import BatchCore, field_generators`` goes on working until
the views import :mod:`envs.core` directly.
"""

from __future__ import annotations

from envs.core import Core, field_generators

__all__ = ["BatchCore", "field_generators"]

BatchCore = Core
