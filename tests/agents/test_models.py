"""models/: the small agents shipped in the repository load and decide on today's environments."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from agents import load_agent
from wheelrail_env.envs.vector_env import AdhesionEstimationVectorEnv, TractionControlVectorEnv

MODELS = sorted(p for p in (Path(__file__).resolve().parents[2] / "models").glob("*") if (p / "agent.json").exists())


def test_every_trained_kind_is_shipped():
    assert {p.name for p in MODELS} >= {"threshold", "classifier", "ppo", "dqn", "imm", "ppo-wsp", "ppo-wsp-braking"}


@pytest.mark.parametrize("folder", MODELS, ids=lambda p: p.name)
def test_shipped_agent_decides_on_the_environment(folder):
    agent = load_agent(folder)
    env = (AdhesionEstimationVectorEnv if agent.task == "adhesion" else TractionControlVectorEnv)(
        2, episode_seconds=0.3, **agent.required_env_options)
    agent.check_features(env.feature_names)
    observation, info = env.reset(seed=0)
    for step in range(3):
        action = agent.predict(observation, episode_start=np.full(2, step == 0), info=info)
        observation, _, _, _, info = env.step(action)
    assert env.action_space.contains(np.asarray(action, dtype=env.action_space.dtype))


def test_a_training_run_may_replace_every_shipped_agent_folder():
    """train.py --agent all --out models replaces each folder whole only when every file in it is one a train run
    writes: every file the shipped models/ hold must be among RUN_FILES (policy.pt was missing after #14)."""
    from pathlib import Path

    from agents.training import RUN_FILES

    models = Path(__file__).resolve().parents[2] / "models"
    for folder in sorted(p for p in models.iterdir() if p.is_dir()):
        foreign = sorted(f.name for f in folder.iterdir() if f.name not in RUN_FILES and f.name != "run.json")
        assert not foreign, f"{folder.name}: {foreign}"


@pytest.mark.parametrize("kind", ["ppo", "dqn"])
def test_the_shipped_estimation_policies_carry_their_default_change_cost(kind):
    """models/ppo and models/dqn are what `train.py --agent KIND` trains today: the learned cost on class changes
    (agents.policies.CHANGE_PENALTIES), with their own previous answer fed back."""
    from agents.policies import CHANGE_PENALTIES, change_cost_options

    models = Path(__file__).resolve().parents[2] / "models"
    agent = load_agent(models / kind)
    assert agent.env_options == change_cost_options(CHANGE_PENALTIES[kind]) == type(agent).defaults.env_options
    assert agent.feedback == agent.policy.action_space.n == 4
