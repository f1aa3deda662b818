"""MuJoCo plant and Gymnasium environment of the flexible-joint rehabilitation robot."""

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
