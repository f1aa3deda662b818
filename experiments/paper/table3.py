"""Table 3 and Fig. 13: constant K = 100 N/m against the paper's adaptive law (section 3.3).

Task A (0.5, 0) -> C (0.2, 0) in 10 s; a person of high participation (p = 1), drawn per
seed around the participation table (:func:`rehab_env.human.sample_profile`); the
stiffness is chosen every control step (100 Hz), as the paper's law runs in the loop.
Policies: constant K = 100 N/m; the adaptive law (eq. 15 from the online FFRLS estimates,
clamped by eq. 16) with eq. 15 evaluated literally, and with K_h_hat <= 0 read as minimal
participation (K_max); the same law fed by the ``closed_loop`` estimator (a probe of the
reference and instrumental variables, whose estimates are right in closed loop); the
oracle (eq. 15-16 from the true K_h, B_h; privileged).
Reward eq. 8 (a1 = 10, a2 = 2), averaged (mean) and maximised (max) over the episode, with
its power term a1 F.V and its error term -(a2 e)^2 beside.

Beyond the paper, on the same seeds' people (:func:`run_variants`, part of :func:`run`):

* variants: the constant grid K = 10 ... 400 N/m with Table 3's laws, at p = 1 (the paper's
  protocol) and p = 0.8, with eq. 8 and eq. 15 read in SI units and in millimetres (the
  ``mm`` reading rescores eq. 8 from the per-step SI terms, power x 1000 and error x 10^6,
  and reruns the laws with eq. 15 in mm, ``PaperAdaptive(length_scale=1000)``): one row
  per variant, policy, seed in table3_variants_runs.csv, means in table3_variants.csv;
* table3_paired.csv: every policy against the paper's law and against constant K = 100,
  paired over the same people (mean difference, 95 % CI, wins, Wilcoxon p) per variant;
* the a2 sweep (p = 1, SI): the constants rescored offline (a2 only enters the reward),
  the laws rerun with each a2 (eq. 15 reads it): table3_a2_runs.csv, and the ranking per
  a2 with where it changes in table3_a2.csv;
* pareto.png: the person's power against the tracking error
  (:func:`experiments.evaluation.pareto.write_pareto`).

Every table counts the episodes the safety monitor stopped: the runs per episode
(``safety_stops``, ``stop_time``), the summaries per policy (``safety_stops``, a count), the
paired tables per side (``stops``, ``baseline_stops``). A stopped episode's reward includes the
stop penalty in every reading (the penalty is a count of steps, not a length: the mm reading
and the a2 sweep subtract it unscaled), and the reports give no verdict where either side of a
comparison was stopped (:func:`experiments.stats.reading`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from agents.registry import parse_policy
from controllers.policies import Oracle, PaperAdaptive
from experiments.evaluation.episodes import episode_metrics, run_policy_episode
from experiments.evaluation.pareto import write_pareto
from experiments.evaluation.suites import (
    TABLE3_ENV_KWARGS,
    TABLE3_PARTICIPATION,
    TABLE3_READINGS,
    table3_person,
    table3_variant,
)
from experiments.io import label_time_axes, plt, save_figure, write_table
from experiments.parallel import run_jobs
from experiments.stats import STOPS, mean_ci, paired_table
from rehab_env.env import RehabArmEnv

PARTICIPATION = TABLE3_PARTICIPATION
ENV_KWARGS: dict[str, Any] = TABLE3_ENV_KWARGS
PAPER = pd.DataFrame(
    {
        "policy": ["constant K=100", "adaptive"],
        "mean_reward": [0.0152, 0.8514],
        "max_reward": [0.0471, 13.3437],
    }
)


#: The policies compared: table name -> policy name of :mod:`agents.registry`.
POLICIES = {
    "constant K=100": "constant:100",
    "adaptive": "adaptive",
    "adaptive (K_hat<=0 -> k_max)": "adaptive_kmax",
    "adaptive (closed_loop)": "adaptive:closed_loop",
    "oracle (privileged)": "oracle",
}


#: The seed's person as a profile dict (:func:`experiments.evaluation.suites.table3_person`).
person = table3_person


def build_policy(name: str, env: RehabArmEnv, length_scale: float = 1.0) -> Any:
    """The policy of table name ``name`` for ``env``; a law (``adaptive*``, ``oracle``) reads
    eq. 15 with lengths in ``length_scale`` units per metre (1000: the millimetre reading)."""
    spec = parse_policy(registry_name(name))
    if length_scale == 1.0 or spec.kind not in LAWS:
        return spec.build(env)
    if spec.kind == "oracle":
        return Oracle(env, length_scale=length_scale)
    spec._check_estimator(env)
    nonpositive = "k_max" if spec.kind == "adaptive_kmax" else "literal"
    return PaperAdaptive.from_env(env, nonpositive=nonpositive, length_scale=length_scale)


def registry_name(name: str) -> str:
    """The :mod:`agents.registry` name of a table row (``constant K=30`` -> ``constant:30``)."""
    if name in POLICIES:
        return POLICIES[name]
    if name.startswith("constant K="):
        return f"constant:{name.split('=')[1]}"
    raise ValueError(f"unknown Table 3 policy {name!r}; use one of {list(POLICIES)} or 'constant K=<N/m>'")


def episode(
    name: str,
    seed: int,
    participation: float = PARTICIPATION,
    length_scale: float = 1.0,
    error_cost_weight: float | None = None,
) -> tuple[dict, pd.DataFrame]:
    """One episode of policy ``name`` with the seed's person (builds its own env); its
    metrics (SI, eq. 8 with the env's a2) and the per-step table. ``length_scale`` is the
    law's reading of eq. 15 (:func:`build_policy`); ``error_cost_weight`` sets a2 of the
    env's reward and of the law (None: the env's default)."""
    extra = {} if error_cost_weight is None else {"error_cost_weight": error_cost_weight}
    spec = parse_policy(registry_name(name))
    env = RehabArmEnv(**{**ENV_KWARGS, **extra, **spec.env_kwargs})
    df = run_policy_episode(
        env, build_policy(name, env, length_scale), seed, {"human": person(seed, participation)}
    )
    return episode_metrics(df, env.k_min, env.k_max), df


def scored_episode(
    name: str, seed: int, participation: float, length_scale: float, error_cost_weight: float | None
) -> dict[str, float]:
    """:func:`episode`'s metrics, plus eq. 8 read in millimetres (``mm_*``, :func:`reading_metrics`)."""
    metrics, df = episode(name, seed, participation, length_scale, error_cost_weight)
    return {**metrics, **{f"mm_{k}": v for k, v in reading_metrics(df, READINGS["mm"]).items()}}


