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
