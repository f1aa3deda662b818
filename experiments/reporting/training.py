"""The generated blocks (README and docs/) about training: the budget benchmark and the shipped models.

Read from ``results/train_benchmark_<algo>.csv`` (``python -m experiments.benchmarks.train_benchmark
--algo ALGO --out results/train_benchmark_<algo>.csv``) and the ``config.json`` of the
shipped runs in ``agents/models/``; :func:`training_blocks` is merged into
:func:`experiments.reporting.report.readme_blocks`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pandas as pd

from experiments import REPO
from experiments.io import read_meta
from experiments.reporting.table3 import AT_K_MIN
from experiments.stats import interval, reading, row_count, row_reading, row_stopped_said
from rehab_env.env import RehabArmEnv

MODELS = REPO / "agents" / "models"
#: The wall-time goals of the issue on training speed (s): beat the paper's law within them.
GOALS = {"ppo": 30.0, "sac": 90.0}


def beats_law(r: Any) -> bool:
    """A benchmark row beats the paper's law when the paired interval of the difference is
    above zero and the two unpaired intervals do not overlap (the rule of
    :mod:`experiments.benchmarks.train_benchmark`), read again from the row's numbers, and the
    safety monitor stopped no episode of either (:func:`experiments.stats.reading`; the row's
    ``stops`` and ``law_stops`` where it has them)."""
    word = reading(r.paired_ci_low, r.paired_ci_high, row_count(r, "stops"), row_count(r, "law_stops"))
    return word == "ahead" and bool(r.reward_ci_low > r.law_ci_high)


def budget_markdown(table: pd.DataFrame) -> str:
    """One row per training run of the benchmark: time, where it went, held-out reward."""
    head = (
        "| algo | arms N | seed | steps | wall (s) | arms / evaluation / algorithm (s) | steps/s | "
        "held-out reward | paper's law | paired difference | ahead for | Wilcoxon p | beats the law |\n"
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    )
    rows = [
        f"| {r.algo.upper()} | {r.n_envs} | {r.seed} | {r.timesteps} | {r.wall_s:.1f} | "
        f"{r.env_s:.1f} / {r.eval_s:.1f} / {r.learning_s:.1f} | {r.steps_per_s:.0f} | "
        f"{interval(r.reward, r.reward_ci_low, r.reward_ci_high)} | "
        f"{interval(r.law_reward, r.law_ci_low, r.law_ci_high)} | "
        f"{interval(r.paired_difference, r.paired_ci_low, r.paired_ci_high, sign=True)} | "
        f"{r.wins} of {r.people} | {r.wilcoxon_p:.2g} | {'yes' if beats_law(r) else 'no'} |"
        for r in table.itertuples()
    ]
    return "\n".join([head, *rows])


def budget_sentence(table: pd.DataFrame) -> str:
    """Whether each algorithm met its wall-time goal, from the benchmark's rows."""
    parts = []
    for algo, goal in GOALS.items():
        runs = table[table.algo == algo]
        if runs.empty:
            continue
        beats = runs.apply(beats_law, axis=1).astype(bool)
        ok = runs[beats & (runs.wall_s <= goal)]
        name = algo.upper()
        if ok.empty:
            best = runs.loc[runs.wall_s.idxmin()]
            parts.append(
                f"{name} does not beat the paper's law within {goal:.0f} s in these runs (fastest run: "
                f"{best.wall_s:.1f} s on {best.n_envs} arms, "
                f"{'beating' if beats_law(best) else 'not beating'} it)"
            )
        else:
            fast = ok.loc[ok.wall_s.idxmin()]
            parts.append(
                f"{name} beats the paper's law (paired difference "
                f"{interval(fast.paired_difference, fast.paired_ci_low, fast.paired_ci_high, sign=True)}, "
                f"ahead for {fast.wins} of {fast.people}) in {fast.wall_s:.1f} s of wall time on "
                f"{fast.n_envs} arms, within the {goal:.0f} s goal; {len(ok)} of {len(runs)} runs meet it"
            )
    return "; ".join(parts) + "." if parts else ""


def shipped_markdown(models: Path = MODELS) -> str:
    """How the shipped models were made: from each run's own ``config.json``."""
    head = (
        "| model | algo | arms | steps | passivity filter | wall (s) | steps/s |\n"
        "|---|---|---|---|---|---|---|"
    )
    rows = []
    for run in sorted(p.parent for p in models.glob("*/config.json")):
        meta = json.loads((run / "config.json").read_text())
        c = meta["config"]
        filt = bool(c.get("env_kwargs", {}).get("passivity_filter", False))
        rows.append(
            f"| `agents/models/{run.name}` | {c['algo'].upper()} | {c['n_envs']} "
            f"({c.get('vec_env', 'dummy')}) | {c['n_timesteps']} | {'on' if filt else 'off'} | "
            f"{meta['wall_seconds']:.0f} | {meta['steps_per_second']:.0f} |"
        )
    return "\n".join([head, *rows])


