"""Claims of adhesion_env.py: the Gymnasium contract (spaces, seeding, truncation, errors), the reward's
asymmetry, truth in info about the observation it comes with, and the frames of rgb_array rendering."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from wheelrail_env.envs.adhesion_env import AdhesionEstimationEnv
from wheelrail_env.envs.config import REGIONS, EnvConfig
from wheelrail_env.envs.tasks import ADHESION_SCALE, continuous_reward, estimate_from_action, estimation_reward
from wheelrail_env.errors import InputShapeError

SHORT = {"episode_seconds": 2.0}
INFO_KEYS = {"peak_adhesion", "adhesion_class", "class_name", "condition", "region", "region_index", "creepage",
             "max_creepage", "peak_creepage", "adhesion_used", "utilisation", "residuals", "seconds_on_patch",
             "speed", "torque", "time", "design_speed", "track", "noise_factor"}


def rollout(env, seed, actions):
    observation, info = env.reset(seed=seed)
    steps = [(observation, 0.0, False, False, info)]
    for action in actions:
        steps.append(env.step(action))
    return steps


def test_reward_is_one_when_right_and_heavier_when_over_estimating():
    config = EnvConfig()
    true = np.array([1, 1, 1, 1])
    np.testing.assert_array_equal(estimation_reward(np.array([1, 0, 2, 3]), true, config), [1.0, -1.0, -2.0, -4.0])
    config = EnvConfig(overestimate_penalty=3.0, underestimate_penalty=0.5)
    np.testing.assert_array_equal(estimation_reward(np.array([3, 0]), np.array([0, 3]), config), [-9.0, -1.5])


def test_continuous_reward_and_action_map():
    config = EnvConfig()
    np.testing.assert_allclose(estimate_from_action(np.array([-1.0, 0.0, 1.0, 7.0])), [0.0, 0.25, 0.5, 0.5])
    np.testing.assert_allclose(continuous_reward(np.array([0.2, 0.25, 0.15]), np.array([0.2, 0.2, 0.2]), config),
                               [1.0, 1.0 - 2.0 * 0.05 / ADHESION_SCALE, 1.0 - 0.05 / ADHESION_SCALE], atol=1e-12)


def test_same_seed_same_episode_bit_for_bit():
    actions = [k % 4 for k in range(15)]
    first = rollout(AdhesionEstimationEnv(**SHORT), 7, actions)
    second = rollout(AdhesionEstimationEnv(**SHORT), 7, actions)
    for a, b in zip(first, second):
        np.testing.assert_array_equal(a[0], b[0])
        assert a[1:4] == b[1:4]
        assert a[4].keys() == b[4].keys()
        for key in a[4]:
            np.testing.assert_array_equal(a[4][key], b[4][key])
    other = rollout(AdhesionEstimationEnv(**SHORT), 8, actions)
    assert not np.array_equal(first[5][0], other[5][0])


def test_reset_without_seed_continues_the_generator():
    env = AdhesionEstimationEnv(**SHORT)
    first, _ = env.reset(seed=3)
    second, _ = env.reset()
    again = AdhesionEstimationEnv(**SHORT)
    again.reset(seed=3)
    np.testing.assert_array_equal(again.reset()[0], second)
    assert not np.array_equal(first, second)


def test_reward_scores_the_action_against_the_observation_it_answers():
    env = AdhesionEstimationEnv(**SHORT)
    _, info = env.reset(seed=2)
    for _ in range(10):
        truth = info["adhesion_class"]
        action = (truth + 1) % 4
        _, reward, _, _, info = env.step(action)
        assert reward == estimation_reward(np.array(action), np.array(truth), env.config)
        assert info["estimated_class"] == action


def test_info_carries_the_truth():
    env = AdhesionEstimationEnv(**SHORT)
    observation, info = env.reset(seed=0)
    assert INFO_KEYS <= set(info)
    _, _, _, _, info = env.step(0)
    assert info["region"] in REGIONS and REGIONS[info["region_index"]] == info["region"]
    assert info["condition"].startswith("gen-")  # the default rails: a curve drawn from the training generator
    observation, _, _, _, info = env.step(0)
    np.testing.assert_allclose(observation[:4], np.minimum(info["residuals"], env.config.residual_ceiling), rtol=1e-6)
    assert info["residuals"].shape == (4,) and info["residuals"].dtype == np.float64


def test_episode_truncates_at_its_time_limit_and_never_terminates():
    env = AdhesionEstimationEnv(episode_seconds=1.0)
    env.reset(seed=0)
    flags = [env.step(0)[2:4] for _ in range(10)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])


def test_braking_train_truncates_when_it_stops():
    env = AdhesionEstimationEnv(mode="braking", speed_range=(6.0, 6.0), min_speed=5.0, episode_seconds=60.0,
                                train_conditions=("C_A",), demand_mix=(0.0, 0.0, 1.0), high_demand=(0.3, 0.3),
                                demand_phase_seconds=(60.0, 60.0))
    env.reset(seed=0)
    for _ in range(600):
        _, _, terminated, truncated, info = env.step(3)
        if truncated:
            break
    assert truncated and not terminated and info["speed"] < 5.0 and info["time"] < 60.0


@pytest.mark.parametrize("action", [4, -1, 1.5, "a", [1, 2], np.nan, True])
def test_bad_action_is_refused(action):
    env = AdhesionEstimationEnv(**SHORT)
    env.reset(seed=0)
    with pytest.raises(InputShapeError):
        env.step(action)


def test_step_before_reset_is_refused():
    with pytest.raises(gym.error.ResetNeeded):
        AdhesionEstimationEnv(**SHORT).step(0)


def test_continuous_variant_reports_its_estimate():
    env = AdhesionEstimationEnv(action_type="continuous", **SHORT)
    _, info = env.reset(seed=0)
    assert env.action_space.shape == (1,) and env.action_space.dtype == np.float32
    _, reward, _, _, step_info = env.step(np.array([0.0], dtype=np.float32))
    assert step_info["estimated_peak_adhesion"] == 0.25
    assert reward == pytest.approx(float(continuous_reward(np.array(0.25), np.array(info["peak_adhesion"]),
                                                            env.config)))
    with pytest.raises(InputShapeError):
        env.step(np.array([np.inf]))


def test_rgb_array_render_gives_a_frame():
    env = AdhesionEstimationEnv(render_mode="rgb_array", **SHORT)
    env.reset(seed=0)
    env.step(2)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3 and frame.std() > 0
    assert AdhesionEstimationEnv(**SHORT).render() is None
    with pytest.raises(gym.error.Error):
        AdhesionEstimationEnv(render_mode="human")


def test_a_held_out_curve_never_appears_in_a_training_episode():
    """64 training episodes of 30 s, every decision's rail: none held out, and the held-out split the reverse."""
    from wheelrail_env.envs.vector_env import AdhesionEstimationVectorEnv

    held_out = set(EnvConfig().heldout_conditions)
    for split in ("train", "heldout"):
        env = AdhesionEstimationVectorEnv(64, split=split)
        _, info = env.reset(seed=100)
        seen = set(info["condition"])
        for _ in range(env.config.max_steps):
            _, _, _, _, info = env.step(np.zeros(64, dtype=np.int64))
            seen |= set(info["condition"])
        if split == "train":  # generated rails, a fresh one per patch, none of them held out
            assert all(name.startswith("gen-") for name in seen) and len(seen) > 64 and not seen & held_out
        else:
            assert seen == held_out


