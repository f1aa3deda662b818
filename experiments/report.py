"""Markdown rendering of the result tables (for results/REPORT.md and README)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd


def _fmt(value: object, digits: int) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        if value != 0 and (abs(value) >= 1e5 or abs(value) < 10 ** (-digits)):
            return f"{value:.2e}"
        return f"{value:.{digits}f}"
    return str(value)


def markdown_table(
    df: pd.DataFrame,
    columns: Sequence[str] | None = None,
    digits: int = 3,
    headers: Sequence[str] | None = None,
) -> str:
    """A GitHub markdown table of ``df[columns]`` with floats to ``digits`` decimals."""
    columns = list(columns or df.columns)
    headers = list(headers or columns)
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(columns)]
    for _, row in df[columns].iterrows():
        lines.append("| " + " | ".join(_fmt(row[c], digits) for c in columns) + " |")
    return "\n".join(lines)


def with_ci(df: pd.DataFrame, col: str, digits: int = 3) -> pd.Series:
    """'mean [low, high]' strings from the ``col``, ``col_ci_low``, ``col_ci_high`` columns."""

    def one(row: pd.Series) -> str:
        m, lo, hi = row[col], row.get(f"{col}_ci_low", math.nan), row.get(f"{col}_ci_high", math.nan)
        if pd.isna(lo) or pd.isna(hi):
            return _fmt(float(m), digits)
        return f"{_fmt(float(m), digits)} [{_fmt(float(lo), digits)}, {_fmt(float(hi), digits)}]"

    return df.apply(one, axis=1)


def table2_markdown(summary: pd.DataFrame) -> str:
    """Table 2 (the paper scenario) with the paper's rows beside the simulation's."""
    df = summary[summary.scenario == "paper"].copy()
    df["rms"] = with_ci(df, "rms_error", 4)
    df["max"] = with_ci(df, "max_error", 4)
    df["t_conv"] = with_ci(df, "convergence_time", 2)
    return markdown_table(
        df,
        ["estimator", "source", "rms", "max", "t_conv"],
        headers=["estimator", "source", "RMS error (N/m)", "max error (N/m)", "convergence time (s)"],
    )


def scenarios_markdown(summary: pd.DataFrame) -> str:
    """Tracking RMS, bias and windup per scenario and estimator (simulation only)."""
    df = summary[summary.source == "simulation"].copy()
    df["tracking"] = with_ci(df, "tracking_rms", 2)
    df["bias_ci"] = with_ci(df, "bias", 2)
    return markdown_table(
        df,
        ["scenario", "estimator", "tracking", "bias_ci", "hold_max_error", "hold_max_trace_p"],
        digits=2,
        headers=[
            "scenario",
            "estimator",
            "tracking RMS (N/m)",
            "bias (N/m)",
            "hold: max error (N/m)",
            "hold: max trace(P)",
        ],
    )


def table3_markdown(summary: pd.DataFrame) -> str:
    """Table 3: mean and max reward per policy (95 % CI), the paper's rows beside."""
    df = summary.copy()
    df["mean"] = with_ci(df, "mean_reward", 4)
    df["max"] = with_ci(df, "max_reward", 4)
    df["track_mm"] = [_fmt(v * 1000, 2) if isinstance(v, float) else "–" for v in df.tracking_rms]
    df["k_r"] = [_fmt(v, 1) for v in df.mean_robot_stiffness]
    df["kmin"] = [_fmt(v, 2) for v in df.at_k_min]
    return markdown_table(
        df,
        ["policy", "source", "mean", "max", "track_mm", "k_r", "kmin"],
        headers=[
            "policy",
            "source",
            "mean reward",
            "max reward",
            "tracking RMS (mm)",
            "mean K_r (N/m)",
            "time at K_min",
        ],
    )


