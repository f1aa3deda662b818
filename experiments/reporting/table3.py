"""The generated blocks of Table 3 (docs/reproduction/table3.md): the table beside the
paper's, its headline, its variants and the a2 sweep, and what decides it (eq. 8's two terms)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from experiments.paper.sensitivity import DAMPING_RATIO, k_min_threshold
from experiments.reporting.markdown import _fmt, markdown_table, with_ci
from experiments.stats import STOPS, interval, paired_said, row_reading, row_stopped_said
from rehab_env.env import RehabArmEnv

#: The share of the time at K_min that counts as "sits at K_min" in the readings.
AT_K_MIN = 0.99


#: How a paired interval of the law minus constant K = 100 reads against the paper's direction.
TABLE3_VERDICT = {
    "ahead": "the simulation confirms the paper's direction",
    "behind": "constant stiffness is ahead",
    "undecided": "the simulation cannot tell them apart",
    "stopped": "the simulation gives no verdict (the safety monitor stopped episodes)",
}


def env_defaults() -> dict[str, float]:
    """The env's defaults the experiments ran with: eq. 15's constants (B_h = ratio K_h), its
    closed-form threshold for K_min in SI and mm (:func:`experiments.paper.sensitivity.k_min_threshold`)
    and the control steps per action ``n_ctrl``."""

    env = RehabArmEnv()
    c = {
        "a1": float(env.power_reward_weight),
        "a2": float(env.error_cost_weight),
        "b_r": float(env.admittance_damping),
        "k_min": float(env.k_min),
        "ratio": float(DAMPING_RATIO),
        "n_ctrl": float(env.n_ctrl),
    }
    c["threshold"] = k_min_threshold(c["a1"], c["a2"], c["b_r"], c["k_min"])
    c["threshold_mm"] = k_min_threshold(c["a1"], c["a2"], c["b_r"], c["k_min"], length_scale=1000.0)
    env.close()
    return c


def table3_markdown(summary: pd.DataFrame) -> str:
    """Table 3: mean and max reward per policy (95 % CI), eq. 8's two terms beside the mean,
    the paper's rows beside; a column of the episodes the safety monitor stopped where any
    policy has one."""
    df = summary.copy()
    df["mean"] = with_ci(df, "mean_reward", 4)
    df["max"] = with_ci(df, "max_reward", 4)
    df["power"] = [_fmt(v, 4) for v in df.mean_reward_power]
    df["error"] = [_fmt(v, 4) for v in df.mean_reward_error]
    df["track_mm"] = [_fmt(v * 1000, 2) if isinstance(v, float) else "–" for v in df.tracking_rms]
    df["k_r"] = [_fmt(v, 1) for v in df.mean_robot_stiffness]
    df["kmin"] = [_fmt(v, 2) for v in df.at_k_min]
    cols = ["policy", "source", "mean", "power", "error", "max", "track_mm", "k_r", "kmin"]
    headers = [
        "policy",
        "source",
        "mean reward",
        "power term a1 F.V",
        "error term -(a2 e)^2",
        "max reward",
        "tracking RMS (mm)",
        "mean K_r (N/m)",
        "time at K_min",
    ]
    if STOPS in df and df[STOPS].fillna(0).any():
        df["stops"] = [
            f"{int(k)} of {int(n)}" if src == "simulation" else "–"
            for k, n, src in zip(df[STOPS].fillna(0), df.n_seeds.fillna(0), df.source, strict=True)
        ]
        cols.append("stops")
        headers.append("stopped by the safety monitor")
    return markdown_table(df, cols, headers=headers)


def _law_vs_constant(paired: pd.DataFrame, variant: str = "SI, p = 1") -> Any:
    """The paired row 'adaptive minus constant K = 100' (mean reward) of one Table 3 variant."""
    q = paired[(paired.variant == variant) & (paired.metric == "mean_reward")]
    return q[(q.policy == "adaptive") & (q.baseline == "constant K=100")].iloc[0]


def _sentence_table3(summary: pd.DataFrame, paired: pd.DataFrame | None = None) -> str:
    sim = summary[summary.source == "simulation"].set_index("policy")
    paper = summary[summary.source != "simulation"].set_index("policy")  # the paper's rows
    c, a = sim.loc["constant K=100"], sim.loc["adaptive"]
    verdict = "no paired table (run `rehab table3`)"
    if paired is not None:
        r = _law_vs_constant(paired)
        verdict = (
            f"paired over the same {int(r.n)} people the law minus constant K = 100 is {paired_said(r)}, so "
            + TABLE3_VERDICT[row_reading(r)]
        )
    o = sim.loc["oracle (privileged)"]
    text = (
        f"In simulation the adaptive law's mean reward is {a.mean_reward:.4f} against "
        f"{c.mean_reward:.4f} for constant K = 100 N/m (paper: {paper.loc['adaptive', 'mean_reward']:.4f} "
        f"against {paper.loc['constant K=100', 'mean_reward']:.4f}); {verdict}. "
        f"The oracle, eq. 15 from the true impedance, sits at K_min {o.at_k_min:.0%} of the time "
        f"and scores {o.mean_reward:.4f}"
    )
    if o.at_k_min < AT_K_MIN:
        text += ": for these people eq. 15 does not always ask for the softest robot."
    else:
        text += (
            ": for these people eq. 15 itself asks for the softest robot (DESIGN.md section 2 predicts it)."
        )
        if a.at_k_min < AT_K_MIN:
            text += (
                f" The adaptive law, fed the online estimate, sits there only {a.at_k_min:.0%} of the time "
                f"(mean K_r {a.mean_robot_stiffness:.0f} N/m): what moves it off K_min is the estimate."
            )
    return text + _sentence_table3_closed_loop(sim)


def table3_headline(summary: pd.DataFrame, paired: pd.DataFrame) -> str:
    """README's one line on Table 3: whether the paper's advantage of its law is reproduced,
    with the two mean rewards, the paired difference and the paper's."""
    sim = summary[summary.source == "simulation"].set_index("policy")
    paper = summary[summary.source != "simulation"].set_index("policy")
    r = _law_vs_constant(paired)
    held = row_reading(r) == "ahead" and (
        paper.loc["adaptive", "mean_reward"] > paper.loc["constant K=100", "mean_reward"]
    )
    stops = row_stopped_said(r, "the law", "constant K = 100")
    return (
        ("reproduced" if held else "not reproduced" + (f" ({stops})" if stops else ""))
        + f": constant K = 100 N/m scores {sim.loc['constant K=100', 'mean_reward']:.3f} against the law's "
        f"{sim.loc['adaptive', 'mean_reward']:.3f} (paper: {paper.loc['constant K=100', 'mean_reward']:.2g} "
        f"against {paper.loc['adaptive', 'mean_reward']:.2g}); paired over the same {int(r.n)} people the "
        f"law minus constant is {interval(r.mean_diff, r.ci_low, r.ci_high, sign=True)}, the law ahead for "
        f"{int(r.wins)} of {int(r.n)}"
    )


