"""Statistics for the result tables: intervals of a mean, and paired comparisons.

Two policies met on the same people (or seeds) are compared **paired** (DESIGN.md
section 10): the per-unit differences, their mean with a 95 % Student-t interval, how many
units each policy wins, and a Wilcoxon signed-rank test (scipy). :func:`paired` compares
two aligned arrays; :func:`paired_table` does it over a tidy long table, one row per
(group, policy, metric) against a baseline policy.

The reports read and print these rows through one set of helpers: :func:`side` (which side
of zero a paired interval lies on, the source of every verdict word), :func:`number`,
:func:`interval`, :func:`paired_cell` and :func:`paired_said`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd
from numpy.typing import ArrayLike
from scipy import stats


def t_quantile_975(df: int) -> float:
    """0.975 quantile of Student's t with ``df`` >= 1 degrees of freedom (scipy)."""
    return float(stats.t.ppf(0.975, df))


def mean_ci(x: ArrayLike) -> tuple[float, float, float]:
    """Mean and the 95 % Student-t confidence interval of the mean (NaN if empty; NaN
    bounds for one value)."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if x.size == 1:
        return m, math.nan, math.nan
    half = t_quantile_975(x.size - 1) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return m, m - half, m + half


#: The columns of :func:`paired` (and of every paired table), in order.
PAIRED_COLUMNS = ("n", "mean_diff", "ci_low", "ci_high", "wins", "losses", "ties", "wilcoxon_p")


def wilcoxon_p(diff: ArrayLike) -> float:
    """Two-sided p of the Wilcoxon signed-rank test of ``diff`` (scipy, zero differences
    dropped); NaN with fewer than two non-zero differences, where no test is possible."""
    d = np.asarray(diff, dtype=float)
    d = d[d != 0]
    if d.size < 2:
        return math.nan
    return float(stats.wilcoxon(d).pvalue)


def paired(a: ArrayLike, b: ArrayLike) -> dict[str, Any]:
    """``a`` against ``b``, paired element by element (the same people, in the same order).

    Returns n, the mean difference ``mean(a - b)`` with its 95 % Student-t interval (the
    interval of ``scipy.stats.ttest_rel(a, b)``), ``wins`` (a > b), ``losses`` (a < b),
    ``ties`` (a == b) and the Wilcoxon signed-rank p (:func:`wilcoxon_p`). Pairs with a NaN
    on either side are dropped.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"paired samples need the same shape, got {a.shape} and {b.shape}")
    d = (a - b)[~(np.isnan(a) | np.isnan(b))]
    m, lo, hi = mean_ci(d)
    return {
        "n": int(d.size),
        "mean_diff": m,
        "ci_low": lo,
        "ci_high": hi,
        "wins": int((d > 0).sum()),
        "losses": int((d < 0).sum()),
        "ties": int((d == 0).sum()),
        "wilcoxon_p": wilcoxon_p(d),
    }


def paired_table(
    long: pd.DataFrame,
    unit: str,
    policy: str,
    values: str | Sequence[str],
    baseline: str,
    by: Sequence[str] = (),
) -> pd.DataFrame:
    """Every policy against ``baseline`` on the same units, per group of ``by``.

    ``long`` has one row per (groups..., policy, unit) with the metric columns ``values``;
    a unit is a person or a seed, met by both policies. One output row per group, policy
    (other than the baseline; a group without the baseline gives none) and metric: the
    ``by`` columns, ``policy``, ``baseline``, ``metric`` and :data:`PAIRED_COLUMNS` of
    :func:`paired` (policy minus baseline). Units only one policy met are left out.
    """
    cols = [values] if isinstance(values, str) else list(values)
    rows = []
    groups = long.groupby(list(by), sort=False, dropna=False) if by else [((), long)]
    for key, g in groups:
        keys = dict(zip(by, key if isinstance(key, tuple) else (key,), strict=True))
        if baseline not in set(g[policy]):
            continue
        for col in cols:
            wide = g.pivot_table(index=unit, columns=policy, values=col, aggfunc="mean", dropna=False)
            for name in [p for p in dict.fromkeys(g[policy]) if p != baseline]:
                pair = wide[[name, baseline]].dropna()
                res = paired(pair[name].to_numpy(), pair[baseline].to_numpy())
                rows.append({**keys, "policy": name, "baseline": baseline, "metric": col, **res})
    return pd.DataFrame(rows, columns=[*by, "policy", "baseline", "metric", *PAIRED_COLUMNS])


