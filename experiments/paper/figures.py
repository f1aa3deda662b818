"""Figs. 8-10 (variable impedance, section 3.2) and Fig. 12 (participation, section 3.3)."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from agents.registry import make_policy
from controllers.admittance import admittance_step
from controllers.kinematics import inverse_kinematics
from controllers.trajectory import TASKS
from experiments.evaluation.episodes import run_policy_episode, stop_limit
from experiments.io import label_time_axes, plt, save_figure, write_table
from rehab_env.chain import ControlChain
from rehab_env.env import RehabArmEnv
from rehab_env.human import HumanProfile, HumanState, profile_from_participation
from rehab_env.plant import RehabPlant
from rehab_env.simulation import run_episode

PAPER_ERROR_BOUND = 0.06  # section 3.2: steady-state error "did not exceed 0.06"
SETTLE_TIME = 2.0  # s: what counts as steady state in the error bound and the check
#: The check's pass mark: the commanded impedance predicts the handle's deviation from X_d
#: within this normalised RMS error (RMS of the residual / RMS of the deviation, t >= 2 s).
CHECK_TOLERANCE = 0.15


def stiffness_eq17(t: float) -> np.ndarray:
    """K_d(t) = diag(10 + 10 sin 2t, 10 + 10 cos 2t) N/m (eq. 17)."""
    return np.array([10 + 10 * np.sin(2 * t), 10 + 10 * np.cos(2 * t)])


#: The stiffness a run commands (``simulated``) or a prediction assumes: eq. 17's and wrong ones.
STIFFNESSES: dict[str, Callable[[float], np.ndarray]] = {
    "eq. 17 K_d(t)": stiffness_eq17,
    "K_d = 0": lambda t: np.zeros(2),
    "2 K_d(t)": lambda t: 2 * stiffness_eq17(t),
    "constant 10 N/m": lambda t: np.full(2, 10.0),
    "constant 400 N/m": lambda t: np.full(2, 400.0),
}
TRUE_STIFFNESS = "eq. 17 K_d(t)"


def _chain_default(name: str) -> float:
    return float(inspect.signature(ControlChain.__init__).parameters[name].default)


#: Admittance settings of the check: the chain's defaults (the paper's B_r; at eq. 17's
#: 2 rad/s B_r w = 100 N/m swamps K_d in [0, 20] N/m) and a light one where K_d matters
#: (B_r w = 30 N/m, M_r w^2 = 1 N/m).
ADMITTANCES: dict[str, dict[str, float]] = {
    "paper B_r": {
        "admittance_mass": _chain_default("admittance_mass"),
        "admittance_damping": _chain_default("admittance_damping"),
    },
    "light B_r": {"admittance_mass": 0.25, "admittance_damping": 15.0},
}


class Load:
    """An external load f(t) = (2 sin 2t, 2 cos 2t) N (eq. 18) in place of a person."""

    def state(self, t: float) -> HumanState:
        zero = np.zeros(2)
        return HumanState(zero, zero, np.array([0.4, 0.0]), np.array([2 * np.sin(2 * t), 2 * np.cos(2 * t)]))


def simulate_variable(stiffness: str, admittance: dict[str, float], seed: int = 0) -> pd.DataFrame:
    """Section 3.2's run: the A -> C plan, the robot commanding ``STIFFNESSES[stiffness]``
    under eq. 18's load, with ``admittance`` (M_r, B_r). The log of
    :func:`rehab_env.simulation.run_episode` plus the joint error e = q_r - q (rad) of the
    IK of X_r, its rate, K_d and the handle's deviation from the plan (m)."""
    task = TASKS["reach_ac"]
    load_only = HumanProfile(stiffness=0.0, damping=0.0, mass=0.05, intent_gain=0.0)
    plant = RehabPlant()
    k_d = STIFFNESSES[stiffness]
    log = run_episode(
        task,
        load_only,
        seed=seed,
        stiffness=lambda t, m: k_d(t),
        person=Load(),
        plant=plant,
        admittance_mass=admittance["admittance_mass"],
        admittance_damping=admittance["admittance_damping"],
    )
    q_r = inverse_kinematics(log[["x_reference", "y_reference"]].to_numpy(), *plant.link_lengths)
    dt = float(log.time.diff().median())
    for i in (1, 2):
        log[f"e_{i}"] = q_r[:, i - 1] - log[f"q_{i}"]
        log[f"de_{i}"] = np.gradient(log[f"e_{i}"], dt)
        log[f"k_d_{i}"] = log[f"robot_stiffness_{'xy'[i - 1]}"]
    log["deviation_x"], log["deviation_y"] = log.x - log.x_desired, log.y - log.y_desired
    return log


