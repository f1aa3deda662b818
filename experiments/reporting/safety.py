"""The safety monitor's limits and the probe's safety, in words computed from the code and
``results/`` (docs/environment/safety.md, docs/identification.md)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from controllers.safety import SOURCES, SafetyLimits
from experiments.paper.identification import ROTATED, headline_reading
from experiments.paper.probe_safety import BAND_ONLY, BEFORE, FADE_ONLY, GATED, NONE, RADIUS_ONLY, probe_costs
from experiments.reporting.markdown import markdown_table
from experiments.stats import mean_ci
from rehab_env.plant import RehabPlant

#: The goal of issue 22 item 3: the gated probe costs at most this share of the old one's.
COST_GOAL = 0.25


def limits_table(limits: SafetyLimits | None = None) -> str:
    """The monitor's limits with their defaults (from :class:`SafetyLimits`) and sources."""
    d = limits or SafetyLimits()
    l1, l2 = RehabPlant().link_lengths
    r_lo, r_hi = abs(l1 - l2) + d.workspace_margin, l1 + l2 - d.workspace_margin
    q = d.joint_limits
    bound = {
        "force": f"‖F_h‖ <= {d.max_force:g} N",
        "speed": f"‖V‖ <= {d.max_speed:g} m/s",
        "workspace": f"{r_lo:.2f} m <= ‖x‖ <= {r_hi:.2f} m from the shoulder",
        "joint_1": "none" if q is None else f"{q[0]:g} <= q1 <= {q[1]:g} rad",
        "joint_2": "none" if q is None else f"{q[2]:g} <= q2 <= {q[3]:g} rad",
        "energy": f"tank >= {d.min_energy:g} J, with the passivity filter on",
    }
    rows = [
        {"limit": name, "field": f"`{key}`", "default": bound[name], "source": src}
        for name, key, src in SOURCES
    ]
    return markdown_table(pd.DataFrame(rows))


def probe_reading(results: Path) -> str:
    """What the probe did to the sidestep person before and after the gate, and its cost
    (``probe_safety.csv``, ``probe_cost.csv`` of :mod:`experiments.paper.probe_safety`)."""
    table = pd.read_csv(results / "probe_safety.csv", dtype={"crossed": str})
    table["crossed"] = table.crossed.fillna("")
    side, wide = table[table.offset == 0.03], table[table.offset > 0.03]
    cost = pd.read_csv(results / "probe_cost.csv", dtype={"safety_stop": str})
    costs = probe_costs(cost).set_index("probe")
    n = side.groupby("probe").size()

    def crossed(probe: str) -> int:
        return int((side[side.probe == probe].crossed != "").sum())

    def peak(probe: str, col: str) -> float:
        return float(side[side.probe == probe][col].max())

    def saturated(probe: str) -> float:
        return peak(probe, "shoulder_saturated_after_release")

    before, gated = costs.loc[BEFORE], costs.loc[GATED]
    ratio = gated.median_cost / before.median_cost if before.median_cost < 0 else float("nan")
    met = "meets" if ratio <= COST_GOAL else "misses"
    people = cost.person.nunique()
    worse = gated.k_err_median > before.k_err_median and gated.b_err_median > before.b_err_median
    better = gated.k_err_median < before.k_err_median and gated.b_err_median < before.b_err_median
    parts = [
        (BAND_ONLY, "the lower band, ungated"),
        (RADIUS_ONLY, "the old band with only the plan-radius scaling"),
        (FADE_ONLY, "the old band with only the fade and freeze"),
    ]
    ran = [(key, words) for key, words in parts if key in n.index and key in costs.index]
    ablation = ""
    if ran:
        each = "; ".join(
            f"{words} crosses a limit in {crossed(key)} of {int(n[key])} (shoulder saturated for at most "
            f"{saturated(key):.0%}; cost {costs.loc[key].median_cost:+.3f})"
            for key, words in ran
        )
        ablation = f" Each part of the gate alone, on the same person and seeds: {each}."
    accuracy = (
        "It identifies less accurately"
        if worse
        else "It identifies more accurately"
        if better
        else ("Its accuracy is mixed")
    )
    return (
        f"On the sidestepping person at K_r = 10 N/m ({int(n[BEFORE])} seeds, the monitor off so that "
        f"each episode runs to its end, every control step read), the probe before the fix crossed a "
        f"limit of the monitor in {crossed(BEFORE)} of {int(n[BEFORE])} episodes (peak force up to "
        f"{peak(BEFORE, 'peak_force'):.1f} N, speed up to {peak(BEFORE, 'peak_speed'):.2f} m/s), its "
        f"shoulder motor at the 19 N m limit for up to {saturated(BEFORE):.0%} of the control steps "
        f"after the intent's release; the gated probe crossed one in "
        f"{crossed(GATED)} of {int(n[GATED])} (peak {peak(GATED, 'peak_force'):.1f} N, saturated for at most "
        f"{saturated(GATED):.0%}), and no probe in {crossed(NONE)} of "
        f"{int(n[NONE])} (at most {saturated(NONE):.0%}). "
        f"Without any probe, a person stepping {100 * float(wide.offset.max()):g} cm sideways crosses "
        f"one in {int((wide.crossed != '').sum())} of {len(wide)} (peak force up to "
        f"{float(wide.peak_force.max()):.1f} N). The gated probe "
        f"costs a median {gated.median_cost:+.3f} of eq. 8's mean reward against no probe "
        f"({int(gated.episodes)} episodes: {people} people under K_r = 10, 100 and 400 N/m, paired), "
        f"against {before.median_cost:+.3f} before: {ratio:.0%} of it, which {met} the goal of at most "
        f"{COST_GOAL:.0%}. {accuracy}: the median error of K_hat over t >= 3 s is "
        f"{gated.k_err_median:.1%} (before: {before.k_err_median:.1%}), of B_hat {gated.b_err_median:.1%} "
        f"(before: {before.b_err_median:.1%}).{ablation}"
    )


