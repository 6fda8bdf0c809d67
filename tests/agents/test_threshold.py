"""agents/threshold.py: the calibrated smallest-residual rule table."""

from __future__ import annotations

import json

import numpy as np
import pytest

from agents import load_agent
from agents.base import AgentError
from agents.threshold import ThresholdClassifier, best_split, winners
from wheelrail_env.envs.config import make_config
from wheelrail_env.envs.tasks import estimation_reward


def test_winners_order_the_residuals():
    winner, runner_up, margin = winners(np.array([[0.3, 0.1, 0.2, 0.9]]))
    assert (winner[0], runner_up[0]) == (1, 2)
    assert margin[0] == pytest.approx(np.log(2.0))


def test_best_split_finds_the_separating_margin():
    margin = np.array([0.1, 0.2, 0.3, 1.0, 1.1, 1.2])
    true = np.array([1, 1, 1, 3, 3, 3])
    rewards = np.stack([estimation_reward(np.full(6, c), true, make_config()) for c in range(4)], axis=1)
    low, high, threshold, total = best_split(margin, rewards)
    assert (low, high) == (1, 3) and 0.3 < threshold < 1.0 and total == 6.0


def test_best_split_keeps_one_class_when_no_cut_helps():
    margin = np.array([0.1, 0.5, 0.9])
    rewards = np.stack([estimation_reward(np.full(3, c), np.array([2, 2, 2]), make_config()) for c in range(4)], 1)
    low, high, _, total = best_split(margin, rewards)
    assert low == high == 2 and total == 3.0


def test_calibration_beats_every_constant_class_on_training_data(train_episodes):
    agent = ThresholdClassifier.calibrate(train_episodes)
    predicted = agent.predict(train_episodes.flat("observations"))
    true = train_episodes.flat("adhesion_class")
    config = make_config()
    reward = estimation_reward(predicted, true, config).sum()
    for c in range(4):
        assert reward >= estimation_reward(np.full(len(true), c), true, config).sum()


def test_rules_cover_every_winner_pair(train_episodes):
    agent = ThresholdClassifier.calibrate(train_episodes)
    assert {(r["winner"], r["runner_up"]) for r in agent.rules} == {(k, j) for k in range(1, 5)
                                                                     for j in range(1, 5) if k != j}


def test_describe_prints_every_rule(train_episodes):
    agent = ThresholdClassifier.calibrate(train_episodes)
    assert sum(line.startswith("  filter ") for line in agent.describe().splitlines()) == 12


def test_save_load_gives_identical_predictions(train_episodes, heldout_episodes, tmp_path):
    agent = ThresholdClassifier.calibrate(train_episodes)
    agent.save(tmp_path)
    loaded = load_agent(tmp_path)
    observations = heldout_episodes.flat("observations")
    np.testing.assert_array_equal(agent.predict(observations), loaded.predict(observations))
    np.testing.assert_array_equal(agent.predict_peak(observations), loaded.predict_peak(observations))


def test_saved_rules_are_plain_json(train_episodes, tmp_path):
    ThresholdClassifier.calibrate(train_episodes).save(tmp_path)
    record = json.loads((tmp_path / "agent.json").read_text())
    assert record["kind"] == "threshold" and len(record["settings"]["rules"]) == 12


def test_single_observation_gives_one_class(train_episodes):
    agent = ThresholdClassifier.calibrate(train_episodes)
    assert np.ndim(agent.predict(train_episodes.observations[0, 0])) == 0


def test_uncalibrated_classifier_refuses_to_predict(train_episodes):
    agent = ThresholdClassifier(train_episodes.feature_names)
    with pytest.raises(AgentError, match="calibrate"):
        agent.predict(train_episodes.observations[0, 0])


def test_features_without_residuals_are_refused():
    with pytest.raises(AgentError, match="residual"):
        ThresholdClassifier(("torque_ratio", "speed_ratio"))
