"""RL Zoo (rl_zoo3) as a client, run as its users would: ``python -m rl_zoo3.train`` with
``--gym-packages wheelrail_env`` and the shipped hyper-parameters (hyperparams/ppo.yml), a few hundred timesteps
(``-n``) instead of the file's budget."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import yaml
from stable_baselines3 import PPO

from wheelrail_env.envs.config import make_config
from wheelrail_env.envs.registration import ENVIRONMENTS

ROOT = Path(__file__).resolve().parents[2]
HYPERPARAMS = ROOT / "hyperparams" / "ppo.yml"


def test_the_hyperparameter_file_covers_every_id():
    table = yaml.safe_load(HYPERPARAMS.read_text())
    assert set(table) == set(ENVIRONMENTS)
    for env_id, entry in table.items():
        assert entry["policy"] == "MlpPolicy" and entry["n_timesteps"] >= 1e5 and entry["frame_stack"] == 4, env_id
        make_config(**entry.get("env_kwargs", {}))  # environment options are EnvConfig fields with valid values


def test_rl_zoo_trains_ppo_with_the_shipped_hyperparameters(tmp_path):
    command = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "WheelRail/AdhesionEstimation-v0",
               "--gym-packages", "wheelrail_env", "-conf", str(HYPERPARAMS), "-n", "256", "--seed", "0",
               "-f", str(tmp_path), "--eval-freq", "-1", "--device", "cpu", "--num-threads", "1"]
    result = subprocess.run(command, capture_output=True, text=True, timeout=240, cwd=tmp_path)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    run = tmp_path / "ppo" / "WheelRail-AdhesionEstimation-v0_1"  # RL Zoo writes the id's "/" as "-"
    model = PPO.load(run / "WheelRail-AdhesionEstimation-v0.zip", device="cpu")
    # -n 256 is less than one rollout: PPO collects one (16 environments x 128 steps) and updates once
    assert (model.gamma, model.n_steps, model.n_envs, model.num_timesteps) == (0.5, 128, 16, 2048)
    # frame_stack: the last 4 observations of 8 features and the previous answer's 4 (the file's change cost)
    assert model.observation_space.shape == (4 * 12,)
    action, _ = model.predict(np.zeros((1, 48), dtype=np.float32), deterministic=True)
    assert action.shape == (1,) and 0 <= int(action[0]) < 4
    assert (run / "WheelRail-AdhesionEstimation-v0" / "vecnormalize.pkl").exists()  # normalize: observations
