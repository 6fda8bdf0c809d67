"""agents/wsp.py: the wheel-slip protection baselines."""

from __future__ import annotations

import numpy as np
import pytest

from agents import load_agent
from agents.base import AgentError
from agents.training import build_baseline
from agents.wsp import FullTorque, OracleWSP, PeakOracleWSP, ReactiveWSP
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
    for kind in ("full-torque", "reactive-wsp", "oracle-wsp", "peak-oracle-wsp"):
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


def _truth(peak: float, creepage: float, peak_creepage: float = 0.01, rows: int = 2) -> dict[str, np.ndarray]:
    return {"upcoming_peak_adhesion": np.full(rows, peak), "creepage": np.full(rows, creepage),
            "peak_creepage": np.full(rows, peak_creepage)}


def _multiplier(action: np.ndarray) -> np.ndarray:
    return (np.asarray(action, dtype=np.float64).reshape(-1) + 1.0) / 2.0


def test_peak_oracle_starts_at_its_share_of_the_peak():
    agent = PeakOracleWSP(NAMES, start=0.85)
    # demand 0.4 x 0.5 = 0.2 against a peak of 0.1: it asks for 0.85 x 0.1 = 0.085, a multiplier of 0.425
    action = agent.predict(_observations(0.0, demand_ratio=0.4), episode_start=True, info=_truth(0.1, 0.0))
    np.testing.assert_allclose(_multiplier(action), 0.425, rtol=1e-6)


def test_peak_oracle_raises_its_share_towards_the_creepage_target():
    agent = PeakOracleWSP(NAMES, creep_target=1.25, start=0.85, gain=0.05)
    agent.predict(_observations(0.0, demand_ratio=0.4), episode_start=True, info=_truth(0.1, 0.0))
    # the last command was limited by the rail; the creepage ran at 0.25 peak creepages:
    # share 0.85 + 0.05 (1.25 - 0.25) = 0.90, so 0.9 x 0.1 / 0.2 = 0.45 of the demand
    action = agent.predict(_observations(0.0, demand_ratio=0.4), info=_truth(0.1, 0.0025))
    np.testing.assert_allclose(_multiplier(action), 0.45, rtol=1e-6)


def test_peak_oracle_lowers_its_share_past_the_creepage_target():
    agent = PeakOracleWSP(NAMES, creep_target=1.25, start=0.85, gain=0.05, runaway=3.0)
    agent.predict(_observations(0.0, demand_ratio=0.4), episode_start=True, info=_truth(0.1, 0.0))
    # 2.25 peak creepages, short of a runaway: share 0.85 + 0.05 (1.25 - 2.25) = 0.80, so 0.4 of the demand
    action = agent.predict(_observations(0.0, demand_ratio=0.4), info=_truth(0.1, -0.0225))  # braking: |creepage|
    np.testing.assert_allclose(_multiplier(action), 0.40, rtol=1e-6)


def test_peak_oracle_cuts_when_the_wheel_runs_away():
    agent = PeakOracleWSP(NAMES, start=0.85, cut=0.9, runaway=3.0)
    agent.predict(_observations(0.0, demand_ratio=0.4), episode_start=True, info=_truth(0.1, 0.0))
    # 4 peak creepages: share 0.9 x 0.85 = 0.765, so 0.765 x 0.1 / 0.2 = 0.3825 of the demand
    action = agent.predict(_observations(0.0, demand_ratio=0.4), info=_truth(0.1, 0.04))
    np.testing.assert_allclose(_multiplier(action), 0.3825, rtol=1e-6)


def test_peak_oracle_does_not_wind_up_while_the_driver_limits():
    agent = PeakOracleWSP(NAMES, start=0.85, gain=0.05)
    light = _observations(0.0, demand_ratio=0.1)  # 0.05 of demand below 0.085 allowed: the whole demand
    np.testing.assert_array_equal(_multiplier(agent.predict(light, episode_start=True, info=_truth(0.1, 0.0))), 1.0)
    agent.predict(light, info=_truth(0.1, 0.0))  # low creepage, but not limited by the rail: no raise
    action = agent.predict(_observations(0.0, demand_ratio=0.4), info=_truth(0.1, 0.0))
    np.testing.assert_allclose(_multiplier(action), 0.425, rtol=1e-6)


def test_peak_oracle_forgets_at_an_episode_start():
    agent = PeakOracleWSP(NAMES, start=0.85)
    agent.predict(_observations(0.0, demand_ratio=0.4), episode_start=True, info=_truth(0.1, 0.0))
    action = agent.predict(_observations(0.0, demand_ratio=0.4), episode_start=np.array([True, False]),
                           info=_truth(0.1, 0.04))
    np.testing.assert_allclose(_multiplier(action), [0.425, 0.3825], rtol=1e-6)


def test_peak_oracle_needs_the_true_creepage():
    with pytest.raises(AgentError, match="creepage"):
        PeakOracleWSP(NAMES).predict(_observations(0.0), info={"upcoming_peak_adhesion": np.full(2, 0.1)})


def test_peak_oracle_refuses_a_target_beyond_its_runaway():
    with pytest.raises(AgentError, match="runaway"):
        PeakOracleWSP(NAMES, creep_target=3.0, runaway=2.0)


def test_a_rule_with_rates_asks_for_the_decision_interval_they_assume():
    assert ReactiveWSP(NAMES, decision_interval=0.05).required_env_options == {"decision_interval": 0.05}
    assert "decision_interval" not in FullTorque(NAMES).required_env_options  # no rates