def _settings(table: pd.DataFrame, algo: str) -> list[dict[str, Any]]:
    """Each benchmark row's ``algo_kwargs`` (the YAML's settings scaled to its arms) with its arms."""
    rows = table[table.algo == algo]
    return [json.loads(r.algo_kwargs) | {"n_envs": int(r.n_envs)} for r in rows.itertuples()]


def budget_protocol(table: pd.DataFrame) -> str:
    """The budget benchmark's protocol: the commands (their step counts), the arms, what the
    YAML's settings become at N arms (PPO's rollout, SAC's gradient steps per transition, from
    each row's ``algo_kwargs``), the held-out people and the goals (:data:`GOALS`)."""
    steps = table.groupby("algo").timesteps.first()
    rollout = sorted({s["n_steps"] * s["n_envs"] for s in _settings(table, "ppo")})
    ratio = sorted({s["gradient_steps"] / (s["train_freq"] * s["n_envs"]) for s in _settings(table, "sac")})
    arms = sorted(set(table.n_envs.astype(int)))
    return (
        "**Budget** (training on the batched arms). `python -m experiments.benchmarks.train_benchmark --algo "
        f"ppo --timesteps {steps['ppo']} --out results/train_benchmark_ppo.csv` and `--algo sac --timesteps "
        f"{steps['sac']} --out results/train_benchmark_sac.csv` train at N = "
        f"{', '.join(str(a) for a in arms[:-1])} and {arms[-1]} arms (the YAML's settings scaled to N: PPO's "
        f"rollout of {' / '.join(str(r) for r in rollout)} steps, SAC's "
        f"{' / '.join(f'{r:g}' for r in ratio)} "
        "gradient steps per transition; the periodic evaluation of `rehab train` on), each run timed and "
        "split "
        "into stepping the arms, evaluating and the algorithm, then score the final model and the paper's "
        "law "
        f"on the {table.people.unique().item()} in-distribution held-out people, paired. The goals: PPO "
        "beats "
        f"the law in ≤ {GOALS['ppo']:g} s of wall time, SAC in ≤ {GOALS['sac']:g} s, on this 2-core machine. "
        "The committed run (its timings depend on what else the shared machine runs; see the reading):"
    )


