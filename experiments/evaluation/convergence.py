"""Is the cached optimum converged? A coordinate ascent from its actions, against the law's regret.

The score card's optimum (:func:`experiments.evaluation.optimum.plan`, cached per episode in
``optimum_cache/<suite>.parquet`` with its actions) is a lower bound of the best schedule:
the search may stop short of it. Issue 24's goal is that the optimum be converged to under
1 % of the law's regret (the gap it measures). This module checks it:

* :func:`refine`: a plain coordinate ascent that starts from the optimum's actions, exactly
  (their reward is the start, checked against the cache). Each round tries, for every knot of
  each axis of an ``knots``-knot linear schedule (:func:`~experiments.evaluation.optimum.basis`,
  the planner's), the knot's hat function times ``+step`` and ``-step`` (action units, 1 =
  (k_max - k_min) / 2) added to the actions, clipped to [-1, 1]; every candidate of a round is
  scored on one :class:`~experiments.evaluation.optimum.Evaluator` (the exact episode: the
  same person and noise; its reward is a plain env's). **Acceptance**: of each (knot, axis)
  the better of its two changes where it improves on the current actions; all of these
  together form one more candidate, scored; the round keeps that combination where it beats
  the single best change, else the single best change (so a round never loses: monotone).
  A round without gain halves ``step``. Deterministic (no sampling).
* :func:`check`: :func:`refine` on the first ``per_suite`` cached episodes of every suite
  (each reward's), beside the law's regret on the same episode (``scorecard_runs.csv``
  beside the cache: policy ``adaptive``, column ``regret``); writes
  ``optimum_convergence.csv`` (one row per episode: the optimum's reward, the refined
  reward, the gain, the law's regret, gain / law's regret, episodes simulated, wall s).
  :func:`convergence_sentence` says it in words.

The gain is a lower bound of how far the optimum is from the best schedule (the ascent
itself may stop short), so a goal met here is necessary, not sufficient.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from experiments.evaluation.optimum import LAW, Evaluator, PlannerSettings, basis
from experiments.evaluation.scorecard import OPTIMUM, OptimumCache, _no_actions, cache_key, suite_episodes
from experiments.evaluation.suites import Episode
from experiments.io import write_table
from experiments.parallel import run_jobs

#: Issue 24's goal: the refined gain under this fraction of the law's regret, on every episode.
GOAL = 0.01
#: How far the cached reward may differ from the Evaluator's score of the cached actions.
START_ATOL = 1e-9
TABLE = "optimum_convergence.csv"
RUNS = "scorecard_runs.csv"


def candidates(
    current: np.ndarray, hats: np.ndarray, step: float
) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Every change of one round (c, n_steps, 2): ``current`` plus ``+-step`` times each knot's
    hat (``hats``: (n_steps, n_knots)) on each axis, clipped to [-1, 1], those that change
    nothing (clipped away) dropped; and each one's (knot, axis)."""
    seqs, where = [], []
    for j in range(hats.shape[1]):
        for axis in range(current.shape[1]):
            for sign in (1.0, -1.0):
                c = current.copy()
                c[:, axis] = np.clip(c[:, axis] + sign * step * hats[:, j], -1.0, 1.0)
                if not np.array_equal(c, current):
                    seqs.append(c)
                    where.append((j, axis))
    return np.array(seqs).reshape(-1, *current.shape), where


def combine(current: np.ndarray, seqs: np.ndarray, scores: np.ndarray, where: list[tuple[int, int]],
            reward: float) -> np.ndarray | None:  # fmt: skip
    """The best improving change of every (knot, axis) applied together to ``current`` (their
    differences summed, clipped to [-1, 1]); None where fewer than two improve."""
    best: dict[tuple[int, int], int] = {}
    for i, key in enumerate(where):
        if scores[i] > reward and (key not in best or scores[i] > scores[best[key]]):
            best[key] = i
    if len(best) < 2:
        return None
    return np.clip(current + sum(seqs[i] - current for i in best.values()), -1.0, 1.0)


