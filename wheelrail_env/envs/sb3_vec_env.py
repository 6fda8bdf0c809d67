"""stable-baselines3's VecEnv over wheelrail's native vector environment: N wheelsets stepped in one process and
one call of the batched plant and bank, instead of N gymnasium environments stepped one by one (``DummyVecEnv``)
or N processes (``SubprocVecEnv``). The only way for stable-baselines3 and RL Zoo users to get the native speed-up.

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor
    from wheelrail_env.envs.sb3_vec_env import NativeVecEnv

    env = VecMonitor(NativeVecEnv.from_id("WheelRail/AdhesionEstimation-v0", num_envs=64, seed=0))
    PPO("MlpPolicy", env).learn(100_000)

This module imports stable-baselines3, which ``wheelrail_env`` itself does not need: nothing imports it
eagerly (``wheelrail_env.NativeVecEnv`` loads it on first use).

stable-baselines3 resets a finished sub-environment in the same step and returns the new episode's first
observation, the last one going into ``infos[i]["terminal_observation"]``; wheelrail's vector env resets in
the next step (gymnasium's NEXT_STEP mode). The adapter bridges the two with
:meth:`WheelRailVectorEnv.start_episodes`, so every step it returns is a real transition, and sub-environment i
sees the same episodes as ``DummyVecEnv`` of single environments seeded ``seed + i``. Each info dict holds only
what stable-baselines3 reads: ``terminal_observation`` and ``TimeLimit.truncated`` (wrap in ``VecMonitor`` for
episode returns and lengths).
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from ..errors import ArgumentTypeError, ConfigError, InputShapeError, MissingDependencyError

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as error:  # pragma: no cover - exercised in a subprocess without stable-baselines3
    raise MissingDependencyError("wheelrail_env.envs.sb3_vec_env (NativeVecEnv) needs stable-baselines3: "
                      "pip install stable-baselines3") from error

from .vector_env import WheelRailVectorEnv


class NativeVecEnv(VecEnv):
    """stable-baselines3 VecEnv view of a :class:`WheelRailVectorEnv` (see the module docstring).

    ``seed`` seeds the first :meth:`reset` (sub-environment i gets ``seed + i``), as ``VecEnv.seed`` does."""

    def __init__(self, env: WheelRailVectorEnv, seed: int | None = None) -> None:
        if not isinstance(env, WheelRailVectorEnv):
            raise ArgumentTypeError(f"NativeVecEnv wraps a WheelRailVectorEnv (gymnasium.make_vec(id).unwrapped), got "
                            f"{type(env).__name__}")
        mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        if mode != AutoresetMode.NEXT_STEP:  # start_episodes after a done step is NEXT_STEP's bridge
            raise ConfigError(f"NativeVecEnv needs the vector env's NEXT_STEP autoreset mode, got {mode}")
        self.env = env
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._seed = seed
        self._actions: np.ndarray | None = None
        self.metadata = {"render_modes": []}

    @classmethod
    def from_id(cls, env_id: str, num_envs: int, seed: int | None = None, **options: Any) -> "NativeVecEnv":
        """The adapter over ``gymnasium.make_vec(env_id, num_envs=num_envs, **options)``, the native form of one of
        the WheelRail ids (options are EnvConfig's fields)."""
        env = gym.make_vec(env_id, num_envs=num_envs, **options).unwrapped
        if not isinstance(env, WheelRailVectorEnv):
            raise InputShapeError(f"{env_id} is not a WheelRail id: its vector form is {type(env).__name__}")
        return cls(env, seed=seed)

    def reset(self) -> np.ndarray:
        seed = self._seeds[0] if self._seeds and self._seeds[0] is not None else self._seed
        observations, _ = self.env.reset(seed=seed)
        self._seed = None  # a seed is used once, as stable-baselines3's own VecEnvs do
        self._reset_seeds()
        return observations

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        actions = self._actions
        assert actions is not None, "step_async() comes before step_wait()"
        if self.env.single_action_space.shape == (1,):
            actions = actions.reshape(self.num_envs, 1)
        observations, rewards, terminated, truncated, _ = self.env.step(actions)
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{"TimeLimit.truncated": bool(truncated[i] and not terminated[i])}
                                       for i in range(self.num_envs)]
        if dones.any():
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = observations[i].copy()
            observations, _ = self.env.start_episodes(dones)
        return observations, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.env.close()

    # -- the attribute plumbing VecEnv requires (one underlying env, so every index sees it) ---------------
    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self.env, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: Any = None, **method_kwargs: Any) -> list:
        return [getattr(self.env, method_name)(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
