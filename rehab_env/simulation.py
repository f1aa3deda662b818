"""A plain (non-Gymnasium) closed loop: the paper's position chain with a person attached.

Plan X_d (quintic) -> inverse kinematics q_d -> motor set-points that compensate the
measured spring deflection, theta = q_d + tau_f/K_s (tau_f: low-passed joint torque,
:class:`~controllers.joint_control.DeflectionCompensator`) -> MuJoCo PD servos, with the person
of a :class:`~rehab_env.human.HumanProfile` pulling on the handle. Used by the demo and
as the reference the Gymnasium environment builds on.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from controllers.joint_control import DeflectionCompensator
from controllers.kinematics import inverse_kinematics
from controllers.trajectory import Task
from rehab_env.human import Human, HumanProfile
from rehab_env.plant import RehabPlant, SensorNoise


def simulate_position_control(
    task: Task,
    profile: HumanProfile,
    seed: int = 0,
    control_rate: float = 100.0,
    noise: SensorNoise | None = None,
    plant: RehabPlant | None = None,
    compensation_time_constant: float = 0.5,
) -> pd.DataFrame:
    """Run ``task`` under joint position control with the person attached.

    Returns one row per control step (time in s, SI units): desired and measured
    handle position, interaction force, joint torques, spring deflection, the
    person's stiffness and intent.
    """
    plant = plant or RehabPlant()
    noise = noise or SensorNoise()
    rng = np.random.default_rng(seed)
    human = Human(profile, task, rng)
    n_sub = int(round(1.0 / (control_rate * plant.timestep)))
    if n_sub < 1 or abs(n_sub * plant.timestep * control_rate - 1.0) > 1e-9:
        raise ValueError(
            f"control_rate {control_rate} Hz must divide the physics rate {1 / plant.timestep:g} Hz"
        )
    dt = n_sub * plant.timestep
    compensate = DeflectionCompensator(plant.spring_stiffness, dt, compensation_time_constant)
    plant.reset(task.start)
    plant.set_hand_mass(profile.mass)
    rows = []
    for k in range(int(round(task.total_time / dt)) + 1):
        t = k * dt
        state = human.state(t)
        plant.set_human(state.stiffness, state.damping, state.intent, state.effort)
        meas = plant.measure(rng, noise)
        x_d = task.evaluate(t)[0]
        rows.append(_row(t, x_d, meas, plant, state))
        q_next = inverse_kinematics(task.evaluate(t + dt)[0], *plant.link_lengths)
        plant.command_motors(compensate(q_next, meas.joint_torque), dt)
        plant.step(n_sub)
    return pd.DataFrame(rows)


def _row(t, x_d, meas, plant, state) -> dict[str, float]:
    x, f = plant.handle_position(), meas.interaction_force
    tau, delta = plant.joint_torque(), plant.spring_deflection()
    return {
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
