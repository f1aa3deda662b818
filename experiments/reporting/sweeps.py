"""The generated blocks of the shipped training study (docs/sweeps/training.md; ``results/sweeps/training/``).

Read from the files ``rehab sweep summarize results/sweeps/training`` writes
(:func:`experiments.sweeps.rl_stats.summarize_training`): ``aggregates.csv`` (IQM, mean, median,
optimality gap per configuration, with bootstrap intervals over whole runs, training wall
time), ``probability_of_improvement.csv`` (every pair) and ``coverage.csv`` (the intervals'
coverage by simulation with a seed effect). The sentences are
:func:`experiments.sweeps.rl_stats.summary_text` of the same tables, so a verdict appears only
where the numbers carry it (and none for a configuration the safety monitor stopped).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from experiments.stats import STOPS, interval, row_count
from experiments.sweeps.rl_stats import summary_text
from experiments.sweeps.training import load_spec

STUDY = Path("sweeps") / "training"


def aggregates_markdown(agg: pd.DataFrame) -> str:
    """One row per configuration, best IQM first; where the safety monitor stopped any
    evaluation episode, a column of the model's and the law's stopped episodes."""
    stops = any(agg[c].fillna(0).any() for c in (STOPS, f"law_{STOPS}") if c in agg)
    rows = [
        "| configuration | IQM | mean | median | optimality gap | seeds x people "
        "| training wall time per run (s) |"
        + (" stopped by the safety monitor (model / law) |" if stops else ""),
        "|---|---|---|---|---|---|---|" + ("---|" if stops else ""),
    ]
    for r in agg.sort_values("iqm", ascending=False, kind="stable").itertuples():
        cells = [
            interval(getattr(r, m), getattr(r, f"{m}_ci_low"), getattr(r, f"{m}_ci_high"), 3, True)
            for m in ("iqm", "mean", "median", "optimality_gap")
        ]
        model, law, n = (int(row_count(r, c)) for c in (STOPS, f"law_{STOPS}", "episodes"))
        stopped = f" {model} / {law} of {n} |" if stops else ""
        rows.append(
            f"| {r.config} | {' | '.join(cells)} | {r.n_seeds} x {r.n_people} | {r.wall_s_mean:.0f} |"
            + stopped
        )
    return "\n".join(rows)


def poi_markdown(poi: pd.DataFrame) -> str:
    """P(X > Y) for every pair, with its interval and whether it excludes one half."""
    rows = ["| X | Y | P(X > Y) | separated (interval excludes 0.5) |", "|---|---|---|---|"]
    for r in poi.itertuples():
        rows.append(
            f"| {r.x} | {r.y} | {interval(r.probability, r.ci_low, r.ci_high, 2, False)} | "
            f"{'yes' if r.ci_excludes_half else 'no'} |"
        )
    return "\n".join(rows)


def cost_sentence(agg: pd.DataFrame, workers: int = 2) -> str:
    """The study's training cost, from the runs' own wall times."""
    total = float(agg.wall_s_total.sum())
    runs = int(agg.n_seeds.sum())
    return (
        f"The {runs} runs trained for {total / 60:.0f} min of wall time in all (each run's own "
        f"clock, training and the final evaluation), so about {total / workers / 60:.0f} min on "
        f"this machine's {workers} cores with one run per core."
    )


def coverage_markdown(cov: pd.DataFrame) -> str:
    """Per bootstrap and seed effect (a multiple of the measured one): the lowest coverage of
    a nominal 95 % interval over the configurations, per aggregate, and over the pairs, of
    P(X > Y)."""
    metrics = ("iqm", "mean", "median", "optimality_gap")
    rows = [
        "| interval | seed effect (x the measured) | IQM | mean | median | optimality gap | P(X > Y) |",
        "|---|---|---|---|---|---|---|",
    ]
    pair = cov["pair"].astype(bool) if "pair" in cov else pd.Series(False, index=cov.index)
    singles, pairs = cov[~pair], cov[pair]
    for (method, scale), g in singles.groupby(["ci_method", "seed_scale"], sort=False):
        cells = [f"{g[f'coverage_{m}'].min():.1%}" for m in metrics]
        p = pairs[(pairs.ci_method == method) & (pairs.seed_scale == scale)]
        cells.append(f"{p.coverage_probability_of_improvement.min():.1%}" if len(p) else "–")
        rows.append(f"| {method} | {scale:g} | {' | '.join(cells)} |")
    return "\n".join(rows)


def sweep_blocks(results: Path) -> dict[str, str]:
    """The blocks ``training_study``, ``training_study_poi``, ``training_study_reading`` and
    ``training_study_coverage`` (when the study's summary exists)."""
    root = results / STUDY
    if not (root / "aggregates.csv").exists() or not (root / "probability_of_improvement.csv").exists():
        return {}
    agg = pd.read_csv(root / "aggregates.csv")
    poi = pd.read_csv(root / "probability_of_improvement.csv")
    reading = summary_text(agg, poi).replace("\n", " ") + " " + cost_sentence(agg)
    if (root / "spec.yaml").exists():
        reading += " " + coverage_sentence(agg, root / "spec.yaml")
    blocks = {
        "training_study": aggregates_markdown(agg),
        "training_study_poi": poi_markdown(poi),
        "training_study_reading": reading,
    }
    if (root / "coverage.csv").exists():
        blocks["training_study_coverage"] = coverage_markdown(pd.read_csv(root / "coverage.csv"))
    return blocks


def coverage_sentence(agg: pd.DataFrame, spec_path: Path) -> str:
    """How many of the spec's runs the summary holds (a sweep stopped early is resumed by
    running the spec again)."""
    planned = len(load_spec(spec_path).runs())
    done = int(agg.n_seeds.sum())
    if done >= planned:
        return f"The summary holds all {planned} runs of the spec."
    return (
        f"The summary holds {done} of the spec's {planned} runs (the sweep was stopped before the "
        f"rest; running the spec again trains only those)."
    )
