"""The score card: a policy on named suites, paired against the paper's law and the optimum.

:func:`evaluate` (``rehab evaluate POLICY``) and :func:`scorecard` (``rehab scorecard``,
several policies) run every policy on every episode of each suite
(:mod:`experiments.evaluation.suites`), and on the same episodes the reference (the paper's law,
``adaptive``) and the optimum (:func:`experiments.evaluation.optimum.plan`, a privileged planner
through the simulator, never worse than the law, whose actions it starts from). A policy
is a registry name (:mod:`agents.registry`: ``constant:K``, ``adaptive[:ESTIMATOR]``,
``oracle``, ``model:PATH``), ``optimum``, or a bare path to a ``rehab train`` run or an
rl_zoo3 output folder (read as ``model:PATH``). Analytic policies, the law and the optimum
run in the suite's environment; a learned policy in the environment it was trained with
(its ``env_kwargs``, less the training person distribution) with the suite's task.

The optimum is **cached** (``optimum_cache/<suite>.parquet``, one row per episode keyed by
the person, the task, the seed, the environment and the planner's settings), so evaluating
another policy on the same suites plans nothing again. The planner's cost is capped by its
settings (:data:`CARD_PLANNER`: two CEM restarts of 16 x 8 = 256 episodes, then up to 20 rounds
of a coordinate ascent of about 45 episodes each, plus 7 baselines and a replay, per episode)
and reported, measured: episodes and wall seconds per episode, planned now and cached
(``scorecard.md``'s planner line, each cached row's ``episodes`` and ``wall_s``). ``rehab evaluate
POLICY --cache results/scorecard/optimum_cache`` reuses the score card's optimum.

**Baselines** (:data:`DEFAULT_POLICIES`): constant K_min and K_max, identify-then-commit
(non-privileged, :data:`BASELINES`), the per-person best constant (:data:`BEST_CONSTANT`,
privileged: :func:`with_best_constant`), the oracle (eq. 15 fed the truth) and the optimum
(:data:`PRIVILEGED` says what each knows). **Rewards**: each suite under eq. 8 and, with
``rewards``, the assist-as-needed cost (:func:`reward_suite`: ``<suite>@aan``).
**Statistics**: the person is the unit (:func:`summarize`, :func:`paired`); every interval
names its method (``ci_method``, :data:`experiments.stats.CI_METHODS`).

Writes into ``out``: ``scorecard_runs.csv`` (one row per suite, episode and policy: every
metric of :data:`experiments.evaluation.compare.METRICS`, SI units, and the regret, optimum minus
policy), ``scorecard.csv`` (per suite, policy and metric: the mean over the people and its
95 % Student-t CI over the people; metric ``regret`` and ``regret_ratio``: the policy's
mean regret over the law's, with a paired bootstrap 95 % CI over the people),
``scorecard_paired.csv`` (every policy against the law, the non-privileged baselines and
the optimum, paired per person: mean difference, Student-t CI over the people, wins,
losses, ties, Wilcoxon p, each side's episodes stopped by the safety monitor;
:func:`experiments.stats.paired_table`), ``scorecard.md`` (a table per suite; a verdict word
only when the paired CI excludes 0 and neither side was stopped) and ``scorecard.png``.

**Safety stops.** ``scorecard.csv`` counts, on every row, the episodes of that suite and
policy the safety monitor stopped (``safety_stops``; ``scorecard_runs.csv`` has the per-episode
``safety_stops`` and ``stop_time``). A stopped episode's reward includes the stop penalty
(10 per action step left), and so does the optimum's: the planner sees it and steers clear of
a schedule the monitor stops (:mod:`experiments.evaluation.optimum`). No verdict calls a
policy ahead of (or behind) a baseline where either was stopped on the suite
(:func:`experiments.stats.reading`); the Markdown says in how many episodes instead, with a
column of the stops on every suite that has one, and the figure marks each stopped episode.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import re
import time
from collections.abc import Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats as sstats

from agents.registry import FORMS, KINDS, ROOT, parse_policy
from experiments.evaluation import suites as suites_mod
from experiments.evaluation.compare import METRICS
from experiments.evaluation.episodes import episode_metrics, run_policy_episode
from experiments.evaluation.optimum import CONSTANT_GRID, GOAL, LAW, PlannerSettings, plan, replay
from experiments.evaluation.suites import Episode
from experiments.io import UNITS, atomic_write_text, plt, save_figure, stored_unit, write_table
from experiments.parallel import run_jobs
from experiments.stats import (
    CI_METHODS,
    STOPS,
    number,
    paired_table,
    row_reading,
    row_stopped_said,
    t_ci,
)
from experiments.stats import interval as stats_interval
from rehab_env.env import RehabArmEnv

OPTIMUM = "optimum"
REFERENCE = LAW  # "adaptive": the paper's law
DEFAULT_ROOT = Path("results") / "evaluate"
CACHE_DIR = "optimum_cache"
#: The score card's optimum (issue 24, item 2): two CEM restarts of 16 x 8, then the local
#: refinement (a coordinate ascent on the knots) until its step falls below 0.0125 or after 20
#: rounds. ``rehab convergence`` plans again at twice this budget and measures the change.
CARD_PLANNER = PlannerSettings(restarts=2, refine_rounds=20)
#: The privileged per-person best constant (:func:`with_best_constant`).
BEST_CONSTANT = "best_constant"
#: The constant baselines every card carries: the ends of the default range [K_min, K_max].
K_MIN_POLICY, K_MAX_POLICY = "constant:10", "constant:400"
#: The non-privileged baselines, and the privileged rows (they know the person, or the
#: person and the noise): what each is, for the tables.
BASELINES = (K_MIN_POLICY, K_MAX_POLICY, "identify_commit")
PRIVILEGED = {
    "oracle": "eq. 15 fed the true K_h, B_h (privileged: knows the person)",
    BEST_CONSTANT: "the best constant K_r of the planner's grid (10, 30, 100, 200, 400 N/m) per person "
                   "and task, chosen on the very episodes (and noise seeds) it is scored on (privileged: "
                   "knows the person; on suites with several seeds also a choice among 5 on the same "
                   "noise)",
    OPTIMUM: "the planner's schedule (privileged: knows the person and the noise)",
}  # fmt: skip
#: ``rehab scorecard``'s policies: the shipped comparison.
DEFAULT_POLICIES = (K_MIN_POLICY, K_MAX_POLICY, "constant:100", BEST_CONSTANT, "identify_commit", "adaptive",
                    "adaptive:closed_loop", "oracle", "model:agents/models/sac", "model:agents/models/ppo",
                    "model:agents/models/sac_passive", "model:agents/models/sac_v1",
                    "model:agents/models/ppo_v1", OPTIMUM)  # fmt: skip
#: The rewards a card can score under (``RehabArmEnv(reward=...)``): eq. 8 (the paper's, the
#: default) and the assist-as-needed cost (:mod:`controllers.reward`). A suite scored under
#: another reward than eq. 8 is named ``<suite>@<tag>``.
REWARD_TAGS = {"eq8": "", "assist_as_needed": "aan"}
#: Each reward's name on a figure's axes and in a printed unit.
REWARD_LABELS = {"eq8": "eq. 8", "assist_as_needed": "assist-as-needed cost"}
#: ``rehab scorecard``'s rewards: both.
DEFAULT_REWARDS = ("eq8", "assist_as_needed")
#: The fewest people a regret ratio's interval is given for: a percentile bootstrap of a
#: ratio over fewer people covers far below its nominal level (NaN bounds below it).
RATIO_MIN_PEOPLE = 6
#: ``rehab scorecard``'s people per suite (None: the suite's default size): 8 held-out, 2 of
#: each OOD group, 3 gallery people (x 3 seeds), 2 people x 8 centre-out targets, 4 circles,
#: 4 of each test group, 4 figure eights, 2 of each kind of changing person: 69 episodes per
#: reward. The optimum (:data:`CARD_PLANNER`) costs the most by far (its measured cost is
#: scorecard.md's planner line); with the cache, the card takes a few minutes.
SCORECARD_PEOPLE: dict[str, int | None] = {"heldout": 8, "ood": 2, "gallery": 3, "centre_out": 2,
                                           "circle": 4, "test": 4, "figure_eight": 4,
                                           "changing": 2}  # fmt: skip
#: The metrics the paired tables compare (all of compare's).
PAIRED_METRICS = METRICS
RATIO_RESAMPLES = 1999


# ------------------------------------------------------------------ policies
def resolve_policy(text: str) -> str:
    """The canonical name of a policy argument: a registry name, ``optimum``, or a bare
    path (a run directory) as ``model:PATH`` (relative to the repository when inside it).
    ``ValueError`` naming the value and the forms."""
    if not isinstance(text, str) or not text:
        raise ValueError(f"a policy is {FORMS}, optimum, best_constant, or a run directory; got {text!r}")
    if text in (OPTIMUM, BEST_CONSTANT):
        return text
    if text.partition(":")[0] not in KINDS:
        path = Path(text).expanduser()
        if not path.exists():
            raise ValueError(
                f"policy {text!r} is neither a policy name ({FORMS}, optimum, best_constant) nor an "
                "existing run directory (`rehab train`'s or an rl_zoo3 output folder)"
            )
        path = path.resolve()
        text = f"model:{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}"
    parse_policy(text)  # validates (model: the run's files)
    return text


def short(name: str) -> str:
    """A policy's name for a figure: a model by the last two parts of its path."""
    return f"model:{'/'.join(Path(name[6:]).parts[-2:])}" if name.startswith("model:") else name