def predicted_deviation(
    log: pd.DataFrame, stiffness: Callable[[float], np.ndarray], admittance: dict[str, float]
) -> np.ndarray:
    """The deviation from X_d (m, (n, 2)) that the commanded impedance
    M_r dx'' + B_r dx' + K(t) dx = F predicts for the logged force F (the force the chain
    measured, the person's on the handle): the chain's own discretisation
    (:func:`controllers.admittance.admittance_step`); row k is X_r(t_k) - X_d(t_k), the
    correction computed from the force at t_(k-1)."""
    m, b = admittance["admittance_mass"], admittance["admittance_damping"]
    force, times = log[["force_x", "force_y"]].to_numpy(), log.time.to_numpy()
    dt = float(np.median(np.diff(times)))
    dx, dv = np.zeros(2), np.zeros(2)
    out = np.empty((len(times), 2))
    for k, t in enumerate(times):
        out[k] = dx
        dx, dv = admittance_step(dx, dv, force[k], stiffness(t), m, b, dt)
    return out


def prediction_error(log: pd.DataFrame, predicted: np.ndarray) -> float:
    """RMS of (simulated - predicted deviation) over RMS of the simulated deviation, t >= 2 s."""
    steady = log.time.to_numpy() >= SETTLE_TIME
    dev = log[["deviation_x", "deviation_y"]].to_numpy()[steady]
    res = dev - predicted[steady]
    return float(np.sqrt(np.mean(np.sum(res**2, axis=1))) / np.sqrt(np.mean(np.sum(dev**2, axis=1))))


def _bound_columns(log: pd.DataFrame) -> dict[str, float]:
    """The paper's joint-error bound of a run (both joints; it does not discriminate)."""
    steady = log[log.time >= SETTLE_TIME]
    err = steady[["e_1", "e_2"]].abs()
    worst = float(err.max().max())
    return {
        "steady_state_max_abs_error_rad": worst,
        "steady_state_rms_error_rad": float(np.sqrt((steady[["e_1", "e_2"]] ** 2).mean()).max()),
        "max_abs_torque_nm": float(log[["torque_1", "torque_2"]].abs().max().max()),
        "paper_error_bound": PAPER_ERROR_BOUND,
        "within_paper_bound": worst <= PAPER_ERROR_BOUND,
    }


def variable_check(seed: int = 0) -> tuple[pd.DataFrame, dict[str, pd.DataFrame], list[pd.DataFrame]]:
    """Section 3.2's check that can fail: for each admittance and each commanded stiffness
    (eq. 17's and wrong ones), the normalised error of the deviation predicted with each
    assumed stiffness. A prediction fits when its error is at most :data:`CHECK_TOLERANCE`;
    it should fit exactly when the assumed stiffness is the commanded one (``expected``).
    ``discriminates`` (per admittance): the eq. 17 run fits the eq. 17 prediction, and
    neither a wrong prediction of it nor the eq. 17 prediction of a wrong run fits. The
    paper's joint-error bound of each run beside (``within_paper_bound``). Returns the
    table, the logs of the eq. 17 runs by admittance and the wrong runs at the paper's B_r."""
    rows, logs, wrong = [], {}, []
    for case, adm in ADMITTANCES.items():
        for simulated in STIFFNESSES:
            log = simulate_variable(simulated, adm, seed)
            if simulated == TRUE_STIFFNESS:
                logs[case] = log
            elif case == "paper B_r":
                wrong.append(log)
            dev_rms = float(np.sqrt(np.mean(np.sum(log[["deviation_x", "deviation_y"]] ** 2, axis=1))))
            bound = _bound_columns(log)
            for assumed, k in STIFFNESSES.items():
                err = prediction_error(log, predicted_deviation(log, k, adm))
                rows.append({"admittance": case, **adm, "simulated_stiffness": simulated,
                             "predicted_stiffness": assumed, "deviation_rms_m": dev_rms,
                             "prediction_nrmse": err, "tolerance": CHECK_TOLERANCE,
                             "fits": err <= CHECK_TOLERANCE, "expected": simulated == assumed,
                             **bound})  # fmt: skip
    table = pd.DataFrame(rows)
    table["correct"] = table.fits == table.expected
    return table.merge(check_summary(table), on="admittance"), logs, wrong


