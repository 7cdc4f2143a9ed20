"""Cycle (flip-book) child index and morph weight (spec §5.6, §5.7)."""

from __future__ import annotations

import math
from collections.abc import Iterable


def cycle_index(K: float, n: int, *, compat_booga: bool = False) -> int:
    """Index of the shown child for summed ticks K and n children.

    Q12: for K >= 0 this is the code's trunc(K*n) rem n (so K = 1 wraps to child 0). For K < 0
    we use floor, so every slot is one child wide; `compat_booga` keeps the truncation, which
    holds child 0 for two slots around K = 0. A non-finite K shows child 0.
    """
    if n <= 0:
        raise ValueError("a cycle needs at least one child")
    x = K * n
    if not math.isfinite(x):
        return 0
    if compat_booga:
        i = math.trunc(x) % n if x >= 0 else -(math.trunc(-x) % n)  # C++ (long) and %
        return i + n if i < 0 else i
    return math.floor(x) % n


def morph_weight(terms: Iterable[tuple[float, float]]) -> float:
    """K = clamp(sum of ticks_i * alpha_i, 0, 1) over (ticks, alpha) pairs in action order."""
    total = 0.0
    for ticks, alpha in terms:
        total += ticks * alpha
    return min(max(total, 0.0), 1.0)


def morph_mix(a: float, b: float, K: float) -> float:
    """Morph parameter interpolation (1 - K)*a + K*b, in the original's form."""
    return (1 - K) * a + K * b
