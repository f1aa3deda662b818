"""RL-grade statistics over a training sweep, after rliable (Agarwal et al., NeurIPS 2021).

A training sweep gives, per configuration (``config_label``: algorithm and settings), a
few runs (seeds), each evaluated on the held-out people. rliable's layout is a score
matrix of **runs x tasks**; here a task is a held-out person, so a configuration's matrix
has one row per run (sorted by seed) and one column per person (sorted by id).

**The score.** ``normalized="law"`` (the default): ``mean_reward - law_mean_reward``, the
run's eq. 8 episode-mean reward minus the paper's adaptive law's on the same person and
episode seed, so 0 is the paper's law and a positive score beats it (units: eq. 8 reward
per step); where the sweep has runs with and without the passivity filter, the law is the
published one (filter off) for every row (:func:`scores`). ``normalized="raw"``:
``mean_reward`` itself. Several rows of one (run, person) are averaged first.

**The aggregates** (point estimates from rliable ``metrics``), each with a 95 % percentile
bootstrap interval over **whole runs** (:func:`bootstrap_interval` with :func:`run_resample`: a
configuration's runs are drawn with replacement, each keeping its whole row of people; the
held-out people are kept): interquartile mean (IQM: the 25 % trimmed mean of all
runs x people), mean, median of the per-person means, and the optimality gap at ``gamma``,
rliable's ``gamma - mean(min(score, gamma))`` = ``mean(max(gamma - score, 0))``. With the
default ``gamma = 0`` on the law scale the gap is **how far short of the paper's law a run
falls on a person, on average, counting runs ahead of the law as 0** (0 = never behind the
law; lower is better). The probability of improvement P(X > Y) is rliable's: per person, the
Mann-Whitney probability that a run of X scores above a run of Y (ties count a half),
averaged over the people, with a bootstrap interval that resamples X's and Y's whole runs
independently; it says nothing about how large the improvement is. Performance profiles
are rliable's score distributions (the fraction of runs x people with score > tau, with
bands), learning curves the IQM over runs of each run's mean evaluation reward at each
timestep (a resample draws whole runs, each with its whole curve).

**Why whole runs** (issue 24). One model per seed is scored on every held-out person, so a
run's scores on the 20 people share that run's luck: the seed is the unit of replication, not
the (run, person) cell. rliable's stratified bootstrap (``task_bootstrap=False``: runs drawn
independently within each task) treats the cells of a run as independent draws, which is right
for rliable's Atari-style tasks with their own normalisation but not here: with a seed effect
its intervals are far too narrow (:func:`coverage`, a simulation at the study's own variance
components, measures it; ``coverage.csv``). It stays available as ``method="stratified"``, for
comparison with papers that used it. Each table names its interval in ``ci_method``.

**Why not rliable.library.** This is a compatibility decision, not a re-design: the
``method="stratified"`` intervals are those of rliable's ``library.get_interval_estimates``
/ ``create_performance_profile`` (``StratifiedBootstrap`` with ``task_bootstrap=False``,
``StratifiedIndependentBootstrap`` for pairs, the ``percentile`` method), and the bootstrap is
written out here because ``rliable.library`` cannot be imported with this project's pins. rliable 1.2.0 (its
last release, 2024-08) builds its bootstraps on ``arch.bootstrap`` and pins ``arch<8``; arch
7.2 fails to import under pandas 3 (it calls pandas' ``deprecate_kwarg`` without
``new_arg_name``), and arch >= 8 breaks rliable's ``StratifiedBootstrap``, which passes
``random_state=`` as a keyword that arch >= 8 takes for data ("random_state must be an
instance of ndarray..."). The project stays on pandas 3, so only ``rliable.metrics`` (every
point estimate) and ``rliable.plot_utils`` (the figures) are used; they need only numpy,
scipy, matplotlib and seaborn. The bootstrap statistics are vectorised over the resamples
(:func:`batch_aggregates`, :func:`batch_probability_of_improvement`, :func:`batch_profile`,
:func:`batch_iqm_per_column`); the tests check each against rliable's metric resample by
resample. (rliable's own probability of improvement calls ``scipy.stats.mannwhitneyu`` per
person and would take minutes per pair inside 2000 resamples.)

**Seeds.** Every bootstrap draws from its own ``numpy.random.Generator``, seeded from the
caller's ``seed`` and the configuration's name (:func:`stream_seed`), so one configuration's
interval does not depend on which other configurations ran, and numpy's global state is
neither read nor changed. The same inputs and seed give identical tables.
"""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pandas as pd
from scipy import optimize, stats

from experiments.io import atomic_write_text, plt, save_figure, write_table
from experiments.stats import STOPS, reading, row_count, stopped_said

Normalized = Literal["law", "raw"]
Method = Literal["runs", "stratified"]
#: The bootstraps, as each table's ``ci_method`` column names them.
BOOTSTRAPS: dict[str, str] = {
    "runs": "expanded percentile bootstrap over whole runs (a run keeps its row of people; Hesterberg 2015)",
    # the expansion is derived for a mean; for the IQM, median, profiles and curves it is the
    # same widening applied as a heuristic, checked by coverage_table for the aggregates
    "stratified": "rliable's stratified bootstrap (runs resampled within each person)",
}
#: The training study's interval: the run (seed) is the unit of replication.
DEFAULT_METHOD: Method = "runs"
#: The aggregate metrics of :func:`aggregates`, in order, with their printed names.
METRICS = {"iqm": "IQM", "mean": "Mean", "median": "Median", "optimality_gap": "Optimality gap"}
#: Columns :func:`score_matrices` needs, per score.
REQUIRED = {
    "law": ("run_id", "config_label", "seed", "person", "mean_reward", "law_mean_reward"),
    "raw": ("run_id", "config_label", "seed", "person", "mean_reward"),
}
CONFIDENCE = 0.95
#: Score cells resampled per batch in :func:`bootstrap_interval` (bounds its memory).
BATCH_CELLS = 2**16


def _rliable() -> tuple[Any, Any]:
    """rliable's ``metrics`` and ``plot_utils``, imported on first use (not ``library``: see
    the module docstring). Imported here, not at the top: rliable is optional (the 'rl' extra)."""
    try:
        from rliable import metrics, plot_utils
    except ImportError as e:
        raise ImportError(
            "experiments.sweeps.rl_stats needs rliable: pip install -c constraints.txt -e '.[rl]'"
        ) from e
    return metrics, plot_utils


