"""Statistics for the result tables: intervals of a mean, and paired comparisons.

Two policies met on the same people (or seeds) are compared **paired** (DESIGN.md
section 10): the per-unit differences, their mean with a 95 % Student-t interval, how many
units each policy wins, and a Wilcoxon signed-rank test (scipy). :func:`paired` compares
two aligned arrays; :func:`paired_table` does it over a tidy long table, one row per
(group, policy, metric) against a baseline policy.

The reports read and print these rows through one set of helpers: :func:`side` (which side
of zero a paired interval lies on), :func:`reading` (the same, unless the safety monitor
stopped an episode of either policy: the source of every verdict word), :func:`stopped_said`
(what is said instead), :func:`number`, :func:`interval`, :func:`paired_cell` and
:func:`paired_said`.

**Safety stops.** An episode the safety monitor stops (:mod:`controllers.safety`) ends early
and its stopping step's reward carries the stop penalty (10 per action step left), so its
mean reward is not a performance to rank. A table of runs counts them in its
``safety_stops`` column (1 for a stopped episode, 0 otherwise;
:func:`experiments.evaluation.episodes.episode_metrics`); :func:`paired_table` carries each
side's count (:data:`STOP_COLUMNS`), and no verdict calls a policy ahead of, or behind, another
in a comparison where either had a stopped episode: :func:`reading` says ``"stopped"`` there,
and :func:`stopped_said` says by how many episodes.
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
#: A run table's count of the safety monitor's stops (1 per stopped episode, 0 otherwise).
STOPS = "safety_stops"
#: The columns :func:`paired_table` adds after :data:`PAIRED_COLUMNS`: each side's episodes
#: over the paired units and how many of them the safety monitor stopped.
STOP_COLUMNS = ("episodes", "stops", "baseline_episodes", "baseline_stops")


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
    ``by`` columns, ``policy``, ``baseline``, ``metric``, :data:`PAIRED_COLUMNS` of
    :func:`paired` (policy minus baseline) and :data:`STOP_COLUMNS`: each side's rows over the
    paired units and how many of them the safety monitor stopped (the :data:`STOPS` column of
    ``long``; none where ``long`` has no such column). Units only one policy met are left out.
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
                counts = stop_counts(g, unit, policy, name, baseline, pair.index)
                rows.append({**keys, "policy": name, "baseline": baseline, "metric": col, **res, **counts})
    return pd.DataFrame(rows, columns=[*by, "policy", "baseline", "metric", *PAIRED_COLUMNS, *STOP_COLUMNS])


def stop_counts(
    g: pd.DataFrame, unit: str, policy: str, name: str, baseline: str, units: Sequence[Any] | pd.Index
) -> dict[str, int]:
    """:data:`STOP_COLUMNS` of ``name`` against ``baseline`` in the run table ``g``: each
    side's rows whose ``unit`` is in ``units`` and how many of them were stopped (the
    :data:`STOPS` column; 0 where ``g`` has none)."""
    on = g[unit].isin(list(units))
    out = {}
    for who, prefix in ((name, ""), (baseline, "baseline_")):
        rows = g[on & (g[policy] == who)]
        stopped = rows[STOPS].fillna(0).to_numpy(float).sum() if STOPS in rows else 0.0
        out[f"{prefix}episodes"], out[f"{prefix}stops"] = len(rows), int(round(float(stopped)))
    return out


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
    ``"undecided"`` (it spans zero, or is NaN). The verdict words of the reports (beats,
    ahead, behind, holds, ...) read it through :func:`reading`, which first asks whether the
    safety monitor stopped either side."""
    if ci_low > 0:
        return "ahead"
    if ci_high < 0:
        return "behind"
    return "undecided"


#: The readings of a comparison (:func:`reading`): :data:`SIDES`, and ``"stopped"``.
READINGS = (*SIDES, "stopped")


def reading(ci_low: float, ci_high: float, stops: float = 0, baseline_stops: float = 0) -> str:
    """The verdict of a comparison: :func:`side` of its 95 % interval (``"ahead"``,
    ``"behind"``, ``"undecided"``), unless the safety monitor stopped any episode of either
    side (``stops``: the first policy's stopped episodes in the comparison,
    ``baseline_stops``: the other's; NaN counts as none): then ``"stopped"``, whatever the
    interval. A stopped episode's reward carries the stop penalty, so neither side is called
    ahead of or behind the other there; :func:`stopped_said` says what happened instead.
    Every verdict word of the reports that judges a policy is read through this function."""
    if _count(stops) > 0 or _count(baseline_stops) > 0:
        return "stopped"
    return side(ci_low, ci_high)


