"""The environment's observation vector, as a layout both sides agree on (plain data).

Every policy, analytic or learned, sees the same float32 vector. Units SI.

| index | name | unit |
|---|---|---|
| 0-1 | handle position x, y (forward kinematics of the link encoders) | m |
| 2-3 | handle velocity (state-variable filter) | m/s |
| 4-5 | desired position X_d | m |
| 6-7 | desired velocity | m/s |
| 8-9 | tracking error e = X_d - x | m |
| 10-11 | measured interaction force F_h (person on robot) | N |
| 12 | phase t / T | 1 |
| 13-14 | current robot stiffness K_r | N/m |
| 15-16 | estimated human stiffness K_h_hat | N/m |
| 17-18 | estimated human damping B_h_hat | N s/m |
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

OBS_FIELDS: dict[str, slice] = {
    "position": slice(0, 2),
    "velocity": slice(2, 4),
    "desired_position": slice(4, 6),
    "desired_velocity": slice(6, 8),
    "tracking_error": slice(8, 10),
    "interaction_force": slice(10, 12),
    "phase": slice(12, 13),
    "robot_stiffness": slice(13, 15),
    "estimated_stiffness": slice(15, 17),
    "estimated_damping": slice(17, 19),
}
OBS_SIZE = 19


def build_observation(
    position: ArrayLike,
    velocity: ArrayLike,
    desired_position: ArrayLike,
    desired_velocity: ArrayLike,
    force: ArrayLike,
    phase: ArrayLike,
    robot_stiffness: ArrayLike,
    estimate: ArrayLike,
) -> NDArray[np.float32]:
    """The float32 observation(s), shape (..., OBS_SIZE), from signals of shape (..., 2),
    ``phase`` of shape (...) and the estimate ``[K, B, ...]`` per axis, shape (..., 2, n)."""
    position, desired_position = np.asarray(position), np.asarray(desired_position)
    estimate = np.asarray(estimate)
    obs = np.empty(position.shape[:-1] + (OBS_SIZE,), dtype=np.float32)
    obs[..., OBS_FIELDS["position"]] = position
    obs[..., OBS_FIELDS["velocity"]] = velocity
    obs[..., OBS_FIELDS["desired_position"]] = desired_position
    obs[..., OBS_FIELDS["desired_velocity"]] = desired_velocity
    obs[..., OBS_FIELDS["tracking_error"]] = desired_position - position
    obs[..., OBS_FIELDS["interaction_force"]] = force
    obs[..., OBS_FIELDS["phase"]] = np.minimum(np.asarray(phase, dtype=float), 1.0)[..., None]
    obs[..., OBS_FIELDS["robot_stiffness"]] = robot_stiffness
    obs[..., OBS_FIELDS["estimated_stiffness"]] = estimate[..., 0]
    obs[..., OBS_FIELDS["estimated_damping"]] = estimate[..., 1]
    return obs
