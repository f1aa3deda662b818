"""Is the score card's optimum converged? Twice the planner's budget, against the law's regret.

The score card's optimum (:func:`experiments.evaluation.optimum.plan` with
:data:`~experiments.evaluation.scorecard.CARD_PLANNER`: CEM restarts, then the local
refinement; cached per episode in ``optimum_cache/<suite>.parquet`` with its actions) is a
lower bound of the best schedule: the search may stop short of it. Issue 24's goal is that
the optimum be converged to under 1 % of the law's regret. This module measures it the way
the issue asks, by **doubling the budget** (:meth:`PlannerSettings.doubled`: twice the CEM
iterations, twice the restarts, twice the refinement rounds):

* :func:`check`: on the first ``per_suite`` cached episodes of every suite (each reward's its
  own), the optimum planned again at twice the budget (through the same cache, so the doubled
  plans are kept and a second check plans nothing), beside the card's optimum and the law's
  regret on the same episode (``scorecard_runs.csv`` beside the cache: policy ``adaptive``,
  column ``regret``). Writes ``optimum_convergence.csv``: one row per episode, the card's
  optimum, the doubled one, the change, the law's regret, |change| / the law's regret,
  episodes simulated and wall seconds of each.
* :func:`convergence_sentence` says it in words; :func:`per_suite` gives the largest change
  per suite.

A positive change is a lower bound of how far the card's optimum is from the best schedule
(the doubled search may stop short too), so a goal met here is necessary, not sufficient. A
negative change says the doubled search ended below the card's (its refinement starts from
another point); it counts as movement all the same (|change|): the answer then depends on
the budget.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments.evaluation.optimum import LAW, PlannerSettings
from experiments.evaluation.scorecard import (
    OPTIMUM,
    OptimumCache,
    _no_actions,
    cache_key,
    card_settings,
    optimum_rows,
    suite_episodes,
)
from experiments.evaluation.suites import Episode
from experiments.io import write_table

#: Issue 24's goal: doubling the budget moves the optimum by under this fraction of the law's regret.
GOAL = 0.01
TABLE = "optimum_convergence.csv"
RUNS = "scorecard_runs.csv"
COLUMNS = ["suite", "reward", "unit", "optimum_reward", "doubled_reward", "change", "law_regret",
           "change_to_law_regret", "episodes", "doubled_episodes", "wall_s", "doubled_wall_s",
           "doubled_source", "same_optimum"]  # fmt: skip


def cached_episodes(
    cache: OptimumCache, eps: list[Episode], per_suite: int, settings: dict[str, Any]
) -> list[tuple[Episode, dict[str, Any]]]:
    """The first ``per_suite`` episodes of each suite (each reward's its own) whose optimum
    with ``settings`` is cached with its actions: (episode, cached row)."""
    taken: dict[str, int] = {}
    out: list[tuple[Episode, dict[str, Any]]] = []
    for ep in eps:
        row = cache.get(cache_key(ep, settings))
        if row is None or _no_actions(row) or taken.get(ep.suite, 0) >= per_suite:
            continue
        taken[ep.suite] = taken.get(ep.suite, 0) + 1
        out.append((ep, row))
    return out


def law_regrets(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (suite, unit) of the score card's runs: the law's regret and the optimum's reward."""
    law = runs[runs.policy == LAW].set_index(["suite", "unit"]).regret.rename("law_regret")
    opt = runs[runs.policy == OPTIMUM].set_index(["suite", "unit"]).mean_reward.rename("card_optimum_reward")
    return pd.concat([law, opt], axis=1).reset_index()


def ratio(change: float, regret: float) -> float:
    """|change| / the law's regret; where the law has no regret, 0 without change and inf
    with it (NaN where the regret is unknown)."""
    if math.isnan(regret):
        return math.nan
    if regret > 0:
        return abs(change) / regret
    return 0.0 if change == 0 else math.inf


def check(
    cache_dir: Path,
    suites: Sequence[str],
    people: int | dict[str, int | None] | None,
    rewards: Sequence[str],
    per_suite: int = 1,
    workers: int | None = None,
    out: Path | None = None,
    settings: PlannerSettings | dict[str, Any] | None = None,
) -> pd.DataFrame:
    """The optimum at twice the budget of ``settings`` (default: the card's) on the first
    ``per_suite`` cached episodes of each suite and reward of ``suite_episodes(suites, people,
    rewards)``, beside the cached optimum and the law's regret from ``scorecard_runs.csv``
    beside ``cache_dir``; writes ``optimum_convergence.csv`` into ``out`` (default: beside the
    cache) and returns it. ``same_optimum``: the score card's optimum is the cache's (to 1e-9:
    its regrets are of this optimum)."""
    cache_dir = Path(cache_dir)
    runs_path = cache_dir.parent / RUNS
    if not runs_path.exists():
        raise ValueError(f"no {runs_path}: run `rehab scorecard` first (its runs give the law's regret)")
    base = card_settings(settings)
    doubled = asdict(PlannerSettings(**base).doubled())
    cache = OptimumCache(cache_dir)
    todo = cached_episodes(cache, suite_episodes(suites, people, rewards), per_suite, base)
    if not todo:
        raise ValueError(f"no optimum with its actions in {cache_dir}: run `rehab scorecard` to plan them")
    again, _ = optimum_rows([ep for ep, _ in todo], doubled, cache, workers)
    rows = [{"suite": ep.suite, "reward": ep.env_kwargs.get("reward", "eq8"), "unit": ep.unit,
             "optimum_reward": float(row["mean_reward"]), "doubled_reward": float(two["mean_reward"]),
             "change": float(two["mean_reward"]) - float(row["mean_reward"]),
             "episodes": int(row["episodes"]), "doubled_episodes": int(two["episodes"]),
             "wall_s": float(row["wall_s"]), "doubled_wall_s": float(two["wall_s"]),
             "doubled_source": two.get("source", "")}
            for (ep, row), two in zip(todo, again, strict=True)]  # fmt: skip
    table = pd.DataFrame(rows).merge(law_regrets(pd.read_csv(runs_path)), on=["suite", "unit"], how="left")
    table["change_to_law_regret"] = [ratio(c, r) for c, r in zip(table.change, table.law_regret, strict=True)]
    table["same_optimum"] = np.isclose(table.card_optimum_reward, table.optimum_reward, rtol=0, atol=1e-9)
    table = table[COLUMNS]
    config = {"cache": str(cache_dir), "runs": str(runs_path), "suites": list(suites), "people": people,
              "rewards": list(rewards), "per_suite": per_suite, "goal": GOAL, "planner": base,
              "doubled": doubled, "sentence": convergence_sentence(table)}  # fmt: skip
    write_table(table, Path(out if out is not None else cache_dir.parent) / TABLE, config)
    return table


def per_suite(table: pd.DataFrame) -> pd.DataFrame:
    """Per suite (in the table's order): episodes checked, the largest |change| / the law's
    regret, and whether every episode is under :data:`GOAL`."""
    g = table.groupby("suite", sort=False).change_to_law_regret
    return pd.DataFrame({"episodes": g.size(), "largest": g.max(), "met": g.max() < GOAL}).reset_index()


def convergence_sentence(table: pd.DataFrame) -> str:
    """The check in words: the median and largest change as a % of the law's regret, how many
    episodes and suites are under the goal, and whether it is met (every episode under it)."""
    r = table.change_to_law_regret.to_numpy(dtype=float)
    r = r[~np.isnan(r)]
    if not len(r):
        return "No episode of the convergence check has the law's regret; the goal cannot be judged."
    under = int((r < GOAL).sum())
    suites = per_suite(table[~table.change_to_law_regret.isna()])
    missed = list(suites.suite[~suites.met])
    met = "met" if under == len(r) else "not met"
    worst = "" if not missed else f" (over it: {', '.join(missed)})"
    lower = int((table.change < 0).sum()) if "change" in table else 0
    below = f"; in {lower} the doubled search ended lower" if lower else ""
    return (f"Doubling the planner's budget (twice the CEM iterations and restarts, twice the refinement's "
            f"rounds and resolution) moved the optimum by a median {100 * np.median(r):.2g} % and at most "
            f"{100 * r.max():.2g} % of the law's regret{below}; {under} of {len(r)} episodes and "
            f"{int(suites.met.sum())} of {len(suites)} suites are under the {100 * GOAL:g} % goal{worst}, "
            f"so the goal is {met} (a gain at twice the budget is a lower bound of the optimum's "
            "shortfall).")  # fmt: skip