def reading_metrics(df: pd.DataFrame, length_scale: float) -> dict[str, float]:
    """Eq. 8 of an episode read with lengths in ``length_scale`` units per metre: the power
    term a1 F V scales with V (x s), the error term (a2 e)^2 with e^2 (x s^2). Mean and max
    reward and the mean of each term, from the per-step SI terms; the safety monitor's stop
    penalty (a count of steps left, not a length) is subtracted unscaled."""
    power, error = df.reward_power * length_scale, df.reward_error * length_scale**2
    penalty = df.stop_penalty if "stop_penalty" in df else 0.0
    return {
        "mean_reward": float((power + error - penalty).mean()),
        "max_reward": float((power + error - penalty).max()),
        "mean_reward_power": float(power.mean()),
        "mean_reward_error": float(error.mean()),
    }


def run(out: Path, seeds: int = 10, base_seed: int = 0, write: bool = True, a2: bool = True) -> pd.DataFrame:
    """Run every policy on every seed's person; write table3.csv, table3_runs.csv, figure
    and (with ``write``) the variants of :func:`run_variants` and the Pareto figure; ``a2``:
    with the a2 sweep (:func:`run_variants`)."""
    names = list(POLICIES)
    jobs = [(name, base_seed + i) for i in range(seeds) for name in names]
    rows, traces = [], {}
    for (name, seed), (metrics, df) in zip(jobs, run_jobs(episode, jobs, "table3"), strict=True):
        rows.append({"policy": name, "seed": seed, **metrics})
        if seed == base_seed:
            traces[name] = df
    runs = pd.DataFrame(rows)
    summary = summarize(runs)
    if write:
        config = {
            "seeds": seeds,
            "base_seed": base_seed,
            "participation": PARTICIPATION,
            "env": ENV_KWARGS,
            "policies": POLICIES,
        }
        write_table(runs, out / "table3_runs.csv", config)
        write_table(summary, out / "table3.csv", config)
        save_figure(plot(traces), out / "table3_fig13.png")
        run_variants(out, seeds, base_seed, a2=a2)
    return summary


