"""Where does the adaptive law beat constant K = 100 N/m? A map over the person.

Grid: the person's stiffness K_h (B_h = 0.05 K_h, Selen et al. 2009) times a behaviour
model (DESIGN.md section 3: whether adaptive beats constant depends on it):

    follower   intent on the plan, no effort: eq. (9) of the paper holds exactly
    effort     follower plus a constant 2 N push along the task
    leading    intent 0.5 s ahead of the plan
    lagging    intent 0.5 s behind the plan
    passive    intent at the start posture: the limb resists being moved
    slacker    follower plus a 2 N push that slacks with the robot's assistance
    fatigues   follower plus a 2 N push that tires with use (capacity drains, recovers slowly)
    learner    half the plan's intent, learning a command from its errors: the cell is the
               last trial of a 4-trial session under the policy

For each cell: mean reward of constant K = 100, the adaptive law and the oracle, with
eq. 8's power and error terms beside (``mean_reward_power``, ``mean_reward_error``); how
often the adaptive law and the oracle sit at K_min or K_max. Eq. 15 in SI units puts
the oracle at K_min whenever K_h exceeds ``k_min_threshold`` (closed form below).
``sensitivity_paired.csv``: per cell, the adaptive law and the oracle against constant
K = 100 paired over the cell's seeds (mean difference, 95 % CI, wins, Wilcoxon p; with
three seeds the smallest two-sided Wilcoxon p is 0.25, so only the CI can decide), and each
side's episodes stopped by the safety monitor (``stops``, ``baseline_stops``).
``sensitivity.csv`` has every episode's ``safety_stops`` and ``stop_time``; a stopped
episode's reward includes the stop penalty, and the map marks its cell † (no verdict) instead
of a star.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from agents.registry import make_policy
from experiments.evaluation.episodes import episode_metrics, run_policy_episode
from experiments.io import plt, save_figure, write_table
from experiments.parallel import run_jobs
from experiments.stats import PAIRED_COLUMNS, STOP_COLUMNS, paired_table, row_reading
from rehab_env.env import RehabArmEnv
from rehab_env.human import HumanProfile

HUMAN_STIFFNESS = (1.0, 3.0, 10.0, 30.0, 100.0, 300.0, 1000.0)
BEHAVIOURS: dict[str, dict[str, Any]] = {
    "follower": {},
    "effort": {"effort": 2.0},
    "leading": {"intent_lead": 0.5},
    "lagging": {"intent_lead": -0.5},
    "passive": {"intent_gain": 0.0},
    # the person who reacts (rehab_env.human): effort that slacks when the robot assists,
    # effort that tires with use, and a command learned over a session's trials
    "slacker": {"effort": 2.0, "slacking": {"gain": 0.2, "time_constant": 1.0}},
    "fatigues": {"effort": 2.0, "fatigue": {"rate": 0.5, "recovery": 0.02, "mvc": 4.0}},
    "learner": {"intent_gain": 0.5, "learning": {"retention": 0.95, "gain": 100.0}},
}
#: Behaviours whose cell is the last trial of a session of this many trials under the policy
#: (the person's adaptive state carried over, rehab_env.env.Session): what it learned there.
SESSION_TRIALS = {"learner": 4}
DAMPING_RATIO = 0.05  # B_h = 0.05 K_h


def k_min_threshold(
    power_reward_weight: float,
    error_cost_weight: float,
    robot_damping: float,
    k_min: float,
    damping_ratio: float = DAMPING_RATIO,
    length_scale: float = 1.0,
) -> float:
    """K_h (N/m) above which eq. 15 gives K_r* <= k_min, for B_h = damping_ratio * K_h;
    ``length_scale``: the unit eq. 8 is read in, per metre (1000: mm, about 216 N/m).

    Solves 2 a2^2 s (B_r + c K) / (a1 K) - K = k_min, i.e.
    K^2 + (k_min - 2 a2^2 s c / a1) K - 2 a2^2 s B_r / a1 = 0, for its positive root.
    """
    a1, a2 = power_reward_weight, error_cost_weight  # eq. 8's symbols
    g = 2 * a2**2 * length_scale / a1
    b = k_min - g * damping_ratio
    return (-b + math.sqrt(b * b + 4 * g * robot_damping)) / 2


SEEDS = 3  # noise and identification seeds per cell


#: Table name -> policy name of :mod:`agents.registry`.
POLICIES = {"constant K=100": "constant:100", "adaptive": "adaptive", "oracle (privileged)": "oracle"}


def run_cell(behaviour: str, k_h: float, name: str, seed: int) -> dict:
    """One episode of one cell (builds its own environment: safe in a worker process)."""
    trials = SESSION_TRIALS.get(behaviour, 1)
    env = RehabArmEnv(action_rate=100.0, session=trials if trials > 1 else None)
    person = HumanProfile(stiffness=k_h, damping=DAMPING_RATIO * k_h, **BEHAVIOURS[behaviour]).to_dict()
    policy = make_policy(POLICIES[name], env)
    df = run_policy_episode(env, policy, seed, {"human": person})
    for _ in range(trials - 1):  # the session's next trials: the person carries its state
        df = run_policy_episode(env, policy, None)
    est = df.estimated_stiffness_x.to_numpy()
    return {
        "behaviour": behaviour,
        "human_stiffness": k_h,
        "policy": name,
        "seed": seed,
        **episode_metrics(df, env.k_min, env.k_max),
        "estimate_final": float(est[-1]),
        "estimate_negative": float(np.mean(est < 0)),
    }


def run(out: Path, seed: int = 0, seeds: int = SEEDS, workers: int | None = None) -> pd.DataFrame:
    jobs = [
        (b, k, p, seed + s)
        for b in BEHAVIOURS
        for k in HUMAN_STIFFNESS
        for p in POLICIES
        for s in range(seeds)
    ]
    table = pd.DataFrame(run_jobs(run_cell, jobs, "sensitivity", workers))
    env = RehabArmEnv()
    threshold = k_min_threshold(
        env.power_reward_weight, env.error_cost_weight, env.admittance_damping, env.k_min
    )
    cfg = {"seed": seed, "seeds": seeds, "behaviours": BEHAVIOURS, "k_min_threshold": threshold}
    write_table(table, out / "sensitivity.csv", cfg)
    write_table(paired(table), out / "sensitivity_paired.csv", cfg)
    save_figure(plot(table, threshold), out / "sensitivity_map.png")
    return table


def advantage(table: pd.DataFrame, other: str = "adaptive") -> pd.DataFrame:
    """Mean reward (over seeds) of ``other`` minus constant K = 100, per behaviour and K_h."""
    wide = table.pivot_table(
        index=["behaviour", "human_stiffness"], columns="policy", values="mean_reward", aggfunc="mean"
    )
    return (wide[other] - wide["constant K=100"]).unstack("human_stiffness").loc[list(BEHAVIOURS)]


PAIRED_METRICS = ("mean_reward", "mean_reward_power", "mean_reward_error")


def paired(table: pd.DataFrame) -> pd.DataFrame:
    """Per cell (behaviour, K_h): the adaptive law and the oracle against constant K = 100,
    paired over the cell's seeds, for the reward and each of its terms."""
    return paired_table(
        table, "seed", "policy", PAIRED_METRICS, "constant K=100", by=["behaviour", "human_stiffness"]
    )


