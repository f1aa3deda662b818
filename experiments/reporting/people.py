"""The generated blocks (README and docs/) about the person who reacts: the sessions, the reactive rows of
the sensitivity map and the gallery's people in the comparison.

Each block is a measurement read from ``results/`` (``sessions_summary.csv``,
``sensitivity_paired.csv``, ``compare_paired.csv``); :func:`people_blocks` is merged into
:func:`experiments.reporting.report.readme_blocks`. Where the paper's ordering (the adaptive law ahead
of constant stiffness) appears is said from the paired intervals, never assumed, and not at all
where the safety monitor stopped an episode of either side (:func:`experiments.stats.reading`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from experiments.stats import READINGS, interval, reading, row_count, row_reading, row_stopped_said

REACTIVE = ("slacker", "fatigues", "learner")


def _counts(p: pd.DataFrame) -> dict[str, int]:
    """How many paired rows fall ahead, behind, undecided and stopped
    (:func:`experiments.stats.row_reading`)."""
    counts = dict.fromkeys(READINGS, 0)
    for r in p.itertuples():
        counts[row_reading(r)] += 1
    return counts


def _stopped_cells(counts: dict[str, int]) -> str:
    """``", and no verdict in k (the safety monitor stopped episodes there)"``; "" for none."""
    k = counts["stopped"]
    return f", and no verdict in {k} (the safety monitor stopped episodes there)" if k else ""


def _cell(r: pd.Series) -> str:
    """A paired row as ``+diff [+ci_low, +ci_high]``, with ``(stopped: ...)`` where the safety
    monitor stopped an episode of either side."""
    cell = interval(float(r["mean_diff"]), float(r["ci_low"]), float(r["ci_high"]), sign=True)
    why = row_stopped_said(r, "policy", "baseline")
    return f"{cell} ({why})" if why else cell


def _law_on(paired: pd.DataFrame) -> pd.DataFrame:
    """The paper's law against constant K = 100 (mean reward) in the sensitivity map."""
    return paired[(paired.policy == "adaptive") & (paired.metric == "mean_reward")]


def _gallery_vs_law(paired: pd.DataFrame) -> pd.DataFrame:
    """Every policy against the paper's law on the gallery's people (mean reward, filter off)."""
    return paired[
        paired.group.str.startswith("gallery:")
        & ~paired.passivity_filter.astype(bool)
        & (paired.metric == "mean_reward")
        & (paired.baseline == "adaptive (paper)")
    ]


def sessions_markdown(summary: pd.DataFrame) -> str:
    """First against last trials of each person's session under each policy; a column of the
    session's trials the safety monitor stopped where any has one."""
    stops = "safety_stops" in summary and bool(summary.safety_stops.fillna(0).any())
    head = (
        "| person | policy | effort, first → last (N) | active work, first → last (J) | "
        "share of the work, first → last | learned command, first → last (N) | reward, first → last |"
        + (" trials stopped by the safety monitor |" if stops else "")
        + "\n|---|---|---|---|---|---|---|"
        + ("---|" if stops else "")
    )
    rows = []
    for r in summary.itertuples():
        rows.append(
            f"| {r.person} | {r.policy} | "
            f"{r.mean_voluntary_effort_first:.2f} → {r.mean_voluntary_effort_last:.2f} | "
            f"{r.person_work_first:.2f} → {r.person_work_last:.2f} | "
            f"{r.person_work_fraction_first:.3f} → {r.person_work_fraction_last:.3f} | "
            f"{r.learned_command_first:.2f} → {r.learned_command_last:.2f} | "
            f"{r.mean_reward_first:.3f} → {r.mean_reward_last:.3f} |"
            + (f" {int(r.safety_stops)} |" if stops else "")
        )
    return "\n".join([head, *rows])