def slug(name: str) -> str:
    """A directory name for a policy (``model:agents/models/sac`` -> ``model-models-sac``)."""
    if name.startswith("model:"):
        name = "model-" + "-".join(Path(name[6:]).parts[-2:])
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", name).strip("-")


@functools.lru_cache(maxsize=8)
def _model(path: str) -> Any:
    """A learned policy, loaded once per process (it is stateless between episodes)."""
    from agents.policy import SB3Policy

    return SB3Policy(path)


#: A learned policy's training arguments a suite replaces with its own person and task.
TRAINING_ONLY = ("human_distribution", "person_distribution", "task_distribution")


def env_kwargs(name: str, ep: Episode) -> dict[str, Any]:
    """The environment ``name`` runs ``ep`` in: a learned policy's training env (its
    env_kwargs without the person distribution) under the suite's, then the policy's needs."""
    spec = parse_policy(name, check_files=False)
    trained = {}
    if spec.kind == "model":
        trained = {k: v for k, v in _model(str(spec.path)).env_kwargs.items() if k not in TRAINING_ONLY}
    return {**trained, **ep.env(), **spec.env_kwargs}


def run_episode(name: str, ep: Episode) -> dict[str, Any]:
    """One episode of policy ``name`` (a picklable job): the row of scorecard_runs.csv."""
    spec = parse_policy(name, check_files=False)
    kwargs = env_kwargs(name, ep)
    env = RehabArmEnv(**kwargs)
    pol = _model(str(spec.path)) if spec.kind == "model" else spec.build(env)
    df = run_policy_episode(env, pol, ep.seed, {"human": ep.profile})
    return {**ep.keys(), "policy": name, "env": json.dumps(kwargs, sort_keys=True),
            **episode_metrics(df, env.k_min, env.k_max)}  # fmt: skip


# ------------------------------------------------------------------ rewards and the best constant
def reward_suite(suite: str, reward: str) -> str:
    """The name of ``suite`` scored under ``reward``: the suite's own name under eq. 8,
    ``<suite>@<tag>`` under another (:data:`REWARD_TAGS`)."""
    if reward not in REWARD_TAGS:
        raise ValueError(f"unknown reward {reward!r}; the score card's rewards are {', '.join(REWARD_TAGS)}")
    tag = REWARD_TAGS[reward]
    return f"{suite}@{tag}" if tag else suite


def split_suite(name: str) -> tuple[str, str]:
    """``(suite, reward)`` of a card's suite name (:func:`reward_suite` inverted)."""
    base, _, tag = name.partition("@")
    rewards = {t: r for r, t in REWARD_TAGS.items()}
    if tag not in rewards:
        tags = ", ".join(filter(None, rewards))
        raise ValueError(f"unknown reward tag {tag!r} in suite {name!r}; tags: {tags}")
    return base, rewards[tag]


def under_reward(ep: Episode, reward: str) -> Episode:
    """``ep`` scored under ``reward``: the same person, task and seed, in a suite of its own
    name (:func:`reward_suite`); eq. 8's episode is ``ep`` itself (its optimum's cache key unchanged)."""
    if reward == "eq8":
        return ep
    return dataclasses.replace(ep, suite=reward_suite(ep.suite, reward),
                               env_kwargs={**ep.env_kwargs, "reward": reward})  # fmt: skip


def constant_grid(env: dict[str, Any]) -> list[str]:
    """The best constant's candidates for an episode's environment: the planner's constant
    grid (:data:`experiments.evaluation.optimum.CONSTANT_GRID`, 10-400 N/m) inside its
    [k_min, k_max], as registry names. The planner scores the same constants on every
    episode, so the optimum is never below the best constant (its regret is >= 0)."""
    k_min, k_max = float(env.get("k_min", 10.0)), float(env.get("k_max", 400.0))
    return [f"constant:{k:g}" for k in CONSTANT_GRID if k_min <= k <= k_max]


def _best_of(grid: list[str], means: pd.Series, key: tuple[str, str, str]) -> str:
    """The constant of ``grid`` with the highest mean reward for ``key`` (the first of equals)."""
    scores = [float(means.get((*key, n), -math.inf)) for n in grid]
    scores = [-math.inf if math.isnan(s) else s for s in scores]  # a NaN reward is never the best
    return grid[int(np.argmax(scores))]