def refine(
    profile: dict,
    seed: int,
    env_kwargs: dict[str, Any] | None,
    actions: np.ndarray,
    knots: int = 11,
    rounds: int = 3,
    step: float = 0.1,
    population: int = 16,
    start_reward: float | None = None,
) -> tuple[np.ndarray, float, float, int]:
    """Coordinate ascent from ``actions`` (n_steps, 2) on one episode (module docstring).

    ``step``: the first change, action units; ``population``: the Evaluator's arms (a round's
    candidates run in chunks of that many); ``start_reward``: the reward ``actions`` are known
    to have (the cache's), checked against the Evaluator's score of them. Returns (the best
    actions, their episode-mean reward, the start's reward, episodes simulated)."""
    start = np.array(actions, dtype=float)
    evaluate = Evaluator(profile, seed, population, env_kwargs)
    try:
        if start.shape != (evaluate.n_steps, 2):
            raise ValueError(f"actions must be ({evaluate.n_steps}, 2) for this episode, got {start.shape}")
        first = float(evaluate(start[None]).mean())
        if start_reward is not None and abs(first - start_reward) > START_ATOL:
            raise ValueError(
                f"the start's reward {start_reward!r} is not the simulator's {first!r}: the cache was "
                "planned with other code or another episode; plan it again"
            )
        best, reward = start, first
        hats = basis(evaluate.n_steps, knots, "linear")
        for _ in range(rounds):
            best, gained = ascend(evaluate, best, reward, hats, step)
            step = step if gained > reward else step / 2
            reward = gained
        return best, reward, first, evaluate.episodes
    finally:
        evaluate.close()


def ascend(
    evaluate: Evaluator, current: np.ndarray, reward: float, hats: np.ndarray, step: float
) -> tuple[np.ndarray, float]:
    """One round: the accepted actions and their reward (``current``, ``reward`` without gain)."""
    seqs, where = candidates(current, hats, step)
    if not len(seqs):
        return current, reward
    scores = evaluate(seqs).mean(axis=1)
    top = int(np.argmax(scores))
    both = combine(current, seqs, scores, where, reward)
    if both is not None:
        together = float(evaluate(both[None]).mean())
        if together > max(float(scores[top]), reward):
            return both, together
    if scores[top] > reward:
        return seqs[top].copy(), float(scores[top])
    return current, reward


# ------------------------------------------------------------------ the check of the cache
def refine_job(
    ep: Episode, actions: np.ndarray, start_reward: float, kwargs: dict[str, Any]
) -> dict[str, Any]:
    """:func:`refine` on one cached episode (a picklable job): the row of the table, less the
    law's regret."""
    t0 = time.perf_counter()
    _, reward, first, episodes = refine(ep.profile, ep.seed, ep.env(), actions, start_reward=start_reward,
                                        **kwargs)  # fmt: skip
    return {"suite": ep.suite, "reward": ep.env_kwargs.get("reward", "eq8"), "unit": ep.unit,
            "optimum_reward": first, "refined_reward": reward, "gain": reward - first,
            "episodes": episodes, "wall_s": time.perf_counter() - t0}  # fmt: skip


def cached_episodes(
    cache: OptimumCache, eps: list[Episode], per_suite: int
) -> list[tuple[Episode, np.ndarray, float]]:
    """The first ``per_suite`` episodes of each suite (each reward's its own) whose optimum is
    cached with its actions: (episode, actions (n_steps, 2), cached mean reward)."""
    settings = asdict(PlannerSettings())
    taken: dict[str, int] = {}
    out: list[tuple[Episode, np.ndarray, float]] = []
    for ep in eps:
        row = cache.get(cache_key(ep, settings))
        if row is None or _no_actions(row) or taken.get(ep.suite, 0) >= per_suite:
            continue
        taken[ep.suite] = taken.get(ep.suite, 0) + 1
        out.append((ep, np.asarray(row["actions"], dtype=float).reshape(-1, 2), float(row["mean_reward"])))
    return out