def sessions_sentence(summary: pd.DataFrame) -> str:
    """Whether the classic slacking result appears: effort falls at K_max, not at K_min."""
    s = summary.set_index(["person", "policy"])
    parts = []
    for person in dict.fromkeys(summary.person):
        changes = {
            policy: float(s.loc[(person, policy), "mean_voluntary_effort_change"])
            for policy in dict.fromkeys(summary[summary.person == person].policy)
        }
        words = ", ".join(
            f"{'falls' if c < -0.05 else 'rises' if c > 0.05 else 'stays'} by {abs(c):.2f} N under {p}"
            for p, c in changes.items()
        )
        parts.append(f"the {person} person's effort {words}")
    return "Over the session (mean of the last trials against the first): " + "; ".join(parts) + "."


def sensitivity_reactive_markdown(paired: pd.DataFrame) -> str:
    """The adaptive law against constant K = 100 for the reacting behaviours, per K_h."""
    p = _law_on(paired)
    p = p[p.behaviour.isin(REACTIVE)]
    if p.empty:
        return ""
    stiffness = sorted(p.human_stiffness.unique())
    head = "| behaviour | " + " | ".join(f"K_h = {k:g}" for k in stiffness) + " |\n"
    head += "|---|" + "---|" * len(stiffness)
    rows = []
    for b in REACTIVE:
        g = p[p.behaviour == b].set_index("human_stiffness")
        if g.empty:
            continue
        rows.append(f"| {b} | " + " | ".join(_cell(g.loc[k]) for k in stiffness) + " |")
    return "\n".join([head, *rows])


def sensitivity_reactive_sentence(paired: pd.DataFrame) -> str:
    p = _law_on(paired)
    p = p[p.behaviour.isin(REACTIVE)]
    if p.empty:
        return ""
    counts = _counts(p)
    return (
        f"Over the {len(p)} cells of the reacting behaviours the paper's law is ahead of constant "
        f"K = 100 (paired 95 % CI above zero) in {counts['ahead']}, behind in {counts['behind']} and "
        f"undecided in {counts['undecided']}{_stopped_cells(counts)}."
    )


def gallery_markdown(paired: pd.DataFrame) -> str:
    """Per gallery person (3 noise seeds, filter off): the law against constant K = 100 and
    the learned policies against the law, paired."""
    p = _gallery_vs_law(paired)
    if p.empty:
        return ""
    policies = [
        x
        for x in ("constant K=100", "constant K=10", "oracle (privileged)", "SAC", "PPO")
        if x in set(p.policy)
    ]
    head = "| person | " + " | ".join(f"{x} − law" for x in policies) + " |\n|---|" + "---|" * len(policies)
    rows = []
    for group in dict.fromkeys(p.group):
        g = p[p.group == group].set_index("policy")
        cells = [_cell(g.loc[x]) if x in g.index else "–" for x in policies]
        rows.append(f"| {group.split(':', 1)[1]} | " + " | ".join(cells) + " |")
    return "\n".join([head, *rows])


def gallery_sentence(paired: pd.DataFrame) -> str:
    """Where the paper's ordering (law ahead of constant K = 100) appears among the gallery."""
    p = _gallery_vs_law(paired)
    p = p[p.policy == "constant K=100"]
    if p.empty:
        return ""
    by: dict[str, list[str]] = {k: [] for k in READINGS}
    for r in p.itertuples():  # constant - law: the law is ahead when this is below zero
        word = reading(-r.ci_high, -r.ci_low, row_count(r, "baseline_stops"), row_count(r, "stops"))
        by[word].append(r.group.split(":", 1)[1])
    seeds = "/".join(str(n) for n in sorted(set(p.n.astype(int))))
    return (
        f"The paper's ordering (its law ahead of constant K = 100, paired over {seeds} noise seeds) "
        "holds for "
        + (", ".join(by["ahead"]) or "none")
        + "; the law is behind for "
        + (", ".join(by["behind"]) or "none")
        + "; undecided for "
        + (", ".join(by["undecided"]) or "none")
        + (
            f"; no verdict for {', '.join(by['stopped'])} (the safety monitor stopped episodes)"
            if by["stopped"]
            else ""
        )
        + "."
    )


