"""MuJoCo plant and Gymnasium environment of the flexible-joint rehabilitation robot.

``import rehab_env`` registers ``rehab_env/RehabArm-v0``.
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
    gymnasium.register(id=ENV_ID, entry_point="rehab_env.env:RehabArmEnv", max_episode_steps=100)
