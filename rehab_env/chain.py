"""The paper's control chain (Fig. 3) run at the control rate on a :class:`RehabPlant`.

    X_d (quintic plan) -> admittance filter M_r dx'' + B_r dx' + K_r dx = F_h
    -> X_r = X_d + dx -> inverse kinematics q_r -> motor targets theta = q_r + tau_f / K_s
    -> MuJoCo PD servos (at the physics rate)

With ``stiffness=None`` the admittance filter is bypassed (dx = 0): plain position control,
as in the paper's identification experiment (section 3.1).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from controllers.admittance import AdmittanceFilter
from controllers.joint_control import DeflectionCompensator
from controllers.kinematics import clamp_to_annulus, inverse_kinematics, reachable_annulus
from controllers.trajectory import Task
from rehab_env.plant import Measurement, RehabPlant

Array = NDArray[np.float64]

#: X_r is kept this far (m) inside the reachable annulus, away from the singular
#: stretched-out and folded postures; a workspace safety limit of the chain.
WORKSPACE_MARGIN = 0.02


class ControlChain:
    """Plan, admittance filter, IK and deflection-compensated motor commands.

    Args:
        plant: the MuJoCo plant to command.
        task: the planned movement.
        dt: control period (s), a multiple of the physics step.
        admittance_mass: M_r per axis (kg).
        admittance_damping: B_r per axis (N s/m).
        compensation_time_constant: low-pass of the deflection compensation (s).
        elbow: IK branch, +1 or -1.
    """

    def __init__(
        self,
        plant: RehabPlant,
        task: Task,
        dt: float,
        admittance_mass: ArrayLike = 5.0,
        admittance_damping: ArrayLike = 50.0,
        compensation_time_constant: float = 1.0,
        elbow: int = 1,
    ) -> None:
        self.plant, self.task, self.dt, self.elbow = plant, task, dt, elbow
        self.admittance = AdmittanceFilter(admittance_mass, admittance_damping, dt)
        self.compensator = DeflectionCompensator(plant.spring_stiffness, dt, compensation_time_constant)
        r_in, r_out = reachable_annulus(*plant.link_lengths)
        self._r_min, self._r_max = r_in + WORKSPACE_MARGIN, r_out - WORKSPACE_MARGIN
        self.reference = task.start.copy()

    def reset(self) -> None:
        """Zero the admittance state and the compensation filter."""
        self.admittance.reset()
        self.compensator.reset()
        self.reference = self.task.start.copy()

    def step(self, t: float, meas: Measurement, stiffness: ArrayLike | None) -> Array:
        """Command the motors for the next period from the measurement at ``t`` (s).

        Returns the reference X_r (m) the arm is sent to for ``t + dt``.
        """
        x_d = self.task.evaluate(t + self.dt)[0]
        dx = np.zeros(2) if stiffness is None else self.admittance.step(meas.interaction_force, stiffness)
        self.reference = clamp_to_annulus(x_d + dx, self._r_min, self._r_max)
        q_r = inverse_kinematics(self.reference, *self.plant.link_lengths, elbow=self.elbow)
        self.plant.command_motors(self.compensator(q_r, meas.joint_torque), self.dt)
        return self.reference