def sensitivity_counts_sentence(paired: pd.DataFrame) -> str:
    """How many cells of the map the law wins, loses and leaves undecided against K = 100."""
    p = _law_on(paired)
    counts = _counts(p)
    behaviours = len(set(p.behaviour))
    return (
        f"Over the {len(p)} cells ({behaviours} behaviours) the adaptive law is ahead of constant K = 100 "
        f"with a paired 95 % CI above zero in {counts['ahead']}, behind in {counts['behind']} and "
        f"undecided in {counts['undecided']}{_stopped_cells(counts)}."
    )


def people_blocks(results: Path) -> dict[str, str]:
    """The blocks whose inputs exist: sessions, sessions_reading, sensitivity_reactive(_reading),
    gallery_compare(_reading)."""
    out: dict[str, str] = {}
    if (results / "sessions_summary.csv").exists():
        summary = pd.read_csv(results / "sessions_summary.csv")
        out["sessions"] = sessions_markdown(summary)
        out["sessions_reading"] = sessions_sentence(summary)
    if (results / "sensitivity_paired.csv").exists():
        paired = pd.read_csv(results / "sensitivity_paired.csv")
        out["sensitivity_counts"] = sensitivity_counts_sentence(paired)
        if text := sensitivity_reactive_markdown(paired):
            out["sensitivity_reactive"] = text
            out["sensitivity_reactive_reading"] = sensitivity_reactive_sentence(paired)
    sweep = results / "sweeps" / "participation"
    if (sweep / "summary_paired.csv").exists():
        out["sweep_reading"] = sweep_sentence(
            pd.read_csv(sweep / "summary.csv"), pd.read_csv(sweep / "summary_paired.csv")
        )
    if (results / "compare_paired.csv").exists():
        paired = pd.read_csv(results / "compare_paired.csv")
        if text := gallery_markdown(paired):
            out["gallery_compare"] = text
            out["gallery_compare_reading"] = gallery_sentence(paired)
    return out


def _stops_note(r: Any) -> str:
    """``", stopped by the safety monitor in k of n seeds"`` for a summary row with stops; ""."""
    k = int(row_count(r, "safety_stops"))
    return f", stopped by the safety monitor in {k} of {int(r.n_seeds)} seeds" if k else ""


#: The participation sweep's word for a reading that is not a side of zero.
SWEEP_WORDS = {"stopped": "not compared (the safety monitor stopped episodes)"}


def sweep_sentence(summary: pd.DataFrame, paired: pd.DataFrame) -> str:
    """The participation sweep: where each policy is ahead of the sweep's baseline (paired
    over the seeds), and the order of the mean rewards at each end of the sweep."""
    p = paired[paired.metric == "mean_reward"]
    if p.empty:
        return ""
    baseline = str(p.baseline.iloc[0])
    parts = []
    for name in dict.fromkeys(p.policy):
        by: dict[str, list[str]] = {k: [] for k in READINGS}
        for r in p[p.policy == name].itertuples():
            by[row_reading(r)].append(f"{r.participation:g}")
        words = [f"{SWEEP_WORDS.get(k, k)} at p = {', '.join(v)}" for k, v in by.items() if v]
        parts.append(f"{name} is " + "; ".join(words))
    s = summary[summary.metric == "mean_reward"]
    orders = []
    for level in (s.participation.min(), s.participation.max()):
        g = s[s.participation == level].sort_values("mean", ascending=False)
        orders.append(
            f"at p = {level:g}: "
            + " > ".join(f"{r.policy} ({r.mean:.3f}{_stops_note(r)})" for r in g.itertuples())
        )
    return (
        f"Against {baseline}, paired over the seeds: "
        + "; ".join(parts)
        + ". Mean rewards in order, "
        + "; ".join(orders)
        + "."
    )
