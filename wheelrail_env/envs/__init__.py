"""The Gymnasium environments: a fleet of simulated wheelsets (plant, sensors, bank) in randomised episodes,
seen through one task object per task.

:mod:`.config` (every option), :mod:`.scenario` (an episode's rail, track, speed and demand), :mod:`.fleet`
(the batched simulation), :mod:`.observation`, :mod:`.tasks` (action space, action parsing, reward,
termination and info of each task), :mod:`.adhesion_env` and :mod:`.traction_env` (the single environments),
:mod:`.vector_env` (the native vector form), :mod:`.registration` (the gymnasium ids) and :mod:`.render`;
:mod:`.sb3_vec_env` (stable-baselines3's VecEnv over the native form) is not imported here: it needs
stable-baselines3.
"""

from .adhesion_env import AdhesionEstimationEnv
from .config import ADHESION_CLASS_NAMES, ADHESION_THRESHOLDS, EnvConfig, make_config
from .registration import ENVIRONMENTS, register_environments
from .traction_env import TractionControlEnv
from .vector_env import AdhesionEstimationVectorEnv, TractionControlVectorEnv, WheelRailVectorEnv

__all__ = [
    "ADHESION_CLASS_NAMES",
    "ADHESION_THRESHOLDS",
    "AdhesionEstimationEnv",
    "AdhesionEstimationVectorEnv",
    "ENVIRONMENTS",
    "EnvConfig",
    "TractionControlEnv",
    "TractionControlVectorEnv",
    "WheelRailVectorEnv",
    "make_config",
    "register_environments",
]