def check_summary(table: pd.DataFrame) -> pd.DataFrame:
    """Per admittance: does the check discriminate (eq. 17's run fits eq. 17's prediction and
    no wrong pairing involving eq. 17 fits), and does the paper's bound (it passes the eq. 17
    run and fails every wrong one)?"""
    rows = []
    for case, g in table.groupby("admittance", sort=False):
        involved = g[(g.simulated_stiffness == TRUE_STIFFNESS) | (g.predicted_stiffness == TRUE_STIFFNESS)]
        right = involved[involved.expected]
        runs = g.drop_duplicates("simulated_stiffness").set_index("simulated_stiffness").within_paper_bound
        wrong_runs = runs.drop(TRUE_STIFFNESS)
        rows.append(
            {
                "admittance": case,
                "discriminates": bool(right.fits.all() and not involved[~involved.expected].fits.any()),
                "paper_bound_discriminates": bool(runs[TRUE_STIFFNESS] and not wrong_runs.any()),
            }
        )
    return pd.DataFrame(rows)


def joint_bound_table(logs: dict[str, pd.DataFrame], wrong: list[pd.DataFrame]) -> pd.DataFrame:
    """The paper's check, per joint, on the eq. 17 run at the paper's B_r (``logs``), with the
    worst steady-state error over the runs that command a wrong stiffness (``wrong``, same
    admittance) beside: they meet the bound too, so it does not discriminate."""
    log = logs["paper B_r"]
    steady = log[log.time >= SETTLE_TIME]
    rows = []
    for i in (1, 2):
        worst_wrong = max(float(w[w.time >= SETTLE_TIME][f"e_{i}"].abs().max()) for w in wrong)
        rows.append(
            {
                "joint": i,
                "steady_state_max_abs_error_rad": float(steady[f"e_{i}"].abs().max()),
                "steady_state_rms_error_rad": float(np.sqrt((steady[f"e_{i}"] ** 2).mean())),
                "max_abs_torque_nm": float(log[f"torque_{i}"].abs().max()),
                "max_deviation_from_plan_m": float(np.hypot(log.deviation_x, log.deviation_y).max()),
                "paper_error_bound": PAPER_ERROR_BOUND,
                "wrong_stiffness_max_abs_error_rad": worst_wrong,
                "bound_discriminates": worst_wrong > PAPER_ERROR_BOUND,
            }
        )
    return pd.DataFrame(rows)