def test_user_made_curves_drive_the_episodes():
    from wheelrail_env.physics.creep import ExponentialCurve

    mine = ExponentialCurve.from_peak(0.12, 0.008, 0.5, 10.0, "my rail")
    env = AdhesionEstimationEnv(train_conditions=(mine,), heldout_conditions=("C_H",), **SHORT)
    _, info = env.reset(seed=0)
    assert info["condition"] == "my rail" and info["peak_adhesion"] == pytest.approx(0.12)
    assert info["adhesion_class"] == 2


def test_no_global_random_state_is_used_or_changed():
    import random

    numpy_state, python_state = np.random.get_state(), random.getstate()
    env = AdhesionEstimationEnv(**SHORT)
    env.reset(seed=1)
    for _ in range(5):
        env.step(1)
    assert random.getstate() == python_state
    after = np.random.get_state()
    assert after[0] == numpy_state[0] and np.array_equal(after[1], numpy_state[1]) and after[2:] == numpy_state[2:]


def test_default_class_names_are_the_papers():
    from wheelrail_env.envs.config import ADHESION_CLASS_NAMES

    _, info = AdhesionEstimationEnv(**SHORT).reset(seed=0)
    assert info["class_name"] == ADHESION_CLASS_NAMES[info["adhesion_class"]]
    custom = AdhesionEstimationEnv(thresholds=(0.1, 0.3), **SHORT)
    assert custom.class_names == ("0-0.1", "0.1-0.3", "0.3-inf") and custom.action_space.n == 3