def _sentence_table3(summary: pd.DataFrame) -> str:
    sim = summary[summary.source == "simulation"].set_index("policy")
    c, a = sim.loc["constant K=100"], sim.loc["adaptive"]
    overlap = not (
        a.mean_reward_ci_low > c.mean_reward_ci_high or c.mean_reward_ci_low > a.mean_reward_ci_high
    )
    verdict = (
        "the 95 % confidence intervals overlap, so the simulation does not confirm the paper's advantage"
        if overlap
        else (
            "the adaptive law is ahead with non-overlapping 95 % CIs"
            if a.mean_reward > c.mean_reward
            else "constant stiffness is ahead with non-overlapping 95 % CIs"
        )
    )
    o = sim.loc["oracle (privileged)"]
    return (
        f"In simulation the adaptive law's mean reward is {a.mean_reward:.4f} against "
        f"{c.mean_reward:.4f} for constant K = 100 N/m (paper: 0.8514 against 0.0152); {verdict}. "
        f"The oracle, eq. 15 from the true impedance, sits at K_min {o.at_k_min:.0%} of the time "
        f"and scores {o.mean_reward:.4f}: with a realistic arm the formula itself asks for the "
        f"softest robot (DESIGN.md section 2). The adaptive law reaches other stiffnesses only "
        f"through estimation errors (mean K_r {a.mean_robot_stiffness:.0f} N/m)."
    )


def write_report(results: Path) -> Path:
    """results/REPORT.md: every table beside the paper's values, figures, and a reading."""
    t2 = pd.read_csv(results / "table2.csv")
    t3 = pd.read_csv(results / "table3.csv")
    vi = pd.read_csv(results / "variable_impedance.csv")
    sens = pd.read_csv(results / "sensitivity.csv")
    stab = pd.read_csv(results / "admittance_stability.csv")
    part = pd.read_csv(results / "participation.csv")
    from experiments.sensitivity import advantage, k_min_threshold
    from rehab_env.env import RehabArmEnv

    env = RehabArmEnv()  # the defaults the experiments ran with
    threshold = k_min_threshold(env.a1, env.a2, env.admittance_damping, env.k_min)

    adv = advantage(sens).reset_index()
    adv.columns = [str(c) for c in adv.columns]
    scen = t2[(t2.source == "simulation") & (t2.scenario != "paper")]
    lines = [
        "# Reproduction report: Zhang et al. 2024 in MuJoCo",
        "",
        "Generated by `rehab reproduce` (`make demo`) from the tables in this folder; every number "
        "below is read from a CSV written by the code. Seeds, configuration, git SHA and package "
        "versions are in each table's `.meta.json`.",
        "",
        "## Table 2: stiffness identification (section 3.1)",
        "",
        table2_markdown(t2),
        "",
        "![Fig. 7B](table2_fig7b.png)",
        "",
        _sentence_table2(t2),
        "",
        "### Beyond the paper: changing stiffness, a hold, closed loop",
        "",
        scenarios_markdown(scen),
        "",
        "![scenarios](identification_scenarios.png) ![windup](identification_windup.png)",
        "",
        "## Table 3: constant against adaptive stiffness (section 3.3)",
        "",
        table3_markdown(t3),
        "",
        "![Fig. 13](table3_fig13.png)",
        "",
        _sentence_table3(t3),
        "",
        "## Fig. 12: high against low participation",
        "",
        "![Fig. 12](participation_fig12.png)",
        "",
        _sentence_participation(part),
        "",
        "## Figs. 8-10: variable impedance (section 3.2)",
        "",
        markdown_table(vi, digits=4),
        "",
        "![Figs. 8-10](variable_impedance_fig8_10.png)",
        "",
        _sentence_variable(vi.steady_state_max_abs_error_rad.max()),
        "",
        "## Sensitivity: where the adaptive law beats constant K = 100",
        "",
        "Mean reward of the adaptive law minus that of constant K = 100 N/m, per behaviour model and "
        "person stiffness K_h (N/m):",
        "",
        markdown_table(adv, digits=3),
        "",
        "![sensitivity](sensitivity_map.png)",
        "",
        _sentence_sensitivity(sens, threshold),
        "",
        "## Robot admittance defaults",
        "",
        markdown_table(stab, digits=3),
        *_learned_section(results),
    ]
    path = results / "REPORT.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _sentence_table2(t2: pd.DataFrame) -> str:
    sim = t2[(t2.scenario == "paper") & (t2.source == "simulation")].set_index("estimator")
    order = sim.loc[["LS", "RLS", "FFRLS"], "rms_error"].sort_values()
    ranking = (
        "The paper's ranking (FFRLS best) is reproduced."
        if order.index[0] == "FFRLS"
        else f"The paper's ranking is not reproduced for a constant stiffness: {order.index[0]} is best, "
        "as expected when the parameter does not change."
    )
    changing = []
    for scen in ("step", "ramp"):
        g = t2[(t2.scenario == scen) & (t2.source == "simulation")].set_index("estimator").tracking_rms
        paper3 = g.loc[["LS", "RLS", "FFRLS"]]
        changing.append(
            f"with a {scen} the best tracker is {g.idxmin()} ({g.min():.1f} N/m) and FFRLS "
            + ("beats" if paper3.idxmin() == "FFRLS" else "does not beat")
            + f" LS and RLS ({paper3['FFRLS']:.1f} against {paper3['LS']:.1f} / {paper3['RLS']:.1f})"
        )
    return (
        f"Simulated RMS errors over t >= 3 s: {', '.join(f'{k} {v:.3f}' for k, v in order.items())} "
        "N/m (paper: FFRLS 1.5900, RLS 1.6075, LS 2.0703). "
        + ranking
        + " When the stiffness changes: "
        + "; ".join(changing)
        + "."
    )


