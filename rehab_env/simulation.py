"""A plain (non-Gymnasium) closed loop: the paper's chain with a person attached.

:func:`run_episode` steps the plant at the physics rate and the
:class:`~rehab_env.chain.ControlChain` at the control rate, with the person of a
:class:`~rehab_env.human.HumanProfile` on the handle. A ``stiffness`` callback gives the
robot's K_r (None: position control); ``observers`` see every measurement and add
columns to the log (the identification experiments use them).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from controllers.trajectory import Task
from rehab_env.chain import ControlChain
from rehab_env.human import Human, HumanProfile, HumanState
from rehab_env.plant import Measurement, RehabPlant, SensorNoise

StiffnessFn = Callable[[float, Measurement], np.ndarray | None]
Observer = Callable[[float, Measurement, HumanState], dict[str, float]]


def substeps(control_rate: float, timestep: float) -> int:
    """Physics steps per control period; the rate must divide the physics rate."""
    n = int(round(1.0 / (control_rate * timestep)))
    if n < 1 or abs(n * timestep * control_rate - 1.0) > 1e-9:
        raise ValueError(f"control_rate {control_rate} Hz must divide the physics rate {1 / timestep:g} Hz")
    return n


def run_episode(
    task: Task,
    profile: HumanProfile,
    seed: int = 0,
    stiffness: StiffnessFn | None = None,
    observers: Sequence[Observer] = (),
    control_rate: float = 100.0,
    noise: SensorNoise | None = None,
    plant: RehabPlant | None = None,
    person: Any = None,
    **chain_kwargs: Any,
) -> pd.DataFrame:
    """Run ``task`` once; one row per control step (SI units, time in s).

    ``person`` replaces the :class:`~rehab_env.human.Human` built from ``profile`` by any
    object with ``state(t) -> HumanState`` (e.g. a pure external load); ``profile`` still
    gives the hand mass.
    """
    plant = plant or RehabPlant()
    noise = noise or SensorNoise()
    rng = np.random.default_rng(seed)
    human = person if person is not None else Human(profile, task, rng)
    n_sub = substeps(control_rate, plant.timestep)
    dt = n_sub * plant.timestep
    chain = ControlChain(plant, task, dt, **chain_kwargs)
    plant.reset(task.start, elbow=chain.elbow)
    plant.set_hand_mass(profile.mass)
    rows = []
    for k in range(int(round(task.total_time / dt)) + 1):
        t = k * dt
        state = human.state(t)
        # the full impedance matrices and the tremor (a pair gives a x + 0 y: the old numbers)
        plant.set_human(
            state.stiffness_matrix, state.damping_matrix, state.intent, state.effort + state.tremor
        )
        meas = plant.measure(rng, noise)
        row = _row(t, task.evaluate(t)[0], meas, plant, state)
        row["x_reference"], row["y_reference"] = chain.reference
        k_r = None if stiffness is None else stiffness(t, meas)
        for observe in observers:
            row.update(observe(t, meas, state))
        chain.step(t, meas.interaction_force, meas.joint_torque, k_r)
        if k_r is not None:
            row["robot_stiffness_x"], row["robot_stiffness_y"] = np.broadcast_to(k_r, (2,))
        rows.append(row)
        plant.step(n_sub)
    return pd.DataFrame(rows)


def simulate_position_control(
    task: Task, profile: HumanProfile, seed: int = 0, **kwargs: Any
) -> pd.DataFrame:
    """:func:`run_episode` under plain position control (no admittance)."""
    return run_episode(task, profile, seed, stiffness=None, **kwargs)


def _row(
    t: float, x_d: np.ndarray, meas: Measurement, plant: RehabPlant, state: HumanState
) -> dict[str, float]:
    x, f = plant.handle_position(), meas.interaction_force
    tau, delta, q = plant.joint_torque(), plant.spring_deflection(), plant.link_angles()
    return {
        "q_1": q[0],
        "q_2": q[1],
        "time": t,
        "x_desired": x_d[0],
        "y_desired": x_d[1],
        "x": x[0],
        "y": x[1],
        "x_measured": meas.handle_position[0],
        "y_measured": meas.handle_position[1],
        "force_x": f[0],
        "force_y": f[1],
        "torque_1": tau[0],
        "torque_2": tau[1],
        "deflection_1": delta[0],
        "deflection_2": delta[1],
        "human_stiffness_x": state.stiffness[0],
        "human_stiffness_y": state.stiffness[1],
        "intent_x": state.intent[0],
        "intent_y": state.intent[1],
    }