def variable_impedance(out: Path, seed: int = 0) -> pd.DataFrame:
    """Section 3.2: the A -> C plan under the impedance controller with K_d(t) of eq. 17 and
    the load of eq. 18. The check that can fail (:func:`variable_check`, written to
    variable_impedance_check.csv): the handle's deviation from X_d against the commanded
    impedance's prediction, at the paper's B_r and a light one, for eq. 17's stiffness and
    wrong ones. The paper's joint-error bound per joint (variable_impedance.csv, returned)
    with the worst error of the wrong-stiffness runs beside: it does not discriminate.
    Also the eq. 17 runs' series (variable_impedance_series.csv, column ``admittance``) and
    Figs. 8-10 with the check."""
    progress = tqdm(total=1, desc="variable_impedance", unit="check")
    table, logs, wrong = variable_check(seed)
    cfg = {
        "seed": seed,
        "task": "reach_ac",
        "settle_time": SETTLE_TIME,
        "tolerance": CHECK_TOLERANCE,
        "admittances": ADMITTANCES,
        "stiffnesses": list(STIFFNESSES),
    }
    write_table(table, out / "variable_impedance_check.csv", cfg)
    bound = joint_bound_table(logs, wrong)
    write_table(bound, out / "variable_impedance.csv", cfg)
    cols = ["time", "k_d_1", "k_d_2", "e_1", "e_2", "de_1", "de_2", "torque_1", "torque_2", "x", "y",
            "x_reference", "y_reference", "deviation_x", "deviation_y"]  # fmt: skip
    series = []
    for case, log in logs.items():
        pred = predicted_deviation(log, stiffness_eq17, ADMITTANCES[case])
        series.append(log[cols].assign(admittance=case, predicted_x=pred[:, 0], predicted_y=pred[:, 1]))
    write_table(pd.concat(series, ignore_index=True), out / "variable_impedance_series.csv", cfg)
    save_figure(_plot_variable(logs, table), out / "variable_impedance_fig8_10.png")
    progress.update()
    progress.close()
    return bound