def advantage_ci(table: pd.DataFrame, other: str = "adaptive", metric: str = "mean_reward") -> pd.DataFrame:
    """Per cell: the paired difference ``other`` - constant K = 100 over the seeds
    (``advantage``, its 95 % CI ``ci_low``/``ci_high``), with n, wins, losses, ties and the
    Wilcoxon p of :func:`experiments.stats.paired`, and each side's episodes and stops
    (:data:`experiments.stats.STOP_COLUMNS`)."""
    p = paired_table(
        table[table.policy.isin([other, "constant K=100"])],
        "seed",
        "policy",
        metric,
        "constant K=100",
        by=["behaviour", "human_stiffness"],
    )
    cols = ["behaviour", "human_stiffness", "advantage", *[c for c in PAIRED_COLUMNS if c != "mean_diff"],
            *STOP_COLUMNS]  # fmt: skip
    return p.rename(columns={"mean_diff": "advantage"})[cols].reset_index(drop=True)


#: A cell's mark by :func:`experiments.stats.reading` of its paired row.
CELL_MARKS = {"ahead": "*", "behind": "*", "undecided": "", "stopped": "†"}


def plot(table: pd.DataFrame, threshold: float) -> plt.Figure:
    """Left: the paired advantage of the law over constant K = 100 per cell, with the law's
    wins over the seeds and a star where the 95 % CI excludes zero (a dagger instead where the
    safety monitor stopped an episode of either: no verdict); right: time at K_min."""
    adv = advantage(table)
    ci = advantage_ci(table).set_index(["behaviour", "human_stiffness"])
    at_min = (
        table[table.policy == "adaptive"]
        .pivot_table(index="behaviour", columns="human_stiffness", values="at_k_min")
        .loc[list(BEHAVIOURS)]
    )
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    lim = float(np.nanmax(np.abs(adv.to_numpy())))
    for ax, data, title, cmap, vmin, vmax in (
        (
            axes[0],
            adv,
            "mean reward: adaptive - constant K=100 (wins/seeds, * CI excludes 0"
            + (", † a safety stop: no verdict)" if (ci.stops + ci.baseline_stops).any() else ")"),
            "RdBu",
            -lim,
            lim,
        ),
        (axes[1], at_min, "adaptive law: fraction of time at K_min", "viridis", 0, 1),
    ):
        im = ax.imshow(data.to_numpy(), cmap=cmap, vmin=vmin, vmax=vmax, aspect="auto")
        ax.set_xticks(range(data.shape[1]), [f"{k:g}" for k in data.columns])
        ax.set_yticks(range(data.shape[0]), data.index)
        ax.set_xlabel("person's stiffness K_h (N/m)")
        ax.set_title(title, fontsize=9)
        for (i, j), v in np.ndenumerate(data.to_numpy()):
            label = f"{v:.2f}"
            if data is adv:
                c = ci.loc[(data.index[i], data.columns[j])]
                star = CELL_MARKS[row_reading(c)]
                label += f"\n{int(c.wins)}/{int(c.n)}{star}"
            dark = abs(v) > 0.55 * lim if data is adv else v < 0.45  # white text on dark cells
            ax.text(j, i, label, ha="center", va="center", fontsize=6.5, color="w" if dark else "k")
        fig.colorbar(im, ax=ax)
    fig.suptitle(f"eq. 15 gives K_min for K_h > {threshold:.2f} N/m (closed form, B_r = 50 N s/m)")
    return fig