def _sentence_table3_closed_loop(sim: pd.DataFrame) -> str:
    """The law fed by the closed-loop estimator in Table 3; it "does what eq. 15 asks" when its
    time at K_min is within 0.1 of the oracle's."""
    if "adaptive (closed_loop)" not in sim.index:
        return ""
    cl, o, a = sim.loc["adaptive (closed_loop)"], sim.loc["oracle (privileged)"], sim.loc["adaptive"]
    like = abs(cl.at_k_min - o.at_k_min) <= 0.1
    return (
        f" Fed by the closed-loop estimator the law sits at K_min {cl.at_k_min:.0%} of the time "
        f"(oracle {o.at_k_min:.0%}, the law on FFRLS {a.at_k_min:.0%}), mean K_r "
        f"{cl.mean_robot_stiffness:.0f} N/m, and scores {cl.mean_reward:.4f} (oracle {o.mean_reward:.4f}; "
        f"the probe's own cost included)"
        + (
            ": with working identification the law does what eq. 15 asks, so Table 3 is decided by "
            "eq. 15, not by the estimate."
            if like
            else ": it does not follow the oracle, so the estimate still decides."
        )
    )


def table3_variants_markdown(summary: pd.DataFrame) -> str:
    """Mean reward (power term / error term), per policy (rows) and variant (columns)."""
    rows = []
    for name in dict.fromkeys(summary.policy):
        row = {"policy": name}
        for v, g in summary.groupby("variant", sort=False):
            r = g[g.policy == name].iloc[0]
            d, e = (3, 5) if r.reading == "SI" else (1, 1)
            row[v] = (
                f"{_fmt(float(r.mean_reward), d)} ({_fmt(float(r.mean_reward_power), d)} / "
                f"{_fmt(float(r.mean_reward_error), e)})"
            )
        rows.append(row)
    return markdown_table(pd.DataFrame(rows))