def law_regrets(runs: pd.DataFrame) -> pd.DataFrame:
    """Per (suite, unit) of the score card's runs: the law's regret and the optimum's reward."""
    law = runs[runs.policy == LAW].set_index(["suite", "unit"]).regret.rename("law_regret")
    opt = runs[runs.policy == OPTIMUM].set_index(["suite", "unit"]).mean_reward.rename("card_optimum_reward")
    return pd.concat([law, opt], axis=1).reset_index()


def ratio(gain: float, regret: float) -> float:
    """gain / the law's regret; where the law has no regret, 0 without gain and inf with it
    (NaN where the regret is unknown)."""
    if math.isnan(regret):
        return math.nan
    if regret > 0:
        return gain / regret
    return 0.0 if gain <= 0 else math.inf


def check(
    cache_dir: Path,
    suites: Sequence[str],
    people: int | dict[str, int | None] | None,
    rewards: Sequence[str],
    per_suite: int = 2,
    workers: int | None = None,
    out: Path | None = None,
    **kwargs: Any,
) -> pd.DataFrame:
    """:func:`refine` (``kwargs``: its settings) on the first ``per_suite`` cached episodes of
    each suite and reward of ``suite_episodes(suites, people, rewards)``, beside the law's
    regret from ``scorecard_runs.csv`` beside ``cache_dir``; writes ``optimum_convergence.csv``
    into ``out`` (default: beside the cache) and returns it. ``same_optimum``: the score card's
    optimum is the cache's (to 1e-9: its regrets are of this optimum)."""
    cache_dir = Path(cache_dir)
    runs_path = cache_dir.parent / RUNS
    if not runs_path.exists():
        raise ValueError(f"no {runs_path}: run `rehab scorecard` first (its runs give the law's regret)")
    todo = cached_episodes(OptimumCache(cache_dir), suite_episodes(suites, people, rewards), per_suite)
    if not todo:
        raise ValueError(f"no optimum with its actions in {cache_dir}: run `rehab scorecard` to plan them")
    rows = run_jobs(refine_job, [(ep, a, r, kwargs) for ep, a, r in todo], "optimum convergence", workers)
    table = pd.DataFrame(rows).merge(law_regrets(pd.read_csv(runs_path)), on=["suite", "unit"], how="left")
    table["gain_to_law_regret"] = [ratio(g, r) for g, r in zip(table.gain, table.law_regret, strict=True)]
    table["same_optimum"] = np.isclose(table.card_optimum_reward, table.optimum_reward, rtol=0, atol=1e-9)
    cols = ["suite", "reward", "unit", "optimum_reward", "refined_reward", "gain", "law_regret",
            "gain_to_law_regret", "episodes", "wall_s", "same_optimum"]  # fmt: skip
    table = table[cols]
    config = {"cache": str(cache_dir), "runs": str(runs_path), "suites": list(suites), "people": people,
              "rewards": list(rewards), "per_suite": per_suite, "refine": kwargs, "goal": GOAL,
              "planner": asdict(PlannerSettings()), "sentence": convergence_sentence(table)}  # fmt: skip
    write_table(table, Path(out if out is not None else cache_dir.parent) / TABLE, config)
    return table


def convergence_sentence(table: pd.DataFrame) -> str:
    """The check in words: the median and largest gain as a % of the law's regret, how many
    episodes are under the goal, and whether it is met (every episode under it)."""
    r = table.gain_to_law_regret.to_numpy(dtype=float)
    r = r[~np.isnan(r)]
    if not len(r):
        return "No episode of the convergence check has the law's regret; the goal cannot be judged."
    under = int((r < GOAL).sum())
    met = "met" if under == len(r) else "not met"
    return (f"A coordinate ascent from the optimum gained a median {100 * np.median(r):.2g} % and at most "
            f"{100 * r.max():.2g} % of the law's regret; {under} of {len(r)} episodes are under the "
            f"{100 * GOAL:g} % goal, so the goal is {met} (the gain is a lower bound of the optimum's "
            "shortfall).")  # fmt: skip