def bootstrap_ci(x: ArrayLike, seed: int = 0, resamples: int = 9999) -> tuple[float, float, float]:
    """Mean and the 95 % bootstrap (BCa, scipy) interval of the mean, seeded.

    A bootstrap interval of a mean lies within the sample's range, so the interval of a
    quantity that cannot be negative (a tracking error, a peak force) stays non-negative,
    unlike a Student-t interval of a few people. NaN bounds with fewer than two values or
    when every value is equal (the interval is then the value itself)."""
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
        res = stats.bootstrap((x,), np.mean, n_resamples=resamples, method="percentile", random_state=seed)
        low, high = float(res.confidence_interval.low), float(res.confidence_interval.high)
    return m, low, high


# ----------------------------------------------------------- words and cells of the reports
#: The three readings of a paired 95 % interval (:func:`side`).
SIDES = ("ahead", "behind", "undecided")


def side(ci_low: float, ci_high: float) -> str:
    """Which side of zero a paired difference's 95 % interval lies on: ``"ahead"`` (the whole
    interval above zero: the first policy wins), ``"behind"`` (below zero) or
    ``"undecided"`` (it spans zero, or is NaN). Every verdict word of the reports (beats,
    ahead, behind, holds, ...) is read through this one function."""
    if ci_low > 0:
        return "ahead"
    if ci_high < 0:
        return "behind"
    return "undecided"


def number(x: float, digits: int = 3, sign: bool = False) -> str:
    """A float for a table or a sentence: ``digits`` decimals; ``x.xxe±yy`` where fixed
    decimals would show none of it (below 10^-digits) or too many (10^5 and above); "–" for NaN;
    a leading "+" on non-negative values when ``sign``."""
    if math.isnan(x):
        return "–"
    plus = "+" if sign else ""
    if x != 0 and (abs(x) >= 1e5 or abs(x) < 10 ** (-digits)):
        return f"{x:{plus}.2e}"
    return f"{x:{plus}.{digits}f}"


def interval(m: float, lo: float, hi: float, digits: int = 3, sign: bool = False) -> str:
    """``m [lo, hi]`` (each by :func:`number`); ``m`` alone when a bound is NaN."""
    if math.isnan(lo) or math.isnan(hi):
        return number(m, digits, sign)
    return f"{number(m, digits, sign)} [{number(lo, digits, sign)}, {number(hi, digits, sign)}]"


def paired_cell(r: Any, digits: int = 3) -> str:
    """One paired row (:data:`PAIRED_COLUMNS`) as a table cell: ``Δ [low, high], wins/n
    (ties), p = ...``; "–" for a missing row."""
    if r is None or math.isnan(float(r.mean_diff)):
        return "–"
    ties = f" ({int(r.ties)} ties)" if r.ties else ""
    p = "" if math.isnan(float(r.wilcoxon_p)) else f", p = {r.wilcoxon_p:.2g}"
    cell = interval(float(r.mean_diff), float(r.ci_low), float(r.ci_high), digits)
    return f"{cell}, {int(r.wins)}/{int(r.n)}{ties}{p}"


def paired_said(r: Any, wilcoxon: bool = True) -> str:
    """One paired row in a sentence: ``+Δ [+low, +high] (ahead for wins of n, Wilcoxon p = ...)``."""
    p = f", Wilcoxon p = {r.wilcoxon_p:.2g}" if wilcoxon and not math.isnan(float(r.wilcoxon_p)) else ""
    return (
        f"{interval(float(r.mean_diff), float(r.ci_low), float(r.ci_high), sign=True)} "
        f"(ahead for {int(r.wins)} of {int(r.n)}{p})"
    )
