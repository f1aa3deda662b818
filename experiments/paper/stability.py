"""Why the robot's admittance defaults are M_r = 5 kg, B_r = 50 N s/m (paper: not given).

The admittance loop closes through the flexible (2.7 Hz) joints and the person's
stiffness. For each candidate (M_r, B_r), a constant K_r and a person of stiffness K_h
(B_h = 0.05 K_h, 2 N effort, intent on the plan), we measure the oscillation in the
interaction force: the standard deviation of the force minus its 0.25 s moving average.
The defaults are the lightest admittance in the grid that stays quiet over 30-1000 N/m.
Each row also says whether the safety monitor stopped the episode (``safety_stops``, 1 or 0,
and the limit, ``safety_stop``): a stopped episode's force oscillation covers only the steps it
ran and its mean reward includes the stop penalty, so an admittance with a stopped episode is
never the choice (:func:`experiments.reporting.prose.stability_choice`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from tqdm import tqdm

from agents.registry import make_policy
from experiments.evaluation.episodes import run_policy_episode, stop_limit
from experiments.io import write_table
from rehab_env.env import RehabArmEnv
from rehab_env.human import HumanProfile

ADMITTANCES = ((2.0, 20.0), (2.0, 50.0), (5.0, 50.0))  # (M_r kg, B_r N s/m)
HUMAN_STIFFNESS = (30.0, 300.0, 1000.0)
ROBOT_STIFFNESS = (10.0, 400.0)


def oscillation(force: np.ndarray, window: int = 25) -> float:
    """Std (N) of the force minus its moving average, edges dropped."""
    hp = force - np.convolve(force, np.ones(window) / window, mode="same")
    return float(hp[window:-window].std())


def run(out: Path, seed: int = 0) -> pd.DataFrame:
    rows = []
    jobs = [(a, kh, kr) for a in ADMITTANCES for kh in HUMAN_STIFFNESS for kr in ROBOT_STIFFNESS]
    for (m_r, b_r), k_h, k_r in tqdm(jobs, desc="stability", unit="episode"):
        env = RehabArmEnv(action_rate=100.0, admittance_mass=m_r, admittance_damping=b_r)
        person = HumanProfile(stiffness=k_h, damping=0.05 * k_h, effort=2.0).to_dict()
        df = run_policy_episode(env, make_policy(f"constant:{k_r:g}", env), seed, {"human": person})
        rows.append(
            {
                "admittance_mass": m_r,
                "admittance_damping": b_r,
                "human_stiffness": k_h,
                "robot_stiffness": k_r,
                "force_oscillation": oscillation(df.interaction_force_x.to_numpy()),
                "mean_reward": float(df.reward.mean()),
                "safety_stops": float(bool(stop_limit(df))),
                "safety_stop": stop_limit(df),
            }
        )
    table = pd.DataFrame(rows)
    write_table(table, out / "admittance_stability.csv", {"seed": seed, "admittances": ADMITTANCES})
    return table
