"""wheelrail_env/envs/sb3_vec_env.py: stable-baselines3's VecEnv over the native vector environment, public
API that only its own module (and ``wheelrail_env.NativeVecEnv``, on first use) imports stable-baselines3 for."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

import wheelrail_env
from wheelrail_env.envs.sb3_vec_env import NativeVecEnv
from wheelrail_env.envs.traction_env import TractionControlEnv
from wheelrail_env.envs.vector_env import AdhesionEstimationVectorEnv, TractionControlVectorEnv
from wheelrail_env.errors import ConfigError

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


def test_is_public_at_the_package_and_the_old_agents_path():
    import agents.sb3_env

    assert wheelrail_env.NativeVecEnv is NativeVecEnv is agents.sb3_env.NativeVecEnv
    with pytest.raises(AttributeError):
        wheelrail_env.NoSuchThing  # noqa: B018


def test_wheelrail_env_imports_without_stable_baselines3():
    code = ("import sys; sys.modules['stable_baselines3'] = None  # blocks the import\n"
            "import gymnasium as gym, wheelrail_env\n"
            "env = gym.make_vec('WheelRail/AdhesionEstimation-v0', num_envs=2, episode_seconds=1.0)\n"
            "env.reset(seed=0)\n"
            "try:\n"
            "    wheelrail_env.NativeVecEnv\n"
            "except ImportError as error:\n"
            "    print('ImportError:', error)\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "needs stable-baselines3" in result.stdout


def test_from_id_builds_the_native_form_with_options():
    env = NativeVecEnv.from_id("WheelRail/BrakingControl-v0", num_envs=3, seed=1, **SHORT)
    assert isinstance(env.env, TractionControlVectorEnv) and env.env.config.mode == "braking"
    assert env.reset().shape == (3, 10)


def test_refuses_what_it_cannot_bridge():
    with pytest.raises(TypeError, match="WheelRailVectorEnv"):
        NativeVecEnv(TractionControlEnv(**SHORT))
    vector = AdhesionEstimationVectorEnv(2, **SHORT)
    vector.metadata = {**vector.metadata, "autoreset_mode": AutoresetMode.SAME_STEP}
    with pytest.raises(ConfigError, match="NEXT_STEP"):
        NativeVecEnv(vector)


def test_stable_baselines3_ppo_trains_on_it():
    env = VecMonitor(NativeVecEnv.from_id("WheelRail/TractionControl-v0", num_envs=4, seed=0, **SHORT))
    model = PPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(256)  # 2 rollouts of 4 x 32 steps: 64 per sub-environment, episodes of at most 3 decisions
    episodes = list(model.ep_info_buffer)
    assert model.num_timesteps == 256 and len(episodes) >= 4 * (64 // 3) and all(e["l"] <= 3 for e in episodes)
