"""The environments' gymnasium ids, registered when ``wheelrail_env`` is imported.

``gymnasium.make("WheelRail/AdhesionEstimation-v0", **options)`` after ``import wheelrail_env``, or
``gymnasium.make("wheelrail_env:WheelRail/AdhesionEstimation-v0")`` without it; options are EnvConfig's
fields. ``gymnasium.make_vec(id, num_envs=N)`` builds the native vectorised form (vector_env.py).
"""

from __future__ import annotations

import gymnasium as gym

_ADHESION = ("wheelrail_env.envs.adhesion_env:AdhesionEstimationEnv",
             "wheelrail_env.envs.vector_env:AdhesionEstimationVectorEnv")
_TRACTION = ("wheelrail_env.envs.traction_env:TractionControlEnv",
             "wheelrail_env.envs.vector_env:TractionControlVectorEnv")

#: id -> (entry point, vector entry point, fixed options)
ENVIRONMENTS: dict[str, tuple[str, str, dict]] = {
    "WheelRail/AdhesionEstimation-v0": (*_ADHESION, {}),
    "WheelRail/AdhesionRegression-v0": (*_ADHESION, {"action_type": "continuous"}),
    "WheelRail/TractionControl-v0": (*_TRACTION, {}),
    "WheelRail/BrakingControl-v0": (*_TRACTION, {"mode": "braking"}),
}


def register_environments() -> None:
    """Register every id of ENVIRONMENTS with gymnasium (once; later calls change nothing)."""
    for env_id, (entry_point, vector_entry_point, options) in ENVIRONMENTS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, vector_entry_point=vector_entry_point,
                         kwargs=dict(options))
