"""agents/evaluation.py: estimation and traction figures."""

from __future__ import annotations

import numpy as np
import pytest

from agents.data import Episodes
from agents.evaluation import (
    confusion_matrix,
    detection_latencies,
    estimation_metrics,
    macro_f1,
    run_estimator,
    run_traction,
    traction_metrics,
)
from agents.threshold import ThresholdClassifier
from agents.training import build_baseline
from wheelrail_env.envs.config import make_config


def _episodes(classes: list[list[int]], conditions: list[list[str]], dt: float = 0.1) -> Episodes:
    classes = np.array(classes)
    e, t = classes.shape
    seconds = np.zeros((e, t))
    condition = np.array(conditions, dtype=object)
    for i in range(e):
        for k in range(1, t):
            seconds[i, k] = 0.0 if condition[i, k] != condition[i, k - 1] else seconds[i, k - 1] + dt
    return Episodes(observations=np.zeros((e, t, 4), np.float32), adhesion_class=classes,
                    peak_adhesion=0.1 * classes + 0.02, region_index=np.zeros((e, t), int), seconds_on_patch=seconds,
                    condition=condition, speed=np.full((e, t), 20.0), time=np.arange(t)[None] * dt + 0 * seconds,
                    feature_names=("residual_1", "residual_2", "residual_3", "residual_4"), decision_interval=dt)


def test_confusion_matrix_rows_are_the_truth():
    matrix = confusion_matrix(np.array([0, 0, 1]), np.array([0, 1, 1]), 2)
    np.testing.assert_array_equal(matrix, [[1, 1], [0, 1]])


def test_macro_f1_of_perfect_estimates_is_one():
    assert macro_f1(confusion_matrix(np.array([0, 2, 3]), np.array([0, 2, 3]), 4)) == 1.0


def test_macro_f1_ignores_classes_absent_from_truth_and_estimates():
    # class 0: precision 1, recall 0.5 -> F1 2/3; class 1: precision 0.5, recall 1 -> 2/3; classes 2, 3 absent
    matrix = confusion_matrix(np.array([0, 0, 1]), np.array([0, 1, 1]), 4)
    assert macro_f1(matrix) == pytest.approx(2 / 3)


def test_latency_counts_from_the_first_decision_on_the_new_rail():
    truth = [[3] * 5 + [0] * 15]
    episodes = _episodes(truth, [["a"] * 5 + ["b"] * 15])
    estimates = np.array([[3] * 8 + [0] * 12])  # right 3 decisions after the change, and stays right
    latencies, changes = detection_latencies(estimates, episodes)
    assert changes == 1 and latencies.tolist() == [pytest.approx(0.3)]


def test_a_flicker_shorter_than_the_confirmation_is_not_a_detection():
    episodes = _episodes([[3] * 5 + [0] * 15], [["a"] * 5 + ["b"] * 15])
    estimates = np.array([[3] * 6 + [0] + [3] * 3 + [0] * 10])
    latencies, _ = detection_latencies(estimates, episodes)
    assert latencies.tolist() == [pytest.approx(0.5)]


def test_a_change_within_one_class_needs_no_detection():
    episodes = _episodes([[2] * 20], [["a"] * 10 + ["b"] * 10])
    assert detection_latencies(np.full((1, 20), 2), episodes)[1] == 0


def test_a_change_never_detected_is_counted_but_has_no_latency():
    episodes = _episodes([[3] * 10 + [0] * 10], [["a"] * 10 + ["b"] * 10])
    metrics = estimation_metrics(np.full((1, 20), 3), None, episodes, 4)
    assert metrics["class_changes"] == 1 and metrics["detected_share"] == 0.0
    assert np.isnan(metrics["latency_median_s"])


def test_unsafe_overestimates_count_only_estimates_above_the_truth():
    episodes = _episodes([[1, 1, 1, 1]], [["a"] * 4])
    metrics = estimation_metrics(np.array([[0, 1, 2, 3]]), None, episodes, 4)
    assert metrics["unsafe_overestimate_rate"] == 0.5 and metrics["accuracy"] == 0.25


