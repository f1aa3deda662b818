"""Sessions of 30 trials: does the person slack under a stiff robot and keep working under a
compliant one?

Three gallery people who adapt across trials (``slacker``: slacks with assistance and
forgets its learned command; ``learner``: learns a command from its errors; ``fatigues``:
tires with its effort) each do a session of :data:`TRIALS` trials of the paper's A -> C
movement with :data:`REST` s of rest between trials (:class:`rehab_env.env.Session`: slack,
fatigue and the learned command carry over), under constant K_max = 400 N/m, constant
K_min = 10 N/m and the paper's adaptive law. Per trial: the person's mean voluntary effort
(N), their active work and the robot's work on the hand (J), their share of the positive
work, the learned command (N), eq. 8's reward and its two terms, tracking, and whether the
safety monitor stopped the trial (``safety_stops``, ``stop_time``; a stopped trial's reward
includes the stop penalty, and the session goes on with the next trial). Writes
``sessions.csv`` (one row per person, policy and trial), ``sessions_summary.csv`` (first
against last trials per person and policy, and ``safety_stops``: the session's stopped
trials) and ``sessions.png`` (a stopped trial marked with a red cross).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from agents.registry import parse_policy
from experiments.evaluation.episodes import episode_metrics, run_policy_episode
from experiments.io import plt, save_figure, write_table
from experiments.parallel import run_jobs
from experiments.stats import STOPS
from rehab_env.env import RehabArmEnv, Session

PEOPLE = ("slacker", "learner", "fatigues")
#: table name -> policy name of agents.registry
POLICIES = {
    "constant K_max = 400": "constant:400",
    "constant K_min = 10": "constant:10",
    "adaptive": "adaptive",
}
TRIALS = 30
REST = 5.0  # s between trials
#: what the first and last trials are compared on (sessions_summary.csv)
OUTCOMES = ("mean_voluntary_effort", "person_work", "person_work_fraction", "learned_command", "mean_reward")
EDGE = 5  # trials averaged at each end of the session


def session(person: str, name: str, seed: int, trials: int = TRIALS) -> list[dict]:
    """One session (a picklable job): one row per trial."""
    spec = parse_policy(POLICIES[name])
    env = RehabArmEnv(**{**spec.env_kwargs, "session": Session(trials=trials, rest=REST)})
    policy = spec.build(env)
    rows = []
    for trial in range(trials):  # the first reset is seeded (a new session); the others continue it
        first = trial == 0
        df = run_policy_episode(env, policy, seed if first else None, {"human": person} if first else None)
        rows.append(
            {
                "person": person,
                "policy": name,
                "trial": trial,
                **episode_metrics(df, env.k_min, env.k_max),
                "learned_command": float(df.learned_command.iloc[0]),  # constant within a trial
                "slack_end": float(df.slack.iloc[-1]),
                "fatigue_end": float(df.fatigue.iloc[-1]),
            }
        )
    return rows


def summarize(runs: pd.DataFrame, edge: int = EDGE) -> pd.DataFrame:
    """Mean of the first and of the last ``edge`` trials per person and policy, the change,
    and ``safety_stops``: how many of the session's trials the safety monitor stopped."""
    out = []
    for (person, name), g in runs.groupby(["person", "policy"], sort=False):
        first, last = g[g.trial < edge], g[g.trial > g.trial.max() - edge]
        row: dict = {"person": person, "policy": name}
        for key in OUTCOMES:
            a, b = float(first[key].mean()), float(last[key].mean())
            row |= {f"{key}_first": a, f"{key}_last": b, f"{key}_change": b - a}
        row[STOPS] = int(g[STOPS].fillna(0).sum()) if STOPS in g else 0
        out.append(row)
    return pd.DataFrame(out)


def plot(runs: pd.DataFrame) -> plt.Figure:
    panels = [
        ("mean_voluntary_effort", "mean voluntary effort (N)"),
        ("person_work", "person's active work (J)"),
        ("person_work_fraction", "person's share of the work"),
        ("mean_reward", "eq. 8 mean reward"),
    ]
    fig, axes = plt.subplots(len(PEOPLE), len(panels), figsize=(15, 3.2 * len(PEOPLE)), sharex=True)
    for i, person in enumerate(PEOPLE):
        for j, (key, label) in enumerate(panels):
            ax = axes[i, j]
            for name, g in runs[runs.person == person].groupby("policy", sort=False):
                line = ax.plot(g.trial + 1, g[key], marker=".", label=name)[0]
                if STOPS in g and (hit := g[g[STOPS].fillna(0) > 0]).size:  # stopped trials
                    ax.plot(hit.trial + 1, hit[key], "x", color="red", ms=7, label=f"{name}: safety stop")
                    line.set_zorder(1)
            ax.set_title(f"{person}: {label}", fontsize=9)
            ax.grid(alpha=0.3)
            if i == len(PEOPLE) - 1:
                ax.set_xlabel("trial")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(
        f"Sessions of {runs.trial.max() + 1} trials ({REST:g} s rest): "
        "the person's adaptive state carries over"
    )
    fig.tight_layout()
    return fig


def run(out: Path, seed: int = 0, workers: int | None = None, trials: int = TRIALS) -> pd.DataFrame:
    jobs = [(person, name, seed, trials) for person in PEOPLE for name in POLICIES]
    runs = pd.DataFrame([row for rows in run_jobs(session, jobs, "sessions", workers) for row in rows])
    summary = summarize(runs, min(EDGE, trials))
    cfg = {
        "people": PEOPLE,
        "policies": POLICIES,
        "trials": trials,
        "rest_s": REST,
        "seed": seed,
        "edge": EDGE,
    }
    write_table(runs, out / "sessions.csv", cfg)
    write_table(summary, out / "sessions_summary.csv", cfg)
    save_figure(plot(runs), out / "sessions.png")
    return summary
