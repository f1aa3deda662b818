"""Figs. 8-10 (variable impedance, section 3.2) and Fig. 12 (participation, section 3.3)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from tqdm import tqdm  # noqa: E402

from agents.registry import make_policy  # noqa: E402
from controllers.kinematics import inverse_kinematics  # noqa: E402
from controllers.trajectory import TASKS  # noqa: E402
from experiments.episodes import run_policy_episode  # noqa: E402
from experiments.io import label_time_axes, save_figure, write_table  # noqa: E402
from rehab_env.env import RehabArmEnv  # noqa: E402
from rehab_env.human import HumanProfile, HumanState, profile_from_participation  # noqa: E402
from rehab_env.plant import RehabPlant  # noqa: E402
from rehab_env.simulation import run_episode  # noqa: E402

PAPER_ERROR_BOUND = 0.06  # section 3.2: steady-state error "did not exceed 0.06"
SETTLE_TIME = 2.0  # s: what counts as steady state in the error bound


def stiffness_eq17(t: float) -> np.ndarray:
    """K_d(t) = diag(10 + 10 sin 2t, 10 + 10 cos 2t) N/m (eq. 17)."""
    return np.array([10 + 10 * np.sin(2 * t), 10 + 10 * np.cos(2 * t)])


class Load:
    """An external load f(t) = (2 sin 2t, 2 cos 2t) N (eq. 18) in place of a person."""

    def state(self, t: float) -> HumanState:
        zero = np.zeros(2)
        return HumanState(zero, zero, np.array([0.4, 0.0]), np.array([2 * np.sin(2 * t), 2 * np.cos(2 * t)]))


def variable_impedance(out: Path, seed: int = 0) -> pd.DataFrame:
    """Section 3.2: the A -> C plan under the impedance controller with K_d(t) of eq. 17 and
    the load of eq. 18. Joint tracking error e = q_r - q (rad) of the IK of X_r, its
    derivative and the joint torques; steady-state bound beside the paper's 0.06."""
    task = TASKS["reach_ac"]
    progress = tqdm(total=1, desc="variable_impedance", unit="run")
    load_only = HumanProfile(stiffness=0.0, damping=0.0, mass=0.05, intent_gain=0.0)
    plant = RehabPlant()
    log = run_episode(
        task, load_only, seed=seed, stiffness=lambda t, m: stiffness_eq17(t), person=Load(), plant=plant
    )
    q_r = inverse_kinematics(log[["x_reference", "y_reference"]].to_numpy(), *plant.link_lengths)
    dt = float(log.time.diff().median())
    for i in (1, 2):
        log[f"e_{i}"] = q_r[:, i - 1] - log[f"q_{i}"]
        log[f"de_{i}"] = np.gradient(log[f"e_{i}"], dt)
        log[f"k_d_{i}"] = log[f"robot_stiffness_{'xy'[i - 1]}"]
    steady = log[log.time >= SETTLE_TIME]
    summary = pd.DataFrame(
        [
            {
                "joint": i,
                "steady_state_max_abs_error_rad": float(steady[f"e_{i}"].abs().max()),
                "steady_state_rms_error_rad": float(np.sqrt((steady[f"e_{i}"] ** 2).mean())),
                "max_abs_torque_nm": float(log[f"torque_{i}"].abs().max()),
                "max_deviation_from_plan_m": float(
                    np.hypot(log.x - log.x_desired, log.y - log.y_desired).max()
                ),
                "paper_error_bound": PAPER_ERROR_BOUND,
            }
            for i in (1, 2)
        ]
    )
    cfg = {"seed": seed, "task": "reach_ac", "settle_time": SETTLE_TIME}
    write_table(summary, out / "variable_impedance.csv", cfg)
    cols = [
        "time",
        "k_d_1",
        "k_d_2",
        "e_1",
        "e_2",
        "de_1",
        "de_2",
        "torque_1",
        "torque_2",
        "x",
        "y",
        "x_reference",
        "y_reference",
    ]
    write_table(log[cols], out / "variable_impedance_series.csv", cfg)
    save_figure(_plot_variable(log), out / "variable_impedance_fig8_10.png")
    progress.update()
    progress.close()
    return summary