def test_peak_mae_is_reported_for_regressors():
    episodes = _episodes([[1, 1]], [["a"] * 2])
    metrics = estimation_metrics(np.array([[1, 1]]), np.array([[0.12, 0.14]]), episodes, 4)
    assert metrics["peak_mae"] == pytest.approx(0.01)


def test_run_estimator_feeds_every_decision(train_episodes):
    agent = ThresholdClassifier.calibrate(train_episodes)
    classes, peaks = run_estimator(agent, train_episodes)
    np.testing.assert_array_equal(classes.reshape(-1), agent.predict(train_episodes.flat("observations")))
    assert peaks.shape == classes.shape


def test_traction_runs_of_one_seed_are_the_same_episodes():
    config = make_config(episode_seconds=2.0)
    first = run_traction(build_baseline("reactive-wsp"), 3, 7, config)
    second = run_traction(build_baseline("reactive-wsp"), 3, 7, config)
    np.testing.assert_array_equal(first.delivered, second.delivered)


def test_full_torque_commands_the_whole_demand():
    config = make_config(episode_seconds=2.0, model="paper")
    full = traction_metrics(run_traction(build_baseline("full-torque"), 4, 7, config), config)
    assert full["mean_command"] == 1.0


@pytest.mark.parametrize("model", ["paper", "realistic"])
def test_below_the_peak_full_torque_delivers_the_demand(model):
    # moderate demands (0.02-0.08) on a dry rail (peak about 0.4) never reach the peak: what is delivered is what
    # is demanded, but for the torque's slew and the wheelset's creep transients (measured 0.998 and 0.994)
    config = make_config(episode_seconds=4.0, model=model, demand_mix=(0.0, 1.0, 0.0), train_conditions=("dry",))
    full = traction_metrics(run_traction(build_baseline("full-torque"), 4, 7, config), config)
    assert full["utilisation"] > 0.98


def test_traction_metrics_count_slip_events():
    config = make_config(episode_seconds=3.0, high_demand=(0.45, 0.45), demand_mix=(0.0, 0.0, 1.0),
                         train_conditions=("leaves",))
    run = run_traction(build_baseline("full-torque", {}), 2, 0, config)
    metrics = traction_metrics(run, config)
    assert metrics["slip_events"] == 2 and metrics["simulated_seconds"] < 6.0


def test_run_estimation_keeps_the_stated_probabilities_of_each_decision(train_episodes):
    from agents.classifier import ClassifierConfig, TorchClassifier
    from agents.evaluation import run_estimation

    agent = TorchClassifier(train_episodes.feature_names, ClassifierConfig(history=3, hidden=(8,), epochs=1))
    agent.fit(train_episodes, train_episodes, seed=0)
    answers = run_estimation(agent, train_episodes)
    np.testing.assert_array_equal(answers.probabilities.argmax(axis=2), answers.classes)


def test_run_estimation_has_no_probabilities_for_an_agent_that_states_none(train_episodes):
    from agents.evaluation import run_estimation

    assert run_estimation(ThresholdClassifier.calibrate(train_episodes), train_episodes).probabilities is None


def test_the_agents_required_options_merge_and_a_conflict_names_both():
    from types import SimpleNamespace

    from agents.base import AgentError
    from agents.evaluation import required_options

    imm = SimpleNamespace(required_env_options={"model": "realistic", "imm": True})
    classifier = SimpleNamespace(required_env_options={"model": "realistic"})
    assert required_options({"imm": imm, "classifier": classifier}) == {"model": "realistic", "imm": True}
    paper = SimpleNamespace(required_env_options={"model": "paper"})
    with pytest.raises(AgentError, match="'paper'.*'imm' needs 'realistic'"):
        required_options({"imm": imm, "old": paper})
