"""Claims of rollout.py: a recorded episode is the episode the environment gives for that seed, with the
truth held beside each observation, and its CSV and summary say the same."""

import csv

import gymnasium as gym
import numpy as np

from wheelrail_env.tools.rollout import TRUTH_KEYS, run_episode, write_episode


def test_record_is_the_environments_episode():
    record = run_episode("WheelRail/AdhesionEstimation-v0", seed=3, policy=lambda o, i: 2, episode_seconds=2.0)
    env = gym.make("WheelRail/AdhesionEstimation-v0", episode_seconds=2.0)
    observation, info = env.reset(seed=3)
    for k in range(len(record.rewards)):
        np.testing.assert_array_equal(record.observations[k], observation)
        assert record.truth["condition"][k] == info["condition"]
        observation, reward, _, _, info = env.step(2)
        assert record.rewards[k] == reward
    assert len(record.rewards) == 20 and not record.terminated


def test_csv_and_summary(tmp_path):
    record = run_episode("WheelRail/TractionControl-v0", seed=1, episode_seconds=1.0)
    written = write_episode(record, tmp_path, plots=False)
    assert [p.name for p in written] == ["episode.csv", "summary.json"]
    with open(tmp_path / "episode.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == len(record.rewards)
    assert set(TRUTH_KEYS) <= set(rows[0]) and "obs_command" in rows[0] and "raw_residual_4" in rows[0]
    np.testing.assert_allclose([float(r["reward"]) for r in rows], record.rewards)
    summary = record.summary()
    assert summary["decisions"] == len(rows)
    assert abs(sum(summary["region_share"].values()) - 1.0) < 1e-12


def test_truth_is_the_info_that_came_with_each_observation():
    record = run_episode("WheelRail/AdhesionEstimation-v0", seed=0, episode_seconds=1.0)
    np.testing.assert_allclose(record.truth["time"], 0.1 * np.arange(10), atol=1e-9)
