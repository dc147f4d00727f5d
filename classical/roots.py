"""Root finders on a scalar residual with its derivative, as :func:`classical.kick_plan.plan`
solves Eq. (1) for the kick time ``T``: a growing-step scan for the first sign change, then
bisection or Newton's method safeguarded by bisection on that bracket."""

from __future__ import annotations

import math
from collections.abc import Callable

__all__ = ["Residual", "bisect", "newton", "scan"]

Residual = Callable[[float], tuple[float, float]]
"""``T -> (f(T), f'(T))``."""


def scan(f: Residual, t_lo: float, t_cap: float) -> tuple[float, float, float] | None:
    """The first sign change of ``f`` from ``t_lo`` (where ``f < 0``) in growing steps
    (0.05 s, doubling): ``(t_a, t_b, f(t_b))`` with ``f(t_a) < 0 <= f(t_b)``, or None when
    ``f`` stays negative up to ``t_cap``."""
    t_a = t_lo
    step = 0.05
    while True:
        t_b = min(t_a + step, t_cap)
        f_b, _ = f(t_b)
        if f_b >= 0.0:
            return t_a, t_b, f_b
        if t_b >= t_cap:
            return None
        t_a = t_b
        step *= 2.0


def bisect(
    f: Residual, t_a: float, t_b: float, max_iter: int, tol: float
) -> tuple[float, int, bool, float]:
    """Bisection on ``[t_a, t_b]`` (``f(t_a) < 0 <= f(t_b)``) until the bracket is at most
    ``tol`` wide or ``max_iter`` halvings: ``(T, iterations, converged, f(T))``."""
    iterations = 0
    converged = False
    while iterations < max_iter:
        iterations += 1
        T = 0.5 * (t_a + t_b)
        fm, _ = f(T)
        if fm < 0.0:
            t_a = T
        else:
            t_b = T
        if t_b - t_a <= tol:
            converged = True
            break
    T = 0.5 * (t_a + t_b)
    res, _ = f(T)
    return T, iterations, converged, res


def newton(
    f: Residual, t_a: float, t_b: float, T0: float, max_iter: int, tol: float
) -> tuple[float, int, bool, float]:
    """Newton's method from ``T0`` (clipped into ``[t_a, t_b]``), safeguarded by bisection,
    until a step is at most ``tol`` or ``max_iter`` steps: ``(T, iterations, converged,
    f(T))``."""
    iterations = 0
    converged = False
    T = min(max(T0, t_a), t_b)
    fT, dfT = f(T)
    newton_last = True
    prev_abs = math.inf
    while iterations < max_iter:
        if fT < 0.0:
            t_a = T
        else:
            t_b = T
        # Newton, unless the last Newton step did not halve |f| or this one leaves the
        # bracket: then bisect (the safe fallback)
        T_new = T - fT / dfT if dfT > 0.0 else math.nan
        use_newton = (t_a < T_new < t_b) and not (newton_last and abs(fT) > 0.5 * prev_abs)
        if not use_newton:
            T_new = 0.5 * (t_a + t_b)
        newton_last = use_newton
        step_size = abs(T_new - T)
        prev_abs = abs(fT)
        T = T_new
        fT, dfT = f(T)
        iterations += 1
        if step_size <= tol or fT == 0.0:
            converged = True
            break
    return T, iterations, converged, fT