def with_best_constant(
    runs: pd.DataFrame, grids: dict[tuple[str, str], list[str]], keep: set[str]
) -> pd.DataFrame:
    """``runs`` with the rows of :data:`BEST_CONSTANT`: for each suite, person and task, the
    constant of its grid (``grids[(suite, unit)]``, :func:`constant_grid`) whose mean reward
    over the person's seeds on that task is highest (the first of equals: the softest), its
    rows relabelled, with the chosen K_r in ``best_constant_k`` (N/m). Privileged: it is
    chosen on the very episodes it is scored on. The grid's rows of constants not in
    ``keep`` are dropped."""
    who = list(zip(runs.suite, runs.person, runs.task, strict=True))
    grid = [grids[(s, u)] for s, u in zip(runs.suite, runs.unit, strict=True)]
    on_grid = np.array([p in g for p, g in zip(runs.policy, grid, strict=True)])
    order = {k: g for k, g in zip(who, grid, strict=True)}
    means = runs[on_grid].groupby(["suite", "person", "task", "policy"], sort=False).mean_reward.mean()
    best = {k: _best_of(order[k], means, k) for k in dict.fromkeys(who)}
    chosen = np.array([on_grid[i] and runs.policy.iat[i] == best[k] for i, k in enumerate(who)])
    picked = runs[chosen]
    picked = picked.assign(policy=BEST_CONSTANT,
                           best_constant_k=[float(p.split(":")[1]) for p in picked.policy])  # fmt: skip
    return pd.concat([runs[~on_grid | runs.policy.isin(list(keep)).to_numpy()], picked], ignore_index=True)


# ------------------------------------------------------------------ the optimum, cached
def card_settings(settings: PlannerSettings | dict[str, Any] | None = None) -> dict[str, Any]:
    """The planner's settings as a mapping: ``settings`` itself, or its fields replacing
    :data:`CARD_PLANNER`'s (None: the card's own)."""
    if isinstance(settings, PlannerSettings):
        return asdict(settings)
    return asdict(dataclasses.replace(CARD_PLANNER, **(settings or {})))


def cache_key(ep: Episode, settings: dict[str, Any]) -> str:
    """What the optimum of an episode depends on: person, seed, environment, planner."""
    blob = {"profile": ep.profile, "seed": ep.seed, "env": ep.env(), "planner": settings}
    return hashlib.sha256(json.dumps(blob, sort_keys=True, default=str).encode()).hexdigest()[:20]


def plan_episode(ep: Episode, settings: dict[str, Any]) -> dict[str, Any]:
    """The optimum of one episode (a picklable job): its metrics from a replay in a plain
    env, the planner's own run of the law, its cost (episodes and wall seconds, replay included)."""
    start = time.perf_counter()
    actions, reward, info = plan(ep.profile, ep.seed, ep.env(), **settings)
    metrics = replay(actions, ep.profile, ep.seed, ep.env())
    return {**ep.keys(), "policy": OPTIMUM, "env": json.dumps(ep.env(), sort_keys=True), **metrics,
            "planned_reward": reward, "planner_law_reward": info["rewards"][LAW],
            "best_constant": info["best_constant"], "source": info["source"],
            "episodes": info["episodes"] + 1, "wall_s": time.perf_counter() - start,
            "key": cache_key(ep, settings),
            "actions": np.asarray(actions, dtype=float).ravel().tolist()}  # fmt: skip


def refill_episode(row: dict[str, Any], ep: Episode) -> dict[str, Any]:
    """A cached optimum row whose metrics predate a metric of :data:`METRICS` (a picklable
    job): its stored actions replayed (:func:`~experiments.evaluation.optimum.replay`), every
    metric recomputed, the plan and its cost kept."""
    actions = np.asarray(row["actions"], dtype=float).reshape(-1, 2)
    return {**row, **replay(actions, ep.profile, ep.seed, ep.env())}


def stale(row: dict[str, Any] | None) -> bool:
    """Whether a cached optimum row lacks a metric of :data:`METRICS` (made by older code):
    a missing column, or a NaN in a row without actions (an old row in a file with newer
    ones; a row with its actions may hold a metric that is NaN by definition, e.g. the
    smoothness of a stop after two steps, and is not replayed for it)."""
    if row is None:
        return False
    missing = any(m not in row or row[m] is None for m in METRICS)
    nan = any(isinstance(row.get(m), float) and math.isnan(row[m]) for m in METRICS)
    return missing or (nan and _no_actions(row))


class OptimumCache:
    """The optimum's rows on disk: ``directory/<suite>.parquet``, looked up by :func:`cache_key`
    in every file (the same episode in two suites is planned once)."""

    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)
        files = sorted(self.directory.glob("*.parquet")) if self.directory.is_dir() else []
        frames = [pd.read_parquet(f) for f in files]
        rows = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["key"])
        self.rows = {r["key"]: r for r in rows.to_dict("records")}

    def get(self, key: str) -> dict[str, Any] | None:
        return self.rows.get(key)

    def add(self, rows: list[dict[str, Any]]) -> None:
        """Store new rows (each in its suite's file) and remember them."""
        for suite, group in pd.DataFrame(rows).groupby("suite", sort=False):
            path = self.directory / f"{suite}.parquet"
            old = pd.read_parquet(path) if path.exists() else None
            table = group if old is None else pd.concat([old, group], ignore_index=True)
            path.parent.mkdir(parents=True, exist_ok=True)
            table.drop_duplicates("key", keep="last").to_parquet(path, index=False)
        self.rows.update({r["key"]: r for r in rows})


def _no_actions(row: dict[str, Any] | None) -> bool:
    a = None if row is None else row.get("actions")
    return a is None or (isinstance(a, float) and math.isnan(a)) or len(a) == 0


def optimum_rows(
    eps: list[Episode], settings: dict[str, Any], cache: OptimumCache, workers: int | None
) -> tuple[list[dict[str, Any]], dict[str, Any]]:
    """The optimum's row of every episode (from the cache, else planned and cached, suite by
    suite: an interrupted run keeps the suites it finished) and the cost: episodes planned
    now and their wall seconds, rows reused."""
    keys = [cache_key(ep, settings) for ep in eps]
    hits = {k: cache.get(k) for k in keys}
    # a row without its actions cannot be replayed: planned again, as a missing one
    todo = {k: ep for k, ep in zip(keys, eps, strict=True)
            if hits[k] is None or (stale(hits[k]) and _no_actions(hits[k]))}  # fmt: skip
    refill = [(hits[k], ep) for k, ep in zip(keys, eps, strict=True) if k not in todo and stale(hits[k])]
    start = time.perf_counter()
    for suite in dict.fromkeys(ep.suite for ep in todo.values()):
        jobs = [(ep, settings) for ep in todo.values() if ep.suite == suite]
        cache.add(run_jobs(plan_episode, jobs, f"optimum ({suite})", workers))
    if refill:
        cache.add(run_jobs(refill_episode, refill, "optimum (new metrics, replayed)", workers))
    rows = [{**{c: v for c, v in cache.rows[k].items() if c != "actions"}, **ep.keys(),
             "cached": k not in todo} for k, ep in zip(keys, eps, strict=True)]  # fmt: skip
    cost = {"planned": len(todo), "reused": len(eps) - len(todo),
            "planner_wall_s": time.perf_counter() - start,
            "planner_episodes": int(sum(r["episodes"] for r in rows if not r["cached"])),
            "episodes_per_plan": int(np.median([r["episodes"] for r in rows])) if rows else 0,
            "wall_s_summed": float(sum(r["wall_s"] for r in rows))}  # fmt: skip
    return rows, cost


