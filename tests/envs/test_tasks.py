"""Claims of tasks.py: one task object per task serves the single and the native vector environments alike
(the same spaces and rules); the adhesion task scores an answer against the observation it answers; the
traction task terminates exactly on a slip event; action parsing is the same for one env and for many."""

import gymnasium as gym
import numpy as np
import pytest

from wheelrail_env.envs.config import make_config
from wheelrail_env.envs.fleet import WheelsetFleet
from wheelrail_env.envs.registration import ENVIRONMENTS
from wheelrail_env.envs.tasks import TASKS, AdhesionTask, TractionTask, change_cost, make_task, slip_event
from wheelrail_env.errors import InputShapeError

SHORT = {"episode_seconds": 1.0}


@pytest.mark.parametrize("env_id", sorted(ENVIRONMENTS))
def test_single_and_vector_forms_pose_the_same_task(env_id):
    single = gym.make(env_id, **SHORT).unwrapped
    vector = gym.make_vec(env_id, num_envs=2, **SHORT)
    assert type(single.task) is type(vector._task)
    assert single.action_space == vector.single_action_space
    assert single.observation_space == vector.single_observation_space
    assert single.feature_names == vector.feature_names


def test_the_tasks_are_named_and_an_unknown_one_is_refused():
    assert set(TASKS) == {"adhesion", "traction"}
    with pytest.raises(InputShapeError, match="task must be one of"):
        make_task("cruise", make_config(None))


def started_fleet(config, size=3, seed=0):
    fleet = WheelsetFleet(config, size)
    for i in range(size):
        fleet.start(i, np.random.default_rng(seed + i))
    return fleet


def test_the_adhesion_task_scores_the_answer_against_the_observation_it_answers():
    config = make_config(None, **SHORT)
    task = AdhesionTask(config)
    fleet = started_fleet(config)
    truth = fleet.last.adhesion_class.copy()
    transition = task.step(fleet, truth)
    np.testing.assert_array_equal(transition.rewards, np.ones(3))
    np.testing.assert_array_equal(transition.extra["estimated_class"], truth)
    assert not transition.terminated.any()
    assert np.all(fleet.last.time > 0.0)  # the fleet moved on after scoring


def test_the_traction_task_terminates_exactly_on_a_slip_event():
    config = make_config(None, mode="traction", **SHORT)
    task = TractionTask(config)
    fleet = started_fleet(config, seed=5)
    for _ in range(8):
        transition = task.step(fleet, np.ones(3))
        np.testing.assert_array_equal(transition.terminated, slip_event(fleet.last, config))


def test_action_parsing_is_the_same_for_one_environment_and_for_many():
    task = TractionTask(make_config(None))
    np.testing.assert_array_equal(task.parse_actions(np.array([0.25])), [0.25])
    np.testing.assert_array_equal(task.parse_actions(np.array([[0.25], [0.5]]), 2), [0.25, 0.5])
    with pytest.raises(InputShapeError):
        task.parse_actions(np.array([np.nan]))
    with pytest.raises(InputShapeError):
        task.parse_actions(np.array([0.1, 0.2, 0.3]), 2)
    adhesion = AdhesionTask(make_config(None))
    np.testing.assert_array_equal(adhesion.parse_actions(2), [2])
    np.testing.assert_array_equal(adhesion.parse_actions(np.array([0, 3]), 2), [0, 3])
    with pytest.raises(InputShapeError):
        adhesion.parse_actions(4)


def test_a_change_costs_the_penalty_and_a_first_answer_costs_nothing():
    config = make_config(change_penalty=0.5, observe_previous_estimate=True)
    previous = np.array([-1, 0, 1, 2, 3])
    estimated = np.array([3, 0, 2, 2, 0])
    np.testing.assert_array_equal(change_cost(estimated, previous, config), [0.0, 0.0, 0.5, 0.0, 0.5])


@pytest.mark.parametrize("option", [{"observe_previous_estimate": True},
                                    {"observe_previous_estimate": True, "change_penalty": 1.0}])
def test_the_traction_task_refuses_the_adhesion_tasks_previous_answer(option):
    from wheelrail_env.errors import ConfigError

    with pytest.raises(ConfigError, match="AdhesionEstimation options"):
        gym.make("WheelRail/TractionControl-v0", **option)