def fuzz_reading(results: Path) -> str:
    """The fuzz grid's verdicts (``safety_fuzz_summary.csv``, ``safety_fuzz_probe_pairs.csv``,
    ``safety_fuzz.csv`` of :mod:`experiments.evaluation.safety`): the monitor against the
    independent reading, and issue 22's criterion (no probe-on episode crosses a limit its
    probe-less twin does not) with, for each failing pair, whether the same stiffness
    schedule replayed without the probe crosses it too."""
    totals = pd.read_csv(results / "safety_fuzz_summary.csv")
    pairs = pd.read_csv(results / "safety_fuzz_probe_pairs.csv")
    table = pd.read_csv(results / "safety_fuzz.csv")
    total = totals[totals.policy == "all"].iloc[0]
    n = int(total.episodes)
    agree = (
        "flags exactly the episodes that cross a limit"
        if int(total.agree) == n
        else f"disagrees with the independent reading on {n - int(total.agree)} episodes"
    )
    off = table[table.probe == "off"]
    by_probe = int((pairs.cause == "probe").sum()) if len(pairs) else 0
    if pairs.empty:
        criterion = (
            "no episode with the probe crosses a limit that its probe-less twin does not: issue 22's "
            "criterion is met"
        )
    else:
        which = ", ".join(sorted({f"{r.policy} on {r.task}" for r in pairs.itertuples()}))
        replay = (
            "in each, the same stiffness schedule replayed without the probe crosses it too: the "
            "crossing comes from the schedule that the probe's estimate led the policy to, not from "
            "the excitation itself"
            if by_probe == 0
            else f"in {by_probe} of them the same stiffness schedule replayed without the probe stays "
            "inside: the excitation itself did it"
        )
        criterion = (
            f"{len(pairs)} episodes with the probe cross a limit that their probe-less twin does not "
            f"({which}), so issue 22's criterion is not met; {replay}"
        )
    consts = table[table.policy.str.startswith("constant:")].policy.nunique()
    return (
        f"Over {n} episodes ({table.person.nunique()} people × {table.task.nunique()} tasks × "
        f"{consts} constant stiffnesses and the paper's law × {table.estimator.nunique()} estimators × "
        f"the probe on and off), read at every control step with the monitor off, {int(total.crossed)} "
        f"cross a limit; the monitor {agree} ({int(total.agree)} of {n} agree: flagged iff crossed, "
        f"the same limit at the same step). Without a probe, the highest force is "
        f"{float(off.peak_force.max()):.1f} N and the highest speed {float(off.peak_speed.max()):.3f} m/s. "
        f"{criterion[0].upper()}{criterion[1:]}."
    )


LAW_CL, ORACLE = "adaptive:closed_loop", "oracle"


def closed_loop_law_reading(runs: pd.DataFrame, goal: float) -> str:
    """Per score-card suite under eq. 8 (the goal is an eq. 8 reward; the assist-as-needed
    suites, ``<suite>@aan``, are left out), the law fed by the closed-loop estimate against the
    law fed the truth (the oracle), paired per person (each person's episodes averaged first,
    the score card's unit; policy minus oracle, mean reward): whether it comes within ``goal``
    (a reward per step, > 0) of it, issue 22 item 3's goal."""
    parts, within, suites = [], 0, 0
    unit = "person" if "person" in runs else "unit"
    for suite, g in runs.groupby("suite", sort=False):
        if "@" in str(suite):
            continue
        wide = g.pivot_table(index=unit, columns="policy", values="mean_reward", aggfunc="mean")
        if LAW_CL not in wide or ORACLE not in wide:
            continue
        d = (wide[LAW_CL] - wide[ORACLE]).dropna()
        if d.empty:
            continue
        mean, lo, hi = mean_ci(d.to_numpy())
        suites += 1
        ok = mean >= -goal
        within += ok
        parts.append(f"{suite} {mean:+.3f} [{lo:+.3f}, {hi:+.3f}] ({'within' if ok else 'not within'})")
    if not suites:
        return "The score card has no suite with both the closed-loop-fed law and the oracle."
    verdict = "on every suite" if within == suites else f"on {within} of {suites} suites"
    return (
        f"Paired per person on each score-card suite under eq. 8, the law fed the closed-loop estimate "
        f"minus the law fed the truth (the oracle), in mean reward (Student-t 95 % intervals over the "
        f"people): "
        f"{'; '.join(parts)}. Its mean comes within {goal:.3f} (the gated probe's median cost) of "
        f"the truth-fed law {verdict}."
    )


