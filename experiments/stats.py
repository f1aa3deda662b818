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

**The unit** (issue 24 item 6). :func:`clustered_bootstrap_ci` (people, then seeds within a
person), :func:`person_means`, :func:`run_level_ci` (the training study: the run is the unit),
:func:`crossed_bootstrap_ci` (people and runs at once), each named in :data:`CI_METHODS` for a
table's ``ci_method`` column; :func:`coverage` measures an interval's coverage by simulation.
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
    bounds for one value): :func:`t_ci` at 0.95."""
    return t_ci(x, 0.95)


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


# ------------------------------------------------- intervals over the right unit (issue 24.6)
#: The name of each interval method, for a table's ``ci_method`` column. In every suite the
#: person is the unit (seeds averaged within a person, or resampled within a resampled
#: person); in the training study, where one model per training seed is scored on every
#: person, the unit is the run (the seed).
CI_METHODS = {
    "t": "Student t over people",
    "paired_t": "Student t over people of the paired difference (each person's episodes averaged first)",
    "ratio_bootstrap": "paired percentile bootstrap over people of a ratio of means",
    "bootstrap": "BCa bootstrap over people",
    "percentile_bootstrap": "percentile bootstrap over people",
    "clustered_bootstrap": "two-stage percentile bootstrap: people, then seeds within each person",
    "run_t": "Student t over runs (each run averaged over the people)",
    "run_bootstrap": "percentile bootstrap over runs (each run averaged over the people)",
    "crossed_bootstrap": "pigeonhole bootstrap: people and runs resampled independently",
    "row_bootstrap": "percentile bootstrap over rows (every person and seed independent: wrong unit)",
}


def t_ci(x: ArrayLike, level: float = 0.95) -> tuple[float, float, float]:
    """Mean and the Student-t interval of the mean at ``level`` (:func:`mean_ci` at 0.95):
    ``m ± t_{(1+level)/2, n-1} s / √n``; NaN bounds with fewer than two values."""
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    m = float(x.mean())
    if x.size == 1:
        return m, math.nan, math.nan
    half = float(stats.t.ppf(0.5 + level / 2, x.size - 1)) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return m, m - half, m + half


def _percentile(m: float, boot: np.ndarray, level: float) -> tuple[float, float, float]:
    """``(m, lo, hi)``: the ``(1 - level) / 2`` and ``(1 + level) / 2`` quantiles of the
    bootstrap statistics ``boot`` (linear interpolation)."""
    lo, hi = np.quantile(boot, [(1 - level) / 2, (1 + level) / 2])
    return m, float(lo), float(hi)


def percentile_bootstrap_ci(
    x: ArrayLike, seed: int = 0, resamples: int = 9999, level: float = 0.95
) -> tuple[float, float, float]:
    """Mean and the percentile-bootstrap interval of the mean of ``x`` (one value per unit).

    The resampled indices are ``default_rng(seed).integers(0, n, (resamples, n))``: the very
    draws of the first stage of :func:`clustered_bootstrap_ci`, which therefore returns this
    interval, bit for bit, when every person has one seed. NaN bounds with fewer than two
    values."""
    x = np.asarray(x, dtype=float)
    if x.size < 2:
        return (float(x.mean()) if x.size else math.nan), math.nan, math.nan
    idx = np.random.default_rng(seed).integers(0, x.size, size=(resamples, x.size))
    return _percentile(float(x.mean()), x[idx].mean(axis=1), level)


def _cell_matrix(
    values: np.ndarray, clusters: ArrayLike, subclusters: ArrayLike | None
) -> tuple[np.ndarray, np.ndarray]:
    """The per-(cluster, subcluster) means as a padded matrix (clusters sorted by label, one
    row each; subclusters sorted by label, NaN past a cluster's count) and each row's count.
    Without ``subclusters`` every row of a cluster is its own subcluster (in the given order)."""
    c = pd.Series(np.asarray(clusters)).to_numpy()
    s = np.arange(values.size) if subclusters is None else pd.Series(np.asarray(subclusters)).to_numpy()
    cells = pd.DataFrame({"c": c, "s": s, "v": values}).groupby(["c", "s"], sort=True)["v"].mean()
    per = [g.to_numpy() for _, g in cells.groupby(level="c", sort=True)]
    counts = np.array([p.size for p in per])
    mat = np.full((len(per), counts.max()), math.nan)
    for i, p in enumerate(per):
        mat[i, : p.size] = p
    return mat, counts


def clustered_bootstrap_ci(
    values: ArrayLike,
    clusters: ArrayLike,
    subclusters: ArrayLike | None = None,
    seed: int = 0,
    resamples: int = 9999,
    level: float = 0.95,
) -> tuple[float, float, float]:
    """The mean over people of each person's mean over seeds, and its two-stage percentile
    bootstrap interval (:data:`CI_METHODS` ``"clustered_bootstrap"``).

    ``values`` has one entry per row (a score, or a paired difference policy − baseline),
    ``clusters`` the row's person and ``subclusters`` its seed (rows of one (person, seed)
    are averaged first; without ``subclusters`` each row is its own seed). Stage 1 draws
    the people with replacement, ``default_rng(seed).integers(0, n_people, (resamples,
    n_people))``; stage 2 then draws, within each drawn person, that person's seeds with
    replacement. The statistic is the mean of the resampled person means; the interval is
    its ``(1 ∓ level) / 2`` quantiles. People are sorted by label, so the order of the rows
    does not matter. One seed per person gives :func:`percentile_bootstrap_ci` of the person
    values exactly (stage 2 then always draws that seed). Seeds are resampled independently
    per person, so a seed effect *shared* by the people (one model per seed scored on
    everyone) is not covered: use :func:`run_level_ci` there. NaN bounds with fewer than two
    people."""
    v = np.asarray(values, dtype=float)
    mat, counts = _cell_matrix(v, clusters, subclusters)
    person = np.nanmean(mat, axis=1)
    m = float(person.mean())
    if person.size < 2:
        return m, math.nan, math.nan
    rng = np.random.default_rng(seed)
    who = rng.integers(0, person.size, size=(resamples, person.size))  # stage 1: people
    u = rng.random((resamples, person.size, mat.shape[1]))  # stage 2: seeds of each drawn person
    n = counts[who]
    pick = np.minimum((u * n[..., None]).astype(int), n[..., None] - 1)
    draws = mat[who[..., None], pick]
    inside = np.arange(mat.shape[1]) < n[..., None]
    boot = (np.where(inside, draws, 0.0).sum(axis=2) / n).mean(axis=1)
    return _percentile(m, boot, level)


def person_means(df: pd.DataFrame, person_col: str, seed_col: str, value_col: str) -> pd.DataFrame:
    """The person-unit reduction: one row per person (sorted), ``value_col`` the mean over its
    seeds of each seed's mean (every seed weighs the same, however many episodes it has),
    and ``n_seeds``. NaN values are dropped."""
    cells = df.dropna(subset=[value_col]).groupby([person_col, seed_col], sort=True)[value_col].mean()
    out = cells.groupby(level=person_col, sort=True).agg(["mean", "size"])
    return out.rename(columns={"mean": value_col, "size": "n_seeds"}).reset_index()


def run_level_ci(
    values: ArrayLike,
    runs: ArrayLike,
    method: str = "t",
    seed: int = 0,
    resamples: int = 9999,
    level: float = 0.95,
) -> tuple[float, float, float]:
    """The training study's interval: the run is the unit (one model per training seed, scored
    on every person, so a run's scores share its seed's luck). Each run's rows (people) are
    averaged first; then ``method`` ``"t"`` (:func:`t_ci`, :data:`CI_METHODS` ``"run_t"``)
    or ``"bootstrap"`` (:func:`percentile_bootstrap_ci`, ``"run_bootstrap"``) over the run
    means, in the order of the sorted run labels. The people are fixed: the interval is of
    the mean over *these* people (see :func:`crossed_bootstrap_ci` for a new set of people too)."""
    per_run = pd.Series(np.asarray(values, dtype=float)).groupby(np.asarray(runs), sort=True).mean()
    x = per_run.to_numpy()
    if method == "t":
        return t_ci(x, level)
    if method == "bootstrap":
        return percentile_bootstrap_ci(x, seed, resamples, level)
    raise ValueError(f"run_level_ci method must be 't' or 'bootstrap', got {method!r}")


def crossed_bootstrap_ci(
    values: ArrayLike,
    people: ArrayLike,
    runs: ArrayLike,
    seed: int = 0,
    resamples: int = 9999,
    level: float = 0.95,
) -> tuple[float, float, float]:
    """The mean of a people × runs table (every run scored on every person; cells averaged)
    and its pigeonhole-bootstrap interval (Owen 2007, Ann. Appl. Stat. 1(2):474-503):
    people and runs are drawn with replacement independently, and the statistic is the mean
    of the drawn rows and columns. It covers a person effect and a shared seed effect at once
    (slightly conservatively: the interaction counts twice). A missing cell raises."""
    cells = pd.DataFrame({"p": np.asarray(people), "r": np.asarray(runs), "v": np.asarray(values, float)})
    table = cells.pivot_table(index="p", columns="r", values="v", aggfunc="mean", sort=True)
    y = table.to_numpy()
    if np.isnan(y).any():
        raise ValueError(
            "crossed_bootstrap_ci needs every run scored on every person; some cells are missing"
        )
    m = float(y.mean())
    if min(y.shape) < 2:
        return m, math.nan, math.nan
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, y.shape[0], size=(resamples, y.shape[0]))
    cols = rng.integers(0, y.shape[1], size=(resamples, y.shape[1]))
    boot = np.einsum("bi,ij,bj->b", _counts(rows, y.shape[0]), y, _counts(cols, y.shape[1]))
    return _percentile(m, boot / (y.shape[0] * y.shape[1]), level)


def _counts(idx: np.ndarray, n: int) -> np.ndarray:
    """How often each of ``n`` units is drawn in each resample (rows of ``idx``)."""
    flat = idx + n * np.arange(idx.shape[0])[:, None]
    return np.bincount(flat.ravel(), minlength=idx.shape[0] * n).reshape(idx.shape[0], n).astype(float)


def _interval_of(
    method: str, y: np.ndarray, seed: int, resamples: int, level: float
) -> tuple[float, float, float]:
    """The interval ``method`` (a key of :data:`CI_METHODS` other than ``"bootstrap"``) of the
    mean of a people × seeds table ``y``."""
    people = np.repeat(np.arange(y.shape[0]), y.shape[1])
    seeds = np.tile(np.arange(y.shape[1]), y.shape[0])
    flat = y.ravel()
    if method == "t":
        return t_ci(y.mean(axis=1), level)
    if method == "percentile_bootstrap":
        return percentile_bootstrap_ci(y.mean(axis=1), seed, resamples, level)
    if method == "row_bootstrap":
        return percentile_bootstrap_ci(flat, seed, resamples, level)
    if method == "clustered_bootstrap":
        return clustered_bootstrap_ci(flat, people, seeds, seed, resamples, level)
    if method in ("run_t", "run_bootstrap"):
        return run_level_ci(flat, seeds, method.removeprefix("run_"), seed, resamples, level)
    if method == "crossed_bootstrap":
        return crossed_bootstrap_ci(flat, people, seeds, seed, resamples, level)
    raise ValueError(
        f"coverage method must be one of {sorted(set(CI_METHODS) - {'bootstrap'})}, got {method!r}"
    )


def coverage(
    method: str,
    n_people: int,
    n_seeds: int,
    person_sd: float,
    seed_sd: float,
    noise_sd: float,
    trials: int,
    seed: int,
    resamples: int = 999,
    level: float = 0.95,
) -> float:
    """The fraction of ``trials`` simulated studies whose ``level`` interval (``method``, a key
    of :data:`CI_METHODS` but ``"bootstrap"``) covers the true mean 0.

    Each study is a people × seeds table ``y[p, s] = a_p + b_s + e_ps`` (units of the score)
    with a person effect ``a_p ~ N(0, person_sd²)``, a seed effect ``b_s ~ N(0, seed_sd²)``
    *shared* by every person (one model per training seed scored on everyone) and independent
    noise ``e_ps ~ N(0, noise_sd²)`` (with ``seed_sd = 0`` it is a seed's own luck per person).
    The truth is the mean over the populations of people and seeds. All draws come from
    ``default_rng(seed)``; trial ``i`` bootstraps with seed ``i``."""
    rng = np.random.default_rng(seed)
    hits = 0
    for i in range(trials):
        y = (
            rng.normal(0.0, person_sd, (n_people, 1))
            + rng.normal(0.0, seed_sd, (1, n_seeds))
            + rng.normal(0.0, noise_sd, (n_people, n_seeds))
        )
        _, lo, hi = _interval_of(method, y, i, resamples, level)
        hits += bool(lo <= 0.0 <= hi)
    return hits / trials
