"""Claims of vector_env.py: sub-environment i of the native vector form is the single environment seeded
seed + i, through automatic resets, bit for bit; spaces are batched; infos follow gymnasium's convention."""

import gymnasium as gym
import numpy as np
import pytest

from wheelrail_env.envs.adhesion_env import AdhesionEstimationEnv
from wheelrail_env.envs.traction_env import TractionControlEnv
from wheelrail_env.envs.vector_env import AdhesionEstimationVectorEnv, TractionControlVectorEnv
from wheelrail_env.errors import InputShapeError

SHORT = {"episode_seconds": 1.5}


def assert_same_as_single_envs(vector, singles, steps, seed):
    observations, infos = vector.reset(seed=seed)
    for i, env in enumerate(singles):
        observation, info = env.reset(seed=seed + i)
        np.testing.assert_array_equal(observations[i], observation)
        np.testing.assert_array_equal(infos["residuals"][i], info["residuals"])
    ended = [False] * len(singles)
    vector.action_space.seed(1)
    episodes_ended = 0
    for _ in range(steps):
        batch = vector.action_space.sample()
        observations, rewards, terminated, truncated, infos = vector.step(batch)
        for i, env in enumerate(singles):
            if ended[i]:
                observation, info = env.reset()
                reward, term, trunc = 0.0, False, False
            else:
                observation, reward, term, trunc, info = env.step(batch[i])
            ended[i] = term or trunc
            episodes_ended += ended[i]
            np.testing.assert_array_equal(observations[i], observation)
            assert (rewards[i], terminated[i], truncated[i]) == (reward, term, trunc)
            for key in ("peak_adhesion", "condition", "region", "creepage", "time"):
                assert infos[key][i] == info[key], key
    return episodes_ended


def test_native_adhesion_vector_is_n_single_envs_through_resets():
    ended = assert_same_as_single_envs(AdhesionEstimationVectorEnv(3, **SHORT),
                                       [AdhesionEstimationEnv(**SHORT) for _ in range(3)], 35, seed=20)
    assert ended >= 3  # every sub-environment went through at least one automatic reset


def test_native_traction_vector_is_n_single_envs_through_terminations():
    ended = assert_same_as_single_envs(TractionControlVectorEnv(3, **SHORT),
                                       [TractionControlEnv(**SHORT) for _ in range(3)], 35, seed=4)
    assert ended >= 3


def test_spaces_are_batched():
    env = AdhesionEstimationVectorEnv(5, **SHORT)
    assert env.observation_space.shape == (5, 8) and env.observation_space.dtype == np.float32
    assert env.single_action_space == gym.spaces.Discrete(4)
    observations, infos = env.reset(seed=0)
    assert env.observation_space.contains(observations)
    assert infos["residuals"].shape == (5, 4) and infos["_residuals"].all()


def test_infos_mask_the_estimates_of_restarted_sub_environments():
    env = AdhesionEstimationVectorEnv(2, episode_seconds=0.2)
    env.reset(seed=0)
    env.step(np.array([1, 2]))
    _, _, _, truncated, _ = env.step(np.array([1, 2]))
    assert truncated.all()
    _, rewards, _, _, infos = env.step(np.array([3, 3]))
    assert not infos["_estimated_class"].any() and np.all(rewards == 0.0)
    assert np.all(infos["time"] == 0.0)


def test_make_vec_builds_the_native_form():
    env = gym.make_vec("WheelRail/AdhesionEstimation-v0", num_envs=4, **SHORT)
    assert isinstance(env, AdhesionEstimationVectorEnv) and env.num_envs == 4
    assert env.config.episode_seconds == 1.5


@pytest.mark.parametrize("actions", [np.array([0, 1]), np.array([0, 1, 9]), np.array([[0], [1], [2]])])
def test_bad_batch_of_actions_is_refused(actions):
    env = AdhesionEstimationVectorEnv(3, **SHORT)
    env.reset(seed=0)
    with pytest.raises(InputShapeError):
        env.step(actions)


def test_seed_list_and_bad_seed_list():
    env = TractionControlVectorEnv(2, **SHORT)
    first, _ = env.reset(seed=[5, 9])
    single = TractionControlEnv(**SHORT)
    np.testing.assert_array_equal(first[1], single.reset(seed=9)[0])
    with pytest.raises(InputShapeError):
        env.reset(seed=[1, 2, 3])


def test_native_traction_vector_matches_single_envs_through_slip_terminations():
    options = {"train_conditions": ("C_B", "leaves"), "demand_mix": (0.0, 0.0, 1.0), "high_demand": (0.3, 0.3),
               "demand_rate": 10.0, "episode_seconds": 3.0}
    ended = assert_same_as_single_envs(TractionControlVectorEnv(3, **options),
                                       [TractionControlEnv(**options) for _ in range(3)], 30, seed=7)
    assert ended >= 6
