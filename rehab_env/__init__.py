"""MuJoCo plant and Gymnasium environment of the flexible-joint rehabilitation robot.

``import rehab_env`` registers ``rehab_env/RehabArm-v0`` and ``rehab_env/RehabArm-v1``
(a person and a task drawn at every reset, an observation relative to the handle). v0:
``gymnasium.make`` gives one arm, ``gymnasium.make_vec(ENV_ID, num_envs=N)`` the native batch
(:class:`rehab_env.vector.RehabArmVectorEnv`, compiled chain and batched physics),
``vectorization_mode="sync"`` N single environments. Nothing here imports
stable-baselines3: the same arms as an SB3 ``VecEnv`` are :class:`agents.vec_env.BatchedRehabArm`.

Modules:
    plant       the MuJoCo plant (rehab_arm.xml): named measurements, the person as controls
    human       the simulated person: impedance, intent, effort, schedules, distributions
    chain       ChainConfig (the chain's settings) and ControlChain (the chain in numpy)
    hotpath     the chain compiled with numba for N arms: one call per action, physics included
    mjc         MuJoCo's C mj_step called from numba, and the arms' MjModel / MjData pointers
    reference   the environment's episode in numpy, the reference of the compiled chain
    observation RehabArm-v1's observation from the chain's v0 observation and the plan (compiled)
    env         RehabArmEnv (Gymnasium) and its registered entry points (v0, v1)
    vector      N arms: BatchedArms (SB3's VecEnv interface, no SB3) and RehabArmVectorEnv (Gymnasium)
    simulation  plain simulations under position control (demo, Table 2)
"""

import gymnasium

from rehab_env.human import Human, HumanProfile, Schedule, profile_from_participation
from rehab_env.plant import Measurement, RehabPlant, SensorNoise

__all__ = [
    "Human",
    "HumanProfile",
    "Measurement",
    "RehabPlant",
    "Schedule",
    "SensorNoise",
    "profile_from_participation",
]

ENV_ID = "rehab_env/RehabArm-v0"
if ENV_ID not in gymnasium.registry:
    # The creator wraps the env in a TimeLimit of task time x action rate, so the limit is
    # right for any task or action_rate passed to gymnasium.make (100 steps by default).
    gymnasium.register(
        id=ENV_ID,
        entry_point="rehab_env.env:make_rehab_arm",
        vector_entry_point="rehab_env.vector:RehabArmVectorEnv",
        disable_env_checker=False,
    )
#: RehabArm-v1: v0's physics and rewards, a person and a task drawn at every reset, and an
#: observation relative to the handle (rehab_env.env.V1_DEFAULTS). The batched arms share one
#: plan, so its vector form is N single environments (``vectorization_mode="sync"``).
ENV_ID_V1 = "rehab_env/RehabArm-v1"
if ENV_ID_V1 not in gymnasium.registry:
    gymnasium.register(id=ENV_ID_V1, entry_point="rehab_env.env:make_rehab_arm_v1", disable_env_checker=False)
