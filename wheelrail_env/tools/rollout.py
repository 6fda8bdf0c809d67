"""One episode of a registered environment recorded decision by decision: what an agent saw, did and got,
beside the truth. ``python -m wheelrail_env episode`` is its command line (CSV, PNG and JSON)."""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import gymnasium as gym
import numpy as np

from .._output import naming
from ..envs import registration  # noqa: F401 - the ids are registered on import of the package
from ..envs.wheelset_env import WheelsetEnv

#: Columns of the record's truth, taken from ``info``.
TRUTH_KEYS = ("time", "condition", "peak_adhesion", "adhesion_class", "region", "seconds_on_patch", "creepage",
              "max_creepage", "utilisation", "adhesion_used", "speed", "torque", "design_speed")


@dataclass(frozen=True, eq=False)
class EpisodeRecord:
    """Per decision k: the observation, the truth ``info`` held with it, the action taken on it and the reward."""

    env_id: str
    seed: int
    feature_names: tuple[str, ...]
    observations: np.ndarray          # (n, features) float32
    actions: np.ndarray               # (n, ...) the action taken on observation k
    rewards: np.ndarray               # (n,) the reward of that action
    truth: dict[str, np.ndarray]      # TRUTH_KEYS -> (n,) arrays; "residuals" -> (n, 4)
    terminated: bool

    def summary(self) -> dict[str, Any]:
        """Headline figures: length, total reward, time per region and per rail condition."""
        regions, counts = np.unique(self.truth["region"], return_counts=True)
        conditions = [str(c) for c in dict.fromkeys(self.truth["condition"].tolist())]
        return {
            "env_id": self.env_id, "seed": self.seed, "decisions": len(self.rewards),
            "total_reward": float(self.rewards.sum()), "terminated": self.terminated,
            "simulated_seconds": float(self.truth["time"][-1]),
            "region_share": {str(r): float(c / len(self.rewards)) for r, c in zip(regions, counts)},
            "conditions_in_order": conditions,
        }

    def write_csv(self, path: Path) -> None:
        """One row per decision: truth, raw residuals, observation features, action, reward."""
        columns: dict[str, list] = {key: self.truth[key].tolist() for key in TRUTH_KEYS}
        for index in range(self.truth["residuals"].shape[1]):
            columns[f"raw_residual_{index + 1}"] = self.truth["residuals"][:, index].tolist()
        for index, name in enumerate(self.feature_names):
            columns[f"obs_{name}"] = self.observations[:, index].tolist()
        actions = self.actions.reshape(len(self.actions), -1)
        for index in range(actions.shape[1]):
            columns[f"action_{index}"] = actions[:, index].tolist()
        columns["reward"] = self.rewards.tolist()
        with naming(path), open(path, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(columns)
            writer.writerows(zip(*columns.values()))


def run_episode(env_id: str, seed: int = 0, policy: Callable[[np.ndarray, dict], Any] | None = None,
                **options: Any) -> EpisodeRecord:
    """Run one episode of ``env_id`` (options are EnvConfig fields) under ``policy(observation, info)``, a
    random policy by default (the action space seeded with ``seed``)."""
    env = gym.make(env_id, **options)
    env.action_space.seed(seed)
    policy = policy or (lambda observation, info: env.action_space.sample())
    observation, info = env.reset(seed=seed)
    observations, actions, rewards, infos = [], [], [], []
    terminated = truncated = False
    while not (terminated or truncated):
        action = policy(observation, info)
        observations.append(observation)
        infos.append(info)
        actions.append(np.asarray(action))
        observation, reward, terminated, truncated, info = env.step(action)
        rewards.append(reward)
    truth = {key: np.array([i[key] for i in infos]) for key in (*TRUTH_KEYS, "residuals")}
    unwrapped = env.unwrapped
    assert isinstance(unwrapped, WheelsetEnv), f"{env_id} is not one of this package's environments"
    names = tuple(unwrapped.feature_names)
    env.close()
    return EpisodeRecord(env_id, seed, names, np.array(observations), np.array(actions), np.array(rewards), truth,
                         bool(terminated))


def write_episode(record: EpisodeRecord, out: Path, plots: bool = True) -> list[Path]:
    """episode.csv, summary.json and (``plots``) episode.png in ``out``; returns the paths written (plain writes:
    ``python -m wheelrail_env episode`` gives it a temporary folder that it swaps in whole)."""
    out.mkdir(parents=True, exist_ok=True)
    written = [out / "episode.csv", out / "summary.json"]
    record.write_csv(written[0])
    with naming(written[1]):
        written[1].write_text(json.dumps(record.summary(), indent=2) + "\n")
    if plots:
        from .plotting import plot_episode  # matplotlib only when a figure is wanted

        written.append(out / "episode.png")
        with naming(written[-1]):
            plot_episode(record, written[-1])
    return written
