"""agents/sb3_env.py: stable-baselines3's VecEnv over the native vector environment."""

from __future__ import annotations

import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv

from agents.sb3_env import NativeVecEnv
from wheelrail_env.envs.traction_env import TractionControlEnv
from wheelrail_env.envs.vector_env import AdhesionEstimationVectorEnv, TractionControlVectorEnv

SHORT = {"episode_seconds": 0.3}


def test_reset_returns_the_batch_of_observations():
    env = NativeVecEnv(AdhesionEstimationVectorEnv(3, **SHORT), seed=0)
    assert env.reset().shape == (3, 8)


def test_done_step_returns_the_new_episode_and_keeps_the_last_observation():
    env = NativeVecEnv(AdhesionEstimationVectorEnv(2, **SHORT), seed=0)
    env.reset()
    for _ in range(2):
        _, _, dones, _ = env.step(np.zeros(2, dtype=np.int64))
        assert not dones.any()
    observations, _, dones, infos = env.step(np.zeros(2, dtype=np.int64))
    assert dones.all()
    assert all(info["TimeLimit.truncated"] for info in infos)
    assert not np.array_equal(infos[0]["terminal_observation"], observations[0])


def test_matches_dummy_vec_env_of_single_envs_step_by_step():
    options = {"episode_seconds": 0.5}
    native = NativeVecEnv(TractionControlVectorEnv(2, **options), seed=4)
    dummy = DummyVecEnv([lambda: TractionControlEnv(**options) for _ in range(2)])
    dummy.seed(4)
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(0)
    for _ in range(12):  # crosses an episode end: both reset in the same step
        actions = rng.uniform(-1, 1, (2, 1)).astype(np.float32)
        a, b = native.step(actions), dummy.step(actions)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_allclose(a[1], b[1], rtol=1e-6)
        np.testing.assert_array_equal(a[2], b[2])


def test_attribute_plumbing_reaches_the_wrapped_env():
    env = NativeVecEnv(AdhesionEstimationVectorEnv(2, **SHORT))
    assert env.get_attr("task") == ["adhesion", "adhesion"]
    assert env.env_is_wrapped(object) == [False, False]