METRICS = (
    "mean_reward",
    "max_reward",
    "mean_reward_power",
    "mean_reward_error",
    "tracking_rms",
    "human_power",
    "peak_force",
    "at_k_min",
    "at_k_max",
    "mean_robot_stiffness",
    "person_work",
    "robot_work",
    "person_work_fraction",
    "mean_voluntary_effort",
)


def summarize(runs: pd.DataFrame, paper: bool = True) -> pd.DataFrame:
    """Mean and 95 % CI over seeds per policy, and ``safety_stops`` (how many of the policy's
    episodes the safety monitor stopped), with the paper's Table 3 beside (``paper``)."""
    out = []
    for name, g in runs.groupby("policy", sort=False):
        stops = int(g[STOPS].fillna(0).sum()) if STOPS in g else 0
        row = {"policy": name, "source": "simulation", "n_seeds": len(g), STOPS: stops}
        for col in METRICS:
            m, lo, hi = mean_ci(g[col].to_numpy())
            row.update({col: m, f"{col}_ci_low": lo, f"{col}_ci_high": hi})
        out.append(row)
    if not paper:
        return pd.DataFrame(out)
    rows = PAPER.assign(source="paper (Zhang et al. 2024, Table 3)")
    return pd.concat([pd.DataFrame(out), rows], ignore_index=True)


def plot(traces: dict[str, pd.DataFrame]) -> plt.Figure:
    """Like Fig. 13: trajectory, interaction force and reward over time, per policy."""
    fig, axes = plt.subplots(4, 1, figsize=(7, 10), sharex=True)
    for name, df in traces.items():
        axes[0].plot(df.time, df.x, label=name)
        axes[1].plot(df.time, df.interaction_force_x, label=name)
        axes[2].plot(df.time, df.robot_stiffness_x, label=name)
        axes[3].plot(df.time, df.reward, label=name, lw=0.8)
    axes[0].plot(df.time, df.x_desired, "k:", label="plan")
    labels = ["handle x (m)", "interaction force x (N)", "robot stiffness K_r,x (N/m)", "reward (eq. 8)"]
    label_time_axes(
        fig, axes, labels, "A (0.5, 0) -> C (0.2, 0), high participation, seed 0", legend_size=None
    )
    axes[0].legend(fontsize=7)
    return fig


# ------------------------------------------------------------------------ variants
#: The constant stiffnesses of the variants (N/m); the best constant is read off this grid.
CONSTANT_GRID = (10.0, 30.0, 100.0, 200.0, 400.0)
#: Policies whose stiffness comes from eq. 15 (they change with its reading and with a2).
LAWS = ("adaptive", "adaptive_kmax", "oracle")
LAW_POLICIES = [name for name in POLICIES if not name.startswith("constant")]
#: Length units per metre in which eq. 8 and eq. 15 are read (DESIGN.md section 2).
READINGS = TABLE3_READINGS
#: Participation levels of the variants: the paper's protocol (1) and p = 0.8.
VARIANT_PARTICIPATION = (1.0, 0.8)
#: a2 of eq. 8 (1/m), sqrt(10) apart from the paper's 2 to 2000; 2 sqrt(1000) = 63.2 is the
#: SI a2 of the millimetre reading (eq. 8 in mm is 1000 x eq. 8 in SI with a2^2 x 1000).
A2_GRID = tuple(round(2.0 * 10 ** (i / 2), 4) for i in range(7))


#: ``"SI, p = 1"`` (the paper's protocol), ``"mm, p = 0.8"``, ...
variant_name = table3_variant


def variant_policies() -> list[str]:
    """The constant grid, then Table 3's laws."""
    return [f"constant K={k:g}" for k in CONSTANT_GRID] + LAW_POLICIES