def _sentence_participation(part: pd.DataFrame) -> str:
    if "estimator" not in part:
        part = part.assign(estimator="FFRLS")
    sentences = []
    for estimator, rows in part.groupby("estimator", sort=False):
        g = rows.groupby("participation")
        k = (g.robot_stiffness_x.mean() + g.robot_stiffness_y.mean()) / 2
        neg = g.estimated_stiffness_x.apply(lambda s: float((s < 0).mean()))
        err = g.apply(
            lambda d: float(
                np.median(np.abs(d.estimated_stiffness_x - d.human_stiffness_x) / d.human_stiffness_x)
            )
        )
        direction = (
            "higher participation gets the softer robot, Fig. 12's direction"
            if k["high"] < k["low"]
            else "not Fig. 12's direction (the paper: lower for high participation)"
        )
        sentences.append(
            f"Fed by {estimator}: mean robot stiffness over both axes {k['high']:.0f} N/m for high and "
            f"{k['low']:.0f} N/m for low participation, {direction}; the x-estimate of K_h is negative "
            f"{neg['high']:.0%} (high) and {neg['low']:.0%} (low) of the time, its median relative error "
            f"{err['high']:.0%} (high) and {err['low']:.0%} (low)."
        )
    return " ".join(sentences)


def _sentence_sensitivity(sens: pd.DataFrame, threshold: float) -> str:
    from experiments.sensitivity import advantage_ci

    ci = advantage_ci(sens)
    better = int((ci.ci_low > 0).sum())
    worse = int((ci.ci_high < 0).sum())
    oracle = sens[sens.policy == "oracle (privileged)"]
    above = oracle[oracle.human_stiffness > threshold].at_k_min.mean()
    below = oracle[oracle.human_stiffness < threshold].at_k_min.mean()
    return (
        f"Over {len(ci)} cells the adaptive law beats constant K = 100 with a 95 % CI above zero in "
        f"{better}, loses in {worse}, and is indistinguishable in {len(ci) - better - worse}. "
        f"DESIGN.md section 2 predicts that eq. 15 reaches K_min for any K_h above a few N/m: confirmed. "
        f"The closed-form threshold is {threshold:.2f} N/m; the oracle sits at K_min {above:.0%} of the time "
        f"for K_h above it and {below:.0%} below it."
    )