def table3_a2_markdown(ranking: pd.DataFrame) -> str:
    """Per a2: the best policy, the ranks of K = 100, the law and the oracle, K = 100's error
    share (|error term| / |power term|) and whether the ranking changed."""
    rows = []
    for a2, g in ranking.groupby("a2", sort=True):
        g = g.set_index("policy")
        k100 = g.loc["constant K=100"]
        best = ", ".join(g.index[g["rank"] == 1])
        row = {
            "a2 (1/m)": f"{a2:.4g}",
            "best": best,
            "K=100 error / power": f"{abs(k100.mean_reward_error / k100.mean_reward_power):.3g}",
        }
        for name in ("constant K=100", "adaptive", "adaptive (closed_loop)", "oracle (privileged)"):
            row[f"rank: {name}"] = str(int(g.loc[name, "rank"])) if name in g.index else "–"
        row["ranking changed"] = "yes" if g.ranking_changed.any() else ""
        rows.append(row)
    return markdown_table(pd.DataFrame(rows))


def table3_decides_sentence(
    variants: pd.DataFrame,
    paired: pd.DataFrame,
    ranking: pd.DataFrame,
    paper_constant: float,
    eq15: dict[str, float] | None = None,
) -> str:
    """What decides Table 3, every number read from the variants, their paired table and the
    a2 sweep; ``paper_constant`` is the paper's mean reward of constant K = 100 (its Table 3
    row). The closing verdict names only the causes the numbers show."""
    si = variants[variants.variant == "SI, p = 1"].set_index("policy")
    eq15 = eq15 or env_defaults()
    return " ".join(
        [
            _decides_si(si),
            _decides_paired(paired, si),
            _decides_mm(
                variants[variants.reading == "mm"].set_index(["participation", "policy"]),
                eq15,
                paper_constant,
            ),
            _decides_a2(ranking, eq15["a2"]),
            _decides_verdict(si, paired, ranking),
        ]
    )


def _power_orders(si: pd.DataFrame) -> bool:
    """Whether the order of the policies by mean reward is their order by the person's power."""
    return list(si.mean_reward.sort_values(ascending=False).index) == list(
        si.human_power.sort_values(ascending=False).index
    )


def _decides_verdict(si: pd.DataFrame, paired: pd.DataFrame, ranking: pd.DataFrame) -> str:
    """The closing sentence: power decides if it orders the policies, the reading of eq. 8 if
    a2 reorders them, and identification does not if the law on the closed-loop estimator
    stands against constant K = 100 where the law on FFRLS does."""
    causes = []
    if _power_orders(si):
        causes.append("the person's power under the stiffness each policy commands")
    if bool(ranking.ranking_changed.astype(bool).any()):
        causes.append("the reading of eq. 8 that sets how much tracking counts")
    q = paired[(paired.variant == "SI, p = 1") & (paired.metric == "mean_reward")]
    q = q[q.baseline == "constant K=100"].set_index("policy")
    ident = None
    if {"adaptive", "adaptive (closed_loop)"} <= set(q.index):
        a, cl = q.loc["adaptive"], q.loc["adaptive (closed_loop)"]
        ident = row_reading(a) != row_reading(cl)
    text = "So Table 3 is decided by " + ", and by ".join(causes) if causes else "So Table 3's order"
    if ident is None:
        return text + "."
    if not causes:
        return text + (" changes" if ident else " does not change") + " with working identification."
    return text + (
        ", and working identification changes the law's standing against constant K = 100."
        if ident
        else ", not by the identification: with working identification the law stands where it stood "
        "against constant K = 100."
    )