def _plot_variable(logs: dict[str, pd.DataFrame], table: pd.DataFrame) -> plt.Figure:
    """Left: Figs. 8-10 at the paper's B_r. Right: the deviation against its predictions at
    each admittance, the prediction errors of the check, and the paper's bound per run."""
    fig, axes = plt.subplots(4, 2, figsize=(14, 11))
    log = logs["paper B_r"]
    left = axes[:, 0]
    for i, ls in ((1, "-"), (2, "--")):
        left[0].plot(log.time, log[f"k_d_{i}"], ls, label=f"K_d,{'xy'[i - 1]} (Fig. 8)")
        left[1].plot(log.time, log[f"e_{i}"], ls, label=f"e_{i} (Fig. 9A)")
        left[2].plot(log.time, log[f"de_{i}"], ls, label=f"de_{i}/dt (Fig. 9B)")
        left[3].plot(log.time, log[f"torque_{i}"], ls, label=f"tau_{i} (Fig. 10)")
    for v in (PAPER_ERROR_BOUND, -PAPER_ERROR_BOUND):
        left[1].axhline(v, color="k", ls=":", lw=0.8)
    labels = ["stiffness (N/m)", "joint error (rad)", "error rate (rad/s)", "joint torque (N m)"]
    label_time_axes(
        fig, left, labels, "Variable impedance (eq. 17) under the load of eq. 18, and a check that can fail"
    )
    left[0].set_title("Figs. 8-10 at the paper's B_r", fontsize=9)
    for ax, (case, lg) in zip(axes[:2, 1], logs.items(), strict=True):
        ax.plot(lg.time, 1000 * lg.deviation_x, "k", lw=1.6, label="simulated handle")
        for j, (name, k) in enumerate(STIFFNESSES.items()):
            pred = predicted_deviation(lg, k, ADMITTANCES[case])
            ax.plot(lg.time, 1000 * pred[:, 0], color=f"C{j}", lw=0.9, label=f"predicted, {name}")
        adm = ADMITTANCES[case]
        ax.set_title(f"{case}: M_r = {adm['admittance_mass']:g} kg, B_r = {adm['admittance_damping']:g} "
                     "N s/m; x deviation from X_d", fontsize=9)  # fmt: skip
        ax.set(xlabel="time (s)", ylabel="x - x_d (mm)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6.5, ncol=2)
    _plot_check_bars(axes[2, 1], axes[3, 1], table)
    fig.tight_layout()
    return fig


def _plot_check_bars(ax_check: Any, ax_bound: Any, table: pd.DataFrame) -> None:
    """The check's normalised errors (eq. 17 run: each assumed stiffness; wrong runs: the eq.
    17 prediction) and the paper's joint-error bound of every run, per admittance."""
    names, width = list(STIFFNESSES), 0.38
    x = np.arange(len(names))
    for j, (case, g) in enumerate(table.groupby("admittance", sort=False)):
        true_run = g[g.simulated_stiffness == TRUE_STIFFNESS].set_index("predicted_stiffness").loc[names]
        wrong = g[g.predicted_stiffness == TRUE_STIFFNESS].set_index("simulated_stiffness").loc[names]
        ax_check.bar(x + (j - 0.5) * width, true_run.prediction_nrmse, width * 0.48, color=f"C{j}",
                     label=f"{case}: eq. 17 run, predicted with ...")  # fmt: skip
        ax_check.bar(x + (j - 0.5) * width + width * 0.5, wrong.prediction_nrmse, width * 0.48,
                     color=f"C{j}", alpha=0.45, label=f"{case}: run with ..., eq. 17 prediction")  # fmt: skip
        ax_bound.bar(x + (j - 0.5) * width, wrong.steady_state_max_abs_error_rad, width * 0.9,
                     color=f"C{j}", label=case)  # fmt: skip
    ax_check.axhline(CHECK_TOLERANCE, color="k", ls="--", lw=0.8, label=f"tolerance {CHECK_TOLERANCE:g}")
    ax_check.set_xticks(x, names, fontsize=8)
    ax_check.set(ylabel="normalised RMS error of the prediction", yscale="log")
    ax_check.set_title("the check: a prediction fits below the dashed line", fontsize=9)
    ax_check.legend(fontsize=6.5)
    ax_bound.axhline(PAPER_ERROR_BOUND, color="k", ls=":", lw=0.8, label="paper's bound 0.06 rad")
    ax_bound.set_xticks(x, names, fontsize=8)
    ax_bound.set(ylabel="steady-state max |joint error| (rad)", xlabel="stiffness the robot commands")
    ax_bound.set_title("the paper's bound: met by every run, right or wrong (not discriminating)", fontsize=9)
    ax_bound.legend(fontsize=6.5)


#: Fig. 12 is run with the paper's estimator and with the closed-loop one (right estimates).
PARTICIPATION_ESTIMATORS = ("FFRLS", "closed_loop")


def participation(out: Path, seed: int = 0) -> pd.DataFrame:
    """Fig. 12: the adaptive law with a high- (p = 1) and a low-participation (p = 0) person:
    estimated K_h and B_h and the robot's K_r over time, fed by the paper's FFRLS and by the
    closed-loop estimator (column ``estimator``). The table's ``safety_stop`` names the limit on
    the step where the safety monitor stopped an episode; the metadata's ``safety_stops`` lists
    each stopped case (estimator, participation, limit) and the figure marks the stop."""
    frames = []
    cases = [(e, name, p) for e in PARTICIPATION_ESTIMATORS for name, p in {"high": 1.0, "low": 0.0}.items()]
    for estimator, name, p in tqdm(cases, desc="participation", unit="person"):
        env = RehabArmEnv(action_rate=100.0, estimator=estimator)
        df = run_policy_episode(
            env, make_policy("adaptive", env), seed, {"human": profile_from_participation(p).to_dict()}
        )
        frames.append(df.assign(participation=name, estimator=estimator))
    table = pd.concat(frames, ignore_index=True)
    stops = [
        {"estimator": e, "participation": p, "limit": stop_limit(g)}
        for (e, p), g in table.groupby(["estimator", "participation"], sort=False)
        if stop_limit(g)
    ]
    cfg = {"seed": seed, "policy": "adaptive", "estimators": PARTICIPATION_ESTIMATORS, "safety_stops": stops}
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
                if limit := stop_limit(df):  # the safety monitor stopped this episode here
                    ax.axvline(df.time.iloc[-1], color=color, ls=":", lw=1, label=f"{name}: {limit} stop")
            axes[2].plot(df.time, df.human_stiffness_x, ":", color=color, label=f"true K_h, {name}")
            axes[3].plot(df.time, df.human_damping_x, ":", color=color, label=f"true B_h, {name}")
        labels = [lab for _, lab in panels]
        label_time_axes(fig, axes, labels, "Adaptive law, high vs low participation (cf. Fig. 12)", 7)
        axes[0].set_title(f"estimator: {estimator}")
    return fig
