"""Every registered id: made by gymnasium (with and without a prior import), passing gymnasium's and
stable-baselines3's environment checkers, and running under gymnasium's and SB3's vector wrappers."""

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import wheelrail_env
from wheelrail_env.envs.registration import ENVIRONMENTS

IDS = sorted(ENVIRONMENTS)
SHORT = {"episode_seconds": 1.0}


@pytest.mark.parametrize("env_id", IDS)
def test_id_passes_gymnasiums_checker(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a checker warning is a failure
        check_env(gym.make(env_id, **SHORT).unwrapped, skip_render_check=False)


@pytest.mark.parametrize("env_id", IDS)
def test_id_passes_stable_baselines3s_checker(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(gym.make(env_id, **SHORT).unwrapped, warn=True)


def test_ids_are_versioned_and_in_the_namespace():
    assert all(env_id.startswith("WheelRail/") and env_id.endswith("-v0") for env_id in IDS)
    assert set(IDS) <= set(gym.registry)
    wheelrail_env.register_environments()  # a second registration changes nothing
    assert set(IDS) <= set(gym.registry)


def test_module_prefixed_id_works_without_a_prior_import():
    code = ("import gymnasium as gym, sys; assert 'wheelrail_env' not in sys.modules; "
            "env = gym.make('wheelrail_env:WheelRail/AdhesionEstimation-v0', episode_seconds=1.0); "
            "o, _ = env.reset(seed=0); print(o.shape)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "(8,)"


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gymnasium_vector_wrappers_run_the_environment(mode):
    vector = gym.make_vec("WheelRail/TractionControl-v0", num_envs=2, vectorization_mode=mode, **SHORT)
    try:
        observations, _ = vector.reset(seed=0)
        for _ in range(12):  # through an automatic reset
            observations, rewards, *_ = vector.step(vector.action_space.sample())
        assert observations.shape == (2, 10) and rewards.shape == (2,)
    finally:
        vector.close()


def test_sync_vector_env_equals_the_native_form():
    sync = gym.make_vec("WheelRail/AdhesionEstimation-v0", num_envs=2, vectorization_mode="sync", **SHORT)
    native = gym.make_vec("WheelRail/AdhesionEstimation-v0", num_envs=2, **SHORT)
    np.testing.assert_array_equal(sync.reset(seed=3)[0], native.reset(seed=3)[0])
    for _ in range(12):
        actions = np.array([1, 3])
        first, second = sync.step(actions), native.step(actions)
        for a, b in zip(first[:4], second[:4]):
            np.testing.assert_array_equal(a, b)
    sync.close()


@pytest.mark.parametrize("vec_env_cls", [None, SubprocVecEnv])
def test_stable_baselines3_vector_wrappers_run_the_environment(vec_env_cls):
    """SubprocVecEnv's workers import nothing of ours: the module-prefixed id makes them register the ids."""
    vector = make_vec_env("wheelrail_env:WheelRail/AdhesionEstimation-v0", n_envs=2, seed=0, env_kwargs=SHORT,
                          vec_env_cls=vec_env_cls)
    try:
        observations = vector.reset()
        for _ in range(12):
            observations, rewards, dones, infos = vector.step(np.array([0, 1]))
        assert observations.shape == (2, 8) and "peak_adhesion" in infos[0]
    finally:
        vector.close()


def test_variant_ids_fix_their_options():
    assert gym.make("WheelRail/BrakingControl-v0").unwrapped.config.mode == "braking"
    assert gym.make("WheelRail/AdhesionRegression-v0").unwrapped.config.action_type == "continuous"
    assert gym.make("WheelRail/TractionControl-v0").unwrapped.config.mode == "traction"


def episode_length(env, action):
    """Decisions until the episode ends, and its last step's (terminated, truncated)."""
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            return steps, (terminated, truncated)


@pytest.mark.parametrize("options, steps", [({}, 300), ({"episode_seconds": 5.0}, 50), ({"episode_seconds": 5.05}, 51),
                                            ({"episode_seconds": 40.0}, 400),
                                            ({"episode_seconds": 2.0, "decision_interval": 0.05}, 40)])
def test_made_envs_spec_carries_its_own_episode_length_and_nothing_cuts_it(options, steps):
    """The registered spec holds no max_episode_steps (gymnasium would apply it as a fixed TimeLimit whatever the
    options); each made env's spec holds its config's count, and the episode runs exactly that long, longer
    than the default one included."""
    env = gym.make("WheelRail/AdhesionEstimation-v0", **options)
    assert env.spec.max_episode_steps == steps == env.unwrapped.config.max_steps
    assert episode_length(env, 1) == (steps, (False, True))


def test_no_id_registers_a_time_limit():
    """A registered max_episode_steps would also be passed by make_vec to the native vector env."""
    assert all(gym.spec(env_id).max_episode_steps is None for env_id in IDS)
    assert not any(isinstance(w, gym.wrappers.TimeLimit) for w in wrapper_stack(gym.make(IDS[0])))


def wrapper_stack(env):
    while isinstance(env, gym.Wrapper):
        yield env
        env = env.env


def test_the_episode_steps_wrapper_changes_no_step():
    options = {"episode_seconds": 1.0}
    made = gym.make("WheelRail/TractionControl-v0", **options)
    plain = wheelrail_env.TractionControlEnv(**options)
    first, second = made.reset(seed=5), plain.reset(seed=5)
    np.testing.assert_array_equal(first[0], second[0])
    for _ in range(12):  # past the episode's end at 10
        a, b = made.step(np.array([0.3])), plain.step(np.array([0.3]))
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4] and a[4].keys() == b[4].keys()
        if a[2] or a[3]:
            made.reset()
            plain.reset()


def test_gymnasiums_max_episode_steps_still_caps_the_episode():
    env = gym.make("WheelRail/AdhesionEstimation-v0", max_episode_steps=7)
    assert env.spec.max_episode_steps == 7 and episode_length(env, 0) == (7, (False, True))
    longer = gym.make("WheelRail/AdhesionEstimation-v0", episode_seconds=1.0, max_episode_steps=50)
    assert episode_length(longer, 0) == (10, (False, True))  # the environment's own limit comes first


def test_a_made_envs_spec_remakes_the_same_env():
    env = gym.make("WheelRail/BrakingControl-v0", episode_seconds=2.0)
    again = gym.make(env.spec)
    assert again.unwrapped.config == env.unwrapped.config and again.spec.max_episode_steps == 20
