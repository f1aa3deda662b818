"""Run a policy in the environment and turn the episode into a tidy table and metrics."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from controllers.policies import Policy
from experiments.evaluation import clinical
from rehab_env.env import RehabArmEnv

#: The person's participation, accumulated over the episode (``info`` keys; the last step's
#: value is the episode's): active work and the robot's work on the hand (J), the person's
#: share of the positive work, mean voluntary effort (N), and the slack, fatigue and learned
#: command (N) now.
PARTICIPATION = (
    "person_work",
    "robot_work",
    "person_work_fraction",
    "mean_voluntary_effort",
    "slack",
    "fatigue",
    "learned_command",
)


def run_policy_episode(
    env: RehabArmEnv, policy: Policy, seed: int | None, options: dict[str, Any] | None = None
) -> pd.DataFrame:
    """One episode; one row per environment step (SI units).

    An episode the safety monitor stops (:mod:`controllers.safety`; the env ends it as
    ``terminated``) has fewer rows than ``env.n_steps``: its last row is the stopping step,
    whose ``safety_stop`` column names the limit crossed (``"force"``, ``"speed"``,
    ``"workspace"``, ``"joint_1"``, ``"joint_2"``, ``"energy"``; ``""`` on every other row)
    and whose ``stop_penalty`` is the penalty ``info["safety"]["penalty"]`` (10 per action
    step left by default; 0 elsewhere). ``reward`` is the env's, penalty included:
    ``reward = reward_power + reward_error - stop_penalty`` on every row. ``task_path_length``
    (m, the same on every row) is the whole task's planned path (:func:`task_path_length`)."""
    obs, info = env.reset(seed=seed, options=options)
    policy.reset(seed=seed)
    rows, done = [], False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        rows.append(_row(reward, info, env))
        done = terminated or truncated
    return pd.DataFrame(rows).assign(task_path_length=task_path_length(env))


def task_path_length(env: RehabArmEnv) -> float:
    """The length (m) of the task's planned path at the action rate, from the first step's
    point (t = one action period, the table's first row) to the last step's: what
    :func:`experiments.evaluation.clinical.task_completion` divides by, so an episode that
    follows the whole plan completes 1 and a stopped one only the part it travelled."""
    x_d, _, _ = env.task.evaluate(np.arange(1, env.n_steps + 1) * env.action_dt)
    return clinical.path_length(x_d)


def _row(reward: float, info: dict[str, Any], env: RehabArmEnv) -> dict[str, float | str]:
    x = env.plant.handle_position()
    stop = info.get("safety")
    row: dict[str, float | str] = {
        "time": info["time"],
        "reward": reward,
        "reward_power": info["reward_power"],
        "reward_error": info["reward_error"],
        "x": x[0],
        "y": x[1],
        "x_desired": env.plan[0][0],
        "y_desired": env.plan[0][1],
        "energy_margin": info["energy_margin"],
        "safety_stop": "" if stop is None else str(stop["limit"]),
        "stop_penalty": 0.0 if stop is None else float(stop["penalty"]),
    }
    for key in PARTICIPATION:  # the person's contribution so far (rehab_env.env.person_info)
        row[key] = float(info[key])
    for key in (
        "human_stiffness",
        "human_damping",
        "estimated_stiffness",
        "estimated_damping",
        "robot_stiffness",
        "tracking_error",
        "interaction_force",
        "handle_velocity",
    ):
        row[f"{key}_x"], row[f"{key}_y"] = (float(v) for v in info[key])
    return row