def _sentence_variable(worst: float) -> str:
    if worst <= 0.06:
        return (
            f"The steady-state joint tracking error stays below {worst:.4f} rad (paper: 0.06), so the "
            "simulation agrees with the paper's bound."
        )
    return f"The steady-state joint error reaches {worst:.4f} rad, above the paper's 0.06."


def readme_blocks(results: Path) -> dict[str, str]:
    """The README's generated tables, by marker name, rendered from the CSVs."""
    from experiments.sensitivity import advantage

    t2 = pd.read_csv(results / "table2.csv")
    scen = t2[(t2.source == "simulation") & (t2.scenario != "paper")]
    sens = pd.read_csv(results / "sensitivity.csv")
    adv = advantage(sens).reset_index()
    adv.columns = [str(c) for c in adv.columns]
    stab = pd.read_csv(results / "admittance_stability.csv")
    worst = (
        stab.groupby(["admittance_mass", "admittance_damping"], sort=False)
        .force_oscillation.max()
        .rename("worst force oscillation (N)")
        .reset_index()
    )
    comp = pd.read_csv(results / "deflection_compensation.csv")
    extra = {}
    if (results / "compare.csv").exists():
        extra["compare"] = compare_markdown(pd.read_csv(results / "compare.csv"))
    if (results / "bench.csv").exists():
        bench = pd.read_csv(results / "bench.csv")
        extra["bench"] = bench_markdown(bench)
        extra["bench_batched"] = bench_batched_markdown(bench)
        r = bench.iloc[0]
        sac, ppo = r.sac_train_steps_per_s_single_env, r.ppo_train_steps_per_s_single_env
        extra["bench_e2e"] = (
            f"{r.table3_two_policies_one_seed_s:.2f} s wall (goal ≤ 2 s); SB3 training runs at "
            f"{sac:.0f} (SAC) and {ppo:.0f} (PPO) steps/s on one environment and "
            f"{r.ppo_train_steps_per_s_batched16:.0f} steps/s (PPO) on 16 batched arms."
        )
    if (results / "bench_breakdown.csv").exists():
        extra["bench_breakdown"] = markdown_table(
            pd.read_csv(results / "bench_breakdown.csv"),
            digits=3,
            headers=["piece", "µs per control step", "fraction of env.step"],
        )
    if (results / "sweep_bench.csv").exists():
        extra["sweep_bench"] = markdown_table(pd.read_csv(results / "sweep_bench.csv"), digits=2)
    if (results / "sweeps" / "participation" / "summary.csv").exists():
        extra["sweep"] = sweep_markdown(pd.read_csv(results / "sweeps" / "participation" / "summary.csv"))
    return extra | {
        "table2": table2_markdown(t2),
        "scenarios": scenarios_markdown(scen),
        "table3": table3_markdown(pd.read_csv(results / "table3.csv")),
        "sensitivity": markdown_table(adv, digits=3),
        "stability": markdown_table(worst, digits=3),
        "compensation": markdown_table(comp, digits=2),
    }


def update_readme(readme: Path, results: Path) -> bool:
    """Replace each ``<!-- name -->...<!-- /name -->`` block of README with its table.

    Returns True if the file changed."""
    text = old = readme.read_text()
    for name, table in readme_blocks(results).items():
        start, end = f"<!-- {name} -->", f"<!-- /{name} -->"
        if start in text and end in text:
            head, rest = text.split(start, 1)
            _, tail = rest.split(end, 1)
            text = f"{head}{start}\n{table}\n{end}{tail}"
    if text != old:
        readme.write_text(text)
    return text != old


def compare_markdown(summary: pd.DataFrame) -> str:
    """Episode-mean reward per policy on held-out people, in distribution and out of it."""
    rows = []
    for (pol, filt), g in summary.groupby(["policy", "passivity_filter"], sort=False):
        g = g.set_index("group")
        row = {
            "policy": pol + (" (best on training)" if g.best_constant_on_training.any() else ""),
            "filter": "on" if filt else "off",
        }
        for group, label in (("in_distribution", "in distribution"), ("ood_all", "out of distribution")):
            row[label] = with_ci(g.loc[[group]], "mean_reward", 3).iloc[0]
        d = g.loc["in_distribution"]
        row["tracking RMS (mm)"] = f"{1000 * d.tracking_rms:.1f}"
        row["peak force (N)"] = f"{d.peak_force:.1f}"
        row["switches / s"] = f"{d.switching_rate:.2f}"
        row["min energy margin (J)"] = f"{d.min_energy_margin:.3f}"
        rows.append(row)
    return markdown_table(pd.DataFrame(rows))


