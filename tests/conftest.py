"""Shared fixtures: small recorded AdhesionEstimation episodes (training and held-out conditions)."""

from __future__ import annotations

import pytest

from agents.data import record_episodes

#: Short episodes keep the agent tests fast: 4 s of simulated time, 40 decisions.
SHORT = {"episode_seconds": 4.0}


@pytest.fixture(scope="session")
def train_episodes():
    return record_episodes(episodes=12, envs=12, seed=0, **SHORT)


@pytest.fixture(scope="session")
def heldout_episodes():
    return record_episodes(episodes=6, envs=6, seed=99, split="heldout", **SHORT)
