"""The generated blocks (README and docs/) about the score card: every policy on every suite, paired
against the paper's law, and the regret goal of the learned policies.

Read from ``results/scorecard/scorecard.csv``, ``scorecard_paired.csv`` and
``scorecard.meta.json`` (``rehab scorecard``, :mod:`experiments.evaluation.scorecard`);
:func:`scorecard_blocks` returns the blocks (none when the score card is missing). Every
number is read from them, and every verdict word from the sign of a paired interval
(:func:`experiments.stats.reading`: none where the safety monitor stopped an episode of
either side, whose count is said instead) or from the regret ratio against the goal.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pandas as pd

from experiments.evaluation.convergence import GOAL as CONVERGENCE_GOAL
from experiments.evaluation.convergence import TABLE as CONVERGENCE_TABLE
from experiments.evaluation.convergence import convergence_sentence, per_suite
from experiments.evaluation.optimum import GOAL
from experiments.evaluation.scorecard import BASELINES, BEST_CONSTANT, OPTIMUM, REFERENCE, split_suite
from experiments.io import read_meta
from experiments.stats import interval, row_count, row_reading, row_stopped_said

#: How the README names the score card's policies (others keep their registry name).
LABELS = {
    "constant:100": "constant K=100",
    "constant:10": "constant K_min = 10",
    "constant:400": "constant K_max = 400",
    "best_constant": "best constant (privileged)",
    "identify_commit": "identify-then-commit",
    "adaptive": "adaptive (paper)",
    "oracle": "oracle (eq. 15 fed the truth; privileged)",
    "model:agents/models/sac": "SAC",
    "model:agents/models/ppo": "PPO",
    "model:agents/models/sac_passive": "SAC (trained with filter)",
    "model:agents/models/sac_v1": "SAC v1",
    "model:agents/models/ppo_v1": "PPO v1",
    "optimum": "optimum (privileged)",
}
#: The learned policies the reading speaks about.
LEARNED = ("model:agents/models/sac", "model:agents/models/ppo", "model:agents/models/sac_passive",
           "model:agents/models/sac_v1", "model:agents/models/ppo_v1")  # fmt: skip
SIDE_WORDS = {"ahead": "ahead of", "behind": "behind", "undecided": "not distinguishable from"}


def reading(d: Any) -> str:
    """The reading of a paired row (:func:`experiments.stats.row_reading`: its side of zero, or
    ``"stopped"`` where the safety monitor stopped an episode of either side), or ``"few"``
    when it has no interval (fewer than two episodes) and no stop."""
    word = row_reading(d)
    if word != "stopped" and not (math.isfinite(d.ci_low) and math.isfinite(d.ci_high)):
        return "few"
    return word


def verdict_words(d: Any, baseline: str = "the law") -> str:
    """A paired row's verdict against ``baseline``: ``"ahead of the law"``, ``"behind the law"``,
    ``"not distinguishable from the law"``, ``"too few episodes"``, or in how many episodes the
    safety monitor stopped either side (:func:`experiments.stats.row_stopped_said`)."""
    word = reading(d)
    if word == "stopped":
        return row_stopped_said(d, "", baseline)
    return "too few episodes" if word == "few" else f"{SIDE_WORDS[word]} {baseline}"


def label(name: str) -> str:
    return LABELS.get(name, name)


def _row(table: pd.DataFrame, **where: Any) -> Any:
    hit = table
    for k, v in where.items():
        hit = hit[hit[k] == v]
    return hit.iloc[0] if len(hit) else None


def _reward_diff(paired: pd.DataFrame, suite: str, name: str, law: str) -> Any:
    return _row(paired, suite=suite, policy=name, baseline=law, metric="mean_reward")


def scorecard_markdown(summary: pd.DataFrame, paired: pd.DataFrame, law: str) -> str:
    """Suite x policy: the reward (mean [95 % CI]), the paired difference to the law with
    its wins, the verdict, the regret and its ratio to the law's regret."""
    head = ["suite", "policy", "reward [95 % CI]", "− law, paired [95 % CI]", "ahead for", "verdict",
            "regret [95 % CI]", "regret / law's [95 % CI]"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for suite in dict.fromkeys(summary.suite):
        for name in dict.fromkeys(summary[summary.suite == suite].policy):
            r = _row(summary, suite=suite, policy=name, metric="mean_reward")
            d = _reward_diff(paired, suite, name, law)
            g = _row(summary, suite=suite, policy=name, metric="regret")
            q = _row(summary, suite=suite, policy=name, metric="regret_ratio")
            cells = [suite, label(name), interval(r["mean"], r.ci_low, r.ci_high)]
            if name == law:
                cells += ["(the law)", "", ""]
            elif d is None:
                cells += ["–", "–", "–"]
            else:
                diff = interval(d.mean_diff, d.ci_low, d.ci_high, sign=True)
                cells += [diff, f"{int(d.wins)} of {int(d.n)}", verdict_words(d)]
            cells.append("–" if g is None else interval(g["mean"], g.ci_low, g.ci_high))
            cells.append("–" if q is None else interval(q["mean"], q.ci_low, q.ci_high, digits=2))
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _goal(summary: pd.DataFrame, suite: str, name: str) -> bool | None:
    """Whether ``name``'s mean regret is within GOAL of the law's on ``suite`` (None: no ratio,
    or the safety monitor stopped some of its episodes there: their regret carries the stop
    penalty, so no goal verdict)."""
    q = _row(summary, suite=suite, policy=name, metric="regret_ratio")
    if q is None or not math.isfinite(q["mean"]) or row_count(q, "safety_stops") > 0:
        return None
    return bool(q["mean"] <= GOAL)


def _listing(items: list[str]) -> str:
    if not items:
        return "no suite"
    return items[0] if len(items) == 1 else ", ".join(items[:-1]) + " and " + items[-1]


def policy_reading(summary: pd.DataFrame, paired: pd.DataFrame, name: str, law: str) -> str | None:
    """Where ``name`` is ahead of the law (paired CI above 0), behind it, undecided; where
    the regret goal is met; None when the score card does not have it."""
    suites = [s for s in dict.fromkeys(summary.suite) if _reward_diff(paired, s, name, law) is not None]
    if not suites:
        return None
    by_side: dict[str, list[str]] = {"ahead": [], "behind": [], "undecided": [], "few": [], "stopped": []}
    for s in suites:
        d = _reward_diff(paired, s, name, law)
        why = row_stopped_said(d, "", "the law") if reading(d) == "stopped" else ""
        by_side[reading(d)].append(f"{s} ({why or interval(d.mean_diff, d.ci_low, d.ci_high, sign=True)})")
    parts = [
        f"{label(name)} is ahead of the paper's law (paired 95 % CI above 0) on {_listing(by_side['ahead'])}"
    ]
    if by_side["behind"]:
        parts.append(f"behind it on {_listing(by_side['behind'])}")
    if by_side["undecided"]:
        parts.append(f"not distinguishable from it on {_listing(by_side['undecided'])}")
    if by_side["few"]:
        parts.append(f"too few episodes for an interval on {_listing(by_side['few'])}")
    if by_side["stopped"]:
        parts.append(f"no verdict on {_listing(by_side['stopped'])}")
    goals = {s: _goal(summary, s, name) for s in suites}
    met = [s for s, ok in goals.items() if ok]
    missed = [s for s, ok in goals.items() if ok is False]
    if met or missed:
        parts.append(f"its regret is within {100 * GOAL:.0f} % of the law's on {_listing(met)}"
                     + (f" and not on {_listing(missed)}" if missed else ""))  # fmt: skip
    return "; ".join(parts) + "."


def testset_reading(summary: pd.DataFrame, paired: pd.DataFrame, law: str) -> str | None:
    """The final claim, on the test suite (people nobody looked at while tuning)."""
    if "test" not in set(summary.suite):
        return None
    parts = []
    for name in [n for n in LEARNED if n in set(summary.policy)]:
        d = _reward_diff(paired, "test", name, law)
        q = _row(summary, suite="test", policy=name, metric="regret_ratio")
        if d is None or reading(d) == "few":
            continue
        diff = interval(d.mean_diff, d.ci_low, d.ci_high, sign=True)
        if reading(d) == "stopped":
            parts.append(f"{label(name)} is not compared with the law: {row_stopped_said(d, '', 'the law')} "
                         f"({diff})")  # fmt: skip
            continue
        text = (f"{label(name)} is {SIDE_WORDS[reading(d)]} the law "
                f"({diff}, ahead for {int(d.wins)} of {int(d.n)})")  # fmt: skip
        if q is not None and math.isfinite(q["mean"]):
            ok = q["mean"] <= GOAL
            text += (f" and its regret is {100 * q['mean']:.0f} % of the law's, "
                     f"{'within' if ok else 'beyond'} the {100 * GOAL:.0f} % goal")  # fmt: skip
        parts.append(text)
    if not parts:
        return None
    return (
        "On the test suite (people nobody looked at while tuning: the final claim), " + "; ".join(parts) + "."
    )


def cost_reading(meta: dict[str, Any]) -> str | None:
    """The planner's settings and cost, from scorecard.meta.json."""
    text = meta.get("config", {}).get("planner_text")
    return str(text) if text else None


def scorecard_blocks(results: Path) -> dict[str, str]:
    """``scorecard`` (the table) and ``scorecard_reading`` (generated sentences), from
    ``results/scorecard/``; empty when the score card has not been run."""
    base = results / "scorecard"
    if not (base / "scorecard.csv").exists() or not (base / "scorecard_paired.csv").exists():
        return {}
    summary, paired = pd.read_csv(base / "scorecard.csv"), pd.read_csv(base / "scorecard_paired.csv")
    meta = read_meta(base / "scorecard.csv")
    law = meta.get("config", {}).get("reference", "adaptive")
    sentences = [policy_reading(summary, paired, n, law) for n in LEARNED]
    sentences += [testset_reading(summary, paired, law), cost_reading(meta)]
    return {
        "scorecard": scorecard_markdown(summary, paired, law),
        "scorecard_reading": " ".join(s for s in sentences if s),
        "adaptation_table": adaptation_markdown(summary, paired),
        "adaptation_reading": adaptation_reading(summary, paired) or "No optimum on the card: no reading.",
        "optimum_convergence": convergence_reading(base),
        "optimum_convergence_table": convergence_markdown(base),
        "v1_goals": v1_goal_reading(summary, paired) or "The card has no v1 policy: no reading.",
    }


def convergence_markdown(base: Path) -> str:
    """Per suite of ``base/optimum_convergence.csv``: the episodes checked, the largest and
    median change at twice the budget as a % of the law's regret, and the goal's verdict."""
    path = base / CONVERGENCE_TABLE
    if not path.exists():
        return "The optimum's convergence has not been checked (`rehab convergence`)."
    table = pd.read_csv(path)
    rows = [
        "| suite | episodes | largest change (% of the law's regret) | median "
        f"| under {100 * CONVERGENCE_GOAL:g} % |",
        "|---|---|---|---|---|",
    ]
    medians = table.groupby("suite", sort=False).change_to_law_regret.median()
    for r in per_suite(table).itertuples():
        rows.append(f"| {r.suite} | {r.episodes} | {100 * r.largest:.2g} | {100 * medians[r.suite]:.2g} | "
                    f"{'yes' if r.met else 'no'} |")  # fmt: skip
    return "\n".join(rows)


def convergence_reading(base: Path) -> str:
    """``rehab convergence``'s reading of ``base/optimum_convergence.csv`` (the optimum at twice
    the card's planner budget, against the law's regret), or what is missing."""
    path = base / CONVERGENCE_TABLE
    if not path.exists():
        return "The optimum's convergence has not been checked (`rehab convergence`)."
    return convergence_sentence(pd.read_csv(path))


# ------------------------------------------------------------------ what adapting can pay (issue 24 item 9)
#: The non-privileged rows a learned policy is measured against (they know neither the
#: person nor the noise): the score card's baselines and the paper's law.
NON_PRIVILEGED = (*BASELINES, REFERENCE)


def nearest_baseline(summary: pd.DataFrame, suite: str) -> str | None:
    """The non-privileged row (:data:`NON_PRIVILEGED`) with the smallest mean regret on
    ``suite`` (None without the optimum)."""
    regrets = {n: _row(summary, suite=suite, policy=n, metric="regret") for n in NON_PRIVILEGED}
    found = {n: float(r["mean"]) for n, r in regrets.items() if r is not None and math.isfinite(r["mean"])}
    return min(found, key=lambda n: found[n]) if found else None


def adaptation_rows(summary: pd.DataFrame, paired: pd.DataFrame) -> list[dict[str, Any]]:
    """Per suite: what adapting within an episode can pay (the optimum minus the per-person
    best constant, paired per person), the nearest non-privileged baseline and its regret,
    and each learned policy minus that baseline, paired per person."""
    rows = []
    for suite in dict.fromkeys(summary.suite):
        pay = _row(paired, suite=suite, policy=BEST_CONSTANT, baseline=OPTIMUM, metric="mean_reward")
        near = nearest_baseline(summary, suite)
        if pay is None or near is None:
            continue
        regret = _row(summary, suite=suite, policy=near, metric="regret")
        row: dict[str, Any] = {"suite": suite, "reward": split_suite(suite)[1], "pay": pay, "nearest": near,
                               "nearest_regret": regret}  # fmt: skip
        for name in LEARNED:
            row[name] = _row(paired, suite=suite, policy=name, baseline=near, metric="mean_reward")
        rows.append(row)
    return rows


def adaptation_markdown(summary: pd.DataFrame, paired: pd.DataFrame) -> str:
    """The table of :func:`adaptation_rows`."""
    rows = adaptation_rows(summary, paired)
    learned = [n for n in LEARNED if any(r[n] is not None for r in rows)]
    head = ["suite", "reward", "optimum − best constant (what adapting can pay)", "nearest non-privileged",
            "its regret", *[f"{label(n)} − it, paired" for n in learned]]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        p, g = r["pay"], r["nearest_regret"]
        cells = [r["suite"], r["reward"], interval(-p.mean_diff, -p.ci_high, -p.ci_low, sign=True),
                 label(r["nearest"]), interval(g["mean"], g.ci_low, g.ci_high)]  # fmt: skip
        for n in learned:
            d = r[n]
            cells.append("–" if d is None else f"{interval(d.mean_diff, d.ci_low, d.ci_high, sign=True)} "
                                               f"({verdict_words(d, 'it')})")  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def adaptation_reading(summary: pd.DataFrame, paired: pd.DataFrame) -> str | None:
    """Per reward, in words: how much adaptive stiffness can pay (the optimum over the
    per-person best constant), which non-privileged baseline comes nearest the optimum, and
    whether the learned policies get the rest (ahead of that baseline, paired per person)."""
    rows = adaptation_rows(summary, paired)
    if not rows:
        return None
    parts = []
    for reward in dict.fromkeys(r["reward"] for r in rows):
        mine = [r for r in rows if r["reward"] == reward]
        pays = [-r["pay"].mean_diff for r in mine]
        pays_side = [reading(r["pay"]) for r in mine]  # best constant - optimum: "behind" = pays
        paying = [r["suite"] for r, w in zip(mine, pays_side, strict=True) if w == "behind"]
        nearest: dict[str, int] = {}
        for r in mine:
            nearest[r["nearest"]] = nearest.get(r["nearest"], 0) + 1
        top = max(nearest, key=lambda n: nearest[n])
        name = "eq. 8" if reward == "eq8" else "the assist-as-needed cost"
        text = (f"Under {name}, the optimum (which also knows the noise: an upper bound of what adapting "
                f"K_r within an episode can pay) is {min(pays):+.4f} to {max(pays):+.4f} per step above the "
                f"per-person best constant, by suite; the paired interval over the people excludes 0 on "
                f"{len(paying)} of {len(mine)} suites"
                + (f" ({_listing(paying)})" if paying else "")
                + f"; the non-privileged baseline nearest the optimum is {label(top)} on {nearest[top]} of "
                f"{len(mine)} suites")  # fmt: skip
        for n in LEARNED:
            ds = [r[n] for r in mine if r[n] is not None]
            if not ds:
                continue
            words = ("ahead", "behind", "undecided", "stopped", "few")
            count = {w: sum(reading(d) == w for d in ds) for w in words}
            text += (f"; {label(n)} is ahead of it on {count['ahead']}, behind on {count['behind']} and not "
                     f"distinguishable on {count['undecided']} of {len(ds)}")  # fmt: skip
            if count["stopped"]:
                text += f" (no verdict on {count['stopped']}: safety stops)"
            if count["few"]:
                text += f" (too few people for an interval on {count['few']})"
        parts.append(text + ".")
    return " ".join(parts)


# ------------------------------------------------------------------ issue 24's goals for the v1 policies
V1_LEARNED = ("model:agents/models/sac_v1", "model:agents/models/ppo_v1")


def v1_goal_reading(summary: pd.DataFrame, paired: pd.DataFrame) -> str | None:
    """Issue 24's goals for the v1 policies on every suite of the card, under both rewards:
    the regret within :data:`GOAL` of the law's, and no worse than identify-then-commit paired
    per person; where a goal is missed, the measured reason given is the policy's mean K_r
    against the best constant's there (what it would have had to find)."""
    names = [n for n in V1_LEARNED if n in set(summary.policy)]
    if not names:
        return None
    suites = list(dict.fromkeys(summary.suite))
    parts, met = [], True
    for name in names:
        ratio_ok, worse, missed = [], [], []
        for s in suites:
            ok = _goal(summary, s, name)
            if ok:
                ratio_ok.append(s)
            elif ok is False:
                mine = _row(summary, suite=s, policy=name, metric="mean_robot_stiffness")
                best = _row(summary, suite=s, policy=BEST_CONSTANT, metric="mean_robot_stiffness")
                why = (
                    ""
                    if mine is None or best is None
                    else (f" (mean K_r {mine['mean']:.0f} N/m, the best constant's {best['mean']:.0f})")
                )
                missed.append(s + why)
            d = _row(paired, suite=s, policy=name, baseline="identify_commit", metric="mean_reward")
            if d is not None and reading(d) == "behind":
                worse.append(s)
        text = (f"{label(name)}: regret within {100 * GOAL:.0f} % of the law's on {len(ratio_ok)} of "
                f"{len(suites)} suites; behind identify-then-commit (paired per person) on {len(worse)}"
                + (f" ({_listing(worse)})" if worse else ""))  # fmt: skip
        if missed:
            text += f"; the regret goal is missed on {_listing(missed)}"
        parts.append(text)
        met = met and not missed and not worse
    verdict = "met on every suite" if met else "not met on every suite"
    return f"Issue 24's goals for the v1 policies are {verdict}. " + "; ".join(parts) + "."