def safety_headline(results: Path) -> str:
    """README's line on safety: the fuzz grid's agreement, issue 22's probe criterion and the
    gated probe's cost."""
    totals = pd.read_csv(results / "safety_fuzz_summary.csv")
    pairs = pd.read_csv(results / "safety_fuzz_probe_pairs.csv")
    total = totals[totals.policy == "all"].iloc[0]
    costs = probe_costs(pd.read_csv(results / "probe_cost.csv", dtype={"safety_stop": str})).set_index(
        "probe"
    )
    ratio = costs.loc[GATED].median_cost / costs.loc[BEFORE].median_cost
    caused = int((pairs.cause == "probe").sum()) if len(pairs) else 0
    probe = (
        "no probe-on episode crosses a limit that its probe-less twin does not"
        if pairs.empty
        else f"{len(pairs)} probe-on episodes cross a limit that their probe-less twin does not (issue 22's "
        f"criterion not met), {len(pairs) - caused} of them also when their own stiffness schedule is "
        "replayed without the probe"
    )
    return (
        f"A safety monitor (force, speed, workspace, joints, energy tank) ends an episode as "
        f"`terminated`; on a fuzzed grid of {int(total.episodes)} episodes it flags "
        f"{int(total.flagged)}, exactly those an independent 100 Hz reading finds crossing a limit "
        f"({int(total.agree)} of {int(total.episodes)} agree). The identification probe is now gated: "
        f"{probe}; it costs {ratio:.0%} of the old probe's cost in reward."
    )


def full_impedance_reading(full: pd.DataFrame) -> str:
    """The full-impedance preset on rotated ellipses at every reading, by matrix norm and by
    worst axis, beside the diagonal preset (the full grid's summary,
    ``closed_loop_identification_full_summary.csv``), and issue 22's goal at the worst seed."""
    rotated = tuple(ROTATED)
    full_m = headline_reading(full, "closed_loop_full", "matrix", goal_b=None, behaviours=rotated)
    full_a = headline_reading(full, "closed_loop_full", "axis", goal_b=None, behaviours=rotated)
    diag = headline_reading(full, "closed_loop", "matrix", goal_b=None, behaviours=rotated)
    worst = "worst seed, median over time"
    (w, n), required = full_m.within(worst), full_m.required
    met = "meets" if w >= required * n else "misses"
    return (
        f"On the rotated ellipses ({len(rotated)} people: {', '.join(rotated)}), K within "
        f"{full_m.goal_k:.0%}: {full_m.sentence().split(' in ', 1)[1]} By worst axis: "
        f"{full_a.sentence().split(' in ', 1)[1]} The diagonal `closed_loop` by matrix norm: "
        f"{diag.sentence().split(' in ', 1)[1]} At the worst seed the full preset has {w} of {n} "
        f"cells within the goal by matrix norm ({w / n:.0%}), which {met} issue 22's "
        f"{required:.0%}."
    )


def safety_blocks(results: Path) -> dict[str, str]:
    """The generated blocks of the safety pages: the limits (from the code) and, where their
    tables exist, the probe's reading."""
    blocks = {"safety_limits": limits_table()}
    if (results / "probe_safety.csv").exists() and (results / "probe_cost.csv").exists():
        blocks["probe_safety"] = probe_reading(results)
    if (results / "safety_fuzz_summary.csv").exists():
        blocks["safety_fuzz"] = fuzz_reading(results)
        if (results / "probe_cost.csv").exists():
            blocks["safety_headline"] = safety_headline(results)
    full = results / "closed_loop_identification_full_summary.csv"
    if full.exists():
        blocks["full_impedance"] = full_impedance_reading(pd.read_csv(full))
    card = results / "scorecard" / "scorecard_runs.csv"
    if card.exists() and (results / "probe_cost.csv").exists():
        costs = probe_costs(pd.read_csv(results / "probe_cost.csv", dtype={"safety_stop": str}))
        cost = float(costs.set_index("probe").loc[GATED].median_cost)
        blocks["closed_loop_law"] = closed_loop_law_reading(pd.read_csv(card), abs(cost))
    return blocks
