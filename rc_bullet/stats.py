"""Confidence intervals: Wilson's for success rates, Student's t for means over seeds."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import stats


def wilson_bounds(successes, n, z: float):
    """Wilson score interval ``(low, high)`` of a proportion, ``z`` standard errors wide;
    elementwise on arrays (``n`` must be > 0), unclipped."""
    p = successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return centre - half, centre + half


def wilson(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a binomial proportion, within [0, 1]."""
    if n == 0:
        return (0.0, 1.0)
    lo, hi = wilson_bounds(successes, n, z)
    return (max(0.0, float(lo)), min(1.0, float(hi)))


def mean_ci(
    values: Sequence[float], bounds: tuple[float, float] | None = None
) -> tuple[float, float, float]:
    """Mean and 95 % Student-t interval over seeds (the interval is the mean for one value),
    clipped to ``bounds`` where given (success rates: (0, 1); with two seeds t is 12.7 and
    the interval can reach past 100 %)."""
    v = np.asarray(values, dtype=float)
    m = float(v.mean())
    if len(v) < 2:
        return m, m, m
    half = float(stats.t.ppf(0.975, len(v) - 1) * v.std(ddof=1) / math.sqrt(len(v)))
    lo, hi = m - half, m + half
    if bounds is not None:
        lo, hi = max(bounds[0], lo), min(bounds[1], hi)
    return m, lo, hi


__all__ = ["mean_ci", "wilson", "wilson_bounds"]
