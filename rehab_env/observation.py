"""RehabArm-v1's observation, from the chain's v0 observation and the plan table.

``RehabArmEnv(observation="v1")`` (the default of ``RehabArm-v1``) shows a policy nothing
absolute: the tracking error, the plan's next points and its target relative to the handle,
the velocities, the plan's direction, the force, K_r, the estimate and the time to go
(:func:`controllers.observation.fill_observation_v1`, the layout's table). It is computed from
the v0 observation the compiled chain writes (the handle position, velocity, force, K_r and
estimate as the policy sees them) and the plan table, so the physics and every other number
of an episode are the same under either observation.

:func:`fill_observation_v1` is written once in :mod:`controllers.observation` (plain scalar
Python); :func:`observe_v1` is it compiled with numba over the arms, and
:func:`observe_v1_reference` the same loop in Python (the test that they agree bit for bit).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from controllers.observation import OBS_FIELDS, fill_observation_v1
from rehab_env.hotpath import jit

_fill_v1 = jit(fill_observation_v1)

# the v0 fields the v1 observation reads (controllers.observation.OBS_FIELDS)
_X, _V = OBS_FIELDS["position"].start, OBS_FIELDS["velocity"].start
_F, _K = OBS_FIELDS["interaction_force"].start, OBS_FIELDS["robot_stiffness"].start
_KH, _BH = OBS_FIELDS["estimated_stiffness"].start, OBS_FIELDS["estimated_damping"].start


@jit
def observe_v1(obs0, plan, step, rows, ahead, total_time, control_dt, out):  # type: ignore[no-untyped-def]
    """The v1 observations ``out[i]`` (float32) of the arms ``rows`` from their v0
    observations ``obs0[i]``, the plan table ``plan`` (rows per control step), each arm's
    control step ``step[i]``, the plan rows ``ahead`` and the task's ``total_time`` (s)."""
    for k in range(rows.shape[0]):
        i = rows[k]
        o, m = obs0[i], step[i]
        _fill_v1(out[i], o[_X], o[_X + 1], o[_V], o[_V + 1], plan, m, ahead, o[_F], o[_F + 1], o[_K],
                 o[_K + 1], o[_KH], o[_KH + 1], o[_BH], o[_BH + 1], total_time - m * control_dt)  # fmt: skip


def observe_v1_reference(
    obs0: NDArray[np.float32],
    plan: NDArray[np.float64],
    step: NDArray[np.int64],
    rows: NDArray[np.int64],
    ahead: NDArray[np.int64],
    total_time: float,
    control_dt: float,
    out: NDArray[np.float32],
) -> None:
    """:func:`observe_v1` in plain Python (numpy scalars): the reference it is tested against."""
    for i in rows:
        o, m = obs0[i], int(step[i])
        fill_observation_v1(out[i], o[_X], o[_X + 1], o[_V], o[_V + 1], plan, m, ahead, o[_F], o[_F + 1],
                            o[_K], o[_K + 1], o[_KH], o[_KH + 1], o[_BH], o[_BH + 1],
                            total_time - m * control_dt)  # fmt: skip