def _decides_si(si: pd.DataFrame) -> str:
    share = (si.mean_reward_error / si.mean_reward_power).abs()
    same = _power_orders(si)
    consts = si[si.index.str.startswith("constant K=")].copy()
    consts["k"] = [float(n.split("=")[1]) for n in consts.index]
    consts = consts.sort_values("k")
    rising = bool(np.all(np.diff(consts.mean_reward.to_numpy()) > 0))
    grid = ", ".join(f"K = {r.k:g}: {r.mean_reward:.3f}" for r in consts.itertuples())
    return (
        f"In SI units (the paper's protocol, p = 1) the error term is {share.min():.2%} to "
        f"{share.max():.2%} of the power term (K = 100: {share['constant K=100']:.2%}), and the order by "
        "mean reward "
        + (
            "is the order by the person's mean power F.V: eq. 8 ranks the policies by the person's "
            "power alone."
            if same
            else "is not the order by the person's mean power F.V."
        )
        + " Over the constant grid the reward "
        + ("rises monotonically with K" if rising else "does not rise monotonically with K")
        + f" ({grid}), so the best constant is K = {consts.mean_reward.idxmax().split('=')[1]} N/m, "
        f"while eq. 15 (the oracle) sits at K_min {si.loc['oracle (privileged)', 'at_k_min']:.0%} of "
        "the time."
    )  # fmt: skip


def _overlap(a: Any, b: Any) -> bool:
    """Whether two rows' unpaired 95 % intervals of the mean reward overlap."""
    return bool(
        a.mean_reward_ci_low <= b.mean_reward_ci_high and b.mean_reward_ci_low <= a.mean_reward_ci_high
    )


def _decides_paired(paired: pd.DataFrame, si: pd.DataFrame) -> str:
    one, low = _law_vs_constant(paired, "SI, p = 1"), _law_vs_constant(paired, "SI, p = 0.8")
    s1, s08 = row_reading(one), row_reading(low)
    text = (
        f"Paired over the same {int(one.n)} people, the law minus constant K = 100 is {paired_said(one)} at "
        f"p = 1 and {paired_said(low)} at p = 0.8"
    )
    clauses = []
    if {s1, s08} == {"ahead", "behind"}:
        clauses.append("which of the two wins depends on the person's participation")
    if s1 in ("ahead", "behind") and _overlap(si.loc["adaptive"], si.loc["constant K=100"]):
        clauses.append("at p = 1 their overlapping unpaired intervals hide a consistent difference")
    return text + (": " + ", and ".join(clauses) if clauses else "") + "."


def _decides_mm(mm: pd.DataFrame, eq15: dict[str, float], paper_constant: float) -> str:
    o1, o08 = mm.loc[(1.0, "oracle (privileged)")], mm.loc[(0.8, "oracle (privileged)")]
    k100 = mm.loc[(1.0, "constant K=100")]
    scale = mm.loc[1.0].mean_reward.abs() / paper_constant
    fig12 = o08.mean_robot_stiffness > o1.mean_robot_stiffness
    leaves = min(o1.at_k_min, o08.at_k_min) < AT_K_MIN
    return (
        "Read in millimetres (eq. 8 and eq. 15 with lengths in mm), eq. 15's threshold for K_min moves "
        f"from {eq15['threshold']:.2f} to {eq15['threshold_mm']:.0f} N/m and the oracle "
        + ("leaves K_min part of the time" if leaves else "still sits at K_min")
        + f" (at K_min {o1.at_k_min:.0%} of the time at p = 1 and {o08.at_k_min:.0%} at p = 0.8): mean K_r "
        f"{o1.mean_robot_stiffness:.0f} N/m at p = 1 and {o08.mean_robot_stiffness:.0f} N/m at p = 0.8 ("
        + (
            "lower participation gets the stiffer robot, Fig. 12's direction"
            if fig12
            else "not Fig. 12's direction"
        )
        + f"); the reward scale becomes {scale.min():.0f} to {scale.max():.0f} times the paper's "
        f"{paper_constant:g} at p = 1 (constant K = 100: power term {k100.mean_reward_power:.1f}, error term "
        f"{k100.mean_reward_error:.1f}, sum {k100.mean_reward:.1f})."
    )


