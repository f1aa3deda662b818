"""Identification in closed loop: can the robot recover the person's impedance while it yields?

``rehab identification`` runs every estimator under admittance control on people of known
impedance and writes:

- ``results/closed_loop_identification.csv``: one row per episode of the headline grid
  (behaviour, true K_h and B_h per axis, K_r, estimator, probe RMS, the median and
  90th-percentile relative error of K_hat and B_hat over t >= 3 s, per axis and as a matrix
  norm, tracking and eq. 8's terms, the safety monitor's stop, seed), and
  ``closed_loop_identification_summary.csv``: per cell (behaviour, K_h, K_r, estimator), the
  median over seeds, every reading (below), the stops, the goal check for ``closed_loop``
  and the probe's cost (the same person and K_r with and without the probe);
- ``results/closed_loop_identification_full.csv`` and ``_full_summary.csv``: the same for
  the full grid, which adds rotated stiffness ellipses, the reactive people, the full-matrix
  preset ``closed_loop_full`` and the ablations of ``closed_loop`` (``rehab headline`` runs
  only the headline grid, the first seven behaviours and four estimators: its rows are the
  full grid's rows of those, bit for bit);
- ``results/closed_loop_probe_choice.csv``: the measurement behind the probe's amplitude
  and band, the mass column's effect with the sensor noise off;
- ``results/closed_loop_identification.png`` (and ``_full.png``): the error map and one
  episode's estimates.

People: B_h = 0.05 K_h (Selen, Franklin & Wolpert 2009), M_h = 1.5 kg, K_h from 30 to 1000
N/m. Headline behaviours: follower, pushes 2 N, leads / lags the plan by 0.3 s, passive at
the start posture, a fatigue ramp of K_h, B_h and effort, anisotropic K_y = K_x / 3. The full
grid adds rotated ellipses (:data:`ROTATED`: K_h is the ellipse's magnitude sqrt(det K), B_h
the same ellipse at 0.05 K_h; the issue's 2.5 : 1 at 120 deg has K_xy = -0.41 K_h, -103 N/m at
250 N/m) and the reactive people (:data:`REACTIVE`: the gallery's slacker, whose effort falls
with an assistance that includes the probe's force, and the gallery's spastic reflex, 30 N s/m
above 0.01 m/s, which A->C's 0.056 m/s peak and the probe's ~2 cm/s cross). The robot:
constant K_r of 10, 100, 400 N/m, or the paper's law fed by the estimator itself.

Estimators (:data:`ESTIMATOR_NAMES`, and in the full grid :data:`FULL_ESTIMATOR_NAMES`): the
paper's FFRLS, the cheap fixes, ``closed_loop`` (probe + high-pass + instrumental variables,
diagonal), ``closed_loop_full`` (the same with the off-diagonal K_xy, B_xy) and the
ablations of ``closed_loop`` (:data:`ABLATIONS`): probe + high-pass + least squares without
instruments; probe + instruments without the high-pass; instruments without a probe.

Readings. Per episode the relative error of each estimated quantity is a time series over
t >= 3 s; it is summarised by its median and its 90th percentile over time. Per cell the
seeds are summarised by their median and by the worst seed. That makes four readings of a
cell (:data:`READINGS`), from the most lenient (median seed of the median over time, the
only reading before) to the strictest (worst seed of the 90th percentile over time). Two
error measures: ``axis``, the worse of the counted axes' diagonal entries |K_hat_aa - K_aa| /
K_aa (an axis counts where its K_aa >= 30 N/m; B on the same axes), and ``matrix``, the
spectral norm ||K_hat - K||_2 / ||K||_2 of the whole 2x2 matrix (the off-diagonal included;
a diagonal estimator's K_hat_xy is 0). The estimate's matrix is the env's
``info["estimated_stiffness_matrix"]``: the two axes' off-diagonal estimates averaged
(symmetrised). For the spastic person the damping's truth is B_h plus the episode's mean
reflex damping b_s over t >= 3 s (the secant damping the person applies; along the movement
the reflex's tangent damping is the full 30 N s/m, so B_hat there is judged against the lower
of the two). :func:`headline_reading` names the strictest reading at which a goal holds in
a required fraction of cells.

Stopped episodes. The safety monitor (:mod:`controllers.safety`) ends an episode as
``terminated`` when a limit is crossed (``info["safety"]``: e.g. the passive person at K_h >=
300 N/m against K_r = 400 N/m pushes 40 N). A row records the limit (``safety_stop``, "" if
none) and the time (``stop_time``, s, NaN if none), and its errors are taken over what ran:
over 3 s <= t < stop_time, NaN where the episode stopped before 3 s. So a stopped episode's
errors cover a shorter window (fewer, earlier samples, with more of the prior in them) than
its neighbours'. Per cell ``n_stops`` counts the stopped seeds and ``n_stopped_early`` those
without a reading; the median-seed readings are the median over the seeds that have one, the
worst-seed readings are NaN where any seed has none (a cell without a reading at its worst
seed does not count as recovered there).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.colors import LogNorm

from agents.registry import make_policy
from controllers.identification import ESTIMATORS
from experiments.io import plt, save_figure, write_table
from experiments.parallel import run_jobs
from rehab_env.env import RehabArmEnv

#: The headline grid's estimators (``rehab headline``).
ESTIMATOR_NAMES = ("FFRLS", "FFRLS-robust", "FFRLS-mass-offset", "closed_loop")
_CLOSED_LOOP = ESTIMATORS["closed_loop"]
#: What each ingredient of ``closed_loop`` does: the preset with one of them taken away.
ABLATIONS: dict[str, dict[str, Any]] = {
    # probe + high-pass + (forgetting-factor) least squares: the instrument removed
    "closed_loop-no-iv": {k: v for k, v in _CLOSED_LOOP.items() if k != "instrument"},
    # probe + instrumental variables on the unfiltered signals: the high-pass removed
    "closed_loop-no-highpass": {k: v for k, v in _CLOSED_LOOP.items() if k != "highpass_hz"},
    # instrumental variables without excitation: the probe's amplitude 0 (its instrument is 0)
    "closed_loop-no-probe": {**_CLOSED_LOOP, "probe": {**_CLOSED_LOOP["probe"], "amplitude": 0.0}},
}
#: The full grid's estimators (``rehab identification``): the headline's, the full-matrix
#: preset and the ablations.
FULL_ESTIMATOR_NAMES = (*ESTIMATOR_NAMES, "closed_loop_full", *ABLATIONS)
#: Estimators judged against the goal (``meets_goal``).
GOAL_ESTIMATORS = ("closed_loop", "closed_loop_full")
STIFFNESSES = (30.0, 100.0, 300.0, 1000.0)
ROBOT = ("10", "100", "400", "adaptive")
SETTLE = 3.0  # s: errors are taken over t >= SETTLE
LATE = 6.0  # s: and over t >= LATE, once the estimator's prior has faded (exp(-3) at a 2 s memory)
GOAL_K, GOAL_B = 0.20, 0.30  # closed_loop: median relative error of K_h and of B_h
#: The fraction of cells a goal must hold in for a reading to hold (issue 22's "90 % of cells").
REQUIRED_FRACTION = 0.9
AXIS_FLOOR = 30.0  # N/m: an axis counts in the per-axis reading where its K_aa is at least this
MASS = 1.5  # kg
ANISOTROPY = 3.0  # K_x / K_y of the anisotropic person
_RAMP = {"kind": "ramp", "value": 1.0, "end_value": 0.5, "t_start": 2.0, "t_end": 8.0}
#: The headline grid's behaviours: profile fields beside K_h, B_h and M_h.
BEHAVIOURS: dict[str, dict[str, Any]] = {
    "follower": {},
    "pushes": {"effort": 2.0},
    "leads": {"intent_lead": 0.3},
    "lags": {"intent_lead": -0.3},
    "passive": {"intent_gain": 0.0},
    "fatigue": {
        "effort": 2.0,
        "stiffness_schedule": _RAMP,
        "damping_schedule": _RAMP,
        "effort_schedule": {**_RAMP, "end_value": 0.2},
    },
    "anisotropic": {},
}
#: Rotated stiffness (and damping) ellipses of the full grid: anisotropy (major / minor) and
#: orientation of the major axis (deg from +x); K_h is the magnitude sqrt(det K).
ROTATED: dict[str, dict[str, float]] = {
    "rotated_2.5_120": {"anisotropy": 2.5, "orientation": 120.0},  # issue 22's person
    "rotated_2.5_45": {"anisotropy": 2.5, "orientation": 45.0},
    "rotated_4_30": {"anisotropy": 4.0, "orientation": 30.0},
}
#: The reactive people of the full grid (experiments/data/people_gallery.json): the slacker's
#: intent, effort and slacking (participation 0.5), the spastic person's reflex on a follower.
REACTIVE: dict[str, dict[str, Any]] = {
    "slacking": {"intent_gain": 0.6, "effort": 1.0, "slacking": {"gain": 0.1, "time_constant": 2.0}},
    "spastic": {"spasticity": {"damping": 30.0, "threshold": 0.01}},
}
HEADLINE_BEHAVIOURS = tuple(BEHAVIOURS)
FULL_BEHAVIOURS = (*BEHAVIOURS, *ROTATED, *REACTIVE)


def person(behaviour: str, k_h: float) -> dict[str, Any]:
    """The profile of a behaviour at stiffness ``k_h`` (N/m; x axis for the anisotropic one,
    the magnitude sqrt(det K) for a rotated ellipse)."""
    if behaviour in ROTATED:
        shape = ROTATED[behaviour]
        return {"stiffness": {"magnitude": k_h, **shape}, "damping": {"magnitude": 0.05 * k_h, **shape},
                "mass": MASS}  # fmt: skip
    extras = REACTIVE[behaviour] if behaviour in REACTIVE else BEHAVIOURS[behaviour]
    k = (k_h, k_h / ANISOTROPY) if behaviour == "anisotropic" else (k_h, k_h)
    return {"stiffness": list(k), "damping": [0.05 * v for v in k], "mass": MASS, **extras}


def estimator_spec(estimator: str | dict[str, Any]) -> str | dict[str, Any]:
    """What the env is given: a preset's name, an ablation's spec, or a spec as it is."""
    return ABLATIONS.get(estimator, estimator) if isinstance(estimator, str) else estimator


_TRACE = ["time", "k_x", "k_y", "b_x", "b_y", "k_hat_x", "k_hat_y", "b_hat_x", "b_hat_y", "e_x", "e_y"]
_TRACE += ["reward", "reward_power", "reward_error", "k_r_x", "k_r_y", "m_hat_x", "m_hat_y"]
_TRACE += ["k_xy", "b_xy", "k_hat_xy", "b_hat_xy", "b_spastic"]


def episode(
    behaviour: str,
    k_h: float,
    robot: str,
    estimator: str | dict[str, Any],
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    trace: bool = False,
) -> dict[str, Any]:
    """One 10 s episode; errors of K_hat and B_hat relative to the person's K_h(t), B_h(t)
    over what ran of t >= SETTLE (module docstring: stopped episodes)."""
    env = RehabArmEnv(estimator=estimator_spec(estimator), **(env_kwargs or {}))
    obs, info = env.reset(seed=seed, options={"human": person(behaviour, k_h)})
    policy = make_policy("adaptive" if robot == "adaptive" else f"constant:{robot}", env)
    rows = []
    terminated = False
    for _ in range(env.n_steps):
        action = policy.act(obs)
        obs, reward, terminated, _, info = env.step(action)
        theta = env.theta
        k_hat, b_hat = info["estimated_stiffness_matrix"], info["estimated_damping_matrix"]
        rows.append(
            (info["time"], *info["human_stiffness"], *info["human_damping"], *theta[:, 0], *theta[:, 1],
             *info["tracking_error"], reward, info["reward_power"], info["reward_error"],
             *info["robot_stiffness"], *(theta[:, 2] if theta.shape[1] > 2 else (math.nan, math.nan)),
             info["human_stiffness_matrix"][0, 1], info["human_damping_matrix"][0, 1], k_hat[0, 1],
             b_hat[0, 1], info["spastic_damping"])
        )  # fmt: skip
        if terminated:
            break
    stop = info.get("safety") if terminated else None
    df = pd.DataFrame(rows, columns=_TRACE)
    late = df[df.time >= SETTLE - 1e-9]
    out = {
        "behaviour": behaviour,
        "k_h": k_h,
        "k_h_x": float(df.k_x.iloc[0]),
        "k_h_y": float(df.k_y.iloc[0]),
        "b_h_x": float(df.b_x.iloc[0]),
        "b_h_y": float(df.b_y.iloc[0]),
        "robot": robot,
        "estimator": estimator if isinstance(estimator, str) else "custom",
        "probe_rms_mm": 1e3 * env.probe_config.amplitude,
        "seed": seed,
        **_errors(df, late),
        "tracking_rms_mm": 1e3 * float(np.sqrt(np.mean(df.e_x**2 + df.e_y**2))),
        "mean_reward": float(df.reward.mean()),
        "mean_reward_power": float(df.reward_power.mean()),
        "mean_reward_error": float(df.reward_error.mean()),
        "mean_robot_stiffness": float(df[["k_r_x", "k_r_y"]].to_numpy().mean()),
        "terminated": bool(terminated),
        **_matrix_errors(late),
        "k_h_xy": float(df.k_xy.iloc[0]),
        "b_h_xy": float(df.b_xy.iloc[0]),
        "safety_stop": "" if stop is None else str(stop["limit"]),
        "stop_time": math.nan if stop is None else float(stop["time"]),
    }
    if trace:
        out["trace"] = df
    return out


#: The per-episode error columns of :func:`_errors` (NaN where no sample has t >= SETTLE).
_ERROR_KEYS = ("k_err_median", "k_err_p90", "k_err_median_x", "k_err_median_y", "k_drift_memory",
               "k_h_min", "k_err_median_late", "b_err_median", "b_err_p90", "b_err_median_x",
               "b_err_median_y", "k_hat_median_x", "k_hat_median_y", "b_hat_median_x", "b_hat_median_y",
               "m_hat_median_x")  # fmt: skip
_MATRIX_KEYS = ("k_err_p90_x", "k_err_p90_y", "b_err_p90_x", "b_err_p90_y", "k_matrix_err_median",
                "k_matrix_err_p90", "b_matrix_err_median", "b_matrix_err_p90", "k_hat_median_xy",
                "b_hat_median_xy", "b_spastic_mean")  # fmt: skip


def _errors(df: pd.DataFrame, late: pd.DataFrame) -> dict[str, float]:
    """Relative errors of the diagonal K_hat, B_hat over ``late`` (the samples t >= SETTLE)
    against the person's K_h(t), B_h(t) (B_h plus the mean reflex damping of a spastic person)."""
    if late.empty:  # stopped before SETTLE: no reading
        return dict.fromkeys(_ERROR_KEYS, math.nan)
    k_true, b_true = late[["k_x", "k_y"]].to_numpy(), late[["b_x", "b_y"]].to_numpy()
    b_true = b_true + float(late.b_spastic.mean())  # + 0.0 (unchanged) without a reflex
    k_err = np.abs(late[["k_hat_x", "k_hat_y"]].to_numpy() - k_true) / k_true
    # how far the person's own K_h moves within one memory time of closed_loop (a floor for
    # any estimator that averages over that memory)
    memory = float(ESTIMATORS["closed_loop"]["memory_time"])
    k_then = np.stack([np.interp(late.time - memory, df.time, df[c]) for c in ("k_x", "k_y")], axis=1)
    k_drift = np.abs(k_then - k_true) / k_true
    b_err = np.abs(late[["b_hat_x", "b_hat_y"]].to_numpy() - b_true) / b_true
    at_late = late.time.to_numpy() >= LATE - 1e-9
    return {
        "k_err_median": float(np.median(k_err)),
        "k_err_p90": float(np.quantile(k_err, 0.9)),
        "k_err_median_x": float(np.median(k_err[:, 0])),
        "k_err_median_y": float(np.median(k_err[:, 1])),
        "k_drift_memory": float(np.median(k_drift)),
        "k_h_min": float(k_true.min()),
        "k_err_median_late": float(np.median(k_err[at_late])) if at_late.any() else math.nan,
        "b_err_median": float(np.median(b_err)),
        "b_err_p90": float(np.quantile(b_err, 0.9)),
        "b_err_median_x": float(np.median(b_err[:, 0])),
        "b_err_median_y": float(np.median(b_err[:, 1])),
        "k_hat_median_x": float(late.k_hat_x.median()),
        "k_hat_median_y": float(late.k_hat_y.median()),
        "b_hat_median_x": float(late.b_hat_x.median()),
        "b_hat_median_y": float(late.b_hat_y.median()),
        "m_hat_median_x": float(late.m_hat_x.median()),
    }


