"""Claims of contract.py and the environments' Gymnasium contract (issue #14 item 6): stepping past an
episode's end without reset() is refused; every action outside the action space is refused the same way,
whatever its kind; the single and the vector environment take the same seeds, numpy integers included, and
refuse True; options beyond their documented ranges, and a vector too large for this machine, are refused
up front with one error naming the option (item 5)."""

import gymnasium as gym
import numpy as np
import pytest

import wheelrail_env  # noqa: F401 - registers the ids
from wheelrail_env.envs.adhesion_env import AdhesionEstimationEnv
from wheelrail_env.envs.config import ConfigError
from wheelrail_env.envs.traction_env import TractionControlEnv
from wheelrail_env.envs.vector_env import AdhesionEstimationVectorEnv, TractionControlVectorEnv
from wheelrail_env.errors import InputShapeError, ResetNeededError

SHORT = {"episode_seconds": 0.3}


@pytest.mark.parametrize("env_class, action", [(AdhesionEstimationEnv, 0), (TractionControlEnv, np.array([1.0]))])
def test_stepping_past_the_end_of_an_episode_needs_a_reset(env_class, action):
    env = env_class(**SHORT)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(action)
        done = terminated or truncated
    with pytest.raises(ResetNeededError, match="call reset"):
        env.step(action)
    assert isinstance(ResetNeededError("x"), gym.error.ResetNeeded)
    env.reset()
    env.step(action)  # a reset makes it steppable again


@pytest.mark.parametrize("action", [np.array([2.0]), np.array([-5.0]), np.array([[0.5]]), np.array([np.nan]),
                                    np.array([np.inf]), 0.5, np.array([0.1, 0.2]), "0.5", None])
def test_every_traction_action_outside_the_space_is_refused(action):
    env = TractionControlEnv(**SHORT)
    env.reset(seed=0)
    with pytest.raises(InputShapeError, match="action space"):
        env.step(action)


def test_actions_on_the_bounds_are_in_the_space():
    env = TractionControlEnv(**SHORT)
    env.reset(seed=0)
    for action in (np.array([-1.0]), np.array([1.0], dtype=np.float32), env.action_space.sample()):
        env.step(action)


def test_the_vector_refuses_the_same_actions_as_the_single_env():
    env = TractionControlVectorEnv(2, **SHORT)
    env.reset(seed=0)
    for actions in (np.array([[2.0], [0.0]]), np.array([0.0, 0.0]), np.array([[np.nan], [0.0]])):
        with pytest.raises(InputShapeError, match="action space"):
            env.step(actions)
    env.step(np.zeros((2, 1)))


def test_single_and_vector_envs_take_numpy_integer_seeds_alike():
    single = AdhesionEstimationEnv(**SHORT)
    from_int, _ = single.reset(seed=7)
    from_numpy, _ = single.reset(seed=np.int64(7))
    np.testing.assert_array_equal(from_int, from_numpy)
    vector = AdhesionEstimationVectorEnv(2, **SHORT)
    batch, _ = vector.reset(seed=np.int32(7))
    np.testing.assert_array_equal(batch[0], from_int)


@pytest.mark.parametrize("seed", [True, False, -1, 1.5, "7"])
def test_seeds_that_are_not_integers_are_refused_by_both_forms(seed):
    with pytest.raises(InputShapeError, match="seed"):
        AdhesionEstimationEnv(**SHORT).reset(seed=seed)
    with pytest.raises(InputShapeError, match="seed"):
        AdhesionEstimationVectorEnv(2, **SHORT).reset(seed=seed)


@pytest.mark.parametrize("option, value", [("episode_seconds", 1e300), ("window", 1e300), ("warmup_seconds", 1e9),
                                           ("control_interval", 0.2), ("control_interval", 1e6),
                                           ("decision_interval", 1e6), ("patch_length", (1e-3, 1.0))])
def test_options_beyond_their_range_are_refused_naming_the_option(option, value):
    with pytest.raises(ConfigError, match=option):
        AdhesionEstimationEnv(**{option: value})


def test_a_vector_larger_than_this_machine_is_refused_before_anything_is_allocated():
    with pytest.raises(ConfigError, match="num_envs=10000000"):
        gym.make_vec("WheelRail/AdhesionEstimation-v0", num_envs=10_000_000)
