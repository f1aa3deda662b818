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


# ------------------------------------------------------------------ RehabArm-v1's observation
#: How far ahead (s) RehabArm-v1 shows the plan: three points the handle should reach next.
LOOKAHEAD_S: tuple[float, float, float] = (0.2, 0.5, 1.0)

OBS_V1_FIELDS: dict[str, slice] = {
    "tracking_error": slice(0, 2),
    "velocity": slice(2, 4),
    "desired_velocity": slice(4, 6),
    "direction": slice(6, 8),
    "plan_ahead": slice(8, 14),
    "target": slice(14, 16),
    "interaction_force": slice(16, 18),
    "robot_stiffness": slice(18, 20),
    "estimated_stiffness": slice(20, 22),
    "estimated_damping": slice(22, 24),
    "time_to_go": slice(24, 25),
}
OBS_V1_SIZE = 25
#: The layouts by name: RehabArmEnv(observation=...) picks one.
OBSERVATIONS: dict[str, tuple[dict[str, slice], int]] = {
    "v0": (OBS_FIELDS, OBS_SIZE),
    "v1": (OBS_V1_FIELDS, OBS_V1_SIZE),
}


def lookahead_rows(control_dt: float, horizons: tuple[float, ...] = LOOKAHEAD_S) -> list[int]:
    """The plan table's rows (control steps of ``control_dt`` s) ``horizons`` (s) ahead."""
    return [int(round(h / control_dt)) for h in horizons]


def fill_observation_v1(  # type: ignore[no-untyped-def]
    o, x0, x1, v0, v1, plan, m, ahead, f0, f1, k0, k1, kh0, kh1, bh0, bh1, time_to_go
):
    """RehabArm-v1's observation into ``o`` (float32, :data:`OBS_V1_SIZE`): nothing absolute,
    so a policy is not tied to one path (issue 24 item 5).

    | index | name | unit |
    |---|---|---|
    | 0-1 | tracking error e = X_d(t) - x | m |
    | 2-3 | handle velocity (state-variable filter) | m/s |
    | 4-5 | desired velocity V_d(t) | m/s |
    | 6-7 | the plan's direction d(t) (unit vector) | 1 |
    | 8-13 | the plan's next points relative to the handle, X_d(t + h) - x, h = :data:`LOOKAHEAD_S` | m |
    | 14-15 | the target (the plan's last point) relative to the handle | m |
    | 16-17 | measured interaction force F_h (person on robot) | N |
    | 18-19 | current robot stiffness K_r | N/m |
    | 20-21 | estimated human stiffness K_h_hat | N/m |
    | 22-23 | estimated human damping B_h_hat | N s/m |
    | 24 | time to go, max(T - t, 0) | s |

    ``(x0, x1)`` is the measured handle position (m), ``(v0, v1)`` its filtered velocity;
    ``plan`` the plan table (rows per control step, columns x_d, v_d, d) and ``m`` the row now;
    ``ahead`` the rows ahead (:func:`lookahead_rows`), clipped to the table's last row. Plain
    scalar Python: the numpy reference calls it as it is and :mod:`rehab_env.hotpath` compiles
    it with numba (written once)."""
    last = plan.shape[0] - 1
    o[0], o[1] = plan[m, 0] - x0, plan[m, 1] - x1
    o[2], o[3] = v0, v1
    o[4], o[5] = plan[m, 2], plan[m, 3]
    o[6], o[7] = plan[m, 4], plan[m, 5]
    for k in range(3):
        r = min(m + ahead[k], last)
        o[8 + 2 * k], o[9 + 2 * k] = plan[r, 0] - x0, plan[r, 1] - x1
    o[14], o[15] = plan[last, 0] - x0, plan[last, 1] - x1
    o[16], o[17] = f0, f1
    o[18], o[19] = k0, k1
    o[20], o[21] = kh0, kh1
    o[22], o[23] = bh0, bh1
    o[24] = max(time_to_go, 0.0)
