"""The generated blocks about the optimum (docs/learned/optimum.md): regret per policy, the
planner's cost, what each of its choices buys (knots against the full rate among them).

Read from ``results/optimum_runs.csv``, ``results/regret.csv`` and (when present)
``results/optimum_ablation.csv`` (:mod:`experiments.evaluation.optimum`); :func:`optimum_blocks` is
merged into :func:`experiments.reporting.report.readme_blocks`. Every number is read from them.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from controllers.trajectory import TASKS
from experiments.io import read_meta
from experiments.stats import interval, number, row_count

SET_LABELS = {"table3": "Table 3's people", "heldout": "held-out people"}
#: Table rows: the same registry policy under each table's name gets one row.
ALIASES = {"adaptive": "adaptive (paper)"}
#: Row order of the regret table (others follow in their order in regret.csv).
ORDER = (
    "constant K=10", "constant K=30", "constant K=100", "constant K=200", "constant K=400",
    "best constant (per person)", "adaptive (paper)", "adaptive (K_hat<=0 -> k_max)",
    "adaptive (closed_loop)", "oracle (privileged)", "SAC", "PPO", "SAC (trained with filter)",
)  # fmt: skip


def _num(x: float, digits: int = 3) -> str:
    return number(float(x), digits)


def _cell(r: Any) -> str:
    return interval(float(r.mean_regret), float(r.mean_regret_ci_low), float(r.mean_regret_ci_high))


def regret_markdown(summary: pd.DataFrame) -> str:
    """One row per policy: per set of people, mean regret [95 % CI], median, the ratio of
    mean regrets to the paper's law's, and (learned policies, held-out people) the goal."""
    summary = summary.assign(policy=summary.policy.replace(ALIASES))
    sets = [s for s in SET_LABELS if s in set(summary.set)]
    names = [n for n in ORDER if n in set(summary.policy)]
    names += [n for n in dict.fromkeys(summary.policy) if n not in names]
    head = ["policy"]
    for s in sets:
        head += [f"{SET_LABELS[s]}: mean regret [95 % CI]", "median", "/ law's"]
    head.append("goal: ≤ 10 % of the law's (held-out)")
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in names:
        cells = [name]
        for s in sets:
            hit = summary[(summary.set == s) & (summary.policy == name)]
            r = hit.iloc[0] if len(hit) else None
            cells += ["–"] * 3 if r is None else [_cell(r), _num(r.median_regret), _num(r.ratio_to_law, 2)]
        goal = summary[(summary.set == "heldout") & (summary.policy == name) & summary.learned.astype(bool)]
        cells.append("–" if goal.empty else ("met" if _true(goal.goal_met.iloc[0]) else "not met"))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _true(v: Any) -> bool:
    return str(v).strip().lower() in ("true", "1", "1.0")


def cost_sentence(runs: pd.DataFrame, planner: dict[str, Any], config: dict[str, Any] | None = None) -> str:
    """The planner's settings and cost per person, per set, and the run's total; ``config``
    (the run's ``.meta.json`` config) names the constant grid and the baselines run first."""
    config = config or {"constant_grid": [10, 30, 100, 200, 400], "baselines": ["adaptive", "oracle"]}
    first = len(config["constant_grid"]) + len(config["baselines"])
    names = [{"adaptive": "the law", "oracle": "the oracle"}.get(b, b) for b in config["baselines"]]
    parts = []
    for s in [s for s in SET_LABELS if s in set(runs.set)]:
        g = runs[runs.set == s]
        parts.append(
            f"{SET_LABELS[s]} ({len(g)}, K_r at {g.action_rate.iloc[0]:g} Hz): {g.episodes.iloc[0]:.0f} "
            f"episodes and a median {g.wall_s.median():.1f} s per person (max {g.wall_s.max():.1f} s)"
        )
    knots = planner["knots"]
    shape = "linearly interpolated" if planner["shape"] == "linear" else "each held"
    return (
        f"The planner: the cross-entropy method, population {planner['population']} x "
        f"{planner['iterations']} iterations over K_r at {knots} knots per axis ({shape}; elite "
        f"fraction {planner['elite_fraction']:g}, first deviation {planner['sigma']:g}, credit "
        f"'{planner['credit']}'), after the {len(config['constant_grid'])} constants, "
        f"{' and '.join(names)} ({first} episodes) and one replay in a plain env. Cost: "
        + "; ".join(parts)
        + f"; {runs.wall_s.sum():.0f} s of "
        f"planning in all (wall seconds inside the workers, summed over people)."
    )


def _goal_word(r: Any) -> str:
    """A learned policy's regret goal: met, not met, or no verdict where the safety monitor
    stopped its episodes (regret.csv's ``safety_stops``; none in a table written before it)."""
    if k := int(row_count(r, "safety_stops")):
        return f"no verdict, stopped by the safety monitor in {k} of {int(r.n_people)} episodes"
    return "met" if _true(r.goal_met) else "not met"


def outcome_sentence(runs: pd.DataFrame, summary: pd.DataFrame) -> str:
    """The optimum against the best constant, the law and the oracle, per set; the law's
    regret; the learned policies' goal; people on whom a policy beat the planner."""
    parts = []
    for s in [s for s in SET_LABELS if s in set(runs.set)]:
        g = runs[runs.set == s]
        won = int((g.source == "cem").sum())
        parts.append(
            f"On {SET_LABELS[s]} the optimum's mean reward is {g.mean_reward.mean():.4f} against the "
            f"per-person best constant's {g.best_constant_reward.mean():.4f}, the law's "
            f"{g.law_reward.mean():.4f} and the oracle's {g.oracle_reward.mean():.4f}; the search beats "
            f"every baseline for {won} of {len(g)} people"
            + (" (for the others a baseline is the best schedule found)" if won < len(g) else "")
        )
    held = summary[summary.set == "heldout"].set_index("policy")
    goal = [
        f"{name} {_num(r.mean_regret, 4)} ({100 * r.ratio_to_law:.1f} % of the law's "
        f"{_num(r.law_mean_regret, 4)}: {_goal_word(r)})"
        for name, r in held[held.learned.astype(bool)].iterrows()
    ]
    text = ". ".join(parts) + "."
    if goal:
        text += " Learned policies on the held-out people, mean regret: " + ", ".join(goal)
        refs = [n for n in ("best constant (per person)", "oracle (privileged)") if n in held.index]
        text += "; for comparison " + " and ".join(f"{n} {_num(held.loc[n].mean_regret, 4)}" for n in refs)
        text += "."
    beat = summary[summary.beats_optimum > 0]
    if len(beat):
        who = ", ".join(f"{r.policy} ({r.beats_optimum} of {r.n_people}, {r.set})" for r in beat.itertuples())
        text += f" A policy scored above the planner's optimum for: {who}; there the regret is negative."
    else:
        text += " No policy scored above the planner's optimum on any person."
    if not summary.consistent.astype(bool).all():
        text += " WARNING: the policy tables' law or oracle rewards differ from the planner's own runs "
        text += "(stale tables): rerun `rehab table3`, `rehab compare` and the optimum."
    return text


def ablation_markdown(runs: pd.DataFrame) -> str:
    """One row per planner variant and budget: episodes per person and, per set, the mean
    gain over the per-person best constant (the optimum found minus the best constant)."""
    sets = [s for s in SET_LABELS if s in set(runs.set)]
    head = ["planner", "budget", "episodes per person"]
    head += [
        f"{SET_LABELS[s]} ({runs[runs.set == s].person.nunique()}): gain over best constant" for s in sets
    ]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for (variant, budget), g in runs.groupby(["variant", "budget"], sort=False):
        cells = [str(variant), str(budget), f"{g.episodes.iloc[0]:.0f}"]
        cells += [_num(float(g[g.set == s].gain.mean()), 4) for s in sets]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def ablation_sentence(runs: pd.DataFrame) -> str:
    """The gap between the knots and the full rate, and the default budget against 4x."""
    parts = []
    for s in [s for s in SET_LABELS if s in set(runs.set)]:
        gain = runs[runs.set == s].groupby(["variant", "budget"]).gain.mean()
        knots, full = gain.get(("default", "default"), math.nan), gain.get(("full rate", "default"), math.nan)
        knots4, full4 = gain.get(("default", "4x"), math.nan), gain.get(("full rate", "4x"), math.nan)
        parts.append(
            f"on {SET_LABELS[s]} the full rate minus the knots is {full - knots:+.4f} at the default "
            f"budget and {full4 - knots4:+.4f} at 4x, and 4x the budget adds {knots4 - knots:+.4f} to "
            f"the knots' optimum"
        )
    return "Mean gains over the best constant: " + "; ".join(parts) + "."


def _rates(runs: pd.DataFrame) -> pd.DataFrame:
    """Per set of people: how many, and the action rate of K_r (Hz)."""
    return runs.groupby("set").agg(people=("person", "nunique"), rate=("action_rate", "first"))


def _actions(rate: float) -> str:
    """The actions of one episode of the task at ``rate`` Hz."""
    return f"{round(TASKS['reach_ac'].total_time * rate)}"


def optimum_protocol(runs: pd.DataFrame, config: dict[str, Any], ablation: pd.DataFrame | None = None) -> str:
    """What the optimum is and how it is planned: the planner's arms and knots, the constant
    grid (``config``: the run's ``.meta.json``), the people and rates of each set; where the
    ablation ran, whether crediting each knot with the whole episode finds less of the gain."""
    planner, sets = config["planner"], _rates(runs)
    t3, held = sets.loc["table3"], sets.loc["heldout"]
    shape = "linearly interpolated" if planner["shape"] == "linear" else "each held"
    finds = "the search finds a fraction of the gain"
    if ablation is not None:
        gain = ablation.groupby(["set", "variant", "budget"]).gain.mean()
        fraction = all(
            0 < gain[(s, "credit episode", "default")] < gain[(s, "default", "default")] for s in SET_LABELS
        )
        finds = finds if fraction else "the search does not find less of the gain"
    return (
        "**The optimum and every policy's regret** (`rehab optimum`, `experiments/evaluation/optimum.py`). "
        "The "
        "oracle is eq. 15 fed the true impedance, not an optimum. The optimum is a privileged planner that "
        "searches the stiffness schedule through the simulator itself. For one person and one episode seed "
        "it "
        f"knows the person and the sensor-noise realisation: {planner['population']} arms of "
        "`BatchedRehabArm`, "
        "all given that person and that seed, share the noise and differ only by their actions, so each "
        "candidate schedule is scored on exactly the episode a policy meets (a test replays the optimum's "
        "actions in a plain `RehabArmEnv` and gets its reward to 1e-12). It first runs the constant grid "
        f"({', '.join(f'{k:g}' for k in config['constant_grid'])} N/m), the paper's law and the oracle as "
        "themselves, records their action sequences and puts the law's and the oracle's in the first "
        "population: the optimum is never worse than any of them (a test), and the best of the grid is a "
        'baseline of its own, "best constant (per person)". Then the cross-entropy method over K_r in action '
        f"space, both axes, as {planner['knots']} knots per axis (one a second, {shape}; the mean starts at "
        "the "
        "person's best constant): each knot's elites are ranked by the reward over the steps that knot acts "
        "on, "
        "so a sample's harmful change late in the movement does not count against its good change early "
        f"(ranked by the whole episode instead, {finds}; see the ablation below). On one deterministic "
        "episode "
        "every policy, whatever it observes, produces one action sequence, so the best open-loop schedule "
        "bounds every policy's reward from above (closed loop or receding horizon add nothing once the "
        "noise is "
        "known); the optimum the planner finds is a lower bound of that bound, and the regrets (optimum − "
        "policy, per person) are lower bounds of the true regrets. A policy above the optimum would show as "
        "a "
        "negative regret (`beats_optimum` in `results/regret.csv`). People: Table 3's "
        f"{t3.people} (p = 1, K_r at {t3.rate:g} Hz: {_actions(t3.rate)} actions) and the {held.people} "
        f"in-distribution held-out people ({held.rate:g} Hz, filter off, compare's seeds). Per person, "
        "`results/optimum_runs.csv` holds the optimum's reward and terms, the person's power and tracking, "
        "the "
        "best constant and its reward, the law's and the oracle's rewards, the planner's wall seconds and "
        "episodes; the schedules are in `results/optimum_schedules.csv`, the regrets per person and policy "
        "in "
        "`results/regret_runs.csv`. Regret is only taken against tables of the same episodes: the law's, the "
        "oracle's and the best constant's rewards in `table3_runs.csv` / `compare_runs.csv` must equal the "
        "planner's own runs of them (`consistent`; the reading warns otherwise). Mean and median regret, and "
        "the ratio of mean regrets to the paper's law's (`results/regret.csv`):"
    )


def ablation_protocol(ablation: pd.DataFrame, runs: pd.DataFrame) -> str:
    """The ablation's protocol: the people per set it ran on, and how many values the full
    rate has per axis at each set's action rate (``runs``: the optimum's runs)."""
    people = ablation.groupby("set").person.nunique().unique().item()
    rates = sorted(set(_rates(runs).rate))
    return (
        "What each of the planner's choices buys (`python -m experiments.evaluation.optimum ablation "
        "--people "
        f"{people}`: each variant on the first {people} people of each set; `results/optimum_ablation.csv`). "
        "The full rate is one value per action ("
        + ", ".join(f"{_actions(r)} at {r:g} Hz" for r in rates)
        + " per axis); it can express every knot schedule, so where it scores lower the difference is the "
        "search's dimension, not what the schedule can say:"
    )


def optimum_blocks(results: Path) -> dict[str, str]:
    """README blocks ``optimum_regret``, ``optimum_reading``, ``optimum_protocol``,
    ``optimum_ablation`` and ``optimum_ablation_protocol`` (those whose tables exist)."""
    out: dict[str, str] = {}
    if not (results / "regret.csv").exists() or not (results / "optimum_runs.csv").exists():
        return out
    runs = pd.read_csv(results / "optimum_runs.csv")
    summary = pd.read_csv(results / "regret.csv")
    config = read_meta(results / "optimum_runs.csv")["config"]
    out["optimum_regret"] = regret_markdown(summary)
    out["optimum_reading"] = (
        cost_sentence(runs, config["planner"], config) + " " + outcome_sentence(runs, summary)
    )
    ablation = None
    if (results / "optimum_ablation.csv").exists():
        ablation = pd.read_csv(results / "optimum_ablation.csv")
        out["optimum_ablation"] = ablation_markdown(ablation) + "\n\n" + ablation_sentence(ablation)
        out["optimum_ablation_protocol"] = ablation_protocol(ablation, runs)
    out["optimum_protocol"] = optimum_protocol(runs, config, ablation)
    return out