def episode_metrics(df: pd.DataFrame, k_min: float, k_max: float) -> dict[str, float]:
    """Mean and max reward, tracking RMS (m), mean human power (W), peak force (N),
    fraction of time at each clamp and mean K_r (both axes averaged), stiffness switching
    rate (steps per second whose K_r changed by > 1 N/m on either axis), the lowest
    energy-tank level (J; negative: the stiffness changes injected more energy than the
    admittance damping had dissipated), the person's participation: active work and the
    robot's work on the hand (J), the person's share of the positive work, mean voluntary
    effort (N), and the safety monitor's verdict: ``safety_stops`` (1.0 if it stopped the
    episode, else 0.0) and ``stop_time`` (s, the end of the stopping step; NaN if not stopped).

    Every mean is over the steps the episode ran. A stopped episode's ``mean_reward``
    includes the stop penalty (``mean_stop_penalty``, the penalty over those steps:
    ``mean_reward = mean_reward_power + mean_reward_error - mean_stop_penalty``), so it
    is far below any episode that ran to its end; it is a count to report, not a
    performance to rank (:func:`experiments.stats.reading`). A table written before the
    monitor (no ``safety_stop`` column) counts no stop.

    Clinical measures beside eq. 8 (:mod:`experiments.evaluation.clinical`), from the rows at
    the action rate (``fs = 1 / dt``): ``sparc`` and ``ldlj`` (smoothness of the handle's
    speed and velocity, dimensionless, the more negative the less smooth; at 10 Hz LDLJ reads a
    handle oscillation near the Nyquist frequency more than the reach's shape, SPARC much less),
    ``force_rms`` (N, the interaction force's RMS; its peak is ``peak_force``) and
    ``task_completion`` (the fraction of the whole task's path followed in order within 1 cm;
    NaN for a table without ``task_path_length``). The person's share of the work is
    ``person_work_fraction``."""
    k = df[["robot_stiffness_x", "robot_stiffness_y"]].to_numpy()
    dt = float(df.time.diff().median()) if len(df) > 1 else 1.0
    err = df[["tracking_error_x", "tracking_error_y"]].to_numpy()
    force = df[["interaction_force_x", "interaction_force_y"]].to_numpy()
    vel = df[["handle_velocity_x", "handle_velocity_y"]].to_numpy()
    switches = np.abs(np.diff(k, axis=0)) > 1.0
    limit = df.safety_stop.fillna("").astype(str) if "safety_stop" in df else pd.Series([""] * len(df))
    stopped = limit.to_numpy() != ""
    return {
        "mean_reward": float(df.reward.mean()),
        "max_reward": float(df.reward.max()),
        "mean_reward_power": float(df.reward_power.mean()),
        "mean_reward_error": float(df.reward_error.mean()),
        "tracking_rms": float(np.sqrt(np.mean(np.sum(err**2, axis=1)))),
        "human_power": float(np.mean(np.sum(force * vel, axis=1))),
        "peak_force": float(np.max(np.linalg.norm(force, axis=1))),
        "at_k_min": float(np.mean(np.isclose(k, k_min))),
        "at_k_max": float(np.mean(np.isclose(k, k_max))),
        "switching_rate": float(switches.any(axis=1).sum() / (len(df) * dt)),
        "mean_robot_stiffness": float(k.mean()),
        "min_energy_margin": float(df.energy_margin.min()),
        # participation: the episode's totals (the last step's running values)
        **{key: float(df[key].iloc[-1]) for key in PARTICIPATION[:4]},
        # the safety monitor: whether it stopped the episode, when, and the penalty per step
        "safety_stops": float(stopped.any()),
        "stop_time": float(df.time.to_numpy()[stopped][0]) if stopped.any() else math.nan,
        "mean_stop_penalty": float(df.stop_penalty.mean()) if "stop_penalty" in df else 0.0,
        **clinical_measures(df, dt, force, vel),
    }


def clinical_measures(df: pd.DataFrame, dt: float, force: np.ndarray, vel: np.ndarray) -> dict[str, float]:
    """SPARC, LDLJ, force RMS (N) and task completion of an episode table (:func:`episode_metrics`)."""
    fs = 1.0 / dt
    path = df[["x_desired", "y_desired"]].to_numpy()
    total = float(df.task_path_length.iloc[0]) if "task_path_length" in df else math.nan
    done = (clinical.task_completion(df[["x", "y"]].to_numpy(), path, total_length=total)
            if math.isfinite(total) else math.nan)  # fmt: skip
    return {
        "sparc": clinical.sparc(clinical.speed_of(vel), fs) if len(df) > 2 else math.nan,
        "ldlj": clinical.ldlj(vel, fs) if len(df) > 2 else math.nan,
        "force_rms": clinical.force_rms(force),
        "task_completion": done,
    }


def stop_limit(df: pd.DataFrame) -> str:
    """The limit the safety monitor stopped the episode ``df`` on ("" if it ran to its end)."""
    if "safety_stop" not in df:
        return ""
    names = [str(v) for v in df.safety_stop.fillna("") if str(v)]
    return names[0] if names else ""