#: Small counts as words.
_WORDS = dict(
    enumerate(["no", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten"])
)


def training_time(walls: list[float]) -> str:
    """How long the shipped models trained, in whole minutes, from their wall seconds:
    'in one to two minutes' (the shortest rounded down, the longest up)."""
    lo, hi = math.floor(min(walls) / 60), math.ceil(max(walls) / 60)
    if lo == 0:
        return f"in under {_WORDS.get(hi, str(hi))} minute{'s' if hi > 1 else ''}"
    if lo == hi:
        return f"in about {_WORDS.get(lo, str(lo))} minutes"
    return f"in {_WORDS.get(lo, str(lo))} to {_WORDS.get(hi, str(hi))} minutes"


def shipped_sentence(models: Path = MODELS) -> str:
    """How many models are shipped and the size of their folder, every file in it (MB)."""
    size = sum(p.stat().st_size for p in models.rglob("*") if p.is_file()) / 1e6
    n = len(list(models.glob("*/config.json")))
    return (
        f"The {_WORDS.get(n, str(n))} models `compare` uses are shipped in `agents/models/` ({size:.1f} "
        "MB), so "
        "`rehab compare` runs without training."
    )


def compare_protocol(runs: pd.DataFrame, config: dict[str, Any], action_rate: float) -> str:
    """The comparison's protocol: how many held-out people (the gallery apart), the action
    rate (Hz), the training people the best constant is chosen on (``config``: compare's
    ``.meta.json``) and that constant."""
    heldout = runs[~runs.group.str.startswith("gallery:")].person.nunique()
    return (
        f"**Comparison** (`rehab compare`): every policy on the {heldout} held-out people, filter off and "
        "on, "
        f"in the training setting ({action_rate:g} Hz actions), with each learned run's final `model.zip` "
        "and its "
        "VecNormalize statistics; episode-mean reward with 95 % CI (`results/compare.csv`; per-person rows "
        "in "
        f"`results/compare_runs.csv`). The best constant is chosen on {config['training_people']} training "
        f"people (it is K = {config['best_constant']:g} N/m)."
    )


def compare_oracle_sentence(
    runs: pd.DataFrame, config: dict[str, Any], k_min: float, at: float = AT_K_MIN
) -> str:
    """What "level with the oracle" means here: whether the oracle sits at K_min (a share of
    the time of at least ``at`` on every held-out person) and whether K_min is the best
    constant on the training people."""
    oracle = runs[(runs.policy == "oracle (privileged)") & ~runs.group.str.startswith("gallery:")].at_k_min
    best = float(config["best_constant"])
    sits = (
        f"sits at K_min = {k_min:g} N/m"
        if (oracle >= at).all()
        else (f"sits at K_min = {k_min:g} N/m only {oracle.mean():.0%} of the time")
    )
    text = f"In this simulation the oracle {sits} (eq. 15 with realistic people, see Table 3), "
    if best == k_min and (oracle >= at).all():
        text += (
            'and K_min is also the best constant on the training people, so "level with the oracle" means '
            '"close to K_min everywhere".'
        )
    elif best == k_min:
        text += "and K_min is the best constant on the training people."
    else:
        text += f"and the best constant on the training people is K = {best:g} N/m."
    return (
        text + " Whether any policy is near the best achievable schedule is what [the optimum](optimum.md) "
        "measures."
    )


def training_blocks(results: Path, models: Path = MODELS) -> dict[str, str]:
    """The blocks ``budget``, ``budget_reading``, ``budget_protocol``, ``shipped_models``,
    ``shipped_training_time``, ``shipped_models_note``, ``learned_reading``, ``learned_plainly``,
    ``compare_protocol`` and ``compare_oracle`` (when their inputs exist)."""
    out: dict[str, str] = {}
    tables = [pd.read_csv(p) for p in sorted(results.glob("train_benchmark_*.csv"))]
    if tables:
        table = pd.concat(tables, ignore_index=True)
        out["budget"] = budget_markdown(table)
        out["budget_reading"] = budget_sentence(table)
        out["budget_protocol"] = budget_protocol(table)
    if configs := sorted(models.glob("*/config.json")):
        out["shipped_models"] = shipped_markdown(models)
        out["shipped_training_time"] = training_time(
            [json.loads(p.read_text())["wall_seconds"] for p in configs]
        )
        out["shipped_models_note"] = shipped_sentence(models)
    if (results / "compare.csv").exists() and (results / "compare_paired.csv").exists():
        paired = pd.read_csv(results / "compare_paired.csv")
        out["learned_reading"] = learned_sentence(pd.read_csv(results / "compare.csv"), paired)
        out["learned_plainly"] = learned_plainly(paired)
    if (results / "compare_runs.csv").exists():
        runs, config = pd.read_csv(results / "compare_runs.csv"), read_meta(results / "compare.csv")["config"]
        env = RehabArmEnv()
        rate, k_min = 1.0 / env.action_dt, float(env.k_min)
        env.close()
        out["compare_protocol"] = compare_protocol(runs, config, rate)
        out["compare_oracle"] = compare_oracle_sentence(runs, config, k_min)
    return out


GROUPS = {
    "in_distribution": "in distribution",
    "ood_low_participation": "low participation",
    "ood_fast_fatigue": "fast fatigue",
    "ood_effort_drop": "a sudden drop of effort",
    "ood_all": "pooled out of distribution",
}


#: A learned policy against a reference, by :func:`experiments.stats.reading` of its paired row.
WORDS = {"ahead": "beats", "behind": "is behind", "undecided": "does not beat (the interval spans zero)",
         "stopped": "is not compared with"}  # fmt: skip
#: The references a learned policy is read against, and how the sentences name them.
REFERENCES = {"adaptive (paper)": "the paper's law", "oracle (privileged)": "the oracle"}


def _clause(r: Any, who: str, where: str) -> str:
    """A learned policy against ``who`` (a paired row ``r``) ``where``: the verdict word with the
    difference and the count of people, or, where the safety monitor stopped an episode of
    either, in how many episodes (:func:`experiments.stats.row_stopped_said`)."""
    if (word := row_reading(r)) == "stopped":
        return f"{WORDS[word]} {who} {where} ({row_stopped_said(r, 'it', who)})"
    return (
        f"{WORDS[word]} {who} {where} ({interval(r.mean_diff, r.ci_low, r.ci_high, sign=True)}, "
        f"ahead for {int(r.wins)} of {int(r.n)})"
    )


def learned_sentence(
    summary: pd.DataFrame, paired: pd.DataFrame, learned: tuple[str, ...] = ("SAC", "PPO")
) -> str:
    """The learned policies against the law and the oracle, paired (filter off), per group;
    the passivity filter's effect; from compare.csv and compare_paired.csv."""
    p = paired[~paired.passivity_filter.astype(bool) & (paired.metric == "mean_reward")]
    parts = []
    for name in learned:
        q = p[p.policy == name]
        if q.empty:
            continue
        clauses = []
        for ref in ("adaptive (paper)", "oracle (privileged)"):
            r = q[(q.baseline == ref) & (q.group == "in_distribution")]
            if r.empty:
                continue
            clauses.append(_clause(r.iloc[0], REFERENCES[ref], "in distribution"))
        ood = {
            g: row_reading(r.iloc[0])
            for g in GROUPS
            if g != "in_distribution"
            and not (r := q[(q.baseline == "adaptive (paper)") & (q.group == g)]).empty
        }
        ahead = [GROUPS[g] for g, word in ood.items() if word == "ahead"]
        clauses.append(
            "out of distribution it beats the law (paired) for "
            + (", ".join(ahead) if ahead else "none of the groups")
        )
        if stopped := [GROUPS[g] for g, word in ood.items() if word == "stopped"]:
            clauses.append(
                "no verdict for " + ", ".join(stopped) + " (the safety monitor stopped episodes there)"
            )
        parts.append(f"{name} " + "; ".join(clauses))
    s = summary[summary.group == "in_distribution"].set_index(["policy", "passivity_filter"])
    extra = ""
    law = "adaptive (paper)"
    if (law, False) in s.index and (law, True) in s.index:
        extra += (
            f" The passivity filter moves the paper's law from {s.loc[(law, False), 'mean_reward']:.3f} to "
            f"{s.loc[(law, True), 'mean_reward']:.3f} in distribution"
        )
        moves = [
            f"{n} from {s.loc[(n, False), 'mean_reward']:.3f} to {s.loc[(n, True), 'mean_reward']:.3f}"
            for n in learned
            if (n, False) in s.index and (n, True) in s.index
        ]
        extra += (", " + ", ".join(moves) if moves else "") + "."
    passive = "SAC (trained with filter)"
    if (passive, False) in s.index:
        r = s.loc[(passive, False)]
        extra += (
            f" The SAC trained with the filter on scores {r.mean_reward:.3f} without it at test time "
            f"(lowest energy margin {r.min_energy_margin:.2f} J)."
        )
    return "; ".join(parts) + "." + extra


#: The groups of the plain summary, and how it names them.
PLAIN_GROUPS = {"in_distribution": "in distribution", "ood_all": "pooled out of distribution"}


def learned_plainly(paired: pd.DataFrame, learned: tuple[str, ...] = ("SAC", "PPO")) -> str:
    """Where each learned policy beats the paper's law and the oracle (paired over the held-out
    people, filter off, in distribution and pooled out of distribution), and where its mean
    difference and its count of people disagree (a few people carry the mean)."""
    p = paired[~paired.passivity_filter.astype(bool) & (paired.metric == "mean_reward")]
    p = p[p.policy.isin(learned) & p.group.isin(list(PLAIN_GROUPS)) & p.baseline.isin(list(REFERENCES))]
    sentences, carried = [], []
    for name in [n for n in learned if n in set(p.policy)]:
        clauses = []
        for ref, who in REFERENCES.items():
            by: dict[str, list[str]] = {}
            for r in p[(p.policy == name) & (p.baseline == ref)].itertuples():
                label = PLAIN_GROUPS[str(r.group)]
                word = row_reading(r)
                count = (
                    row_stopped_said(r, "it", who)
                    if word == "stopped"
                    else f"ahead for {int(r.wins)} of {int(r.n)}"
                )
                by.setdefault(word, []).append(f"{label} ({count})")
                if (r.mean_diff > 0 and r.wins < r.losses) or (r.mean_diff < 0 and r.wins > r.losses):
                    carried.append(
                        f"{name} against {who} {label} (mean {r.mean_diff:+.3f}, ahead for {int(r.wins)} "
                        f"of {int(r.n)}, Wilcoxon p = {r.wilcoxon_p:.2g})"
                    )
            clauses += [f"{WORDS[k]} {who} {' and '.join(v)}" for k, v in by.items()]
        sentences.append(f"{name} " + "; ".join(clauses))
    if not sentences:
        return ""
    text = "Paired over the same held-out people (filter off): " + ". ".join(sentences) + "."
    if carried:
        text += (
            " The sign of the mean difference and the count of people disagree for "
            + "; ".join(carried)
            + ": a few people carry the mean."
        )
    return text
