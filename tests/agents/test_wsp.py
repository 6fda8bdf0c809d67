"""agents/wsp.py: the wheel-slip protection baselines."""

from __future__ import annotations

import numpy as np
import pytest

from agents import load_agent
from agents.base import AgentError
from agents.training import build_baseline
from agents.wsp import FullTorque, OracleWSP, ReactiveWSP
from wheelrail_env.envs.config import make_config
from wheelrail_env.envs.observation import observation_names

NAMES = observation_names(make_config(), drive=True)


def _observations(creepage_percent: float, demand_ratio: float = 0.6, rows: int = 2) -> np.ndarray:
    observation = np.zeros((rows, len(NAMES)), dtype=np.float32)
    observation[:, NAMES.index("creepage_left_percent")] = creepage_percent
    observation[:, NAMES.index("creepage_right_percent")] = creepage_percent
    observation[:, NAMES.index("demand_ratio")] = demand_ratio
    return observation


def test_full_torque_always_asks_for_the_whole_demand():
    np.testing.assert_array_equal(FullTorque(NAMES).predict(_observations(50.0)), [[1.0], [1.0]])


def test_reactive_cuts_when_the_axle_slips():
    agent = ReactiveWSP(NAMES, threshold=0.03, cut=0.5)
    action = agent.predict(_observations(5.0), episode_start=True)
    np.testing.assert_allclose((action + 1) / 2, 0.5)


def test_reactive_recovers_at_its_rate():
    agent = ReactiveWSP(NAMES, threshold=0.03, cut=0.5, recovery=0.5, decision_interval=0.1)
    agent.predict(_observations(5.0), episode_start=True)
    action = agent.predict(_observations(0.5))
    np.testing.assert_allclose((action + 1) / 2, 0.55)


def test_reactive_forgets_at_an_episode_start():
    agent = ReactiveWSP(NAMES)
    agent.predict(_observations(5.0), episode_start=True)
    action = agent.predict(_observations(0.0), episode_start=np.array([True, False]))
    assert action[0, 0] == 1.0 and action[1, 0] < 1.0


def test_reactive_reads_the_axle_not_one_wheel():
    agent = ReactiveWSP(NAMES, threshold=0.03)
    observation = _observations(0.0)
    observation[:, NAMES.index("creepage_left_percent")] = 4.0
    observation[:, NAMES.index("creepage_right_percent")] = -2.0  # mean 1 %: yaw, not slip
    assert agent.predict(observation, episode_start=True)[0, 0] == 1.0


def test_oracle_caps_the_demand_at_its_margin_of_the_peak():
    agent = OracleWSP(NAMES, margin=0.8)
    action = agent.predict(_observations(0.0, demand_ratio=0.4), info={"upcoming_peak_adhesion": np.full(2, 0.1)})
    np.testing.assert_allclose((action + 1) / 2, 0.8 * 0.1 / 0.2, rtol=1e-6)


def test_oracle_passes_a_demand_below_the_peak():
    agent = OracleWSP(NAMES)
    action = agent.predict(_observations(0.0, demand_ratio=0.1), info={"upcoming_peak_adhesion": np.full(2, 0.4)})
    np.testing.assert_array_equal(action, 1.0)


def test_oracle_needs_the_truth():
    with pytest.raises(AgentError, match="info"):
        OracleWSP(NAMES).predict(_observations(0.0))


def test_baselines_round_trip_through_a_folder(tmp_path):
    for kind in ("full-torque", "reactive-wsp", "oracle-wsp"):
        agent = build_baseline(kind)
        agent.save(tmp_path / kind)
        loaded = load_agent(tmp_path / kind)
        assert type(loaded) is type(agent) and loaded.settings() == agent.settings()


def test_reactive_baseline_follows_the_environment_options():
    agent = build_baseline("reactive-wsp", {"slip_threshold": 0.02, "decision_interval": 0.05})
    assert agent.threshold == 0.02 and agent.decision_interval == 0.05


def test_baselines_need_the_drive_features():
    with pytest.raises(AgentError, match="demand_ratio"):
        ReactiveWSP(("residual_1",))


def test_impossible_settings_are_refused():
    with pytest.raises(AgentError):
        ReactiveWSP(NAMES, cut=1.5)
    with pytest.raises(AgentError):
        OracleWSP(NAMES, margin=0.0)
