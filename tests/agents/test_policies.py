"""agents/policies.py: stable-baselines3 policies train for a few steps, predict, and round-trip exactly."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from agents import load_agent
from agents.policies import DQNEstimator, PPOEstimator, PPOTraction

SHORT = {"episode_seconds": 1.0}


def _tiny(cls):
    hyper = dict(cls.defaults.hyperparameters)
    if cls.algorithm == "ppo":
        hyper.update(n_steps=16, batch_size=32, n_epochs=1)
    else:
        hyper.update(learning_starts=16, buffer_size=1000, batch_size=16, target_update_interval=50)
    return replace(cls.defaults, timesteps=128, n_envs=4, eval_every=64, eval_episodes=2, hyperparameters=hyper,
                   env_options=SHORT)


@pytest.fixture(scope="module", params=[PPOEstimator, DQNEstimator, PPOTraction], ids=lambda c: c.kind)
def trained(request, tmp_path_factory):
    cls = request.param
    out = tmp_path_factory.mktemp(cls.kind)
    policy, curve = cls.train(seed=0, out=out, config=_tiny(cls))
    return policy, curve, out


def _observations(policy, rows=3, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 1.0, (rows, policy.n_features)).astype(np.float32)


def test_training_records_validations(trained):
    _, curve, _ = trained
    assert curve and {"timesteps", "validation_reward"} <= set(curve[0])


def test_training_writes_checkpoints(trained):
    _, _, out = trained
    assert list((out / "checkpoints").glob("*.zip"))


def test_predictions_have_the_task_shape(trained):
    policy, _, _ = trained
    actions = policy.predict(_observations(policy), episode_start=True)
    if policy.task == "adhesion":
        assert actions.shape == (3,) and actions.dtype == np.int64 and np.all((actions >= 0) & (actions < 4))
    else:
        assert actions.shape == (3, 1) and np.all(np.abs(actions) <= 1)


def test_save_load_gives_identical_predictions(trained, tmp_path):
    policy, _, _ = trained
    policy.save(tmp_path)
    loaded = load_agent(tmp_path)
    for step in range(4):
        observation = _observations(policy, seed=step)
        np.testing.assert_array_equal(policy.predict(observation, episode_start=step == 0),
                                      loaded.predict(observation, episode_start=step == 0))


def test_history_is_cleared_at_an_episode_start(trained):
    policy, _, _ = trained
    fresh = _observations(policy, seed=9)
    policy.predict(_observations(policy, seed=1), episode_start=True)
    after_history = policy.predict(fresh, episode_start=True)
    policy.predict(_observations(policy, seed=2), episode_start=True)
    np.testing.assert_array_equal(policy.predict(fresh, episode_start=True), after_history)


def test_stack_matches_stable_baselines_frame_stack(trained):
    policy, _, _ = trained
    first, second = _observations(policy, seed=1), _observations(policy, seed=2)
    policy.predict(first, episode_start=True)
    policy.predict(second)
    stacked = policy._stack
    n = policy.n_features
    np.testing.assert_array_equal(stacked[:, -n:], second)
    np.testing.assert_array_equal(stacked[:, -2 * n:-n], first)
    assert np.all(stacked[:, : -2 * n] == 0.0)


def test_worker_processes_train_a_policy_too(tmp_path):
    policy, curve = PPOTraction.train(seed=0, config=_tiny(PPOTraction), workers=2)
    assert curve and policy.predict(_observations(policy), episode_start=True).shape == (3, 1)


FEEDBACK = {"observe_previous_estimate": True, "change_penalty": 0.5, **SHORT}


@pytest.fixture(scope="module")
def fed_back():
    config = replace(_tiny(PPOEstimator), env_options=FEEDBACK)
    policy, _ = PPOEstimator.train(seed=0, config=config)
    return policy


def test_a_policy_trained_on_its_previous_answer_observes_what_every_agent_does(fed_back):
    plain = PPOEstimator.train(seed=0, config=_tiny(PPOEstimator))[0]
    assert fed_back.feature_names == plain.feature_names
    assert fed_back.feedback == 4 and fed_back.obs_mean.shape == (fed_back.history * 12,)


def test_the_fed_back_answer_is_what_stable_baselines_wrappers_give_in_training(fed_back):
    """Closed loop in training's own stack, VecNormalize(VecFrameStack(NativeVecEnv)) with the policy's frozen
    statistics, where the environment supplies previous_class_*, across episode restarts; the policy fed its
    own answers back on the same observations without those features decides alike, step for step."""
    from stable_baselines3.common.vec_env import VecFrameStack, VecNormalize

    from wheelrail_env.envs.sb3_vec_env import NativeVecEnv
    from wheelrail_env.envs.vector_env import AdhesionEstimationVectorEnv

    native = AdhesionEstimationVectorEnv(3, **FEEDBACK)
    env = VecNormalize(VecFrameStack(NativeVecEnv(native, seed=11), fed_back.history), norm_obs=True,
                       norm_reward=False, training=False)
    env.obs_rms.mean, env.obs_rms.var = fed_back.obs_mean.astype(np.float64), fed_back.obs_var.astype(np.float64)
    env.clip_obs, env.epsilon = fed_back.clip, fed_back.epsilon
    normalised = env.reset()
    starts = np.ones(3, dtype=bool)
    answers, restarts = set(), 0
    for _ in range(3 * native.config.max_steps):  # three episodes of each row
        expected, _ = fed_back.policy.predict(normalised, deterministic=True)
        observed = env.get_original_obs()[:, -len(native.feature_names):-4]  # the common observation
        np.testing.assert_array_equal(fed_back.predict(observed, episode_start=starts), expected)
        answers.update(expected.tolist())
        normalised, _, starts, _ = env.step(expected)
        restarts += int(starts.sum())
    assert len(answers) > 1 and restarts >= 6, "the loop must change answers and restart episodes"


def test_a_fed_back_policy_round_trips_through_its_folder(fed_back, tmp_path):
    fed_back.save(tmp_path)
    loaded = load_agent(tmp_path)
    assert loaded.feedback == 4
    for step in range(4):
        observation = _observations(fed_back, seed=step)
        np.testing.assert_array_equal(fed_back.predict(observation, episode_start=step == 0),
                                      loaded.predict(observation, episode_start=step == 0))


@pytest.mark.parametrize("feedback", [-1, 2.0, True, 3, 5])
def test_a_bad_feedback_is_refused(fed_back, feedback):
    from agents import AgentError

    with pytest.raises(AgentError, match="feedback"):
        PPOEstimator(fed_back.feature_names, fed_back.policy, fed_back.history, fed_back.obs_mean,
                     fed_back.obs_var, feedback=feedback)


@pytest.mark.parametrize("feedback", ["4", 3, None, [4]])
def test_a_saved_feedback_other_than_the_policys_classes_is_refused_on_loading(fed_back, tmp_path, feedback):
    import json

    from agents import AgentError

    fed_back.save(tmp_path)
    record = json.loads((tmp_path / "agent.json").read_text())
    record["settings"]["feedback"] = feedback
    (tmp_path / "agent.json").write_text(json.dumps(record))
    with pytest.raises(AgentError):
        load_agent(tmp_path)