def test_info_carries_the_imm_probabilities_only_when_asked():
    env = gym.make("WheelRail/AdhesionEstimation-v0", imm=True, episode_seconds=1.0)
    _, info = env.reset(seed=0)
    assert info["model_probabilities"].shape == (4,) and info["model_probabilities"].sum() == pytest.approx(1.0)
    _, info = gym.make("WheelRail/AdhesionEstimation-v0", episode_seconds=1.0).reset(seed=0)
    assert "model_probabilities" not in info


def test_the_env_with_the_imm_passes_the_checkers():
    env = gym.make("WheelRail/AdhesionEstimation-v0", imm=True, episode_seconds=1.0).unwrapped
    check_env(env, skip_render_check=True)


PREVIOUS = {"observe_previous_estimate": True, "episode_seconds": 1.0}


def test_the_observation_ends_with_the_previous_answer_one_hot():
    env = gym.make("WheelRail/AdhesionEstimation-v0", **PREVIOUS)
    observation, _ = env.reset(seed=3)
    assert env.unwrapped.feature_names[-4:] == ("previous_class_0", "previous_class_1", "previous_class_2",
                                                "previous_class_3")
    np.testing.assert_array_equal(observation[-4:], 0.0)  # no answer yet
    for action in (2, 2, 0, 3):
        observation, *_ = env.step(action)
        np.testing.assert_array_equal(observation[-4:], np.eye(4)[action])
    observation, _ = env.reset(seed=4)
    np.testing.assert_array_equal(observation[-4:], 0.0)  # a new episode forgets the last one's answer


def test_the_previous_answer_leaves_the_rest_of_the_observation_unchanged():
    plain = gym.make("WheelRail/AdhesionEstimation-v0", episode_seconds=1.0)
    with_previous = gym.make("WheelRail/AdhesionEstimation-v0", **PREVIOUS)
    actions = [1, 3, 3, 0, 2]
    for (first, *_), (second, *_) in zip(rollout(plain, 5, actions), rollout(with_previous, 5, actions)):
        np.testing.assert_array_equal(second[:-4], first)


def test_a_change_penalty_is_charged_exactly_on_a_change_of_answer():
    actions = [1, 1, 3, 3, 3, 0, 2, 2]
    free = rollout(gym.make("WheelRail/AdhesionEstimation-v0", **PREVIOUS), 6, actions)
    charged = rollout(gym.make("WheelRail/AdhesionEstimation-v0", change_penalty=0.75, **PREVIOUS), 6, actions)
    changed = [False] + [a != b for a, b in zip(actions, actions[1:])]
    for step, was_changed in enumerate(changed, start=1):
        assert charged[step][1] == pytest.approx(free[step][1] - 0.75 * was_changed)


def test_the_vector_env_forgets_the_previous_answer_when_a_row_restarts():
    env = gym.make_vec("WheelRail/AdhesionEstimation-v0", num_envs=2, decision_interval=0.1, **PREVIOUS)
    observation, _ = env.reset(seed=0)
    steps = env.unwrapped.config.max_steps
    for _ in range(steps):
        observation, _, _, truncated, _ = env.step(np.array([2, 1]))
    assert truncated.all()
    np.testing.assert_array_equal(observation[:, -4:], np.eye(4)[[2, 1]])
    observation, *_ = env.step(np.array([0, 0]))  # NEXT_STEP: the rows begin anew, answering nothing
    np.testing.assert_array_equal(observation[:, -4:], 0.0)


def test_the_env_with_a_change_penalty_passes_the_checkers():
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    check_env(gym.make("WheelRail/AdhesionEstimation-v0", change_penalty=0.5, **PREVIOUS).unwrapped,
              skip_render_check=True)
    sb3_check_env(gym.make("WheelRail/AdhesionEstimation-v0", change_penalty=0.5, **PREVIOUS).unwrapped)
