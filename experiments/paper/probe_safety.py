"""Why the identification probe could destabilise the loop, and what the gated probe costs.

Issue 22 found one closed-loop episode that oscillated to 58 N: the ``closed_loop``
estimator's probe against the softest robot (K_r = 10 N/m) and a person whose intent steps
3 cm sideways between t = 3 and 7 s. ``rehab probe-safety`` measures the mechanism and the
fix (docs/identification.md, "The probe and the loop's safety") and writes:

- ``results/probe_safety.csv``: that person (and, without a probe, one stepping 5 cm
  sideways), seeds 0-9, K_r = 10 N/m, with the probe before
  the fix (2 mm, 0.8-2 Hz, ungated), the gated probe of today (2 mm, 0.6-1.4 Hz,
  :mod:`controllers.probe`) and none; the safety monitor off so that the episode runs to
  its end, and every control step read (action rate = control rate, the action held):
  peak force (N), peak speed (m/s), lowest distance from the shoulder (m), the first limit
  of the monitor's defaults crossed and when, and the share of control steps after the
  intent's release (t >= 7 s) in which the shoulder motor's torque sits at its 19 N m limit;
- ``results/probe_cost.csv``: the probe's cost and what it buys: the gallery and the first
  10 held-out people under constant K_r of 10, 100 and 400 N/m, each probe and none, same
  seed: eq. 8's mean reward (the cost is the paired difference to no probe), the median
  relative error of K_hat and B_hat over t >= 3 s, and the peak force.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from controllers.identification import ESTIMATORS
from controllers.kinematics import reachable_annulus
from controllers.safety import LIMITS, SafetyLimits, first_violation
from controllers.stiffness import stiffness_to_action
from experiments.evaluation.heldout import load as load_heldout
from experiments.io import write_table
from experiments.parallel import run_jobs
from rehab_env.env import RehabArmEnv
from rehab_env.human import gallery

#: Issue 22's person: the default one with a 3 cm sideways intent between t = 3 and 7 s.
SIDESTEP: dict[str, Any] = {
    "intent_offset": [0, 0.03],
    "intent_offset_schedule": {"kind": "window", "value": 0, "end_value": 1, "t_start": 3, "t_end": 7},
}
#: The same person stepping 5 cm sideways: run without any probe, the chain's own limit.
WIDE = 0.05
RELEASE = 7.0  # s: the intent's release
BEFORE, GATED, NONE = "before (0.8-2 Hz, ungated)", "gated (0.6-1.4 Hz)", "none"
#: The gate's parts alone (the ablation): the lower band ungated, and the old band with only
#: the plan-radius scaling (no fade: its thresholds out of reach) or only the fade and freeze
#: (no scaling: a reference radius of 1 um).
BAND_ONLY, RADIUS_ONLY, FADE_ONLY = (
    "0.6-1.4 Hz, ungated",
    "0.8-2 Hz, plan-radius scaling only",
    "0.8-2 Hz, fade and freeze only",
)
_OLD = {"amplitude": 0.002, "f_low": 0.8, "f_high": 2.0}
_NO_FADE = {"speed_gate": (1e6, 2e6), "force_gate": (1e6, 2e6)}
#: The probes compared: before issue 22's fix, today's default, the gate's parts, none.
PROBES: dict[str, dict[str, Any] | None] = {
    BEFORE: {**_OLD, "gated": False},
    GATED: dict(ESTIMATORS["closed_loop"]["probe"]),
    BAND_ONLY: {**ESTIMATORS["closed_loop"]["probe"], "gated": False},
    RADIUS_ONLY: {**_OLD, "gated": True, **_NO_FADE},
    FADE_ONLY: {**_OLD, "gated": True, "r_ref": 1e-6},
    NONE: None,
}
ROBOT = (10.0, 100.0, 400.0)
SETTLE = 3.0  # s: identification errors over t >= SETTLE


def estimator(probe: str) -> dict[str, Any]:
    """The ``closed_loop`` estimator with probe ``probe`` of :data:`PROBES` (amplitude 0: none)."""
    spec = dict(ESTIMATORS["closed_loop"])
    spec["probe"] = PROBES[probe] or {**spec["probe"], "amplitude": 0.0}
    return spec


def sidestep_episode(probe: str, seed: int, offset: float = 0.03) -> dict[str, Any]:
    """One episode of the sidestep person (``offset`` m sideways) at K_r = 10 N/m, every
    control step read."""
    env = RehabArmEnv(estimator=estimator(probe), action_rate=100.0, safety=False)
    env.reset(seed=seed, options={"human": {**SIDESTEP, "intent_offset": [0, offset]}})
    action = stiffness_to_action(np.full(2, 10.0), env.k_min, env.k_max).astype(np.float32)
    limits, (r_in, r_out) = SafetyLimits(), reachable_annulus(*env.plant.link_lengths)
    shoulder = env.plant.model.actuator("servo_1").id  # the shoulder's servo (rehab_arm.xml)
    torque_limit = float(env.plant.model.actuator_forcerange[shoulder, 1])
    peak_f = peak_v = 0.0
    r_min, crossed, crossed_at, saturated, after = math.inf, "", math.nan, 0, 0
    for _ in range(env.n_steps):
        _, _, terminated, _, info = env.step(action)
        f, v = info["interaction_force"], info["handle_velocity"]
        x, q = env.plant.handle_position(), env.plant.link_angles()
        peak_f, peak_v = max(peak_f, float(np.hypot(*f))), max(peak_v, float(np.hypot(*v)))
        r_min = min(r_min, float(np.hypot(*x)))
        code, _ = first_violation(limits.max_force, limits.max_speed, r_in + limits.workspace_margin,
                                  r_out - limits.workspace_margin, *limits.joint_bounds(), limits.min_energy,
                                  False, f[0], f[1], v[0], v[1], x[0], x[1], q[0], q[1],
                                  float(info["energy_margin"]))  # fmt: skip
        if code and not crossed:
            crossed, crossed_at = LIMITS[code - 1][0], float(info["time"])
        if info["time"] >= RELEASE - 1e-9:
            after += 1
            saturated += abs(float(env.plant.data.actuator_force[shoulder])) >= 0.999 * torque_limit
        if terminated:
            break
    return {
        "probe": probe,
        "offset": offset,
        "seed": seed,
        "peak_force": peak_f,
        "peak_speed": peak_v,
        "min_radius": r_min,
        "crossed": crossed,
        "crossed_at": crossed_at,
        "shoulder_saturated_after_release": saturated / max(after, 1),
    }


def cost_episode(person: str, profile: dict[str, Any], k_r: float, probe: str, seed: int) -> dict[str, Any]:
    """One episode of ``person`` at constant K_r (N/m) with ``probe``: reward, identification."""
    env = RehabArmEnv(estimator=estimator(probe))
    env.reset(seed=seed, options={"human": profile})
    action = stiffness_to_action(np.full(2, k_r), env.k_min, env.k_max).astype(np.float32)
    rewards, k_err, b_err, peak, stop = [], [], [], 0.0, ""
    for _ in range(env.n_steps):
        _, reward, terminated, _, info = env.step(action)
        rewards.append(reward)
        peak = max(peak, float(np.hypot(*info["interaction_force"])))
        if info["time"] >= SETTLE - 1e-9:
            k, b = info["human_stiffness"], info["human_damping"]
            k_err.append(np.abs(info["estimated_stiffness"] - k) / k)
            b_err.append(np.abs(info["estimated_damping"] - b) / b)
        if terminated:
            stop = info.get("safety", {}).get("limit", "diverged")
            break
    return {
        "person": person,
        "robot_stiffness": k_r,
        "probe": probe,
        "seed": seed,
        "mean_reward": float(np.mean(rewards)),
        "k_err_median": float(np.median(k_err)) if k_err else math.nan,
        "b_err_median": float(np.median(b_err)) if b_err else math.nan,
        "peak_force": peak,
        "safety_stop": stop,
    }


def people(n_heldout: int = 10) -> list[tuple[str, dict[str, Any]]]:
    """The gallery and the first ``n_heldout`` held-out people: (name, profile)."""
    out = [(name, entry["profile"]) for name, entry in gallery().items()]
    return out + [(p["id"], p["profile"]) for p in load_heldout()[:n_heldout]]


def run(
    out: Path, seeds: int = 10, n_heldout: int = 10, workers: int | None = None
) -> dict[str, pd.DataFrame]:
    """Both tables (module docstring), written to ``out``."""
    jobs_side = [(p, s, 0.03) for p in PROBES for s in range(seeds)] + [(NONE, s, WIDE) for s in range(seeds)]
    side = run_jobs(sidestep_episode, jobs_side, "probe: sidestep", workers)
    sidestep = pd.DataFrame(side)
    jobs = [(name, prof, k, p, 0) for name, prof in people(n_heldout) for k in ROBOT for p in PROBES]
    cost = pd.DataFrame(run_jobs(cost_episode, jobs, "probe: cost", workers))
    config = {"seeds": seeds, "n_heldout": n_heldout, "probes": PROBES, "robot": ROBOT, "settle": SETTLE}
    write_table(sidestep, out / "probe_safety.csv", config)
    write_table(cost, out / "probe_cost.csv", config)
    return {"sidestep": sidestep, "cost": cost}


def probe_costs(cost: pd.DataFrame) -> pd.DataFrame:
    """Per probe: the median over people and K_r of its paired cost (mean reward with it minus
    without, same person, K_r and seed), the median K and B errors, and the episodes stopped."""
    key = ["person", "robot_stiffness", "seed"]
    none = cost[cost.probe == "none"].set_index(key).mean_reward
    rows = []
    for probe, g in cost[cost.probe != "none"].groupby("probe", sort=False):
        diff = g.set_index(key).mean_reward - none.reindex(g.set_index(key).index)
        rows.append(
            {
                "probe": probe,
                "median_cost": float(diff.median()),
                "k_err_median": float(g.k_err_median.median()),
                "b_err_median": float(g.b_err_median.median()),
                "stops": int((g.safety_stop.fillna("") != "").sum()),
                "episodes": len(g),
            }
        )
    return pd.DataFrame(rows)
