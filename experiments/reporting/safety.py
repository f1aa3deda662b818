"""The safety monitor's limits and the probe's safety, in words computed from the code and
``results/`` (docs/environment/safety.md, docs/identification.md)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from controllers.safety import SOURCES, SafetyLimits
from experiments.paper.probe_safety import BEFORE, GATED, NONE, probe_costs
from experiments.reporting.markdown import markdown_table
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
        f"{COST_GOAL:.0%}. It buys less accuracy: the median error of K_hat over t >= 3 s is "
        f"{gated.k_err_median:.1%} (before: {before.k_err_median:.1%}), of B_hat {gated.b_err_median:.1%} "
        f"(before: {before.b_err_median:.1%})."
    )


def fuzz_reading(results: Path) -> str:
    """The fuzz grid's verdicts (``safety_fuzz_summary.csv``, ``safety_fuzz_probe_pairs.csv``,
    ``safety_fuzz.csv`` of :mod:`experiments.evaluation.safety`)."""
    totals = pd.read_csv(results / "safety_fuzz_summary.csv")
    pairs = pd.read_csv(results / "safety_fuzz_probe_pairs.csv")
    table = pd.read_csv(results / "safety_fuzz.csv")
    total = totals[totals.policy == "all"].iloc[0]
    n = int(total.episodes)
    agree = (
        "flags exactly the episodes that cross a limit"
        if int(total.agree) == n
        else (f"disagrees with the independent reading on {n - int(total.agree)} episodes")
    )
    off = table[table.probe == "off"]
    by_probe = int((pairs.cause == "probe").sum()) if len(pairs) else 0
    schedule = len(pairs) - by_probe
    verdict = (
        "none with the probe crosses a limit that the same stiffness schedule without it does not"
        if by_probe == 0
        else f"{by_probe} with the probe cross a limit that the same schedule without it does not"
    )
    pair_text = ""
    if schedule:
        which = sorted({f"{r.policy} on {r.task}" for r in pairs.itertuples() if r.cause == "schedule"})
        pair_text = (
            f" {schedule} probe-on episodes cross a limit that their probe-off twin does not "
            f"({', '.join(which)}), "
            "but their own stiffness schedule replayed without the probe crosses it too: the law fed by "
            "the closed-loop estimate switches K_r where, without the probe's excitation, it has no "
            "estimate and stays at K_max."
        )
    return (
        f"Over {n} episodes ({table.person.nunique()} people × {table.task.nunique()} tasks × "
        f"{table[table.policy.str.startswith('constant:')].policy.nunique()} constant stiffnesses and the "
        f"paper's law × {table.estimator.nunique()} estimators × the probe on and off), read at every "
        f"control step with the monitor off, {int(total.crossed)} cross a limit; the monitor {agree} "
        f"({int(total.agree)} of {n} agree: flagged iff crossed, the same limit at the same step). "
        f"Without a probe, the highest force is {float(off.peak_force.max()):.1f} N and the highest "
        f"speed {float(off.peak_speed.max()):.3f} m/s; {verdict}.{pair_text}"
    )


def safety_blocks(results: Path) -> dict[str, str]:
    """The generated blocks of the safety pages: the limits (from the code) and, where their
    tables exist, the probe's reading."""
    blocks = {"safety_limits": limits_table()}
    if (results / "probe_safety.csv").exists() and (results / "probe_cost.csv").exists():
        blocks["probe_safety"] = probe_reading(results)
    if (results / "safety_fuzz_summary.csv").exists():
        blocks["safety_fuzz"] = fuzz_reading(results)
    return blocks