def _decides_a2(ranking: pd.DataFrame, a2_paper: float) -> str:
    a2s = sorted(set(ranking.a2))
    changes = sorted(set(ranking[ranking.ranking_changed].a2))
    spans = [f"{a2s[a2s.index(a) - 1]:.4g} and {a:.4g}" for a in changes]
    best = ranking[ranking["rank"] == 1].groupby("a2").policy.apply(lambda s: " = ".join(s))
    runs: list[list[Any]] = []  # consecutive a2 values with the same best policy
    for a, b in best.items():
        if runs and runs[-1][0] == b:
            runs[-1][2] = a
        else:
            runs.append([b, a, a])
    where = "; ".join(f"{b} for a2 = {lo:.4g}" + (f" to {hi:.4g}" if hi != lo else "") for b, lo, hi in runs)
    if (
        STOPS in ranking
        and (stopped := ranking[(ranking["rank"] == 1) & (ranking[STOPS].fillna(0) > 0)]).size
    ):
        where += (
            " ("
            + ", ".join(
                f"at a2 = {r.a2:.4g} {r.policy} stopped by the safety monitor in {int(r[STOPS])} of "
                f"{int(r.n_seeds)} episodes"
                for _, r in stopped.iterrows()
            )
            + ")"
        )
    tried = f"(1/m, {len(a2s)} values from {a2s[0]:g} to {a2s[-1]:g})"
    return (
        f"Raising a2 from the paper's {a2_paper:g} "
        + (
            f"changes the ranking between a2 = {', '.join(spans)} {tried}"
            if spans
            else f"changes no ranking {tried}"
        )
        + f"; the best policy is {where}."
    )


#: DESIGN.md section 2: eq. 15 in SI units exceeds 10 N/m "only for K_h below about 1.4-5 N/m".
DESIGN_K_MIN_BAND = (1.4, 5.0)


def kmin_facts(table3: pd.DataFrame, sens: pd.DataFrame, eq15: dict[str, float]) -> dict[str, Any]:
    """What decides DESIGN.md section 2's prediction (:func:`kmin_sentence`): the oracle's time
    at K_min in Table 3 (``table3``), the sensitivity cells above and below eq. 15's closed-form
    threshold and how many of each sit at K_min, and whether the prediction ``holds``."""
    t = eq15["threshold"]
    cells = (
        sens[sens.policy == "oracle (privileged)"]
        .groupby(["behaviour", "human_stiffness"])
        .at_k_min.mean()
        .reset_index()
    )
    above, below = cells[cells.human_stiffness > t], cells[cells.human_stiffness < t]
    n_above, n_below = int((above.at_k_min >= AT_K_MIN).sum()), int((below.at_k_min >= AT_K_MIN).sum())
    sim = table3[table3.source == "simulation"].set_index("policy")
    o3 = float(sim.loc["oracle (privileged)", "at_k_min"])
    lo, hi = DESIGN_K_MIN_BAND
    holds = lo <= t <= hi and o3 >= AT_K_MIN and n_above == len(above) and n_below == 0
    return {
        "threshold": t, "oracle_table3": o3, "above": len(above), "at_k_min_above": n_above,
        "below": len(below), "at_k_min_below": n_below, "holds": holds,
    }  # fmt: skip


def kmin_sentence(table3: pd.DataFrame, sens: pd.DataFrame, eq15: dict[str, float]) -> str:
    """DESIGN.md section 2's prediction (eq. 15 in SI units asks for K_min above a few N/m)
    against the oracle's time at K_min in Table 3 and in every sensitivity cell: "confirmed"
    only when the closed-form threshold lies in DESIGN's band, the oracle sits at K_min in
    Table 3 and in every cell above the threshold, and in none below it."""
    f = kmin_facts(table3, sens, eq15)
    lo, hi = DESIGN_K_MIN_BAND
    return (
        f"DESIGN.md section 2 predicts that eq. 15 in SI units asks for K_min for any K_h above a few N/m "
        f"(about {lo:g}-{hi:g} N/m). With a1 = {eq15['a1']:g}, a2 = {eq15['a2']:g}, "
        f"B_r = {eq15['b_r']:g} N s/m and B_h = {eq15['ratio']:g} K_h it exceeds "
        f"K_min = {eq15['k_min']:g} N/m only for K_h < {f['threshold']:.2f} N/m (closed form). The oracle, "
        f"fed the true impedance, sits at K_min {f['oracle_table3']:.0%} of the time in Table 3, "
        f"in {f['at_k_min_above']} of {f['above']} sensitivity cells with K_h above the threshold and in "
        f"{f['at_k_min_below']} of {f['below']} below it: "
        + ("confirmed." if f["holds"] else "not confirmed.")
    )