def stopped_said(
    stops: float,
    episodes: float,
    baseline_stops: float = 0,
    baseline_episodes: float = 0,
    policy: str = "",
    baseline: str = "the baseline",
) -> str:
    """What a report says instead of a verdict where :func:`reading` is ``"stopped"``:
    ``"stopped by the safety monitor in k of n episodes"`` (``"<policy> was stopped ..."`` when
    ``policy`` is given), and ``"<baseline> was stopped by the safety monitor in j of m
    episodes"`` where the other side was stopped too (or alone); "" where neither was."""
    parts = []
    if _count(stops) > 0:
        who = f"{policy} was " if policy else ""
        parts.append(f"{who}stopped by the safety monitor in {_count(stops)} of {_count(episodes)} episodes")
    if _count(baseline_stops) > 0:
        parts.append(
            f"{baseline} was stopped by the safety monitor in {_count(baseline_stops)} of "
            f"{_count(baseline_episodes)} episodes"
        )
    return "; ".join(parts)


def row_reading(r: Any) -> str:
    """:func:`reading` of a paired row (:data:`PAIRED_COLUMNS` and, where present,
    :data:`STOP_COLUMNS`: a table written before the monitor has none and counts no stop)."""
    return reading(float(r.ci_low), float(r.ci_high), row_count(r, "stops"), row_count(r, "baseline_stops"))


def row_stopped_said(r: Any, policy: str = "", baseline: str = "the baseline") -> str:
    """:func:`stopped_said` of a paired row's :data:`STOP_COLUMNS` ("" without a stop)."""
    return stopped_said(row_count(r, "stops"), row_count(r, "episodes"), row_count(r, "baseline_stops"),
                        row_count(r, "baseline_episodes"), policy, baseline)  # fmt: skip


def row_count(r: Any, name: str) -> float:
    """A row's count ``name`` (a :data:`STOP_COLUMNS` field; 0 where the row has no such field,
    as a table written before the safety monitor)."""
    value = r.get(name, 0) if isinstance(r, dict) else getattr(r, name, 0)
    return 0.0 if value is None else float(value)


def _count(x: float) -> int:
    """A count (NaN and None: 0)."""
    return 0 if x is None or (isinstance(x, float) and math.isnan(x)) else int(round(float(x)))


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
    (ties), p = ...``, and ``; stopped k/n`` (``; baseline stopped j/m``) where the safety
    monitor stopped episodes of the policy (of the baseline); "–" for a missing row."""
    if r is None or math.isnan(float(r.mean_diff)):
        return "–"
    ties = f" ({int(r.ties)} ties)" if r.ties else ""
    p = "" if math.isnan(float(r.wilcoxon_p)) else f", p = {r.wilcoxon_p:.2g}"
    cell = interval(float(r.mean_diff), float(r.ci_low), float(r.ci_high), digits)
    stops = ""
    for prefix, who in (("", "stopped"), ("baseline_", "baseline stopped")):
        if (k := _count(row_count(r, f"{prefix}stops"))) > 0:
            stops += f"; {who} {k}/{_count(row_count(r, f'{prefix}episodes'))}"
    return f"{cell}, {int(r.wins)}/{int(r.n)}{ties}{p}{stops}"


def paired_said(r: Any, wilcoxon: bool = True) -> str:
    """One paired row in a sentence: ``+Δ [+low, +high] (ahead for wins of n, Wilcoxon p = ...)``,
    with :func:`row_stopped_said` in the brackets where the safety monitor stopped episodes."""
    p = f", Wilcoxon p = {r.wilcoxon_p:.2g}" if wilcoxon and not math.isnan(float(r.wilcoxon_p)) else ""
    stops = row_stopped_said(r, "the policy")
    return (
        f"{interval(float(r.mean_diff), float(r.ci_low), float(r.ci_high), sign=True)} "
        f"(ahead for {int(r.wins)} of {int(r.n)}{p}{'; ' + stops if stops else ''})"
    )
