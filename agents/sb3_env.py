"""stable-baselines3's VecEnv over the native vector environment: moved to :mod:`wheelrail_env.envs.sb3_vec_env`
(public API, also ``wheelrail_env.NativeVecEnv``); this name stays for existing imports."""

from wheelrail_env.envs.sb3_vec_env import NativeVecEnv

__all__ = ["NativeVecEnv"]