def _plot_variable(log: pd.DataFrame) -> plt.Figure:
    fig, axes = plt.subplots(4, 1, figsize=(7, 10), sharex=True)
    for i, ls in ((1, "-"), (2, "--")):
        axes[0].plot(log.time, log[f"k_d_{i}"], ls, label=f"K_d,{'xy'[i - 1]} (Fig. 8)")
        axes[1].plot(log.time, log[f"e_{i}"], ls, label=f"e_{i} (Fig. 9A)")
        axes[2].plot(log.time, log[f"de_{i}"], ls, label=f"de_{i}/dt (Fig. 9B)")
        axes[3].plot(log.time, log[f"torque_{i}"], ls, label=f"tau_{i} (Fig. 10)")
    for v in (PAPER_ERROR_BOUND, -PAPER_ERROR_BOUND):
        axes[1].axhline(v, color="k", ls=":", lw=0.8)
    labels = ["stiffness (N/m)", "joint error (rad)", "error rate (rad/s)", "joint torque (N m)"]
    return label_time_axes(fig, axes, labels, "Variable impedance (eq. 17) under the load of eq. 18")


#: Fig. 12 is run with the paper's estimator and with the closed-loop one (right estimates).
PARTICIPATION_ESTIMATORS = ("FFRLS", "closed_loop")


def participation(out: Path, seed: int = 0) -> pd.DataFrame:
    """Fig. 12: the adaptive law with a high- (p = 1) and a low-participation (p = 0) person:
    estimated K_h and B_h and the robot's K_r over time, fed by the paper's FFRLS and by the
    closed-loop estimator (column ``estimator``)."""
    frames = []
    cases = [(e, name, p) for e in PARTICIPATION_ESTIMATORS for name, p in {"high": 1.0, "low": 0.0}.items()]
    for estimator, name, p in tqdm(cases, desc="participation", unit="person"):
        env = RehabArmEnv(action_rate=100.0, estimator=estimator)
        df = run_policy_episode(
            env, make_policy("adaptive", env), seed, {"human": profile_from_participation(p).to_dict()}
        )
        frames.append(df.assign(participation=name, estimator=estimator))
    table = pd.concat(frames, ignore_index=True)
    cfg = {"seed": seed, "policy": "adaptive", "estimators": PARTICIPATION_ESTIMATORS}
    write_table(table, out / "participation.csv", cfg)
    save_figure(_plot_participation(table), out / "participation_fig12.png")
    return table


def _plot_participation(table: pd.DataFrame) -> plt.Figure:
    panels = [
        ("x", "handle x (m)"),
        ("interaction_force_x", "force x (N)"),
        ("estimated_stiffness_x", "K_h,x estimate (N/m)"),
        ("estimated_damping_x", "B_h,x estimate (N s/m)"),
        ("robot_stiffness_x", "robot K_r,x (N/m)"),
    ]
    estimators = list(dict.fromkeys(table.estimator))
    fig, grid = plt.subplots(
        5, len(estimators), figsize=(6 * len(estimators), 11), sharex=True, squeeze=False
    )
    for j, estimator in enumerate(estimators):
        axes = grid[:, j]
        part = table[table.estimator == estimator]
        for (name, df), color in zip(part.groupby("participation", sort=False), ("C0", "C1"), strict=False):
            for ax, (col, _) in zip(axes, panels, strict=True):
                ax.plot(df.time, df[col], color=color, label=f"{name} participation")
            axes[2].plot(df.time, df.human_stiffness_x, ":", color=color, label=f"true K_h, {name}")
            axes[3].plot(df.time, df.human_damping_x, ":", color=color, label=f"true B_h, {name}")
        labels = [lab for _, lab in panels]
        label_time_axes(fig, axes, labels, "Adaptive law, high vs low participation (cf. Fig. 12)", 7)
        axes[0].set_title(f"estimator: {estimator}")
    return fig
