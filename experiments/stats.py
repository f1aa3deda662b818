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
