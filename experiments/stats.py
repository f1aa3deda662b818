"""Small statistics helpers for the result tables."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

# Two-sided 97.5 % quantiles of Student's t for small samples (df 1..30); beyond, 1.96.
_T975 = [
    12.706,
    4.303,
    3.182,
    2.776,
    2.571,
    2.447,
    2.365,
    2.306,
    2.262,
    2.228,
    2.201,
    2.179,
    2.160,
    2.145,
    2.131,
    2.120,
    2.110,
    2.101,
    2.093,
    2.086,
    2.080,
    2.074,
    2.069,
    2.064,
    2.060,
    2.056,
    2.052,
    2.048,
    2.045,
    2.042,
]


def t_quantile_975(df: int) -> float:
    """0.975 quantile of Student's t with ``df`` degrees of freedom (table, then normal)."""
    return _T975[df - 1] if 1 <= df <= len(_T975) else 1.959964


def mean_ci(x: ArrayLike) -> tuple[float, float, float]:
    """Mean and the 95 % Student-t confidence interval of the mean (NaN if empty)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if x.size == 1:
        return m, math.nan, math.nan
    half = t_quantile_975(x.size - 1) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return m, m - half, m + half


def bootstrap_ci(x: ArrayLike, seed: int = 0, resamples: int = 9999) -> tuple[float, float, float]:
    """Mean and the 95 % bootstrap (BCa, scipy) interval of the mean, seeded.

    A bootstrap interval of a mean lies within the sample's range, so the interval of a
    quantity that cannot be negative (a tracking error, a peak force) stays non-negative,
    unlike a Student-t interval of a few people. NaN bounds with fewer than two values or
    when every value is equal (the interval is then the value itself)."""
    from scipy import stats

    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if x.size < 2 or np.all(x == x[0]):
        return m, math.nan, math.nan
    res = stats.bootstrap(
        (x,), np.mean, confidence_level=0.95, n_resamples=resamples, method="BCa", random_state=seed
    )
    low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    if not (math.isfinite(low) and math.isfinite(high)):  # BCa degenerate: percentile instead
        res = stats.bootstrap(
            (x,), np.mean, n_resamples=resamples, method="percentile", random_state=seed
        )
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return m, low, high
