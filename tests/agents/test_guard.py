"""The slip guard of agents/guard.py: the lower of the inner command and a cut-and-reapply limit anchored to the
applied command, saved and loaded like any agent, and acting on the plant's runaway in traction and braking."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from agents import load_agent
from agents.base import Agent, AgentError
from agents.evaluation import run_traction
from agents.guard import SLIP_GUARD, GuardedProtection, SlipGuard, guarded_name, with_guard
from agents.wsp import FullTorque
from wheelrail_env.envs.config import make_config
from wheelrail_env.envs.observation import observation_names

NAMES = observation_names(make_config(), drive=True)
MODELS = Path(__file__).resolve().parents[2] / "models"


class _Constant(Agent):
    """A traction agent asking for a fixed multiplier of the demand."""

    kind = "full-torque"  # a registered kind, so that a saved copy loads
    task = "traction"
    needs_training = False

    def __init__(self, multiplier: float) -> None:
        super().__init__(NAMES)
        self.multiplier = multiplier

    def predict(self, observation, *, episode_start=None, info=None):
        return np.full((len(observation), 1), 2 * self.multiplier - 1, dtype=np.float32)


def _observations(creepage_percent: float, rows: int = 2, right_percent: float | None = None) -> np.ndarray:
    observation = np.zeros((rows, len(NAMES)), dtype=np.float32)
    observation[:, NAMES.index("creepage_left_percent")] = creepage_percent
    observation[:, NAMES.index("creepage_right_percent")] = (creepage_percent if right_percent is None
                                                             else right_percent)
    observation[:, NAMES.index("demand_ratio")] = 0.6
    return observation


def _multiplier(action: np.ndarray) -> np.ndarray:
    return (np.asarray(action) + 1) / 2


def test_below_the_threshold_the_inner_command_passes_unchanged():
    agent = GuardedProtection(_Constant(0.7), SlipGuard(0.05))
    np.testing.assert_allclose(_multiplier(agent.predict(_observations(4.9), episode_start=True)), 0.7, atol=1e-6)


def test_above_the_threshold_the_command_is_cut_then_recovers_at_its_rate():
    agent = GuardedProtection(FullTorque(NAMES), SlipGuard(0.05, cut=0.5, recovery=0.5, decision_interval=0.1))
    np.testing.assert_allclose(_multiplier(agent.predict(_observations(6.0), episode_start=True)), 0.5)
    np.testing.assert_allclose(_multiplier(agent.predict(_observations(6.0))), 0.25)
    np.testing.assert_allclose(_multiplier(agent.predict(_observations(1.0))), 0.30, atol=1e-6)


def test_below_the_threshold_the_guard_never_raises_the_inner_command():
    agent = GuardedProtection(_Constant(0.2), SlipGuard(0.05))
    for _ in range(3):
        np.testing.assert_allclose(_multiplier(agent.predict(_observations(1.0))), 0.2, atol=1e-6)


def test_the_cut_halves_the_applied_command_not_only_the_limit():
    agent = GuardedProtection(_Constant(0.2), SlipGuard(0.05))  # the inner agent asks for less than the limit
    np.testing.assert_allclose(_multiplier(agent.predict(_observations(1.0), episode_start=True)), 0.2, atol=1e-6)
    np.testing.assert_allclose(_multiplier(agent.predict(_observations(6.0))), 0.1, atol=1e-6)
    np.testing.assert_allclose(_multiplier(agent.predict(_observations(6.0))), 0.05, atol=1e-6)


def test_the_larger_wheel_creepage_triggers_the_cut():
    agent = GuardedProtection(FullTorque(NAMES), SlipGuard(0.05))
    action = agent.predict(_observations(0.0, right_percent=6.0), episode_start=True)
    np.testing.assert_allclose(_multiplier(action), 0.5)


def test_a_braking_slide_negative_creepage_is_cut_as_a_slip():
    agent = GuardedProtection(FullTorque(NAMES), SlipGuard(0.05))
    np.testing.assert_allclose(_multiplier(agent.predict(_observations(-6.0), episode_start=True)), 0.5)


def test_a_non_finite_inner_command_is_refused():
    with pytest.raises(AgentError, match="non-finite"):
        GuardedProtection(_Constant(float("nan")), SlipGuard(0.05)).predict(_observations(1.0))


def test_an_episode_start_forgets_the_cut():
    agent = GuardedProtection(FullTorque(NAMES), SlipGuard(0.05))
    agent.predict(_observations(6.0), episode_start=True)
    action = agent.predict(_observations(0.0), episode_start=np.array([True, False]))
    assert action[0, 0] == 1.0 and action[1, 0] < 1.0


def test_a_single_observation_gives_one_action():
    action = GuardedProtection(FullTorque(NAMES), SlipGuard(0.05)).predict(_observations(0.0, rows=1)[0])
    assert np.asarray(action).shape == (1,)


def test_the_guard_cuts_the_runaway_of_full_torque_on_the_plant():
    config = make_config(episode_seconds=10.0)
    raw = run_traction(FullTorque(NAMES), 8, 5, config)
    held = run_traction(GuardedProtection(FullTorque(NAMES), SLIP_GUARD), 8, 5, config)
    assert raw.slip_event.sum() >= 4
    assert held.slip_event.sum() < raw.slip_event.sum()


def test_the_guard_cuts_a_braking_slide_under_a_command_below_full():
    config = make_config(episode_seconds=10.0, mode="braking")
    raw = run_traction(_Constant(0.9), 8, 5, config)
    held = run_traction(GuardedProtection(_Constant(0.9), SLIP_GUARD), 8, 5, config)
    assert raw.slip_event.sum() >= 4
    assert held.slip_event.sum() < raw.slip_event.sum()


def test_a_guarded_agent_round_trips_through_a_folder(tmp_path):
    agent = GuardedProtection(load_agent(MODELS / "ppo-wsp"), SlipGuard(0.05))
    agent.save(tmp_path / "guarded")
    loaded = load_agent(tmp_path / "guarded")
    assert isinstance(loaded, GuardedProtection) and loaded.guard == agent.guard
    observations = np.stack([_observations(c, rows=1)[0] for c in (0.5, 7.0, 2.0)])
    np.testing.assert_array_equal(loaded.predict(observations, episode_start=True),
                                  agent.predict(observations, episode_start=True))
    assert loaded.env_options == agent.agent.env_options  # type: ignore[attr-defined]


@pytest.mark.parametrize("guard", [{"threshold": -0.05, "cut": 0.5, "recovery": 0.5, "decision_interval": 0.1},
                                   {"threshold": 0.05, "cut": 0.5, "recovery": 0.5},
                                   {"threshold": "0.05", "cut": 0.5, "recovery": 0.5, "decision_interval": 0.1}])
def test_a_tampered_guard_is_refused_on_load(tmp_path, guard):
    folder = GuardedProtection(FullTorque(NAMES), SlipGuard(0.05)).save(tmp_path / "guarded")
    record = json.loads((folder / "agent.json").read_text())
    record["settings"]["guard"] = guard
    (folder / "agent.json").write_text(json.dumps(record))
    with pytest.raises(AgentError, match="slip guard"):
        load_agent(folder)


def test_a_guard_around_a_guard_is_refused():
    with pytest.raises(AgentError, match="does not wrap another guarded"):
        GuardedProtection(GuardedProtection(FullTorque(NAMES), SlipGuard(0.05)), SlipGuard(0.05))


def test_a_saved_guard_around_a_guard_is_refused_before_the_inner_one_loads(tmp_path):
    folder = GuardedProtection(FullTorque(NAMES), SlipGuard(0.05)).save(tmp_path / "guarded")
    inner = GuardedProtection(FullTorque(NAMES), SlipGuard(0.05)).save(tmp_path / "inner")
    import shutil

    shutil.rmtree(folder / "inner")
    shutil.copytree(inner, folder / "inner")
    with pytest.raises(AgentError, match="does not wrap another guarded"):
        load_agent(folder)


def test_a_guard_setting_too_large_for_a_float_is_refused_on_load(tmp_path):
    folder = GuardedProtection(FullTorque(NAMES), SlipGuard(0.05)).save(tmp_path / "guarded")
    text = (folder / "agent.json").read_text().replace('"threshold": 0.05', '"threshold": 1' + "0" * 400)
    assert '"threshold": 1000' in text
    (folder / "agent.json").write_text(text)
    with pytest.raises(AgentError, match="slip guard"):
        load_agent(folder)


def test_an_estimation_agent_cannot_be_guarded():
    with pytest.raises(AgentError, match="traction"):
        GuardedProtection(load_agent(MODELS / "threshold"), SlipGuard(0.05))


@pytest.mark.parametrize("value", [float("nan"), True, 0.0])
def test_impossible_guard_settings_are_refused(value):
    with pytest.raises(AgentError, match="slip guard"):
        SlipGuard(value)


def test_with_guard_adds_the_learned_protections_only_under_their_names():
    learned = load_agent(MODELS / "ppo-wsp")
    agents = with_guard({"ppo-wsp/seed-3": learned, "full-torque": FullTorque(NAMES)}, SlipGuard(0.05))
    assert list(agents) == ["ppo-wsp/seed-3", "ppo-wsp+guard/seed-3", "full-torque"]
    assert agents["ppo-wsp+guard/seed-3"].agent is learned  # type: ignore[attr-defined]
    assert guarded_name("ppo-wsp") == "ppo-wsp+guard"


def test_a_saved_guard_recording_another_wheelset_than_its_inner_agent_is_refused(tmp_path):
    inner = load_agent(MODELS / "ppo-wsp")
    folder = GuardedProtection(inner, SlipGuard(0.05)).save(tmp_path / "guarded")
    assert load_agent(folder).env_model == inner.env_model  # the inner agent's, repeated
    other = "paper" if inner.env_model == "realistic" else "realistic"
    record = json.loads((folder / "agent.json").read_text())
    record["env_model"] = other
    (folder / "agent.json").write_text(json.dumps(record))
    with pytest.raises(AgentError, match="inner agent learned on"):
        load_agent(folder)


def test_the_guard_asks_for_the_decision_interval_its_recovery_assumes():
    guarded_agent = GuardedProtection(FullTorque(NAMES), SlipGuard(0.05, decision_interval=0.05))
    assert guarded_agent.required_env_options["decision_interval"] == 0.05


def test_a_guard_deciding_at_another_rate_than_its_inner_rule_is_refused():
    from agents.wsp import ReactiveWSP

    with pytest.raises(AgentError, match="decides every 0.05 s"):
        GuardedProtection(ReactiveWSP(NAMES, decision_interval=0.05), SlipGuard(0.05, decision_interval=0.1))