def stream_seed(seed: int, *keys: str) -> int:
    """A 32-bit seed for one bootstrap, from the caller's ``seed`` and names (``keys``), so
    one configuration's interval does not depend on which other configurations ran."""
    tags = [zlib.crc32(k.encode()) for k in keys]
    return int(np.random.SeedSequence([seed, *tags]).generate_state(1)[0])


# --- the bootstraps -----------------------------------------------------------------------------


def _check_matrix(scores: np.ndarray) -> np.ndarray:
    scores = np.asarray(scores, dtype=float)
    if scores.ndim != 2 or 0 in scores.shape:
        raise ValueError(f"scores must be a non-empty runs x tasks matrix; got shape {scores.shape}")
    return scores


def run_resample(scores: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` bootstrap resamples of a runs x tasks matrix over whole runs: n x runs x tasks.

    Row i of a resample is one of the matrix's rows, drawn uniformly with replacement, with its
    every task: a run's scores stay together, so the interval carries the run-to-run (seed)
    variation that all of one run's scores share."""
    scores = _check_matrix(scores)
    return scores[rng.integers(0, scores.shape[0], size=(n, scores.shape[0]))]


def stratified_resample(scores: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` stratified-bootstrap resamples of a runs x tasks matrix, stacked: n x runs x tasks.

    Column j of every resample is ``runs`` draws with replacement from ``scores[:, j]``: the
    runs are resampled within each task, independently across tasks, and the tasks are kept
    (never pooled or resampled). This is rliable's ``StratifiedBootstrap`` with
    ``task_bootstrap=False`` (one uniform run index per cell), drawn from ``rng``. It ignores
    that one run's scores share its seed: see the module docstring."""
    scores = _check_matrix(scores)
    runs, tasks = scores.shape
    idx = rng.integers(0, runs, size=(n, runs, tasks))
    return scores[idx, np.arange(tasks)]


RESAMPLERS: dict[str, Callable[[np.ndarray, int, np.random.Generator], np.ndarray]] = {
    "runs": run_resample,
    "stratified": stratified_resample,
}


def bootstrap_interval(
    statistic: Callable[..., Any],
    matrices: Sequence[np.ndarray],
    reps: int,
    seed: int,
    confidence: float = CONFIDENCE,
    method: Method = DEFAULT_METHOD,
) -> np.ndarray:
    """The percentile bootstrap interval (2 x ...: low, high) of ``statistic``.

    Each of ``matrices`` (runs x tasks; several for a statistic of several configurations,
    such as the probability of improvement) is resampled ``reps`` times, independently of the
    others (as rliable's ``StratifiedIndependentBootstrap``), from
    ``numpy.random.default_rng(seed)``: over whole runs (``method="runs"``,
    :func:`run_resample`) or rliable's way, runs within each task (``"stratified"``,
    :func:`stratified_resample`).
    ``statistic`` is vectorised: it takes one batch of resamples per matrix (each b x runs x
    tasks) and returns the b values (b x ...). The interval is the ``alpha`` and ``1 - alpha``
    percentiles of the ``reps`` values (numpy's linear interpolation): for ``"stratified"``
    ``alpha = (1 - confidence) / 2``, as arch's ``percentile`` method gives rliable; for
    ``"runs"`` the expanded percentile interval's (:func:`expanded_alpha`), because a study
    has few runs and the plain percentile interval of n runs is too narrow by about
    sqrt((n - 1) / n) and a t quantile. The resamples are drawn in batches of about
    :data:`BATCH_CELLS` cells; the same inputs and seed give the same interval."""
    if reps < 1:
        raise ValueError(f"reps={reps}: the bootstrap needs at least one resample")
    resample = _resampler(method)
    rng = np.random.default_rng(seed)
    batch = max(1, BATCH_CELLS // sum(int(np.size(m)) for m in matrices))
    values = []
    for start in range(0, reps, batch):
        b = min(batch, reps - start)
        values.append(np.asarray(statistic(*(resample(m, b, rng) for m in matrices)), float))
    alpha = (1.0 - confidence) / 2
    if method == "runs":
        alpha = expanded_alpha(min(int(np.shape(m)[0]) for m in matrices), confidence)
    return np.percentile(np.concatenate(values), [100 * alpha, 100 * (1 - alpha)], axis=0)


def expanded_alpha(n: int, confidence: float = CONFIDENCE) -> float:
    """The tail probability of the expanded percentile interval for ``n`` units (Hesterberg
    2015, "What teachers should know about the bootstrap", The American Statistician 69(4),
    section 4.2): ``Phi(-sqrt(n / (n - 1)) * t_{n-1, (1 + confidence) / 2})``, which makes the
    percentile interval of a mean as wide as the t interval (n = 10 at 95 %: 0.0086, the
    0.86 % and 99.14 % percentiles). ``n < 2`` (no spread to widen): the plain ``(1 -
    confidence) / 2``."""
    plain = (1.0 - confidence) / 2
    if n < 2:
        return plain
    t = float(stats.t.ppf(1.0 - plain, n - 1))
    return float(stats.norm.cdf(-np.sqrt(n / (n - 1)) * t))


def _resampler(method: str) -> Callable[[np.ndarray, int, np.random.Generator], np.ndarray]:
    if method not in RESAMPLERS:
        raise ValueError(f"method={method!r} is not a bootstrap; use one of {list(RESAMPLERS)}")
    return RESAMPLERS[method]


# --- the statistics, vectorised over a batch of resamples (b x runs x tasks) ---------------------


def batch_aggregates(s: np.ndarray, gamma: float) -> np.ndarray:
    """b x 4: rliable's IQM, mean, median and optimality gap of each of the b matrices."""
    flat = s.reshape(len(s), -1)
    task_means = s.mean(axis=1)  # rliable: mean over runs per task, then over tasks
    return np.stack(
        [
            stats.trim_mean(flat, proportiontocut=0.25, axis=1),
            task_means.mean(axis=1),
            np.median(task_means, axis=1),
            gamma - np.minimum(flat, gamma).mean(axis=1),
        ],
        axis=1,
    )


def batch_probability_of_improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """b: rliable's probability of improvement of each pair of matrices x[i] (runs_x x tasks),
    y[i] (runs_y x tasks): per task P(X > Y) + P(X = Y) / 2 over all run pairs (the
    Mann-Whitney U over runs_x * runs_y), averaged over the tasks."""
    xs, ys = x[:, :, None, :], y[:, None, :, :]  # b x runs_x x runs_y x tasks
    per_task = (xs > ys).mean(axis=(1, 2)) + 0.5 * (xs == ys).mean(axis=(1, 2))
    return per_task.mean(axis=1)


def batch_profile(s: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """b x len(tau): the fraction of runs x tasks scores above each ``tau`` (rliable's score
    distribution), per matrix."""
    flat = s.reshape(len(s), -1)
    return (flat[:, :, None] > np.asarray(tau, dtype=float)).mean(axis=1)


def batch_iqm_per_column(s: np.ndarray) -> np.ndarray:
    """b x columns: the IQM over the runs (rows) of each column, per matrix."""
    return stats.trim_mean(s, proportiontocut=0.25, axis=1)


# --- score matrices ---------------------------------------------------------------------------


def score_label(normalized: Normalized) -> str:
    """The score's name with its unit, for axes and sentences."""
    return {
        "law": "advantage over the paper's law, eq. 8 reward per step",
        "raw": "eq. 8 reward per step",
    }[normalized]


def _check_columns(df: pd.DataFrame, needed: Sequence[str], what: str) -> None:
    missing = [c for c in needed if c not in df.columns]
    if missing:
        raise ValueError(f"{what} lacks columns {missing}; it has {list(df.columns)}")


def scores(final_df: pd.DataFrame, normalized: Normalized = "law") -> pd.Series:
    """Each row's score: ``mean_reward - law_mean_reward`` (``"law"``) or ``mean_reward``.

    One yardstick for every configuration: where the sweep evaluated runs both with and
    without the passivity filter, each row's law is the paper's law as published (filter
    off) on the same person and seed, so a filter-on configuration is not scored against a
    different law than a filter-off one (its own paired law stays in ``law_mean_reward``)."""
    if normalized not in REQUIRED:
        raise ValueError(f"normalized={normalized!r} is not a score; use one of {list(REQUIRED)}")
    _check_columns(final_df, REQUIRED[normalized], "final_df")
    s = final_df["mean_reward"].astype(float)
    if normalized != "law":
        return s
    law = final_df["law_mean_reward"].astype(float)
    if "passivity_filter" in final_df and final_df["passivity_filter"].nunique() > 1:
        plain = final_df[~final_df["passivity_filter"].astype(bool)]
        published = plain.groupby("person")["law_mean_reward"].first()
        law = final_df["person"].map(published).astype(float).fillna(law)
    return s - law


def configs(df: pd.DataFrame) -> list[str]:
    """The configuration labels of ``df``, in order of first appearance."""
    return [str(c) for c in pd.unique(df["config_label"])]


def score_matrices(final_df: pd.DataFrame, normalized: Normalized = "law") -> dict[str, np.ndarray]:
    """Per configuration, rliable's runs x people matrix of scores (runs by seed, people by id).

    Every run needs a score for every person met in ``final_df`` (rliable's estimators
    compare configurations person by person); a missing one raises, naming it."""
    df = final_df.assign(score=scores(final_df, normalized))
    wide = df.groupby(["config_label", "seed", "run_id", "person"])["score"].mean().unstack("person")
    out = {}
    for label in configs(df):
        m = wide.loc[label]
        holes = m.isna()
        if holes.any().any():
            run = holes.any(axis=1).idxmax()
            raise ValueError(
                f"config {label!r}: run {run[1]!r} (seed {run[0]}) has no score for people "
                f"{list(m.columns[holes.loc[run]])}; every run needs every held-out person (rliable's "
                "runs x people matrix): rerun it or drop those rows"
            )
        out[label] = m.to_numpy(dtype=float)
    return out


# --- aggregates and probability of improvement --------------------------------------------------


def _aggregate_func(gamma: float) -> Callable[[np.ndarray], np.ndarray]:
    """rliable's four aggregates of one runs x tasks matrix (the point estimates)."""
    metrics, _ = _rliable()
    return lambda s: np.array(
        [
            metrics.aggregate_iqm(s),
            metrics.aggregate_mean(s),
            metrics.aggregate_median(s),
            metrics.aggregate_optimality_gap(s, gamma=gamma),
        ]
    )


def _per_config(final_df: pd.DataFrame, label: str) -> dict[str, Any]:
    """The configuration's settings (``algo``, ``passivity_filter`` where one value), its
    training wall time per run (s), and its evaluation episodes (``episodes``: runs x people)
    with how many of them the safety monitor stopped, the model's (``safety_stops``) and the
    law's on the same people (``law_safety_stops``; 0 for runs made before the monitor)."""
    rows = final_df[final_df["config_label"] == label]
    out: dict[str, Any] = {}
    for col in ("algo", "passivity_filter"):
        if col in rows and rows[col].nunique() == 1:
            out[col] = rows[col].iloc[0]
    wall = rows.groupby("run_id")["wall_s"].first() if "wall_s" in rows else pd.Series(dtype=float)
    out["wall_s_mean"] = float(wall.mean()) if len(wall) else float("nan")
    out["wall_s_total"] = float(wall.sum()) if len(wall) else float("nan")
    out["episodes"] = len(rows)
    for col in (STOPS, f"law_{STOPS}"):
        out[col] = int(rows[col].fillna(0).sum()) if col in rows else 0
    return out


def aggregates(
    final_df: pd.DataFrame,
    reps: int = 2000,
    seed: int = 0,
    normalized: Normalized = "law",
    gamma: float = 0.0,
    method: Method = DEFAULT_METHOD,
) -> pd.DataFrame:
    """One row per configuration: ``config``, its settings, ``score``, ``gamma``, ``n_seeds``
    (runs), ``n_people``, ``iqm``, ``mean``, ``median``, ``optimality_gap`` each with
    ``_ci_low``/``_ci_high`` (95 % bootstrap of ``method``, ``reps`` resamples, seeded;
    ``ci_method`` names it), the
    training wall time per run (``wall_s_mean``) and in all (``wall_s_total``), s, and the
    configuration's evaluation ``episodes`` with the model's and the law's stopped by the
    safety monitor (``safety_stops``, ``law_safety_stops``: a stopped episode's score carries
    the stop penalty)."""
    func = _aggregate_func(gamma)
    rows = []
    for label, m in score_matrices(final_df, normalized).items():
        point = func(m)
        ci = bootstrap_interval(
            lambda s: batch_aggregates(s, gamma), [m], reps, stream_seed(seed, "aggregates", label),
            method=method,
        )  # fmt: skip
        row: dict[str, Any] = {"config": label, **_per_config(final_df, label)}
        row |= {"score": normalized, "gamma": gamma, "n_seeds": m.shape[0], "n_people": m.shape[1]}
        for i, name in enumerate(METRICS):
            row |= {name: point[i], f"{name}_ci_low": ci[0, i], f"{name}_ci_high": ci[1, i]}
        rows.append(row | {"ci_method": BOOTSTRAPS[method]})
    return pd.DataFrame(rows)


def ranked(matrices: dict[str, np.ndarray]) -> list[str]:
    """Configurations by IQM point estimate, highest first (ties in input order)."""
    metrics, _ = _rliable()
    iqm = {c: float(metrics.aggregate_iqm(m)) for c, m in matrices.items()}
    return sorted(iqm, key=lambda c: -iqm[c])


def probability_of_improvement(
    final_df: pd.DataFrame,
    pairs: Sequence[tuple[str, str]] | None = None,
    reps: int = 2000,
    seed: int = 0,
    normalized: Normalized = "law",
    method: Method = DEFAULT_METHOD,
) -> pd.DataFrame:
    """P(X > Y) for each pair (x, y): rliable's probability of improvement with its 95 %
    bootstrap interval, X's and Y's runs resampled independently (whole runs by default;
    ``reps`` resamples, seeded; :func:`batch_probability_of_improvement` on the resamples).

    ``pairs=None`` takes every pair once, X the configuration with the higher IQM. Columns:
    ``x``, ``y``, ``probability``, ``ci_low``, ``ci_high``, ``ci_excludes_half``,
    ``n_people``, ``n_runs_x``, ``n_runs_y``, ``ci_method``. P(Y > X) is 1 - P(X > Y)."""
    metrics, _ = _rliable()
    mats = score_matrices(final_df, normalized)
    if pairs is None:
        order = ranked(mats)
        pairs = [(a, b) for i, a in enumerate(order) for b in order[i + 1 :]]
    rows = []
    for x, y in pairs:
        for c in (x, y):
            if c not in mats:
                raise ValueError(
                    f"pair ({x!r}, {y!r}): no configuration {c!r}; the configurations are {list(mats)}"
                )
        point = float(metrics.probability_of_improvement(mats[x], mats[y]))
        lo, hi = bootstrap_interval(
            batch_probability_of_improvement, [mats[x], mats[y]], reps, stream_seed(seed, "poi", x, y),
            method=method,
        )  # fmt: skip
        lo, hi = float(lo), float(hi)
        rows.append(
            {
                "x": x,
                "y": y,
                "probability": point,
                "ci_low": lo,
                "ci_high": hi,
                "ci_excludes_half": bool(lo > 0.5 or hi < 0.5),
                "n_people": mats[x].shape[1],
                "n_runs_x": mats[x].shape[0],
                "n_runs_y": mats[y].shape[0],
                "ci_method": BOOTSTRAPS[method],
            }
        )
    cols = [
        "x",
        "y",
        "probability",
        "ci_low",
        "ci_high",
        "ci_excludes_half",
        "n_people",
        "n_runs_x",
        "n_runs_y",
        "ci_method",
    ]
    return pd.DataFrame(rows, columns=cols)


# --- performance profiles and learning curves ---------------------------------------------------


def default_taus(matrices: dict[str, np.ndarray], n: int = 101) -> np.ndarray:
    """``n`` thresholds across the range of every score, where the profiles fall from 1 to 0."""
    allv = np.concatenate([m.ravel() for m in matrices.values()])
    return np.linspace(float(allv.min()), float(allv.max()), n)


def performance_profile(
    final_df: pd.DataFrame,
    taus: Sequence[float] | np.ndarray | None = None,
    reps: int = 2000,
    seed: int = 0,
    normalized: Normalized = "law",
    method: Method = DEFAULT_METHOD,
) -> pd.DataFrame:
    """rliable's score distributions: per configuration and threshold ``tau``, the fraction
    of runs x people with score > tau and its 95 % bootstrap band (the bootstrap of
    :func:`aggregates`; both are non-increasing in tau). Columns ``tau``, ``config``,
    ``fraction``, ``ci_low``, ``ci_high``, ``ci_method``."""
    mats = score_matrices(final_df, normalized)
    tau = np.asarray(default_taus(mats) if taus is None else taus, dtype=float)
    parts = []
    for label, m in mats.items():
        ci = bootstrap_interval(
            lambda s: batch_profile(s, tau), [m], reps, stream_seed(seed, "profile", label), method=method
        )
        parts.append(
            pd.DataFrame(
                {
                    "tau": tau,
                    "config": label,
                    "fraction": batch_profile(m[None], tau)[0],
                    "ci_low": ci[0],
                    "ci_high": ci[1],
                    "ci_method": BOOTSTRAPS[method],
                }
            )
        )
    return pd.concat(parts, ignore_index=True)


def curve_matrices(curves_df: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per configuration, (timesteps, runs x timesteps matrix): each run's mean evaluation
    reward over its evaluation episodes, at the timesteps every run of it reached.

    Evaluation episodes are averaged within the run: they are drawn per run seed, so the
    k-th episode of two runs is not the same task."""
    _check_columns(curves_df, ("run_id", "config_label", "seed", "timesteps", "eval_reward"), "curves_df")
    per_run = curves_df.groupby(["config_label", "seed", "run_id", "timesteps"])["eval_reward"].mean()
    wide = per_run.unstack("timesteps")
    out = {}
    for label in configs(curves_df):
        m = wide.loc[label].dropna(axis=1)
        if m.shape[1] == 0:
            raise ValueError(f"config {label!r}: its runs share no evaluation timestep; check curves_df")
        out[label] = (m.columns.to_numpy(dtype=float), m.to_numpy(dtype=float))
    return out


def learning_curves(
    curves_df: pd.DataFrame, reps: int = 2000, seed: int = 0, method: Method = DEFAULT_METHOD
) -> pd.DataFrame:
    """IQM over runs of the evaluation reward at each timestep, with its 95 % bootstrap band
    over runs (rliable's sample-efficiency curves). Columns ``config``, ``timesteps``,
    ``iqm``, ``ci_low``, ``ci_high``, ``n_runs``, ``ci_method``.

    The band is pointwise (percentiles per timestep). With ``method="runs"`` a resample
    draws whole runs, each with its whole curve; ``"stratified"`` resamples each timestep's
    runs on their own, as rliable's ``StratifiedBootstrap`` does with its runs x 1 task x
    timesteps array."""
    metrics, _ = _rliable()
    parts = []
    for label, (steps, m) in curve_matrices(curves_df).items():
        point = np.array([metrics.aggregate_iqm(m[:, t]) for t in range(m.shape[1])])
        ci = bootstrap_interval(
            batch_iqm_per_column, [m], reps, stream_seed(seed, "curves", label), method=method
        )
        parts.append(
            pd.DataFrame(
                {
                    "config": label,
                    "timesteps": steps.astype(int),
                    "iqm": point,
                    "ci_low": ci[0],
                    "ci_high": ci[1],
                    "n_runs": m.shape[0],
                    "ci_method": BOOTSTRAPS[method],
                }
            )
        )
    cols = ["config", "timesteps", "iqm", "ci_low", "ci_high", "n_runs", "ci_method"]
    return pd.concat(parts, ignore_index=True) if parts else pd.DataFrame(columns=cols)


# --- the interval's coverage, by simulation with a seed effect ----------------------------------


@dataclass(frozen=True)
class SeedEffectModel:
    """A runs x people score model with a seed effect, in the score's units:
    ``score[r, p] = person_means[p] + a[r] + e[r, p]``, the run's (seed's) effect
    ``a ~ N(0, seed_sd)`` shared by all its people, the cell's ``e ~ N(0, noise_sd)``.

    The people are fixed (the study's held-out people), so an interval is right when it
    covers the aggregate over infinitely many runs on these people (:meth:`truth`)."""

    person_means: np.ndarray
    n_runs: int
    seed_sd: float
    noise_sd: float

    def draw(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """``n`` simulated studies, n x runs x people."""
        people = len(self.person_means)
        seed = rng.normal(0.0, self.seed_sd, size=(n, self.n_runs, 1))
        return self.person_means + seed + rng.normal(0.0, self.noise_sd, size=(n, self.n_runs, people))

    def truth(self, gamma: float = 0.0) -> np.ndarray:
        """The four aggregates of :data:`METRICS` over infinitely many runs, in closed form:
        the pooled scores are the mixture over people of N(person mean, sd), sd**2 =
        seed_sd**2 + noise_sd**2; the IQM is that mixture's 25 %-trimmed mean, the median the
        median of the person means, the optimality gap the mixture's mean of max(gamma - x, 0)."""
        mu = np.asarray(self.person_means, dtype=float)
        sd = float(np.hypot(self.seed_sd, self.noise_sd))
        if sd == 0.0:
            gap0 = np.maximum(gamma - mu, 0).mean()
            return np.array([stats.trim_mean(mu, 0.25), mu.mean(), np.median(mu), gap0])

        def cdf(x: float) -> float:
            return float(stats.norm.cdf((x - mu) / sd).mean())

        lo, hi = float(mu.min() - 10 * sd), float(mu.max() + 10 * sd)
        q25, q75 = (optimize.brentq(lambda x, q=q: cdf(x) - q, lo, hi, xtol=1e-14) for q in (0.25, 0.75))
        a, b = (q25 - mu) / sd, (q75 - mu) / sd  # sum over people of the integral of x dF on [q25, q75]
        inner = mu * (stats.norm.cdf(b) - stats.norm.cdf(a)) - sd * (stats.norm.pdf(b) - stats.norm.pdf(a))
        z = (gamma - mu) / sd
        gap = (gamma - mu) * stats.norm.cdf(z) + sd * stats.norm.pdf(z)
        return np.array([inner.mean() / 0.5, mu.mean(), np.median(mu), gap.mean()])


def variance_components(m: np.ndarray) -> SeedEffectModel:
    """The :class:`SeedEffectModel` of a runs x people matrix, by the two-way analysis of
    variance without replication (method of moments): the person means are the columns'
    means, ``noise_sd`` the root mean square of the interaction residual (runs - 1)(people
    - 1) degrees of freedom, ``seed_sd`` from the variance of the runs' means less the
    noise's share of it (0 where that is negative)."""
    m = _check_matrix(m)
    runs, people = m.shape
    if runs < 2 or people < 2:
        raise ValueError(f"variance components need at least 2 runs and 2 people; got {runs} x {people}")
    row, col = m.mean(axis=1), m.mean(axis=0)
    resid = m - row[:, None] - col[None, :] + m.mean()
    noise_var = float((resid**2).sum() / ((runs - 1) * (people - 1)))
    seed_var = max(float(row.var(ddof=1)) - noise_var / people, 0.0)
    return SeedEffectModel(col, runs, float(np.sqrt(seed_var)), float(np.sqrt(noise_var)))


def coverage(
    model: SeedEffectModel,
    method: Method = DEFAULT_METHOD,
    sims: int = 1000,
    reps: int = 1000,
    seed: int = 0,
    gamma: float = 0.0,
    confidence: float = CONFIDENCE,
) -> np.ndarray:
    """The fraction of ``sims`` simulated studies of ``model`` whose ``confidence`` interval
    (:func:`bootstrap_interval` of ``method``, ``reps`` resamples) contains the true
    aggregate (:meth:`SeedEffectModel.truth`): one coverage per metric of :data:`METRICS`.
    Its Monte-Carlo standard error is sqrt(c (1 - c) / sims)."""
    if sims < 1:
        raise ValueError(f"sims={sims}: the coverage needs at least one simulated study")
    truth = model.truth(gamma)
    rng = np.random.default_rng(stream_seed(seed, "coverage"))  # the same studies for every method
    studies = model.draw(sims, rng)
    hits = np.zeros(len(METRICS))
    for i, m in enumerate(studies):
        ci = bootstrap_interval(
            lambda s: batch_aggregates(s, gamma), [m], reps, stream_seed(seed, "coverage", method, str(i)),
            confidence, method,
        )  # fmt: skip
        tol = 1e-9 * np.maximum(1.0, np.abs(truth))  # a truth of 0 inside an interval [0, 0]
        hits += (ci[0] - tol <= truth) & (truth <= ci[1] + tol)
    return hits / sims


def poi_truth(x: SeedEffectModel, y: SeedEffectModel) -> float:
    """The probability of improvement of X over Y over infinitely many runs of each: per
    person, a random run of X against a random run of Y (independent seeds) differ by
    N(mu_x - mu_y, sd_x^2 + sd_y^2), so P(X > Y) = Phi((mu_x - mu_y) / sd), averaged over the
    people (ties have probability 0)."""
    sd = float(np.sqrt(x.seed_sd**2 + x.noise_sd**2 + y.seed_sd**2 + y.noise_sd**2))
    diff = np.asarray(x.person_means, dtype=float) - np.asarray(y.person_means, dtype=float)
    if sd == 0.0:
        return float(((diff > 0) + 0.5 * (diff == 0)).mean())
    return float(stats.norm.cdf(diff / sd).mean())


def poi_coverage(
    x: SeedEffectModel,
    y: SeedEffectModel,
    method: Method = DEFAULT_METHOD,
    sims: int = 1000,
    reps: int = 1000,
    seed: int = 0,
    confidence: float = CONFIDENCE,
) -> float:
    """The fraction of ``sims`` simulated pairs of studies whose interval of P(X > Y)
    (:func:`probability_of_improvement`'s bootstrap) contains :func:`poi_truth`."""
    if sims < 1:
        raise ValueError(f"sims={sims}: the coverage needs at least one simulated study")
    truth = poi_truth(x, y)
    rng = np.random.default_rng(stream_seed(seed, "poi coverage"))
    xs, ys = x.draw(sims, rng), y.draw(sims, rng)
    hits = 0
    for i in range(sims):
        lo, hi = bootstrap_interval(
            batch_probability_of_improvement, [xs[i], ys[i]], reps,
            stream_seed(seed, "poi coverage", method, str(i)), confidence, method,
        )  # fmt: skip
        hits += int(lo - 1e-12 <= truth <= hi + 1e-12)
    return hits / sims


#: The seed effects of the coverage table, as multiples of the study's measured one.
SEED_SCALES = (0.0, 1.0, 2.0)


def coverage_table(
    final_df: pd.DataFrame,
    sims: int = 1000,
    reps: int = 1000,
    seed: int = 0,
    normalized: Normalized = "law",
    gamma: float = 0.0,
    scales: Sequence[float] = SEED_SCALES,
) -> pd.DataFrame:
    """Per configuration, seed effect and bootstrap: the coverage of each aggregate's nominal
    95 % interval, by :func:`coverage` on the configuration's own variance components
    (:func:`variance_components`) with the seed effect scaled by each of ``scales`` (0: no
    seed effect; 1: the one measured). Columns ``config``, ``seed_scale``, ``seed_sd``,
    ``noise_sd``, ``n_runs``, ``n_people``, ``ci_method``, ``nominal``, ``sims``, ``reps``,
    ``coverage_<metric>`` per metric, and ``mc_se`` (the coverage's Monte-Carlo standard error
    at 0.95). Rows with ``config`` "X > Y" (``pair`` True) hold the coverage of P(X > Y)'s
    interval (:func:`poi_coverage`, ``coverage_probability_of_improvement``) for every pair,
    X the configuration with the higher IQM, at the measured seed effects (scale 1, where
    ``scales`` holds it)."""
    rows = []
    mats = score_matrices(final_df, normalized)
    for label, m in mats.items():
        measured = variance_components(m)
        for scale in scales:
            model = dataclasses.replace(measured, seed_sd=measured.seed_sd * float(scale))
            for method in RESAMPLERS:
                cov = coverage(model, method, sims, reps, stream_seed(seed, label, f"{scale:g}"), gamma)  # type: ignore[arg-type]
                rows.append(
                    {
                        "config": label,
                        "seed_scale": float(scale),
                        "seed_sd": model.seed_sd,
                        "noise_sd": model.noise_sd,
                        "n_runs": model.n_runs,
                        "n_people": len(model.person_means),
                        "ci_method": BOOTSTRAPS[method],
                        "nominal": CONFIDENCE,
                        "sims": sims,
                        "reps": reps,
                        **{f"coverage_{name}": float(c) for name, c in zip(METRICS, cov, strict=True)},
                        "mc_se": float(np.sqrt(CONFIDENCE * (1 - CONFIDENCE) / sims)),
                        "pair": False,
                    }
                )
    order = ranked(mats)
    for i, a in enumerate(order):
        for b in order[i + 1 :]:
            ma, mb = variance_components(mats[a]), variance_components(mats[b])
            for scale in [x for x in scales if float(x) == 1.0]:
                xa = dataclasses.replace(ma, seed_sd=ma.seed_sd * float(scale))
                xb = dataclasses.replace(mb, seed_sd=mb.seed_sd * float(scale))
                for method in RESAMPLERS:
                    c = poi_coverage(xa, xb, method, sims, reps, stream_seed(seed, a, b, f"{scale:g}"))  # type: ignore[arg-type]
                    rows.append(
                        {
                            "config": f"{a} > {b}",
                            "seed_scale": float(scale),
                            "seed_sd": xa.seed_sd,
                            "noise_sd": xa.noise_sd,
                            "n_runs": min(xa.n_runs, xb.n_runs),
                            "n_people": len(xa.person_means),
                            "ci_method": BOOTSTRAPS[method],
                            "nominal": CONFIDENCE,
                            "sims": sims,
                            "reps": reps,
                            "coverage_probability_of_improvement": c,
                            "mc_se": float(np.sqrt(CONFIDENCE * (1 - CONFIDENCE) / sims)),
                            "pair": True,
                        }
                    )
    return pd.DataFrame(rows)


# --- figures (they only read the tables) ---------------------------------------------------------


def plot_aggregates(agg: pd.DataFrame) -> Any:
    """rliable's interval plot of IQM, mean, median and optimality gap per configuration."""
    _, plot_utils = _rliable()
    point = {r.config: np.array([getattr(r, m) for m in METRICS]) for r in agg.itertuples()}
    ci = {
        r.config: np.array(
            [[getattr(r, f"{m}_ci_low") for m in METRICS], [getattr(r, f"{m}_ci_high") for m in METRICS]]
        )
        for r in agg.itertuples()
    }
    fig, _ = plot_utils.plot_interval_estimates(
        point,
        ci,
        metric_names=list(METRICS.values()),
        algorithms=list(point),
        xlabel=score_label(agg.score.iloc[0]),
        xlabel_y_coordinate=-0.25,
        max_ticks=3,
        subfigure_width=4.2,
        row_height=0.6,
    )
    return fig


def _separator(labels: Sequence[str]) -> str:
    return next((s for s in (";", "|", " vs ", "\t") if not any(s in c for c in labels)), "\x1f")


def plot_probability_of_improvement(poi: pd.DataFrame) -> Any:
    """rliable's plot of P(X > Y) with its interval, one bar per pair."""
    _, plot_utils = _rliable()
    sep = _separator([*poi.x, *poi.y])
    keys = [f"{x}{sep}{y}" for x, y in zip(poi.x, poi.y, strict=True)]
    point = dict(zip(keys, poi.probability, strict=True))
    ci = {k: np.array([lo, hi]) for k, lo, hi in zip(keys, poi.ci_low, poi.ci_high, strict=True)}
    ax = plot_utils.plot_probability_of_improvement(
        point,
        ci,
        pair_separator=sep,
        figsize=(4.5, 0.6 * len(keys) + 1.5),
        xticks=[0.0, 0.25, 0.5, 0.75, 1.0],
    )
    ax.axvline(0.5, color="k", lw=0.8, ls="--")
    return ax.figure


def plot_performance_profile(profile: pd.DataFrame, xlabel: str = score_label("law")) -> Any:
    """rliable's performance profiles with their 95 % bands."""
    _, plot_utils = _rliable()
    labels = configs(profile.rename(columns={"config": "config_label"}))
    tau = profile[profile.config == labels[0]].tau.to_numpy()
    by = {c: profile[profile.config == c] for c in labels}
    ax = plot_utils.plot_performance_profiles(
        {c: g.fraction.to_numpy() for c, g in by.items()},
        tau,
        performance_profile_cis={c: (g.ci_low.to_numpy(), g.ci_high.to_numpy()) for c, g in by.items()},
        figsize=(7, 4.5),
        xlabel=f"score tau: {xlabel}",
        ylabel="fraction of runs x people with score > tau",
        labelsize="medium",
        ticklabelsize="medium",
        legend=True,
        legendsize="small",
    )
    return ax.figure


def plot_learning_curves(curves: pd.DataFrame) -> Any:
    """rliable's sample-efficiency curves: IQM evaluation reward against timesteps, with bands."""
    import seaborn as sns  # optional: the 'rl' extra (rliable's plots need it)

    _, plot_utils = _rliable()
    labels = configs(curves.rename(columns={"config": "config_label"}))
    colors = dict(zip(labels, sns.color_palette("colorblind", n_colors=len(labels)), strict=True))
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for c in labels:
        g = curves[curves.config == c]
        plot_utils.plot_sample_efficiency_curve(
            g.timesteps.to_numpy(),
            {c: g.iqm.to_numpy()},
            {c: np.array([g.ci_low, g.ci_high])},
            ax=ax,
            colors=colors,
            xlabel="timesteps",
            ylabel="evaluation reward (IQM over runs)",
            labelsize="medium",
            ticklabelsize="medium",
        )
    ax.legend(fontsize="small")
    return fig


# --- the summary ----------------------------------------------------------------------------------


def _fmt(m: float, lo: float, hi: float) -> str:
    return f"{m:.3g} [{lo:.3g}, {hi:.3g}]"


def _pair(poi: pd.DataFrame, x: str, y: str) -> tuple[float, float, float]:
    """P(x > y) and its interval from ``poi``, from the (y, x) row's complement if need be."""
    row = poi[(poi.x == x) & (poi.y == y)]
    if len(row):
        return float(row.probability.iloc[0]), float(row.ci_low.iloc[0]), float(row.ci_high.iloc[0])
    row = poi[(poi.x == y) & (poi.y == x)]
    if not len(row):
        raise ValueError(f"the probability-of-improvement table has no pair ({x!r}, {y!r}); compute it first")
    return 1 - float(row.probability.iloc[0]), 1 - float(row.ci_high.iloc[0]), 1 - float(row.ci_low.iloc[0])


def _cost(r: Any) -> str:
    if np.isnan(r.wall_s_mean):
        return f"{r.config}: training time not recorded"
    return f"{r.config}: {r.wall_s_mean:.0f} s per run ({r.n_seeds} runs, {r.wall_s_total:.0f} s in all)"


#: A configuration's IQM against the paper's law, by :func:`experiments.stats.reading`.
LAW_WORDS = {"ahead": "ahead of", "behind": "behind", "undecided": "not separated from"}


def _stops(r: Any, prefix: str = "") -> int:
    """An aggregates row's stopped episodes (``safety_stops``, ``law_safety_stops``; 0 where the
    table has none)."""
    return int(row_count(r, f"{prefix}{STOPS}"))


def _against_law(r: Any) -> str:
    if r.score != "law":
        return ""
    word = reading(r.iqm_ci_low, r.iqm_ci_high, _stops(r), _stops(r, "law_"))
    if word == "stopped":
        said = stopped_said(_stops(r), row_count(r, "episodes"), _stops(r, "law_"), row_count(r, "episodes"),
                            r.config, "the paper's law")  # fmt: skip
        return f", not compared with the paper's law ({said})"
    return f", {LAW_WORDS[word]} the paper's law"


def _better(best: Any, second: Any, lo: float, hi: float) -> str:
    """The verdict of P(best > second) with interval [lo, hi]: "better" only where the interval
    excludes 0.5 and the safety monitor stopped no evaluation episode of either
    (:func:`experiments.stats.reading` of the interval less 0.5)."""
    word = reading(lo - 0.5, hi - 0.5, _stops(best), _stops(second))
    if word == "stopped":
        said = stopped_said(_stops(best), row_count(best, "episodes"), _stops(second),
                            row_count(second, "episodes"), best.config, second.config)  # fmt: skip
        return f"no verdict: {said}"
    return {
        "ahead": f"{best.config} is better than {second.config}",
        "behind": f"{second.config} is better than {best.config}",
        "undecided": "the interval contains 0.5: these runs do not separate them",
    }[word]


def _method_of(r: Any) -> str:
    """An aggregates row's interval, as its ``ci_method`` names it (tables written before the
    column: rliable's stratified bootstrap, the only one then)."""
    method = getattr(r, "ci_method", None)
    return str(method) if isinstance(method, str) else BOOTSTRAPS["stratified"]


def coverage_text(cov: pd.DataFrame) -> str:
    """A sentence from :func:`coverage_table`: per bootstrap, the lowest coverage of any
    aggregate at the measured seed effect (seed_scale 1), and at the largest simulated one."""
    cols = [f"coverage_{m}" for m in METRICS]
    if "coverage_probability_of_improvement" in cov:
        cols.append("coverage_probability_of_improvement")
    parts = []
    for method in pd.unique(cov.ci_method):
        rows = cov[cov.ci_method == method]
        said = []
        for scale in (1.0, float(rows.seed_scale.max())):
            at = rows[rows.seed_scale == scale]
            if len(at):
                said.append(
                    f"{np.nanmin(at[cols].to_numpy(float)):.0%} at {scale:g}x the measured seed effect"
                )
        parts.append(f"{method}: at least {' and '.join(dict.fromkeys(said))}")
    first = cov.iloc[0]
    return (
        f"Coverage of the nominal {first.nominal:.0%} intervals, by simulation of {first.sims} studies "
        f"of {first.n_runs} runs x {first.n_people} people at the configurations' own variance "
        f"components (coverage.csv): " + "; ".join(parts) + "."
    )


def summary_text(agg: pd.DataFrame, poi: pd.DataFrame) -> str:
    """Sentences read from the tables alone: the configuration with the highest IQM, the
    probability that it improves on the second with its interval, and the training cost.
    "Better" is said only where the interval of P(improvement) excludes 0.5 and the safety
    monitor stopped no evaluation episode of either configuration; "ahead of the law" only
    where neither the configuration's nor the law's episodes were stopped."""
    by = agg.sort_values("iqm", ascending=False, kind="stable")
    best = by.iloc[0]
    lines = [
        f"Highest IQM: {best.config}, {_fmt(best.iqm, best.iqm_ci_low, best.iqm_ci_high)} "
        f"({score_label(best.score)}; {best.n_seeds} seeds x {best.n_people} people; 95 % "
        f"{_method_of(best)}){_against_law(best)}; optimality gap "
        f"{_fmt(best.optimality_gap, best.optimality_gap_ci_low, best.optimality_gap_ci_high)}."
    ]
    if len(by) > 1:
        second = by.iloc[1]
        p, lo, hi = _pair(poi, best.config, second.config)
        verdict = _better(best, second, lo, hi)
        lines.append(f"P({best.config} > {second.config}) = {_fmt(p, lo, hi)}: {verdict}.")
        lines.append(f"Training cost: {_cost(best)}; {_cost(second)}.")
    else:
        lines.append(f"Training cost: {_cost(best)}.")
    return "\n".join(lines)


def summarize_training(
    out: Path,
    final_df: pd.DataFrame,
    curves_df: pd.DataFrame,
    *,
    reps: int = 2000,
    seed: int = 0,
    normalized: Normalized = "law",
    gamma: float = 0.0,
    method: Method = DEFAULT_METHOD,
    coverage_sims: int = 1000,
) -> dict[str, Any]:
    """Write the sweep's statistics into ``out``: ``aggregates.csv``,
    ``probability_of_improvement.csv``, ``performance_profile.csv``, ``learning_curves.csv``,
    ``coverage.csv`` (each with its ``.meta.json``), their figures (``*.png``) and
    ``summary.txt``.

    ``final_df`` and ``curves_df`` are a training sweep's tables, as
    :func:`experiments.sweeps.training.load_runs` reads them (which calls this module, not
    the other way round). Every interval uses ``reps`` bootstrap resamples of ``method``,
    seeded from ``seed``; the coverage table (:func:`coverage_table`, skipped where a
    configuration has fewer than 2 runs or 2 people, or ``coverage_sims`` is 0) simulates ``coverage_sims``
    studies per cell at the configurations' own variance components. Returns ``{"paths":
    {name: Path}, "text": summary_text(...)}``."""
    out = Path(out)
    config = {
        "reps": reps,
        "seed": seed,
        "normalized": normalized,
        "gamma": gamma,
        "confidence": CONFIDENCE,
        "bootstrap": f"{BOOTSTRAPS[method]}, numpy Generator",
        "coverage_sims": coverage_sims,
        "coverage_reps": reps // 2,
        "source": str(out),
    }
    tables = {
        "aggregates": aggregates(final_df, reps, seed, normalized, gamma, method),
        "probability_of_improvement": probability_of_improvement(
            final_df, None, reps, seed, normalized, method
        ),
        "performance_profile": performance_profile(final_df, None, reps, seed, normalized, method),
        "learning_curves": learning_curves(curves_df, reps, seed, method),
    }
    if coverage_sims > 0 and min(min(m.shape) for m in score_matrices(final_df, normalized).values()) >= 2:
        tables["coverage"] = coverage_table(final_df, coverage_sims, reps // 2, seed, normalized, gamma)
    paths = {name: write_table(t, out / f"{name}.csv", config) for name, t in tables.items()}
    plots: dict[str, Callable[[pd.DataFrame], Any]] = {
        "aggregates": plot_aggregates,
        "probability_of_improvement": plot_probability_of_improvement,
        "performance_profile": lambda t: plot_performance_profile(t, score_label(normalized)),
        "learning_curves": plot_learning_curves,
    }
    for name, plot in plots.items():
        if len(tables[name]):  # one configuration has no pairs; a sweep may have no curves
            paths[f"{name}_png"] = save_figure(plot(tables[name]), out / f"{name}.png")
    text = summary_text(tables["aggregates"], tables["probability_of_improvement"])
    if "coverage" in tables:
        text += "\n" + coverage_text(tables["coverage"])
    paths["summary"] = out / "summary.txt"
    atomic_write_text(paths["summary"], text + "\n")
    return {"paths": paths, "text": text}