def _variant_jobs(
    seeds: int, base_seed: int, a2: bool = True
) -> list[tuple[str, int, float, float, float | None]]:
    """(policy, seed, participation, law reading, a2) of every episode of the variants: a
    constant runs once per person (both readings and every a2 score it offline), a law once
    per reading and per a2 (its stiffness depends on them; without ``a2``, only the paper's)."""
    constants = [f"constant K={k:g}" for k in CONSTANT_GRID]
    jobs: list[tuple[str, int, float, float, float | None]] = []
    for p in VARIANT_PARTICIPATION:
        for i in range(seeds):
            jobs += [(n, base_seed + i, p, 1.0, None) for n in constants]
            jobs += [(n, base_seed + i, p, s, None) for s in READINGS.values() for n in LAW_POLICIES]
    for weight in A2_GRID[1:] if a2 else ():
        jobs += [(n, base_seed + i, 1.0, 1.0, weight) for i in range(seeds) for n in LAW_POLICIES]
    return jobs


#: Metrics that a reading rescales (the rest stay SI: m, W, N, N/m).
REWARD_METRICS = ("mean_reward", "max_reward", "mean_reward_power", "mean_reward_error")


def _variant_rows(jobs: list, results: list[dict]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The variants' runs (one row per variant, policy, seed) and the a2 sweep's runs."""
    variants, sweep = [], []
    for (name, seed, p, scale, a2), m in zip(jobs, results, strict=True):
        is_law = not name.startswith("constant")
        for reading, s in READINGS.items():
            if a2 is None and (not is_law or s == scale):
                scored = m if reading == "SI" else {k: m[f"mm_{k}"] for k in REWARD_METRICS}
                base = {k: v for k, v in m.items() if not k.startswith("mm_")}
                row = {"variant": variant_name(reading, p), "reading": reading, "participation": p}
                variants.append({**row, "policy": name, "seed": seed, **base, **scored})
        if p == PARTICIPATION and scale == 1.0:
            for a in A2_GRID if not is_law else [a2 or A2_GRID[0]]:
                ratio = 1.0 if is_law else (a / A2_GRID[0]) ** 2  # a constant is rescored offline
                error = m["mean_reward_error"] * ratio
                penalty = m.get("mean_stop_penalty", 0.0)  # the stop penalty is not rescored
                sweep.append(
                    {
                        "a2": a,
                        "policy": name,
                        "seed": seed,
                        "mean_reward": m["mean_reward_power"] + error - penalty,
                        "mean_reward_power": m["mean_reward_power"],
                        "mean_reward_error": error,
                        **{
                            k: m[k]
                            for k in ("tracking_rms", "human_power", "at_k_min", "mean_robot_stiffness")
                        },
                        STOPS: m.get(STOPS, 0.0),
                    }
                )
    return pd.DataFrame(variants), pd.DataFrame(sweep)


def run_variants(
    out: Path, seeds: int = 10, base_seed: int = 0, workers: int | None = None, a2: bool = True
) -> pd.DataFrame:
    """Table 3 beyond the paper's protocol, on the same seeds' people: SI and millimetre
    readings of eq. 8 and eq. 15 at p = 1 and p = 0.8 with the constant grid; the a2 sweep
    at p = 1; the paired comparisons; the Pareto figure. Writes table3_variants_runs.csv,
    table3_variants.csv, table3_paired.csv, table3_a2_runs.csv, table3_a2.csv, pareto.png.
    Without ``a2`` the sweep's 240 episodes (of 500) are not run and table3_a2*.csv are left
    as they are (``rehab headline``); every other file is the same."""
    jobs = _variant_jobs(seeds, base_seed, a2)
    runs, sweep = _variant_rows(jobs, run_jobs(scored_episode, jobs, "table3 variants", workers))
    order = {name: i for i, name in enumerate(variant_policies())}
    runs = runs.sort_values(["participation", "reading", "policy", "seed"], key=_policy_key(order),
                            ascending=[False, True, True, True], ignore_index=True)  # fmt: skip
    sweep = sweep.sort_values(["a2", "policy", "seed"], key=_policy_key(order), ignore_index=True)
    config = {
        "seeds": seeds,
        "base_seed": base_seed,
        "env": ENV_KWARGS,
        "readings": READINGS,
        "participation": VARIANT_PARTICIPATION,
        "constant_grid": CONSTANT_GRID,
        "a2_grid": A2_GRID,
        "laws": {name: POLICIES[name] for name in LAW_POLICIES},
    }
    write_table(runs, out / "table3_variants_runs.csv", config)
    summary = summarize_variants(runs)
    write_table(summary, out / "table3_variants.csv", config)
    write_table(paired_variants(runs), out / "table3_paired.csv", config)
    if a2:
        write_table(sweep, out / "table3_a2_runs.csv", config)
        write_table(a2_ranking(sweep), out / "table3_a2.csv", config)
    write_pareto(out)
    return summary


def _policy_key(order: dict[str, int]) -> Any:
    """A sort key putting the policy column in table order (others sort as they are)."""
    return lambda col: col.map(order) if col.name == "policy" else col


def summarize_variants(runs: pd.DataFrame) -> pd.DataFrame:
    """Mean and 95 % CI over the people per variant and policy (:func:`summarize`'s columns)."""
    parts = [
        summarize(g.drop(columns=["variant", "reading", "participation"]), paper=False).assign(
            variant=v, reading=g.reading.iloc[0], participation=g.participation.iloc[0]
        )
        for v, g in runs.groupby("variant", sort=False)
    ]
    out = pd.concat(parts, ignore_index=True)
    return out[
        [
            "variant",
            "reading",
            "participation",
            *[c for c in out if c not in ("variant", "reading", "participation")],
        ]
    ]


#: The two references every policy of a variant is paired against.
BASELINES = ("adaptive", "constant K=100")
PAIRED_METRICS = ("mean_reward", "mean_reward_power", "mean_reward_error")


def paired_variants(runs: pd.DataFrame) -> pd.DataFrame:
    """Each policy against the paper's law and against constant K = 100, paired over the same
    people (seeds), per variant and metric (:func:`experiments.stats.paired_table`)."""
    tables = [
        paired_table(runs, "seed", "policy", PAIRED_METRICS, baseline, by=["variant"])
        for baseline in BASELINES
    ]
    return pd.concat(tables, ignore_index=True)


def a2_ranking(sweep: pd.DataFrame) -> pd.DataFrame:
    """Per a2: each policy's mean reward (95 % CI) and terms, its rank (1 = best mean
    reward; equal means share a rank), its paired difference to constant K = 100, the
    ranking (``>`` between ranks, ``=`` within one), whether it changed from the
    previous a2 (``ranking_changed``, on every row of that a2) and ``safety_stops`` (the
    policy's episodes the safety monitor stopped: their mean reward carries the penalty)."""
    rows, previous = [], None
    for a2, g in sweep.groupby("a2", sort=True):
        means = g.groupby("policy", sort=False).mean_reward.mean()
        # equal up to rounding (a constant rescored offline, a law at K_min rerun) share a rank
        ranks = means.map(lambda v: float(f"{v:.9g}")).rank(ascending=False, method="min").astype(int)
        ranking = " > ".join(" = ".join(ranks.index[ranks == r]) for r in sorted(set(ranks)))
        pairs = paired_table(g, "seed", "policy", "mean_reward", "constant K=100").set_index("policy")
        for name in means.index:
            p = g[g.policy == name]
            m, lo, hi = mean_ci(p.mean_reward.to_numpy())
            row = {"a2": a2, "policy": name, "n_seeds": len(p), "mean_reward": m, "mean_reward_ci_low": lo,
                   "mean_reward_ci_high": hi, "rank": int(ranks[name])}  # fmt: skip
            for col in ("mean_reward_power", "mean_reward_error", "tracking_rms", "human_power", "at_k_min"):
                row[col] = float(p[col].mean())
            row[STOPS] = int(p[STOPS].fillna(0).sum()) if STOPS in p else 0
            vs = pairs.loc[name] if name in pairs.index else None
            for col in ("mean_diff", "ci_low", "ci_high", "wins", "wilcoxon_p"):
                row[f"vs_k100_{col}"] = math.nan if vs is None else vs[col]
            row["ranking"] = ranking
            row["ranking_changed"] = previous is not None and ranks.to_dict() != previous
            rows.append(row)
        previous = ranks.to_dict()
    return pd.DataFrame(rows)