def matrix_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Relative error of 2x2 matrices in the spectral norm, ||X_hat - X||_2 / ||X||_2, over a
    leading axis (shapes (n, 2, 2))."""
    return np.linalg.norm(estimate - truth, ord=2, axis=(-2, -1)) / np.linalg.norm(
        truth, ord=2, axis=(-2, -1)
    )


def _matrices(late: pd.DataFrame, diag: tuple[str, str], off: str) -> np.ndarray:
    """The (n, 2, 2) symmetric matrices of ``late``'s columns ``diag`` and ``off``."""
    a, d, b = (late[c].to_numpy() for c in (*diag, off))
    return np.stack([np.stack([a, b], axis=-1), np.stack([b, d], axis=-1)], axis=-2)


def _matrix_errors(late: pd.DataFrame) -> dict[str, float]:
    """Per-axis 90th percentiles and the matrix-norm errors of K_hat and B_hat over ``late``."""
    if late.empty:
        return dict.fromkeys(_MATRIX_KEYS, math.nan)
    spastic = float(late.b_spastic.mean())
    k_true, b_true = late[["k_x", "k_y"]].to_numpy(), late[["b_x", "b_y"]].to_numpy() + spastic
    k_err = np.abs(late[["k_hat_x", "k_hat_y"]].to_numpy() - k_true) / k_true
    b_err = np.abs(late[["b_hat_x", "b_hat_y"]].to_numpy() - b_true) / b_true
    k_mat = matrix_error(
        _matrices(late, ("k_hat_x", "k_hat_y"), "k_hat_xy"), _matrices(late, ("k_x", "k_y"), "k_xy")
    )
    b_truth = _matrices(late, ("b_x", "b_y"), "b_xy") + spastic * np.eye(2)
    b_mat = matrix_error(_matrices(late, ("b_hat_x", "b_hat_y"), "b_hat_xy"), b_truth)
    return {
        "k_err_p90_x": float(np.quantile(k_err[:, 0], 0.9)),
        "k_err_p90_y": float(np.quantile(k_err[:, 1], 0.9)),
        "b_err_p90_x": float(np.quantile(b_err[:, 0], 0.9)),
        "b_err_p90_y": float(np.quantile(b_err[:, 1], 0.9)),
        "k_matrix_err_median": float(np.median(k_mat)),
        "k_matrix_err_p90": float(np.quantile(k_mat, 0.9)),
        "b_matrix_err_median": float(np.median(b_mat)),
        "b_matrix_err_p90": float(np.quantile(b_mat, 0.9)),
        "k_hat_median_xy": float(late.k_hat_xy.median()),
        "b_hat_median_xy": float(late.b_hat_xy.median()),
        "b_spastic_mean": spastic,
    }