# ------------------------------------------------------------------ running
def collect(
    policies: Sequence[str],
    eps: list[Episode],
    workers: int | None = None,
    reference: str = REFERENCE,
    optimum: bool = True,
    settings: dict[str, Any] | None = None,
    cache: OptimumCache | None = None,
) -> tuple[pd.DataFrame, dict[str, Any]]:
    """The runs (one row per episode and policy: the policies, the reference and, with
    ``optimum``, the optimum) with ``regret`` (optimum minus the policy's mean reward, NaN
    without the optimum), and the planner's cost."""
    settings = settings if settings is not None else asdict(CARD_PLANNER)
    names = list(dict.fromkeys([*policies, reference] + ([OPTIMUM] if optimum else [])))
    run_names = [n for n in names if n not in (OPTIMUM, BEST_CONSTANT)]
    cost: dict[str, Any] = {"planned": 0, "reused": 0, "planner_wall_s": 0.0, "planner_episodes": 0}
    rows: list[dict[str, Any]] = []
    if optimum:
        rows, cost = optimum_rows(eps, settings, cache or OptimumCache(Path(CACHE_DIR)), workers)
    order = sorted(run_names, key=lambda n: not n.startswith("model:"))  # slow ones first
    jobs = [(n, ep) for n in order for ep in eps]
    grids = {(ep.suite, ep.unit): constant_grid(ep.env()) for ep in eps}
    if BEST_CONSTANT in names:  # the grid's other constants, on every episode
        jobs += [(k, ep) for ep in eps for k in grids[(ep.suite, ep.unit)] if k not in run_names]
    rows += run_jobs(run_episode, jobs, "scorecard", workers)
    runs = pd.DataFrame(rows)
    if BEST_CONSTANT in names:
        runs = with_best_constant(runs, grids, set(names))
    runs["policy"] = pd.Categorical(runs.policy, names, ordered=True)
    suite_order = list(dict.fromkeys(ep.suite for ep in eps))
    runs["suite"] = pd.Categorical(runs.suite, suite_order, ordered=True)
    pos = {(ep.suite, ep.unit): i for i, ep in enumerate(eps)}
    runs["_episode"] = [pos[k] for k in zip(runs.suite, runs.unit, strict=True)]
    runs = runs.sort_values(["suite", "policy", "_episode"], kind="stable").reset_index(drop=True)
    runs = runs.drop(columns="_episode").astype({"suite": str, "policy": str})
    return with_regret(runs, optimum), cost


def with_regret(runs: pd.DataFrame, optimum: bool) -> pd.DataFrame:
    """``regret``: the optimum's mean reward minus the policy's, on the same episode."""
    if not optimum:
        return runs.assign(regret=math.nan)
    best = runs[runs.policy == OPTIMUM].set_index(["suite", "unit"]).mean_reward
    index = pd.MultiIndex.from_frame(runs[["suite", "unit"]])
    return runs.assign(regret=best.reindex(index).to_numpy() - runs.mean_reward.to_numpy())


