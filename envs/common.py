"""Legacy name of :mod:`envs.priors` (re-exports it; importers switch, then this goes)."""

from envs.priors import (  # noqa: F401
    PRIORS,
    Controller,
    Prior,
    go_to_ball,
    known_priors,
    reset_prior,
    resolve_prior,
    sample_range,
    stand_still,
)