def grid_jobs(
    seeds: int,
    base_seed: int,
    behaviours: tuple[str, ...] = HEADLINE_BEHAVIOURS,
    estimators: tuple[str, ...] = ESTIMATOR_NAMES,
) -> list[tuple]:
    """Every (behaviour, K_h, K_r, estimator, seed) of a grid (default: the headline's)."""
    return [
        (b, k, r, e, base_seed + s)
        for b in behaviours
        for k in STIFFNESSES
        for r in ROBOT
        for e in estimators
        for s in range(seeds)
    ]


CELL = ["behaviour", "k_h", "robot", "estimator"]
#: A cell's four readings, from the most lenient to the strictest: (name, column suffix).
#: Per cell, a reading is monotone in both its parts (the worst seed >= the median seed, the
#: 90th percentile over time >= the median), so the last is the strictest; the middle two
#: are not ordered with each other.
READINGS: tuple[tuple[str, str], ...] = (
    ("median seed, median over time", ""),
    ("worst seed, median over time", "_worst_seed"),
    ("median seed, 90th percentile over time", "_p90"),
    ("worst seed, 90th percentile over time", "_p90_worst_seed"),
)


def _worst(group: Any, columns: list[str]) -> pd.DataFrame:
    """The worst seed per cell: the largest value, NaN where any seed has none."""
    return group[columns].agg(lambda s: math.nan if s.isna().any() else s.max())


