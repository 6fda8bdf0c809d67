"""agents/data.py: recorded episodes are seeded, chunked without changing a bit, and hold the truth."""

from __future__ import annotations

import numpy as np

from agents.data import record_episodes
from wheelrail_env.envs.config import make_config
from wheelrail_env.envs.observation import observation_names
from wheelrail_env.envs.vector_env import AdhesionEstimationVectorEnv

SHORT = {"episode_seconds": 2.0}


def test_shapes_follow_episodes_and_decisions(train_episodes):
    assert train_episodes.observations.shape == (12, 40, len(train_episodes.feature_names))
    assert train_episodes.adhesion_class.shape == (12, 40)
    assert train_episodes.feature_names == observation_names(make_config())


def test_chunking_does_not_change_the_recording():
    whole = record_episodes(episodes=4, envs=4, seed=5, **SHORT)
    chunked = record_episodes(episodes=4, envs=2, seed=5, **SHORT)
    np.testing.assert_array_equal(whole.observations, chunked.observations)
    np.testing.assert_array_equal(whole.condition, chunked.condition)


def test_workers_do_not_change_the_recording():
    serial = record_episodes(episodes=4, envs=2, seed=5, **SHORT)
    parallel = record_episodes(episodes=4, envs=2, seed=5, workers=2, **SHORT)
    np.testing.assert_array_equal(serial.observations, parallel.observations)


def test_episode_i_is_the_vector_env_seeded_seed_plus_i():
    recorded = record_episodes(episodes=3, envs=3, seed=11, **SHORT)
    env = AdhesionEstimationVectorEnv(3, **SHORT)
    observation, info = env.reset(seed=11)
    np.testing.assert_array_equal(recorded.observations[:, 0], observation)
    observation, *_ = env.step(np.zeros(3, dtype=np.int64))
    np.testing.assert_array_equal(recorded.observations[:, 1], observation)


def test_episode_count_is_cut_to_what_was_asked():
    assert record_episodes(episodes=3, envs=2, seed=0, **SHORT).n_episodes == 3


def test_heldout_recording_draws_only_heldout_conditions(heldout_episodes):
    assert set(heldout_episodes.condition.reshape(-1)) <= {"C_E", "C_F", "C_G", "C_H"}


def test_changes_mark_exactly_the_condition_boundaries():
    recorded = record_episodes(episodes=2, envs=2, seed=3, patch_length=(20.0, 30.0), **SHORT)
    changes = recorded.changes()
    assert changes.any() and not changes[:, 0].any()
    differs = recorded.condition[:, 1:] != recorded.condition[:, :-1]
    np.testing.assert_array_equal(changes[:, 1:], differs)


def test_head_keeps_the_first_episodes(train_episodes):
    head = train_episodes.head(3)
    assert head.n_episodes == 3
    np.testing.assert_array_equal(head.observations, train_episodes.observations[:3])
    assert head.feature_names == train_episodes.feature_names
