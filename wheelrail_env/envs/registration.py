"""The environments' gymnasium ids, registered when ``wheelrail_env`` is imported.

``gymnasium.make("WheelRail/AdhesionEstimation-v0", **options)`` after ``import wheelrail_env``, or
``gymnasium.make("wheelrail_env:WheelRail/AdhesionEstimation-v0")`` without it (the form for processes that
never import the package, such as stable-baselines3's SubprocVecEnv workers: gymnasium 1.x loads no plugins, so
a plain id is unknown in a process that has not imported us); options are EnvConfig's fields.
``gymnasium.make_vec(id, num_envs=N)`` builds the native vectorised form (vector_env.py).

Episode length. The environments truncate themselves at ``episode_seconds``, an option; an id's registered
spec therefore holds no ``max_episode_steps``, which gymnasium would apply as a fixed TimeLimit whatever the
options (cutting ``gymnasium.make(id, episode_seconds=60.0)`` at the default's 300 decisions) and pass to the
vector entry point. Instead the entry points wrap each environment in :class:`EpisodeSteps`, so that
``gymnasium.make(id, **options).spec.max_episode_steps`` is the number of decisions of *that* config's episode
(``EnvConfig.max_steps``: 300 by default, 50 with ``episode_seconds=5.0``), for the libraries that read it
(sb3-contrib's TimeFeatureWrapper...). ``gymnasium.make(id, max_episode_steps=N)`` still adds gymnasium's
TimeLimit, ending episodes after at most N decisions.
"""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym

from .adhesion_env import AdhesionEstimationEnv
from .traction_env import TractionControlEnv
from .wheelset_env import WheelsetEnv

_MODULE = __name__
_ADHESION = (f"{_MODULE}:make_adhesion_env", "wheelrail_env.envs.vector_env:AdhesionEstimationVectorEnv")
_TRACTION = (f"{_MODULE}:make_traction_env", "wheelrail_env.envs.vector_env:TractionControlVectorEnv")

#: id -> (entry point, vector entry point, fixed options)
ENVIRONMENTS: dict[str, tuple[str, str, dict]] = {
    "WheelRail/AdhesionEstimation-v0": (*_ADHESION, {}),
    "WheelRail/AdhesionRegression-v0": (*_ADHESION, {"action_type": "continuous"}),
    "WheelRail/TractionControl-v0": (*_TRACTION, {}),
    "WheelRail/BrakingControl-v0": (*_TRACTION, {"mode": "braking"}),
}


class EpisodeSteps(gym.Wrapper):
    """Reports the wrapped environment's episode length in ``spec.max_episode_steps``: the decisions after which
    it truncates itself (``config.max_steps``; a braking episode may end sooner, below ``min_speed``). It changes
    no observation, reward, flag or info: unlike gymnasium's TimeLimit it enforces nothing, the environment does.
    """

    def __init__(self, env: WheelsetEnv) -> None:
        super().__init__(env)
        self.max_episode_steps = env.config.max_steps

    @property
    def spec(self) -> gym.envs.registration.EnvSpec | None:  # type: ignore[override]  # derived, not set
        inner = self.env.spec
        if inner is None:
            return None
        spec = copy.deepcopy(inner)
        spec.max_episode_steps = self.max_episode_steps
        return spec


def make_adhesion_env(**options: Any) -> gym.Env:
    """Entry point of the AdhesionEstimation ids: ``AdhesionEstimationEnv(**options)`` in :class:`EpisodeSteps`."""
    return EpisodeSteps(AdhesionEstimationEnv(**options))


def make_traction_env(**options: Any) -> gym.Env:
    """Entry point of the TractionControl ids: ``TractionControlEnv(**options)`` in :class:`EpisodeSteps`."""
    return EpisodeSteps(TractionControlEnv(**options))


# gymnasium.make reads the entry point's render modes (to offer "human" and "*_list" through its wrappers).
setattr(make_adhesion_env, "metadata", AdhesionEstimationEnv.metadata)  # noqa: B010 - a function attribute
setattr(make_traction_env, "metadata", TractionControlEnv.metadata)  # noqa: B010


def register_environments() -> None:
    """Register every id of ENVIRONMENTS with gymnasium (once; later calls change nothing)."""
    for env_id, (entry_point, vector_entry_point, options) in ENVIRONMENTS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, vector_entry_point=vector_entry_point,
                         kwargs=dict(options))
