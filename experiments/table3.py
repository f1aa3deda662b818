"""Table 3 and Fig. 13: constant K = 100 N/m against the paper's adaptive law (section 3.3).

Task A (0.5, 0) -> C (0.2, 0) in 10 s; a person of high participation (p = 1), drawn per
seed around the participation table (:func:`rehab_env.human.sample_profile`); the
stiffness is chosen every control step (100 Hz), as the paper's law runs in the loop.
Policies: constant K = 100 N/m; the adaptive law (eq. 15 from the online FFRLS estimates,
clamped by eq. 16) with eq. 15 evaluated literally, and with K_h_hat <= 0 read as minimal
participation (K_max); the same law fed by the ``closed_loop`` estimator (a probe of the
reference and instrumental variables, whose estimates are right in closed loop); the
oracle (eq. 15-16 from the true K_h, B_h; privileged).
Reward eq. 8 (a1 = 10, a2 = 2), averaged (mean) and maximised (max) over the episode.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from agents.registry import parse_policy  # noqa: E402
from experiments.episodes import episode_metrics, run_policy_episode  # noqa: E402
from experiments.io import label_time_axes, save_figure, write_table  # noqa: E402
from experiments.parallel import run_jobs  # noqa: E402
from experiments.stats import mean_ci  # noqa: E402
from rehab_env.env import RehabArmEnv  # noqa: E402
from rehab_env.human import sample_profile  # noqa: E402

PARTICIPATION = 1.0
ENV_KWARGS: dict[str, Any] = {"action_rate": 100.0}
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


def person(seed: int, participation: float = PARTICIPATION) -> dict:
    """The seed's person as a profile dict (drawn from its own generator)."""
    return sample_profile(np.random.default_rng([seed, 7]), participation).to_dict()


def episode(name: str, seed: int) -> tuple[dict, pd.DataFrame]:
    """One episode of policy ``name`` with the seed's person (builds its own env)."""
    spec = parse_policy(POLICIES[name])
    env = RehabArmEnv(**{**ENV_KWARGS, **spec.env_kwargs})
    df = run_policy_episode(env, spec.build(env), seed, {"human": person(seed)})
    return episode_metrics(df, env.k_min, env.k_max), df


def run(out: Path, seeds: int = 10, base_seed: int = 0, write: bool = True) -> pd.DataFrame:
    """Run every policy on every seed's person; write table3.csv, table3_runs.csv, figure."""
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
)


def summarize(runs: pd.DataFrame) -> pd.DataFrame:
    """Mean and 95 % CI over seeds per policy, with the paper's Table 3 beside."""
    out = []
    for name, g in runs.groupby("policy", sort=False):
        row = {"policy": name, "source": "simulation", "n_seeds": len(g)}
        for col in METRICS:
            m, lo, hi = mean_ci(g[col].to_numpy())
            row.update({col: m, f"{col}_ci_low": lo, f"{col}_ci_high": hi})
        out.append(row)
    paper = PAPER.assign(source="paper (Zhang et al. 2024, Table 3)")
    return pd.concat([pd.DataFrame(out), paper], ignore_index=True)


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