def _counted(summary: pd.DataFrame, x: Any, y: Any) -> np.ndarray:
    """The worse of the counted axes (K_aa >= AXIS_FLOOR; x where neither is)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    cy = summary.k_h_y.to_numpy() >= AXIS_FLOOR
    cx = (summary.k_h_x.to_numpy() >= AXIS_FLOOR) | ~cy
    return np.where(cx & cy, np.maximum(x, y), np.where(cy, y, x))


def summarize(runs: pd.DataFrame) -> pd.DataFrame:
    """Per cell: medians over seeds; the goal for closed_loop (K_h >= 30 N/m on an axis
    counts that axis); the probe's cost against FFRLS-robust (no probe) on the same person,
    seed and constant K_r (the estimator does not act on a constant K_r); then every reading
    of :data:`READINGS` (``k_err_counted``, ``b_err_counted``, ``k_matrix_err``,
    ``b_matrix_err`` with the reading's suffix) and the safety monitor's stops per cell."""
    metrics = ["k_err_median", "k_err_p90", "b_err_median", "b_err_p90", "k_err_median_x", "k_err_median_y"]
    metrics += ["tracking_rms_mm", "mean_reward", "mean_reward_power", "mean_reward_error"]
    metrics += ["k_drift_memory", "k_h_min", "k_err_median_late", "b_err_median_x", "b_err_median_y"]
    summary = runs.groupby(CELL, sort=False)[metrics].median().reset_index()
    # the goal is judged per axis: the worse of the axes whose K_h is >= 30 N/m (both axes
    # but for the anisotropic person's y at K_h = 30 and 100 N/m, where K_y = K_x / 3)
    group = runs.groupby(CELL, sort=False)
    axes = group[["k_h_x", "k_h_y", "k_h_xy"]].median().reset_index(drop=True)
    summary["k_err_counted"] = _counted(axes, summary.k_err_median_x, summary.k_err_median_y)
    summary["b_err_counted"] = _counted(axes, summary.b_err_median_x, summary.b_err_median_y)
    summary["meets_goal"] = np.where(
        summary.estimator.isin(GOAL_ESTIMATORS),
        (summary.k_err_counted <= GOAL_K) & (summary.b_err_counted <= GOAL_B),
        np.nan,
    )
    key = ["behaviour", "k_h", "robot", "seed"]
    probe = runs[runs.estimator == "closed_loop"].set_index(key)
    base = runs[runs.estimator == "FFRLS-robust"].set_index(key)
    cost = (
        probe[["tracking_rms_mm", "mean_reward"]] - base[["tracking_rms_mm", "mean_reward"]]
    ).reset_index()
    cost = cost[cost.robot != "adaptive"].groupby(["behaviour", "k_h", "robot"]).median().drop(columns="seed")
    cost = cost.rename(
        columns={"tracking_rms_mm": "probe_tracking_cost_mm", "mean_reward": "probe_reward_cost"}
    )
    summary = summary.merge(cost.reset_index().assign(estimator="closed_loop"), on=CELL, how="left")
    return pd.concat([summary, _readings(runs, axes)], axis=1)


def _readings(runs: pd.DataFrame, axes: pd.DataFrame) -> pd.DataFrame:
    """The columns :func:`summarize` adds after its first part, one row per cell in its order."""
    group = runs.groupby(CELL, sort=False)
    per_axis = ["k_err_median_x", "k_err_median_y", "k_err_p90_x", "k_err_p90_y", "b_err_median_x",
                "b_err_median_y", "b_err_p90_x", "b_err_p90_y"]  # fmt: skip
    matrix = ["k_matrix_err_median", "k_matrix_err_p90", "b_matrix_err_median", "b_matrix_err_p90"]
    med = group[per_axis + matrix].median().reset_index(drop=True)
    worst = _worst(group, per_axis + matrix).reset_index(drop=True)
    out = axes.copy()
    for q in ("k", "b"):
        for suffix, table, stat in (("", med, "median"), ("_worst_seed", worst, "median"),
                                    ("_p90", med, "p90"), ("_p90_worst_seed", worst, "p90")):  # fmt: skip
            if suffix:  # the median-seed, median-time axis reading is k_err_counted itself
                out[f"{q}_err_counted{suffix}"] = _counted(
                    axes, table[f"{q}_err_{stat}_x"], table[f"{q}_err_{stat}_y"]
                )
            out[f"{q}_matrix_err{suffix}"] = table[f"{q}_matrix_err_{stat}"].to_numpy()
    for c in ("k_err_p90_x", "k_err_p90_y"):
        out[c] = med[c].to_numpy()
    extra = group[
        ["k_hat_median_x", "k_hat_median_y", "k_hat_median_xy", "b_hat_median_xy", "b_spastic_mean"]
    ]
    out = pd.concat([out, extra.median().reset_index(drop=True)], axis=1)
    stops = group.safety_stop.agg(lambda s: [v for v in s.fillna("") if v])
    out["seeds"] = group.size().to_numpy()
    out["n_stops"] = stops.map(len).to_numpy()
    out["stop_limits"] = stops.map(lambda v: ";".join(sorted(set(v)))).to_numpy()
    out["n_stopped_early"] = group.k_err_median.agg(lambda s: int(s.isna().sum())).to_numpy()
    return out


@dataclass(frozen=True)
class HeadlineReading:
    """How many cells meet a goal under each reading, and the strictest readings that hold.

    Attributes:
        estimator: the estimator judged. measure: ``"axis"`` (the worse counted axis) or
            ``"matrix"`` (the spectral norm of the 2x2 error).
        goal_k, goal_b: the goal's relative errors of K and of B (None: K only).
        required: the fraction of cells the goal must hold in for a reading to hold.
        counts: (reading, cells within the goal, cells) for each of :data:`READINGS`.
        strictest: the strictest readings that hold (both middle ones where both hold and the
            strictest does not); empty where none holds.
    """

    estimator: str
    measure: str
    goal_k: float
    goal_b: float | None
    required: float
    counts: tuple[tuple[str, int, int], ...]
    strictest: tuple[str, ...]

    def within(self, reading: str) -> tuple[int, int]:
        """(cells within the goal, cells) at ``reading``."""
        return next((w, n) for name, w, n in self.counts if name == reading)

    def sentence(self) -> str:
        """One plain line with every reading's count and the strictest that holds."""
        goal = f"K within {self.goal_k:.0%}" + (
            "" if self.goal_b is None else f" and B within {self.goal_b:.0%}"
        )
        measure = "worst counted axis" if self.measure == "axis" else "matrix norm"
        parts = "; ".join(f"{w} of {n} at the {name}" for name, w, n in self.counts)
        holds = (
            " and ".join(self.strictest)
            if self.strictest
            else f"none (no reading reaches {self.required:.0%})"
        )
        return (
            f"`{self.estimator}`: {goal} ({measure}) in {parts}. The strictest reading that holds in at "
            f"least {self.required:.0%} of cells: {holds}."
        )


def _ok(summary: pd.DataFrame, measure: str, suffix: str, goal_k: float, goal_b: float | None) -> pd.Series:
    """Cells within the goal at one reading (NaN is not within)."""
    k = summary[f"k_err_counted{suffix}" if measure == "axis" else f"k_matrix_err{suffix}"]
    ok = k <= goal_k
    if goal_b is not None:
        ok &= summary[f"b_err_counted{suffix}" if measure == "axis" else f"b_matrix_err{suffix}"] <= goal_b
    return ok


def headline_reading(
    summary: pd.DataFrame,
    estimator: str = "closed_loop",
    measure: str = "axis",
    goal_k: float = GOAL_K,
    goal_b: float | None = GOAL_B,
    required: float = REQUIRED_FRACTION,
    behaviours: tuple[str, ...] | None = None,
) -> HeadlineReading:
    """The strictest reading at which ``estimator`` meets the goal in at least ``required``
    of its cells (of ``behaviours``, all by default), and every reading's count: the
    headline names this reading, not the most lenient one."""
    if measure not in ("axis", "matrix"):
        raise ValueError(f"measure={measure!r} is unknown; choose 'axis' or 'matrix'")
    cells = summary[summary.estimator == estimator]
    if behaviours is not None:
        cells = cells[cells.behaviour.isin(behaviours)]
    if cells.empty:
        raise ValueError(f"the summary has no cells of estimator {estimator!r} (behaviours {behaviours})")
    counts = tuple(
        (name, int(_ok(cells, measure, suffix, goal_k, goal_b).sum()), len(cells))
        for name, suffix in READINGS
    )
    holds = [w >= required * n for _, w, n in counts]
    names = [name for name, _ in READINGS]
    if holds[3]:
        strictest: tuple[str, ...] = (names[3],)
    elif holds[1] or holds[2]:
        strictest = tuple(name for name, h in zip(names[1:3], holds[1:3], strict=True) if h)
    else:
        strictest = (names[0],) if holds[0] else ()
    return HeadlineReading(estimator, measure, goal_k, goal_b, required, counts, strictest)


# ---------------------------------------------------------------- the probe's design
CHOICE_PEOPLE = [(b, k) for b in ("follower", "pushes", "leads", "passive") for k in (30.0, 300.0, 1000.0)]
CHOICE_ROBOT = ("10", "400")


def _variant(name: str, amplitude: float, band: tuple[float, float], **changes: Any) -> tuple[str, dict]:
    spec = dict(ESTIMATORS["closed_loop"])
    spec["probe"] = {**spec["probe"], "amplitude": amplitude, "f_low": band[0], "f_high": band[1]}
    spec["highpass_hz"] = band[0] / 2  # an octave below the band
    spec.update(changes)
    if not spec.get("with_mass", False):
        spec["lower"], spec["upper"] = spec["lower"][:2], spec["upper"][:2]
        spec["p0"] = spec["p0"][:2] if isinstance(spec["p0"], tuple) else spec["p0"]
    return name, spec


def choice_variants() -> list[tuple[str, dict, dict]]:
    """(variant, estimator spec, env kwargs): amplitudes and bands of the probe, the
    mass column off, and the sensor noise off (where the mass column's effect is bias only)."""
    default = ESTIMATORS["closed_loop"]["probe"]
    band = (default["f_low"], default["f_high"])
    out: list[tuple[str, dict[str, Any], dict[str, Any]]] = []
    for amp in (0.0005, 0.001, 0.002, 0.004):
        out.append((*_variant(f"{1e3 * amp:g} mm, {band[0]:g}-{band[1]:g} Hz", amp, band), {}))
    for b in ((0.4, 1.0), (0.8, 2.0), (1.0, 2.2), (1.6, 2.6)):  # 0.8-2 Hz: the band before issue 22
        out.append((*_variant(f"2 mm, {b[0]:g}-{b[1]:g} Hz", 0.002, b), {}))
    quiet = {"sensor_noise": {"encoder_std": 0.0, "force_std": 0.0}}
    out.append((*_variant("2 mm, no mass column", 0.002, band, with_mass=False), {}))
    out.append((*_variant("2 mm, noise off", 0.002, band), quiet))
    out.append((*_variant("2 mm, no mass column, noise off", 0.002, band, with_mass=False), quiet))
    unscaled = {"p0": 1e4}
    out.append((*_variant("2 mm, unscaled prior P(0) = 1e4 I", 0.002, band, **unscaled), {}))
    p0 = np.asarray(ESTIMATORS["closed_loop"]["p0"])
    for factor in (0.1, 10.0):
        out.append((*_variant(f"2 mm, prior P(0) x {factor:g}", 0.002, band, p0=tuple(p0 * factor)), {}))
    # a prior on the hand's mass at 1.5 kg: every simulated person has exactly that mass, so
    # this row shows what knowing it would buy; the preset does not use it (it carries the truth)
    out.append(
        (*_variant("2 mm, prior mean M = 1.5 kg (the truth)", 0.002, band, theta0=(0.0, 0.0, 1.5)), {})
    )
    for hp in (0.2, 0.6):
        name, spec = _variant(f"2 mm, high-pass {hp:g} Hz", 0.002, band)
        out.append((name, {**spec, "highpass_hz": hp}, {}))
    for memory in (1.0, 4.0):
        out.append((*_variant(f"2 mm, memory {memory:g} s", 0.002, band, memory_time=memory), {}))
    out.append(("FFRLS-robust, noise off", ESTIMATORS["FFRLS-robust"], quiet))
    out.append(("FFRLS-mass-offset, noise off", ESTIMATORS["FFRLS-mass-offset"], quiet))
    return out


def _choice_episode(variant: str, spec: dict, env_kwargs: dict, behaviour: str, k_h: float, robot: str,
                    seed: int) -> dict[str, Any]:  # fmt: skip
    return {"variant": variant, **episode(behaviour, k_h, robot, spec, seed, env_kwargs)}


#: The probe choice runs on seeds of its own, disjoint from the main grid's (which judges it).
CHOICE_SEED_OFFSET = 100


def probe_choice(out: Path, seeds: int = 2, base_seed: int = 0, write: bool = True) -> pd.DataFrame:
    """The measurement behind the probe: error and cost per variant (medians over cells)."""
    jobs = [
        (name, spec, kw, b, k, r, base_seed + CHOICE_SEED_OFFSET + s)
        for name, spec, kw in choice_variants()
        for b, k in CHOICE_PEOPLE
        for r in CHOICE_ROBOT
        for s in range(seeds)
    ]
    runs = pd.DataFrame(run_jobs(_choice_episode, jobs, "probe choice"))
    agg = {
        "k_err_median": "median",
        "b_err_median": "median",
        "k_err_p90": "median",
        "tracking_rms_mm": "median",
        "mean_reward": "median",
        "m_hat_median_x": "median",
    }
    table = runs.groupby("variant", sort=False).agg(agg).reset_index()
    worst = runs.groupby(["variant", "behaviour", "k_h", "robot"], sort=False).k_err_median.median()
    table["k_err_worst_cell"] = worst.groupby(level=0, sort=False).max().to_numpy()
    table["k_err_median_late"] = runs.groupby("variant", sort=False).k_err_median_late.median().to_numpy()
    table["k_bias_follower_300"] = (
        runs[(runs.behaviour == "follower") & (runs.k_h == 300.0)]
        .groupby("variant", sort=False)
        .k_hat_median_x.median()
        .reindex(table.variant)
        .to_numpy()
        - 300.0
    )
    if write:
        config = {
            "seeds": seeds,
            "offset": CHOICE_SEED_OFFSET,
            "people": CHOICE_PEOPLE,
            "robot": CHOICE_ROBOT,
        }
        write_table(table, out / "closed_loop_probe_choice.csv", config)
    return table


# ---------------------------------------------------------------- run and plot
def _config(seeds: int, base_seed: int, behaviours: tuple[str, ...], estimators: tuple[str, ...]) -> dict:
    """The ``.meta.json`` configuration of a grid."""
    config: dict[str, Any] = {
        "seeds": seeds,
        "base_seed": base_seed,
        "behaviours": {b: BEHAVIOURS[b] for b in behaviours if b in BEHAVIOURS},
        "stiffnesses": STIFFNESSES,
        "robot": ROBOT,
        "estimators": {name: ABLATIONS.get(name) or ESTIMATORS[name] for name in estimators},
        "settle_time": SETTLE,
        "goal": {"k_err_median": GOAL_K, "b_err_median": GOAL_B},
    }
    rotated = {b: ROTATED[b] for b in behaviours if b in ROTATED}
    reactive = {b: REACTIVE[b] for b in behaviours if b in REACTIVE}
    if rotated or reactive:
        config |= {"rotated": rotated, "reactive": reactive, "readings": [name for name, _ in READINGS],
                   "axis_floor": AXIS_FLOOR, "required_fraction": REQUIRED_FRACTION}  # fmt: skip
    return config


def run(
    out: Path,
    seeds: int = 3,
    base_seed: int = 0,
    write: bool = True,
    choice: bool = True,
    full: bool | None = None,
) -> pd.DataFrame:
    """The grid, its summary, the probe's design table (with ``choice``; without it
    closed_loop_probe_choice.csv is left as it is: ``rehab headline`` needs only the grid) and
    the figure. ``full`` (default: ``choice``, so ``rehab identification`` runs it and ``rehab
    headline`` does not) runs the full grid and writes its ``_full`` tables and figure beside
    the headline's, whose rows are its subset. Returns the summary of the grid that ran."""
    full = choice if full is None else full
    behaviours = FULL_BEHAVIOURS if full else HEADLINE_BEHAVIOURS
    estimators = FULL_ESTIMATOR_NAMES if full else ESTIMATOR_NAMES
    runs = pd.DataFrame(
        run_jobs(episode, grid_jobs(seeds, base_seed, behaviours, estimators), "identification")
    )
    headline = runs[runs.behaviour.isin(HEADLINE_BEHAVIOURS) & runs.estimator.isin(ESTIMATOR_NAMES)]
    headline = headline.reset_index(drop=True)
    summary = summarize(headline)
    full_summary = summarize(runs) if full else summary
    if write:
        config = _config(seeds, base_seed, HEADLINE_BEHAVIOURS, ESTIMATOR_NAMES)
        write_table(headline, out / "closed_loop_identification.csv", config)
        write_table(summary, out / "closed_loop_identification_summary.csv", config)
        if full:
            config = _config(seeds, base_seed, behaviours, estimators)
            write_table(runs, out / "closed_loop_identification_full.csv", config)
            write_table(full_summary, out / "closed_loop_identification_full_summary.csv", config)
            rotated = {
                name: episode("rotated_2.5_120", 300.0, "100", name, base_seed, trace=True)["trace"]
                for name in ("closed_loop", "closed_loop_full")
            }
            save_figure(plot_full(full_summary, rotated), out / "closed_loop_identification_full.png")
        if choice:
            probe_choice(out, base_seed=base_seed)
        traces = {
            name: episode("leads", 300.0, "100", name, base_seed, trace=True)["trace"]
            for name in ESTIMATOR_NAMES
        }
        save_figure(plot(summary, traces), out / "closed_loop_identification.png")
    return full_summary


def _error_maps(
    fig: Any, grid: Any, summary: pd.DataFrame, estimators: tuple[str, ...], behaviours: tuple[str, ...],
    column: str, label: str, rows: int = 1,
) -> None:  # fmt: skip
    """One error map per estimator (colour, log scale): ``column`` per behaviour x (K_h, K_r)."""
    columns = [(k, r) for k in STIFFNESSES for r in ROBOT]
    per_row = math.ceil(len(estimators) / rows)
    image = None
    for j, name in enumerate(estimators):
        ax = fig.add_subplot(grid[j // per_row, j % per_row])
        s = summary[summary.estimator == name].set_index(["behaviour", "k_h", "robot"])[column]
        values = np.array([[s.get((b, k, r), np.nan) for k, r in columns] for b in behaviours])
        image = ax.imshow(np.clip(values, 1e-3, 10), cmap="RdYlGn_r", norm=LogNorm(1e-2, 10))
        ax.set_title(name, fontsize=10)
        first = j % per_row == 0
        ax.set_yticks(range(len(behaviours)), list(behaviours) if first else [""] * len(behaviours))
        ax.set_xticks(range(len(columns)), [f"{k:g}|{r[0] if r == 'adaptive' else r}" for k, r in columns],
                      rotation=90, fontsize=6)  # fmt: skip
        ax.set_xlabel("K_h (N/m) | K_r (N/m, a = paper's law)", fontsize=7)
    assert image is not None
    fig.colorbar(image, ax=fig.axes, shrink=0.5, label=label)


def plot(summary: pd.DataFrame, traces: dict[str, pd.DataFrame]) -> plt.Figure:
    """Top: median relative error of K_hat per cell and estimator (colour, log scale);
    bottom: K_hat along x over one episode (leads the plan by 0.3 s, K_h = 300, K_r = 100)."""
    fig = plt.figure(figsize=(14, 8))
    grid = fig.add_gridspec(2, len(ESTIMATOR_NAMES), height_ratios=[1.3, 1])
    _error_maps(fig, grid, summary, ESTIMATOR_NAMES, HEADLINE_BEHAVIOURS, "k_err_counted",
                "median |K_hat - K_h| / K_h, t >= 3 s")  # fmt: skip
    ax = fig.add_subplot(grid[1, :])
    for name, df in traces.items():
        ax.plot(df.time, df.k_hat_x, label=name)
    df = next(iter(traces.values()))
    ax.plot(df.time, df.k_x, "k--", label="true K_h")
    ax.set_ylim(-500, 800)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("K_hat along x (N/m)")
    ax.set_title("a person who leads the plan by 0.3 s, K_h = 300 N/m, K_r = 100 N/m", fontsize=10)
    ax.legend(fontsize=8, ncol=5)
    ax.grid(alpha=0.3)
    return fig


def plot_full(summary: pd.DataFrame, traces: dict[str, pd.DataFrame]) -> plt.Figure:
    """The full grid. Top: the strictest reading of K_hat's matrix-norm error (worst seed,
    90th percentile over time) per cell and estimator; bottom: K_hat_xx and K_hat_xy over one
    episode of the 2.5 : 1 ellipse at 120 deg (K_h = 300 N/m, K_r = 100 N/m)."""
    fig = plt.figure(figsize=(16, 13))
    rows = 2
    grid = fig.add_gridspec(
        rows + 1, math.ceil(len(FULL_ESTIMATOR_NAMES) / rows), height_ratios=[1.3, 1.3, 1]
    )
    _error_maps(fig, grid, summary, FULL_ESTIMATOR_NAMES, FULL_BEHAVIOURS, "k_matrix_err_p90_worst_seed",
                "||K_hat - K||_2 / ||K||_2: worst seed, 90th percentile over t >= 3 s", rows)  # fmt: skip
    ax = fig.add_subplot(grid[rows, :])
    for name, df in traces.items():
        line = ax.plot(df.time, df.k_hat_x, label=f"{name}: K_hat_xx")[0]
        ax.plot(df.time, df.k_hat_xy, ":", color=line.get_color(), label=f"{name}: K_hat_xy")
    df = next(iter(traces.values()))
    ax.plot(df.time, df.k_x, "k--", label="true K_xx")
    ax.plot(df.time, df.k_xy, "k:", label="true K_xy")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("N/m")
    ax.set_title("a 2.5 : 1 stiffness ellipse at 120 deg, magnitude 300 N/m, K_r = 100 N/m", fontsize=10)
    ax.legend(fontsize=8, ncol=3)
    ax.grid(alpha=0.3)
    return fig
