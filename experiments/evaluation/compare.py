"""Learned stiffness against the analytic policies, on people no policy trained on.

Policies: constant K over a grid (and the best constant on *training* people), the
paper's adaptive law, the oracle (privileged), and the shipped SAC and PPO models (and a
SAC model trained with the passivity filter on). Every policy runs on every held-out
person (:mod:`experiments.evaluation.heldout`) and on every person of the gallery
(``experiments/data/people_gallery.json``: the reacting people, slacker, fatigues, learner,
and the others; each a group ``gallery:<name>`` of 3 noise seeds, not pooled into
``ood_all``) with the passivity filter off and on, in the default environment (10 Hz
actions, the training setting). Writes ``compare_runs.csv`` (one row
per policy, filter, person), ``compare.csv`` (mean, std, 95 % CI per policy, filter and
group; eq. 8's power and error terms beside the reward; ``safety_stops``: how many of the
group's episodes the safety monitor stopped), ``compare_paired.csv`` (every
policy against the paper's law and the oracle, paired over the same people: mean
difference, 95 % CI, wins, Wilcoxon p, each side's stopped episodes), ``compare.png`` and the
Pareto figure (:func:`experiments.evaluation.pareto.write_pareto`). A stopped episode's mean
reward includes the stop penalty; :func:`verdict` gives no verdict where either side of a
comparison has one.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from agents.registry import parse_policy
from experiments import REPO
from experiments.evaluation import heldout
from experiments.evaluation.episodes import episode_metrics, run_policy_episode
from experiments.evaluation.pareto import write_pareto
from experiments.io import plt, save_figure, write_table
from experiments.parallel import run_jobs
from experiments.stats import STOPS, bootstrap_ci, mean_ci, paired_table, row_reading, row_stopped_said
from rehab_env.env import RehabArmEnv
from rehab_env.human import gallery

MODELS = REPO / "agents" / "models"
CONSTANT_GRID = (10.0, 30.0, 100.0, 200.0, 400.0)
LEARNED = {"SAC": "sac", "PPO": "ppo", "SAC (trained with filter)": "sac_passive"}
#: Analytic rows: table name -> policy name of :mod:`agents.registry`.
ANALYTIC = {
    "adaptive (paper)": "adaptive",
    "adaptive (closed_loop)": "adaptive:closed_loop",
    "oracle (privileged)": "oracle",
}
MODEL_FILE = "model.zip"  # the final model, the one its vecnormalize.pkl belongs to
TRAINING_PEOPLE = 20  # people of the training stream used to pick the best constant
METRICS = (
    "mean_reward",
    "mean_reward_power",
    "mean_reward_error",
    "tracking_rms",
    "human_power",
    "peak_force",
    "switching_rate",
    "min_energy_margin",
    "person_work",
    "robot_work",
    "person_work_fraction",
    "mean_voluntary_effort",
    "sparc",
    "ldlj",
    "force_rms",
    "task_completion",
)
#: The references of the paired table and of :func:`verdict`.
REFERENCES = ("adaptive (paper)", "oracle (privileged)")
PAIRED_METRICS = ("mean_reward", "mean_reward_power", "mean_reward_error", "human_power", "tracking_rms")


def policy_name(name: str) -> str:
    """The :mod:`agents.registry` name of a table row (``constant K=30`` -> ``constant:30``)."""
    if name.startswith("constant K="):
        return f"constant:{name.split('=')[1]}"
    if name in LEARNED:
        return f"model:{MODELS / LEARNED[name]}"
    return ANALYTIC[name]


def episode(name: str, filtered: bool, person: dict, seed: int) -> dict:
    """One evaluation episode (a picklable job)."""
    spec = parse_policy(policy_name(name))
    env = RehabArmEnv(**{"passivity_filter": filtered, **spec.env_kwargs})
    df = run_policy_episode(env, spec.build(env, MODEL_FILE), seed, {"human": person["profile"]})
    return {
        "policy": name,
        "passivity_filter": filtered,
        "person": person["id"],
        "group": person["group"],
        **episode_metrics(df, env.k_min, env.k_max),
    }


def best_constant(workers: int | None = None) -> float:
    """The constant of the grid with the highest mean reward on training people."""
    env = RehabArmEnv(human_distribution="train")
    people = []
    for s in range(TRAINING_PEOPLE):  # the same stream training draws from (seed s -> first person)
        env.reset(seed=s)
        people.append({"id": f"train-{s}", "group": "train", "profile": env.profile.to_dict()})
    jobs = [(f"constant K={k:g}", False, p, i) for k in CONSTANT_GRID for i, p in enumerate(people)]
    runs = pd.DataFrame(run_jobs(episode, jobs, "best constant (training people)", workers))
    return float(runs.groupby("policy").mean_reward.mean().idxmax().split("=")[1])


#: The gallery's people (rehab_env.human.gallery), each a group of its own over
#: GALLERY_SEEDS noise seeds: the reacting person (slacker, fatigues, ...) among the rows.
REACTIVE_GROUP = "gallery"
GALLERY_SEEDS = 3


def gallery_people(seeds: int = GALLERY_SEEDS) -> list[tuple[dict, int]]:
    """(person, seed) jobs of the gallery: group ``gallery:<name>``, ids ``<name>-<seed>``."""

    return [
        ({"id": f"{name}-{s}", "group": f"{REACTIVE_GROUP}:{name}", "profile": entry["profile"]}, 1000 + s)
        for name, entry in gallery().items()
        for s in range(seeds)
    ]


def available_learned() -> list[str]:
    return [name for name, d in LEARNED.items() if (MODELS / d / MODEL_FILE).exists()]


def run(out: Path, workers: int | None = None, people: int | None = None) -> pd.DataFrame:
    k_best = best_constant(workers)
    names = [f"constant K={k:g}" for k in CONSTANT_GRID] + list(ANALYTIC)
    names += available_learned()
    heldout_people = heldout.load()[: people or None]
    persons = [(p, i) for i, p in enumerate(heldout_people)] + gallery_people()
    jobs = [(n, f, p, i) for n in names for f in (False, True) for p, i in persons]
    runs = pd.DataFrame(run_jobs(episode, jobs, "compare", workers))
    runs["best_constant_on_training"] = runs.policy == f"constant K={k_best:g}"
    summary = summarize(runs)
    cfg = {
        "constant_grid": CONSTANT_GRID,
        "best_constant": k_best,
        "people": len(heldout_people),
        "gallery_seeds": GALLERY_SEEDS,
        "learned": available_learned(),
        "training_people": TRAINING_PEOPLE,
    }
    write_table(runs, out / "compare_runs.csv", cfg)
    write_table(summary, out / "compare.csv", cfg)
    write_table(paired(runs), out / "compare_paired.csv", {**cfg, "references": REFERENCES})
    save_figure(plot(summary), out / "compare.png")
    write_pareto(out)
    return summary


def with_ood_all(runs: pd.DataFrame) -> pd.DataFrame:
    """The runs plus every out-of-distribution run again as group 'ood_all' (the held-out
    groups; the gallery's reactive people stay a group of their own)."""
    ood = runs[(runs.group != "in_distribution") & ~runs.group.str.startswith(REACTIVE_GROUP)]
    return pd.concat([runs, ood.assign(group="ood_all")], ignore_index=True)


def summarize(runs: pd.DataFrame) -> pd.DataFrame:
    """Mean, std and 95 % CI per policy, filter and group ('in_distribution', OOD groups,
    'ood_all'), and ``safety_stops``: how many of the group's episodes the safety monitor
    stopped (0 for runs written before it)."""
    rows = []
    for (pol, filt, group), g in with_ood_all(runs).groupby(
        ["policy", "passivity_filter", "group"], sort=False
    ):
        row = {
            "policy": pol,
            "passivity_filter": filt,
            "group": group,
            "n_people": len(g),
            "best_constant_on_training": bool(g.best_constant_on_training.any()),
            STOPS: stop_count(g),
        }
        for col in METRICS:
            m, lo, hi = mean_ci(g[col].to_numpy())
            row.update(
                {col: m, f"{col}_std": float(g[col].std(ddof=1)), f"{col}_ci_low": lo, f"{col}_ci_high": hi}
            )
        rows.append(row)
    return pd.DataFrame(rows)


def stop_count(runs: pd.DataFrame) -> int:
    """How many of ``runs``' episodes the safety monitor stopped (its ``safety_stops``
    column; 0 where it has none)."""
    return int(runs[STOPS].fillna(0).sum()) if STOPS in runs else 0


def paired(runs: pd.DataFrame) -> pd.DataFrame:
    """Every policy against each of :data:`REFERENCES`, paired over the same people, per
    group ('ood_all' included) and filter (:func:`experiments.stats.paired_table`)."""
    long = with_ood_all(runs)
    return pd.concat(
        [
            paired_table(long, "person", "policy", PAIRED_METRICS, ref, by=["group", "passivity_filter"])
            for ref in REFERENCES
        ],
        ignore_index=True,
    )


#: A learned policy against a reference, by :func:`experiments.stats.reading` (not "stopped").
VERDICT_WORDS = {"ahead": "beats", "behind": "loses to", "undecided": "does not beat"}


def verdict(paired: pd.DataFrame, group: str, filtered: bool = False) -> dict[str, str]:
    """For each learned policy: does it beat the paper's law and the oracle on mean reward,
    paired over the same people? It beats a reference when the 95 % CI of the paired
    difference is above zero, loses to it when below, and does not beat it otherwise; where
    the safety monitor stopped an episode of either (:func:`experiments.stats.reading`), no
    verdict: it says by how many episodes instead. ``paired`` is :func:`paired`'s table
    (``compare_paired.csv``)."""
    p = paired[
        (paired.group == group)
        & (paired.passivity_filter.astype(bool) == filtered)
        & (paired.metric == "mean_reward")
    ]
    out = {}
    for name in [n for n in LEARNED if n in set(p.policy)]:
        parts = []
        for ref in REFERENCES:
            r = p[(p.policy == name) & (p.baseline == ref)].iloc[0]
            numbers = (
                f"({r.mean_diff:+.3f} [{r.ci_low:+.3f}, {r.ci_high:+.3f}], ahead for "
                f"{int(r.wins)} of {int(r.n)}, Wilcoxon p = {r.wilcoxon_p:.2g})"
            )
            if (reading := row_reading(r)) == "stopped":
                parts.append(f"is not compared with {ref}: {row_stopped_said(r, 'it', ref)} {numbers}")
                continue
            parts.append(f"{VERDICT_WORDS[reading]} {ref} {numbers}")
        out[name] = ", ".join(parts)
    return out


def plot(summary: pd.DataFrame) -> plt.Figure:
    groups = ["in_distribution", "ood_all"]
    fig, axes = plt.subplots(1, 2, figsize=(13, 5), sharey=True)
    for ax, group in zip(axes, groups, strict=True):
        s = summary[summary.group == group]
        names = list(dict.fromkeys(s.policy))
        x = np.arange(len(names))
        for j, filt in enumerate((False, True)):
            g = s[s.passivity_filter == filt].set_index("policy").loc[names]
            err = np.vstack([g.mean_reward - g.mean_reward_ci_low, g.mean_reward_ci_high - g.mean_reward])
            ax.bar(
                x + (j - 0.5) * 0.38,
                g.mean_reward,
                0.38,
                yerr=err,
                capsize=2,
                label="passivity filter on" if filt else "filter off",
            )
        ax.set_xticks(x, names, rotation=60, ha="right", fontsize=8)
        ax.set_title(f"held-out people: {group}")
        ax.axhline(0, color="k", lw=0.5)
        ax.grid(alpha=0.3, axis="y")
    axes[0].set_ylabel("episode-mean reward (eq. 8), mean and 95 % CI")
    axes[0].legend()
    return fig


def evaluate_model(model_dir: Path, episodes: int = 20) -> pd.DataFrame:
    """A trained model on the first ``episodes`` in-distribution held-out people: each
    metric's mean and 95 % bootstrap interval over the people (:func:`bootstrap_ci`), and a
    last row ``safety_stops``: how many of the episodes the safety monitor stopped (its
    ``mean`` is the count; no interval). A stopped episode's reward includes the stop penalty.

    ``model_dir`` is a ``rehab train`` run or an rl_zoo3 output folder
    (``logs/sac/rehab_env-RehabArm-v0_1``; :func:`agents.runs.find_run`); its final model
    runs in the environment it was trained in (its ``env_kwargs``), on each held-out person.
    """
    pool = [p for p in heldout.load() if p["group"] == "in_distribution"]
    if not 1 <= episodes <= len(pool):
        raise ValueError(f"evaluate takes 1 to {len(pool)} in-distribution held-out people, got {episodes}")
    people = pool[:episodes]
    pol = parse_policy(f"model:{Path(model_dir).resolve()}").build(None)
    rows = []
    for i, person in enumerate(people):
        env = RehabArmEnv(**{k: v for k, v in pol.env_kwargs.items() if k != "human_distribution"})
        df = run_policy_episode(env, pol, i, {"human": person["profile"]})
        rows.append(episode_metrics(df, env.k_min, env.k_max))
    runs = pd.DataFrame(rows)
    # bootstrap intervals: they stay inside the people's range, so the interval of a
    # quantity that cannot be negative (tracking, peak force) stays non-negative
    intervals = {c: bootstrap_ci(runs[c].to_numpy()) for c in METRICS}
    table: list[dict[str, Any]] = [
        {"metric": c, "mean": m, "ci_low": lo, "ci_high": hi} for c, (m, lo, hi) in intervals.items()
    ]
    table.append({"metric": STOPS, "mean": float(stop_count(runs)), "ci_low": np.nan, "ci_high": np.nan})
    return pd.DataFrame(table)