# ------------------------------------------------------------------ the score card
def ratio_ci(
    policy: np.ndarray, law: np.ndarray, seed: int = 0, min_units: int = 2
) -> tuple[float, float, float]:
    """mean(policy regret) / mean(law regret) and its paired percentile-bootstrap 95 % CI
    (the units, people in the score card, resampled together); NaN where the law's mean
    regret is not positive, NaN bounds with fewer than ``min_units`` units (>= 2)."""
    law_mean = float(np.mean(law)) if len(law) else math.nan
    if not law_mean > 0:
        return math.nan, math.nan, math.nan
    value = float(np.mean(policy)) / law_mean
    if len(law) < max(2, min_units) or (np.all(policy == policy[0]) and np.all(law == law[0])):
        return value, math.nan, math.nan

    def statistic(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
        return np.mean(a, axis=axis) / np.mean(b, axis=axis)

    res = sstats.bootstrap((policy, law), statistic, paired=True, vectorized=True, method="percentile",
                           n_resamples=RATIO_RESAMPLES, random_state=seed)  # fmt: skip
    return value, float(res.confidence_interval.low), float(res.confidence_interval.high)


#: The metrics of scorecard.csv: compare's, the time at each end of the range, the mean K_r.
SCORE_METRICS = (*METRICS, "at_k_min", "at_k_max", "mean_robot_stiffness")


def person_values(runs: pd.DataFrame, metric: str) -> pd.Series:
    """The person-unit reduction of one policy's runs on one suite: each person's mean of
    ``metric`` over their episodes (seeds and tasks), by person (sorted); NaN values dropped."""
    return runs.dropna(subset=[metric]).groupby("person", sort=True)[metric].mean()


def summarize(runs: pd.DataFrame, reference: str = REFERENCE) -> pd.DataFrame:
    """scorecard.csv: per suite, policy and metric (:data:`SCORE_METRICS`, ``regret``,
    ``regret_ratio``): the metric's stored unit (SI, :func:`experiments.io.stored_unit`).

    **The person is the unit**: each person's episodes (seeds, tasks) are averaged first;
    ``n`` is the number of people, ``episodes`` the episodes, ``mean`` the mean over the
    people, and the 95 % CI the Student-t interval over the people (``ci_method``;
    :func:`experiments.stats.t_ci`; NaN with one person). A bootstrap over the 2-4 people
    of the small suites covers far below 95 % (BCa: 0.53 at 2 people, 0.80 at 4, on normal
    samples); the t interval keeps its level there, at the price of bounds that may leave a
    quantity's range (a negative bound of a force). ``regret_ratio``: the policy's mean regret
    over the law's, its CI a paired percentile bootstrap over the people, given from
    :data:`RATIO_MIN_PEOPLE` people on (NaN bounds below). On every row
    ``safety_stops``: how many of the suite's episodes of the policy the safety monitor
    stopped (0 for runs written before it)."""
    out = []
    for (suite, name), g in runs.groupby(["suite", "policy"], sort=False):
        stops = stop_count(g)
        for metric in [*SCORE_METRICS, "regret"]:
            if metric not in g or (metric == "regret" and g[metric].isna().all()):
                continue
            x = person_values(g, metric)
            m, lo, hi = t_ci(x.to_numpy(dtype=float))
            out.append({"suite": suite, "policy": name, "metric": metric, "n": len(x), "episodes": len(g),
                        "mean": m, "ci_low": lo, "ci_high": hi, "ci_method": CI_METHODS["t"],
                        STOPS: stops})  # fmt: skip
        law = person_values(runs[(runs.suite == suite) & (runs.policy == reference)], "regret")
        if name != reference and len(law):
            mine = person_values(g, "regret").reindex(law.index).to_numpy(dtype=float)
            m, lo, hi = ratio_ci(mine, law.to_numpy(dtype=float), min_units=RATIO_MIN_PEOPLE)
            out.append({"suite": suite, "policy": name, "metric": "regret_ratio", "n": len(law),
                        "episodes": len(g), "mean": m, "ci_low": lo, "ci_high": hi,
                        "ci_method": CI_METHODS["ratio_bootstrap"], STOPS: stops})  # fmt: skip
    cols = ["suite", "policy", "metric", "n", "episodes", "mean", "ci_low", "ci_high", "ci_method", STOPS]
    table = pd.DataFrame(out, columns=cols)
    table.insert(3, "si_unit", [stored_unit(m) for m in table.metric])  # ("unit" is the pairing unit)
    return table


def stop_count(runs: pd.DataFrame) -> int:
    """How many of ``runs``' episodes the safety monitor stopped (0 where the table has no
    ``safety_stops`` column: runs written before the monitor)."""
    return int(runs[STOPS].fillna(0).sum()) if STOPS in runs else 0


def paired(runs: pd.DataFrame, reference: str = REFERENCE) -> pd.DataFrame:
    """scorecard_paired.csv: every policy against the law, the non-privileged baselines
    (:data:`BASELINES`) and the optimum, where each ran, paired per suite with **the person
    as the unit** (each person's episodes averaged first; ``n`` people, ``episodes`` and
    ``stops`` each side's episodes): policy minus baseline, the Student-t 95 % CI over the
    people (``ci_method``), wins, losses and ties over the people, the Wilcoxon p."""
    present = set(runs.policy)
    baselines = [b for b in dict.fromkeys([reference, *BASELINES, OPTIMUM]) if b in present]
    parts = [paired_table(runs, "person", "policy", list(PAIRED_METRICS), b, by=["suite"]) for b in baselines]
    return pd.concat(parts, ignore_index=True).assign(ci_method=CI_METHODS["paired_t"])


#: The verdict of a paired difference to a baseline, by :func:`experiments.stats.side`.
VERDICTS = {"ahead": "ahead of {}", "behind": "behind {}", "undecided": "not distinguishable from {}"}


def verdict(row: Any, baseline: str = "the law") -> str:
    """Ahead of or behind ``baseline`` only when the paired CI excludes 0 and the safety
    monitor stopped no episode of either side (:func:`experiments.stats.reading`); where it
    did, in how many episodes (:func:`experiments.stats.row_stopped_said`) instead."""
    if row is not None and row_reading(row) == "stopped":
        return row_stopped_said(row, "", baseline)
    if row is None or not (math.isfinite(row.ci_low) and math.isfinite(row.ci_high)):
        return "too few episodes"
    return VERDICTS[row_reading(row)].format(baseline)


def interval(m: float, lo: float, hi: float, factor: float = 1.0, digits: int = 3, sign: bool = False) -> str:
    """:func:`experiments.stats.interval` of the values times ``factor`` (mm from m)."""
    return stats_interval(m * factor, lo * factor, hi * factor, digits, sign)


def _stat(summary: pd.DataFrame, suite: str, name: str, metric: str) -> Any:
    hit = summary[(summary.suite == suite) & (summary.policy == name) & (summary.metric == metric)]
    return hit.iloc[0] if len(hit) else None


def _pair(pairs: pd.DataFrame, suite: str, name: str, baseline: str, metric: str = "mean_reward") -> Any:
    hit = pairs[(pairs.suite == suite) & (pairs.policy == name) & (pairs.baseline == baseline)
                & (pairs.metric == metric)]  # fmt: skip
    return hit.iloc[0] if len(hit) else None


def _cell(r: Any, factor: float = 1.0, digits: int = 3) -> str:
    return "–" if r is None else interval(r["mean"], r.ci_low, r.ci_high, factor, digits)


MD_METRICS = (("mean_reward_power", "power term", 1.0, 3), ("mean_reward_error", "error term", 1.0, 5),
              ("tracking_rms", "tracking (mm)", 1e3, 2), ("peak_force", "peak force (N)", 1.0, 2),
              ("force_rms", "force RMS (N)", 1.0, 2), ("sparc", "SPARC", 1.0, 3),
              ("task_completion", "task completion", 1.0, 2),
              ("person_work_fraction", "person's work share", 1.0, 2),
              ("at_k_min", "time at K_min", 1.0, 2))  # fmt: skip


def suite_markdown(summary: pd.DataFrame, pairs: pd.DataFrame, suite: str, reference: str) -> str:
    """One suite's table: per policy the reward, its terms and other metrics (mean [95 %
    CI]), the paired difference to the law with its verdict, the regret and its ratio; on a
    suite where the safety monitor stopped any episode, a column of each policy's stops."""
    names = list(dict.fromkeys(summary[summary.suite == suite].policy))
    stops = {n: suite_stops(summary, suite, n) for n in names}
    head = ["policy", "reward [95 % CI]", *[m[1] for m in MD_METRICS],
            "− law, paired [95 % CI]", "wins/losses", "Wilcoxon p", "verdict", "regret [95 % CI]",
            "regret / law's [95 % CI]"]  # fmt: skip
    if any(stops.values()):
        head.insert(1, "stopped by the safety monitor")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in names:
        d = _pair(pairs, suite, name, reference)
        cells = [f"`{name}`", _cell(_stat(summary, suite, name, "mean_reward"))]
        if any(stops.values()):
            r = _stat(summary, suite, name, "mean_reward")
            cells.insert(1, f"{stops[name]} of {int(r['episodes']) if r is not None else 0}")
        cells += [_cell(_stat(summary, suite, name, m), f, k) for m, _, f, k in MD_METRICS]
        if name == reference:
            cells += [
                "(the law)",
                "",
                "",
                "",
            ]
        else:
            cells += ["–" if d is None else interval(d.mean_diff, d.ci_low, d.ci_high, sign=True),
                      "–" if d is None else f"{int(d.wins)}/{int(d.losses)}",
                      "–" if d is None or not math.isfinite(d.wilcoxon_p) else f"{d.wilcoxon_p:.2g}",
                      verdict(d)]  # fmt: skip
        cells += [
            _cell(_stat(summary, suite, name, "regret")),
            _cell(_stat(summary, suite, name, "regret_ratio"), 1, 2),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def suite_stops(summary: pd.DataFrame, suite: str, name: str) -> int:
    """How many of ``suite``'s episodes of policy ``name`` the safety monitor stopped
    (scorecard.csv's ``safety_stops``; 0 for a card written before the monitor)."""
    r = _stat(summary, suite, name, "mean_reward")
    if r is None or STOPS not in r.index or not math.isfinite(float(r[STOPS])):
        return 0
    return int(r[STOPS])


def goal_sentence(summary: pd.DataFrame, suite: str, name: str) -> str | None:
    """Whether a learned policy's regret is <= GOAL of the law's on ``suite`` (None: no ratio),
    and whether the ratio's 95 % CI lies on the same side of the goal; no goal verdict for a
    policy the safety monitor stopped there (its regret carries the stop penalty)."""
    r = _stat(summary, suite, name, "regret_ratio")
    if r is None or not math.isfinite(r["mean"]):
        return None
    if k := suite_stops(summary, suite, name):
        n = int(_stat(summary, suite, name, "mean_reward")["episodes"])
        return f"`{name}`: stopped by the safety monitor in {k} of {n} episodes: no verdict on the goal"
    met = r["mean"] <= GOAL
    text = f"`{name}`: regret {100 * r['mean']:.1f} % of the law's"
    if math.isfinite(r.ci_low):
        text += f" (95 % CI {100 * r.ci_low:.1f}-{100 * r.ci_high:.1f} %)"
    text += f": the goal (<= {100 * GOAL:.0f} %) is {'met' if met else 'not met'}"
    if met and r.ci_high > GOAL:
        text += ", but the interval reaches above it"
    elif not met and r.ci_low <= GOAL:
        text += ", but the interval reaches below it"
    return text


def markdown(summary: pd.DataFrame, pairs: pd.DataFrame, meta: dict[str, Any]) -> str:
    """scorecard.md: what ran, the statistics, the planner's cost, one table per suite, the goals."""
    ref = meta["reference"]
    rewards = meta.get("rewards", ["eq8"])
    # the methods the tables themselves name (their ci_method columns), not a copy of them
    ratio = summary.metric == "regret_ratio"
    mean_method, ratio_method = (next(iter(summary.ci_method[m]), "") for m in (~ratio, ratio))
    paired_method = next(iter(pairs.ci_method), "")
    lines = ["# Score card", "",
             f"Policies: {', '.join(f'`{p}`' for p in meta['policies'])}; reference: the paper's law "
             f"(`{ref}`); every policy met the same episodes (paired). Rewards: "
             f"{', '.join(REWARD_WORDS[r] for r in rewards)}, each an episode mean per step; a suite "
             "scored under the assist-as-needed cost is named `<suite>@aan` (the learned policies were "
             "trained under eq. 8 and are scored as they are). **The person is the unit**: each "
             "person's episodes (seeds, tasks) are averaged first; a mean's 95 % CI is the "
             f"{mean_method}, a paired difference's the {paired_method}, the regret "
             f"ratio's the {ratio_method}. A verdict word appears only where the paired "
             "95 % CI excludes 0 and the safety monitor stopped neither side's episodes. Regret: the "
             "optimum's reward minus the policy's (a lower bound of the true regret: the planner may "
             f"miss); goal for learned policies: <= {100 * GOAL:.0f} % of the law's, and no worse than "
             "`identify_commit`, paired per person.", "",
             "Privileged rows: " + "; ".join(f"`{k}`: {v}" for k, v in PRIVILEGED.items()) + ". "
             f"`{K_MIN_POLICY}` and `{K_MAX_POLICY}` are the ends of the stiffness range; `identify_commit` "
             "watches the first second and commits to one of them (non-privileged).", ""]  # fmt: skip
    lines.append(meta["planner_text"])
    for suite, info in meta["suites"].items():
        lines += ["", f"## {suite}: {info['episodes']} episodes, reward {info.get('reward', 'eq8')}", "",
                  info["description"], "", suite_markdown(summary, pairs, suite, ref)]  # fmt: skip
        goals = [goal_sentence(summary, suite, n) for n in meta["policies"] if n.startswith("model:")]
        goals += [baseline_sentence(pairs, suite, n) for n in meta["policies"] if n.startswith("model:")]
        if any(goals):
            lines += [""] + [f"- {g}." for g in goals if g]
    return "\n".join(lines) + "\n"


#: How each reward is named in words.
REWARD_WORDS = {"eq8": "eq. 8 (the paper's: power term + error term)",
                "assist_as_needed": "the assist-as-needed cost (controllers.reward: error beyond a 1 cm "
                                    "band + robot force)"}  # fmt: skip


def baseline_sentence(
    pairs: pd.DataFrame, suite: str, name: str, baseline: str = "identify_commit"
) -> str | None:
    """Whether a learned policy scores no worse than ``baseline`` on ``suite``, paired per
    person (the goal's second half); None where that pair did not run; no verdict on the
    goal where the safety monitor stopped either side or there is no interval (one person)."""
    d = _pair(pairs, suite, name, baseline)
    if d is None:
        return None
    word = verdict(d, f"`{baseline}`")
    side = row_reading(d)
    if side == "stopped" or not (math.isfinite(d.ci_low) and math.isfinite(d.ci_high)):
        goal = "no verdict on the goal"
    else:
        goal = f"the goal (no worse) is {'not met' if side == 'behind' else 'met'}"
    return (f"`{name}` − `{baseline}`: {interval(d.mean_diff, d.ci_low, d.ci_high, sign=True)} over "
            f"{int(d.n)} people, {word}: {goal}")  # fmt: skip


def planner_text(cost: dict[str, Any], settings: dict[str, Any] | None, consistent: float | None) -> str:
    """The planner's settings and cost (planned now and reused from the cache)."""
    if settings is None:
        return "No optimum (--no-optimum): no regret."
    restarts, rounds = settings.get("restarts", 1), settings.get("refine_rounds", 0)
    search = (f"{restarts} restart{'s' if restarts != 1 else ''} of the cross-entropy method, "
              f"population {settings['population']} x {settings['iterations']} iterations over "
              f"{settings['knots']} knots per axis")  # fmt: skip
    if rounds:
        search += (f", then a coordinate ascent on the knots of up to {rounds} rounds (step "
                   f"{settings['refine_step']:g}, halved after a round without gain, down to "
                   f"{settings['refine_min_step']:g})")  # fmt: skip
    text = (f"Optimum: {search}, plus the constant grid, the law, the oracle and a replay: a median "
            f"{cost.get('episodes_per_plan', 0)} episodes per episode planned. This run planned "
            f"{cost['planned']} episodes "
            f"({cost['planner_episodes']} simulated episodes, {cost['planner_wall_s']:.0f} s wall) and "
            f"reused {cost['reused']} from the cache; planning all of them took "
            f"{cost.get('wall_s_summed', 0.0):.0f} s, summed over the workers.")  # fmt: skip
    if consistent is not None:
        text += (f" The planner's own run of the law scores what the reference run scores on every "
                 f"episode (largest difference {consistent:.1e}): the same episodes.")  # fmt: skip
    return text


def law_consistency(runs: pd.DataFrame) -> float | None:
    """The largest |planner's law reward - the law's run| over the episodes (None: no optimum)."""
    if OPTIMUM not in set(runs.policy) or LAW not in set(runs.policy):
        return None
    opt = runs[runs.policy == OPTIMUM].set_index(["suite", "unit"]).planner_law_reward
    law = runs[runs.policy == LAW].set_index(["suite", "unit"]).mean_reward
    return float(np.max(np.abs(opt - law.reindex(opt.index))))


def plot(runs: pd.DataFrame, summary: pd.DataFrame, reference: str = REFERENCE) -> Any:
    """Per suite: each policy's reward against the law's, per episode (above the labelled
    diagonal: ahead of the law), with a legend on each of these panels, an episode the
    safety monitor stopped (either side's) circled in red, with its own legend entry; below,
    each policy's mean regret with its 95 % CI (the policies named on the axis), a row drawn
    only when the optimum ran on some suite (the regret needs it), a suite without it
    saying so. One column per suite, a row (or a pair of rows) per reward."""
    names = list(dict.fromkeys(runs.policy))
    palette = plt.get_cmap("tab20" if len(names) > 10 else "tab10")
    colour = {n: palette(i % palette.N) for i, n in enumerate(names)}  # one colour per policy
    suite_names = list(dict.fromkeys(runs.suite))
    bases = list(dict.fromkeys(split_suite(s)[0] for s in suite_names))
    rewards = list(dict.fromkeys(split_suite(s)[1] for s in suite_names))
    regret = summary[(summary.metric == "regret") & summary["mean"].notna()]
    per = 2 if len(regret) else 1  # rows per reward: the scatter, then the regret
    size = (4.8 * len(bases), 4.25 * per * len(rewards))
    fig, axes = plt.subplots(per * len(rewards), len(bases), figsize=size, squeeze=False)
    for suite in suite_names:
        base, reward = split_suite(suite)
        j, top = bases.index(base), per * rewards.index(reward)
        label = REWARD_LABELS[reward]
        g = runs[runs.suite == suite]
        law = g[g.policy == reference].set_index("unit").mean_reward
        law_stopped = _stopped(g[g.policy == reference].set_index("unit")).reindex(law.index)
        ax = axes[top][j]
        marked = False
        for n in [n for n in names if n != reference]:
            mine = g[g.policy == n].set_index("unit")
            stopped = _stopped(mine).reindex(law.index, fill_value=False) | law_stopped
            ax.scatter(law, mine.mean_reward.reindex(law.index), s=12, color=colour[n], label=short(n),
                       alpha=0.8)  # fmt: skip
            if stopped.any():
                ax.scatter(law[stopped], mine.mean_reward.reindex(law.index)[stopped], s=60,
                           facecolors="none", edgecolors="red", lw=1.2,
                           label=None if marked else "stopped by the safety monitor")  # fmt: skip
                marked = True
        lo, hi = float(g.mean_reward.min()), float(g.mean_reward.max())
        ax.plot([lo, hi], [lo, hi], color="k", lw=0.6, label="equal to the law")
        ax.annotate("ahead of the law", xy=(0.04, 0.94), xycoords="axes fraction", fontsize=7, va="top")
        ax.annotate("behind the law", xy=(0.96, 0.04), xycoords="axes fraction", fontsize=7, ha="right")
        ax.set(title=f"{suite}: per episode", xlabel=f"{reference} (the law): reward ({label} per step)",
               ylabel=f"policy: reward ({label} per step)")  # fmt: skip
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best")
        if per == 2:
            _regret_bars(axes[top + 1][j], summary[summary.suite == suite], names, colour)
            axes[top + 1][j].set_title(f"{suite}: regret (optimum - policy)")
    for row in axes:  # a suite not scored under some reward
        for ax in row:
            if not ax.has_data() and not ax.texts:
                ax.set_axis_off()
    fig.tight_layout()
    return fig


def _stopped(runs: pd.DataFrame) -> pd.Series:
    """Per row of ``runs``: whether the safety monitor stopped that episode (False for runs
    written before it)."""
    if STOPS not in runs:
        return pd.Series(False, index=runs.index)
    return runs[STOPS].fillna(0).astype(float) > 0


def _regret_bars(ax: Any, s: pd.DataFrame, names: list[str], colour: dict[str, Any]) -> None:
    r = s[s.metric == "regret"].set_index("policy").reindex([n for n in names if n in set(s.policy)])
    r = r.dropna(subset=["mean"])
    if r.empty:
        ax.set_axis_off()
        ax.text(0.5, 0.5, "no optimum planned on this suite:\nno regret", ha="center", va="center",
                transform=ax.transAxes, fontsize=9)  # fmt: skip
        return
    err = np.vstack([r["mean"] - r.ci_low, r.ci_high - r["mean"]])
    y = np.arange(len(r))
    ax.barh(y, r["mean"], xerr=np.nan_to_num(err), color=[colour[n] for n in r.index], capsize=3)
    ax.set_yticks(y, [short(n) for n in r.index], fontsize=7)
    ax.invert_yaxis()
    ax.axvline(0, color="k", lw=0.5)
    ax.set(xlabel="regret: optimum - policy (mean, 95 % CI)")
    ax.grid(alpha=0.3, axis="x")


# ------------------------------------------------------------------ entry points
def capped_people(suite_names: Sequence[str], people: int | None) -> dict[str, int | None]:
    """``rehab scorecard``'s people per suite: at most ``people`` (each suite's largest size
    caps it), or :data:`SCORECARD_PEOPLE` without it."""
    if people is None:
        return {s: SCORECARD_PEOPLE.get(s) for s in suite_names}
    return {s: min(people, suites_mod.get_suite(s).largest()) for s in suite_names}


def suite_episodes(
    suite_names: Sequence[str], people: int | dict[str, int | None] | None, rewards: Sequence[str] = ("eq8",)
) -> list[Episode]:
    """Every episode of the suites (``people``: for every suite, or per suite name), under
    each reward in turn (:func:`under_reward`: eq. 8's suites first, then ``<suite>@aan``)."""
    if isinstance(suite_names, str) or not suite_names:
        raise ValueError(f"give a list of suites ({', '.join(suites_mod.SUITES)}), got {suite_names!r}")
    if isinstance(rewards, str) or not rewards:
        raise ValueError(f"give a list of rewards ({', '.join(REWARD_TAGS)}), got {rewards!r}")
    for name in suite_names:
        suites_mod.get_suite(name)  # an unknown name: the list of suites, before anything runs
    for r in rewards:
        reward_suite("", r)  # an unknown reward: the list of rewards, before anything runs
    per = people if isinstance(people, dict) else dict.fromkeys(suite_names, people)
    eps = [ep for name in dict.fromkeys(suite_names) for ep in suites_mod.episodes(name, per.get(name))]
    return [under_reward(ep, r) for r in dict.fromkeys(rewards) for ep in eps]


def scorecard(
    policies: Sequence[str],
    suites: Sequence[str] = ("heldout",),
    people: int | dict[str, int | None] | None = None,
    out: Path = Path("results") / "scorecard",
    workers: int | None = None,
    reference: str = REFERENCE,
    optimum: bool = True,
    settings: PlannerSettings | dict[str, Any] | None = None,
    cache: Path | None = None,
    rewards: Sequence[str] = ("eq8",),
) -> pd.DataFrame:
    """Run ``policies`` (with the reference and the optimum) on the suites' episodes, under
    each of ``rewards`` (:data:`REWARD_TAGS`), and write the score card into ``out`` (module
    docstring); returns scorecard.csv's table. ``settings``: the planner's
    (:class:`PlannerSettings` or its fields replacing :data:`CARD_PLANNER`'s); ``cache``: the
    optimum's cache directory (default ``out/optimum_cache``)."""
    names = [resolve_policy(p) for p in policies]
    reference = resolve_policy(reference)
    if reference == OPTIMUM:
        raise ValueError("the reference is a policy the optimum is measured against; give e.g. adaptive")
    eps = suite_episodes(suites, people, rewards)
    cfg = card_settings(settings)
    if OPTIMUM in names and not optimum:
        raise ValueError("policy 'optimum' needs the optimum; drop --no-optimum")
    out = Path(out)
    runs, cost = collect(names, eps, workers, reference, optimum, cfg,
                         OptimumCache(cache if cache is not None else out / CACHE_DIR))  # fmt: skip
    summary, pairs = summarize(runs, reference), paired(runs, reference)
    counts = runs.groupby("suite", sort=False).size() // runs.policy.nunique()
    meta = {"policies": list(dict.fromkeys(runs.policy)), "reference": reference,
            "suites": {s: {"episodes": int(n), "reward": split_suite(s)[1],
                           "description": suites_mod.get_suite(split_suite(s)[0]).description}
                       for s, n in counts.items()},
            "rewards": list(dict.fromkeys(rewards)), "people": people,
            "planner": cfg if optimum else None, "planner_cost": cost}  # fmt: skip
    meta["planner_text"] = planner_text(
        cost, cfg if optimum else None, law_consistency(runs) if reference == LAW else None
    )
    write_table(runs, out / "scorecard_runs.csv", meta)
    write_table(summary, out / "scorecard.csv", meta)
    write_table(pairs, out / "scorecard_paired.csv", meta)
    atomic_write_text(out / "scorecard.md", markdown(summary, pairs, meta))
    save_figure(plot(runs, summary, reference), out / "scorecard.png")
    return summary


def evaluate(
    policy: str,
    suites: Sequence[str] = ("heldout",),
    people: int | dict[str, int | None] | None = None,
    out: Path | None = None,
    workers: int | None = None,
    reference: str = REFERENCE,
    optimum: bool = True,
    settings: PlannerSettings | dict[str, Any] | None = None,
    cache: Path | None = None,
    rewards: Sequence[str] = ("eq8",),
) -> pd.DataFrame:
    """One policy's score card (:func:`scorecard`); ``out`` defaults to
    ``results/evaluate/<policy-slug>/`` and then the cache to ``results/evaluate/optimum_cache``,
    shared by every policy evaluated there."""
    name = resolve_policy(policy)
    out, cache = evaluate_paths(name, out, cache)
    return scorecard([name], suites, people, out, workers, reference, optimum, settings, cache, rewards)


def evaluate_paths(name: str, out: Path | None, cache: Path | None) -> tuple[Path, Path]:
    """Where :func:`evaluate` writes policy ``name``'s score card and finds the optimum's cache."""
    if out is None:
        return DEFAULT_ROOT / slug(name), cache if cache is not None else DEFAULT_ROOT / CACHE_DIR
    return Path(out), cache if cache is not None else Path(out) / CACHE_DIR


# ------------------------------------------------------------------ printed summaries
def metric_lines(
    summary: pd.DataFrame, pairs: pd.DataFrame, suite: str, name: str, reference: str
) -> list[str]:
    """One policy on one suite, a line per metric: its mean [95 % CI], the law's and the
    optimum's means, the paired difference to the law [95 % CI], the unit."""
    lines = [f"  {'metric':22s} {'policy [95 % CI]':34s} {'law':>10s} {'optimum':>10s}  "
             f"{'policy - law, paired [95 % CI]':36s} unit"]  # fmt: skip
    for metric in [*METRICS, "regret", "regret_ratio"]:
        r = _stat(summary, suite, name, metric)
        if r is None:
            continue
        unit, factor = UNITS.get(metric, ("eq. 8 per step" if metric == "regret" else "", 1.0))
        if unit == "eq. 8 per step":  # the suite's own reward
            unit = f"{REWARD_LABELS[split_suite(suite)[1]]} per step"
        law, opt = _stat(summary, suite, reference, metric), _stat(summary, suite, OPTIMUM, metric)
        d = _pair(pairs, suite, name, reference, metric) if metric in METRICS and name != reference else None
        diff = "" if d is None else interval(d.mean_diff, d.ci_low, d.ci_high, factor, 4, True)
        mine = interval(r["mean"], r.ci_low, r.ci_high, factor, 4)
        law_mean = "" if law is None else number(law["mean"] * factor, 4)
        opt_mean = "" if opt is None else number(opt["mean"] * factor, 4)
        lines.append(f"  {metric:22s} {mine:34s} {law_mean:>10s} {opt_mean:>10s}  {diff:36s} {unit}")
    stops = {w: suite_stops(summary, suite, w) for w in dict.fromkeys((name, reference, OPTIMUM))}
    if any(stops.values()):
        n = int(_stat(summary, suite, name, "mean_reward")["episodes"])
        lines.append(
            f"  {'safety_stops':22s} "
            + ", ".join(f"{w}: {k} of {n}" for w, k in stops.items())
            + " episodes stopped by the safety monitor (their reward includes the stop penalty)"
        )
    return lines


def what_ran(suite: str, episodes: int) -> str:
    """How much of ``suite`` ``episodes`` episodes are: ``"all 30 episodes"`` or ``"the first
    8 of its 30 episodes"`` (``"of each group"`` for suites sized per group)."""
    s = suites_mod.get_suite(split_suite(suite)[0])
    full = len(s.build(s.largest()))
    if episodes >= full:
        return f"all {full} episodes"
    each = " (the first of each group)" if s.per_group else ""
    return f"the first {episodes} of its {full} episodes{each}"


def summary_text(summary: pd.DataFrame, pairs: pd.DataFrame, reference: str = REFERENCE) -> str:
    """The printed score card: one policy -> a line per metric per suite; several -> per
    suite a line per policy (reward, paired difference to the law with its verdict, regret)."""
    names = [n for n in dict.fromkeys(summary.policy) if n not in (reference, OPTIMUM)] or [reference]
    blocks = []
    for suite in dict.fromkeys(summary.suite):
        n = int(_stat(summary, suite, reference, "mean_reward")["episodes"])
        base, reward = split_suite(suite)
        head = (f"suite {suite}, {what_ran(suite, n)} (reward {reward}): "
                f"{suites_mod.get_suite(base).description}")  # fmt: skip
        if len(names) == 1:
            blocks.append("\n".join([head, *metric_lines(summary, pairs, suite, names[0], reference)]))
            continue
        per = "eq. 8" if reward == "eq8" else "AAN cost"
        rows = [head, f"  {'policy':34s} {f'reward ({per} per step) [95 % CI]':34s} "
                      f"{'- law, paired [95 % CI]':30s} {'verdict':34s} regret / law's"]  # fmt: skip
        for name in dict.fromkeys(summary[summary.suite == suite].policy):
            d = _pair(pairs, suite, name, reference)
            ratio = _stat(summary, suite, name, "regret_ratio")
            reward = _cell(_stat(summary, suite, name, "mean_reward"))
            diff = "" if d is None else interval(d.mean_diff, d.ci_low, d.ci_high, sign=True)
            word = "(the law)" if name == reference else verdict(d)
            rows.append(f"  {name:34s} {reward:34s} {diff:30s} {word:34s} {_cell(ratio, 1, 2)}")
        blocks.append("\n".join(rows))
    return "\n\n".join(blocks)