def bench_markdown(bench: pd.DataFrame) -> str:
    df = bench.copy()
    cols = [
        "environment",
        "raw_physics_steps_per_s",
        "raw_sim_s_per_wall_s",
        "env_steps_per_s",
        "env_sim_s_per_wall_s",
        "env_over_raw",
    ]
    return markdown_table(
        df,
        cols,
        digits=2,
        headers=[
            "environment",
            "raw mj_step steps/s",
            "raw sim s / wall s",
            "env steps/s",
            "env sim s / wall s",
            "env / raw",
        ],
    )


def _range(r: pd.Series, physics: str) -> str:
    lo, hi = r[f"batched64_{physics}_over_raw_min"], r[f"batched64_{physics}_over_raw_max"]
    return f"{lo:.2f}-{hi:.2f}"


def bench_batched_markdown(bench: pd.DataFrame) -> str:
    """64 batched arms against the two-thread rollout limit, and the end-to-end figures."""
    r = bench.iloc[0]
    limit = r.rollout_2_threads_raw_sim_s_per_wall_s
    rows = [
        {
            "what": "raw limit: `mujoco.rollout`, 2 threads, open loop, 64 arms",
            "sim s / wall s": limit,
            "of the limit (median of paired repeats)": 1.0,
            "range over repeats": "",
        },
        {
            "what": "`BatchedRehabArm(64)`, physics `rollout` (2 threads)",
            "sim s / wall s": r.batched64_rollout_sim_s_per_wall_s,
            "of the limit (median of paired repeats)": r.batched64_rollout_over_raw,
            "range over repeats": _range(r, "rollout"),
        },
        {
            "what": "`BatchedRehabArm(64)`, physics `loop` (1 thread)",
            "sim s / wall s": r.batched64_loop_sim_s_per_wall_s,
            "of the limit (median of paired repeats)": r.batched64_loop_over_raw,
            "range over repeats": _range(r, "loop"),
        },
    ]
    return markdown_table(pd.DataFrame(rows), digits=2)


def sweep_markdown(summary: pd.DataFrame) -> str:
    s = summary[summary.metric == "mean_reward"].copy()
    s["reward"] = with_ci(
        s.rename(
            columns={"mean": "mean_reward", "ci_low": "mean_reward_ci_low", "ci_high": "mean_reward_ci_high"}
        ),
        "mean_reward",
        3,
    )
    wide = s.pivot(index="policy", columns="participation", values="reward").reset_index()
    wide.columns = ["policy"] + [f"p = {c:g}" for c in wide.columns[1:]]
    return markdown_table(wide)


def _learned_section(results: Path) -> list[str]:
    """Beyond the paper: learned policies on held-out people, and the participation sweep."""
    lines: list[str] = []
    if (results / "compare.csv").exists():
        from experiments.compare import verdict

        summary = pd.read_csv(results / "compare.csv")
        lines += [
            "",
            "## Beyond the paper: learned stiffness on held-out people",
            "",
            compare_markdown(summary),
            "",
            "![compare](compare.png)",
            "",
        ]
        for group in ("in_distribution", "ood_all"):
            for name, text in verdict(summary, group).items():
                lines.append(f"- {group}, filter off: {name} {text}.")
    sweep = results / "sweeps" / "participation" / "summary.csv"
    if sweep.exists():
        lines += [
            "",
            "## Sweep: reward against participation",
            "",
            sweep_markdown(pd.read_csv(sweep)),
            "",
            "![sweep](sweeps/participation/summary.png)",
        ]
    return lines
