"""models/: every shipped agent reproduces its held-out figures of models/heldout_figures.json (16 held-out
episodes of 10 s, C_E-C_H, evaluate.py's fixed seeds, the wheelset model written in the file) within the file's
stated tolerances (agents/shipped.py), and an agent with its weights redrawn does not. After retraining models/,
regenerate the file: python scripts/shipped_figures.py."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch

from agents.classifier import TorchClassifier
from agents.policies import SB3Policy
from agents.shipped import FIGURES_FILE, TOLERANCES, heldout_figures, shipped_agents

MODELS = Path(__file__).resolve().parents[2] / "models"
RECORD = json.loads((MODELS / FIGURES_FILE).read_text())
EXPECTED = RECORD["figures"]


@pytest.fixture(scope="module")
def agents():
    return shipped_agents(MODELS)


@pytest.fixture(scope="module")
def measured(agents):
    return heldout_figures(agents, RECORD["settings"])


def test_every_shipped_agent_has_its_figures(agents):
    assert set(EXPECTED) == set(agents)


def test_the_file_states_the_tolerances_the_check_applies():
    assert RECORD["tolerances"] == TOLERANCES


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_the_shipped_agent_reproduces_its_heldout_figures(name, measured):
    for figure, expected in EXPECTED[name].items():
        assert abs(measured[name][figure] - expected) <= TOLERANCES[figure], (figure, measured[name][figure], expected)


def _redrawn(agent):
    torch.manual_seed(0)
    network = agent.network if isinstance(agent, TorchClassifier) else agent.policy
    for module in network.modules():
        if hasattr(module, "reset_parameters"):
            module.reset_parameters()
    return agent


LEARNED = [name for name in sorted(EXPECTED) if name in ("classifier", "ppo", "dqn", "ppo-wsp", "ppo-wsp-seeking",
                                                         "ppo-wsp-braking-seeking")]


@pytest.mark.parametrize("name", LEARNED)
def test_random_weights_do_not_reproduce_the_figures(name):
    agent = _redrawn(shipped_agents(MODELS)[name])
    assert isinstance(agent, (TorchClassifier, SB3Policy))
    figures = heldout_figures({name: agent}, RECORD["settings"])[name]
    assert any(abs(figures[f] - expected) > TOLERANCES[f] for f, expected in EXPECTED[name].items()), figures
