"""TorchRL as a client, run as its users would: ``torchrl.envs.GymEnv`` over every id (TorchRL probes the
constructor with ``frameskip`` and needs the refusal to be a TypeError), and ``GymWrapper`` over the native vector
environment (which needs a gymnasium autoreset mode TorchRL supports)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.vector import AutoresetMode
from torchrl.envs import GymEnv, GymWrapper
from torchrl.envs.utils import check_env_specs

import wheelrail_env  # noqa: F401 - registers the ids
from wheelrail_env.envs.registration import ENVIRONMENTS

IDS = sorted(ENVIRONMENTS)
#: Episodes of 20 decisions: a 300-step rollout crosses 15 automatic resets.
SHORT = {"episode_seconds": 2.0}


@pytest.mark.parametrize("env_id", IDS)
def test_torchrl_gymenv_runs_every_id(env_id):
    env = GymEnv(env_id, **SHORT)
    check_env_specs(env, seed=0)
    rollout = env.rollout(300, break_when_any_done=False)
    assert rollout.batch_size == torch.Size([300])
    assert int(rollout["next", "done"].sum()) >= 300 // 20  # braking episodes may end sooner, below min_speed
    observations = rollout["next", "observation"].numpy()
    space = gym.make(env_id, **SHORT).observation_space
    assert observations.shape == (300, *space.shape) and all(space.contains(o) for o in observations)


def test_torchrl_frame_skip_falls_back_to_its_own_wrapper():
    """TorchRL retries without frameskip when the TypeError names it, and repeats each action itself."""
    env = GymEnv("WheelRail/AdhesionEstimation-v0", frame_skip=2, **SHORT)
    rollout = env.rollout(30, break_when_any_done=False)
    assert env.wrapper_frame_skip == 2
    assert rollout["next", "done"].squeeze(-1).nonzero().flatten().tolist() == [9, 19, 29]  # 10 steps of 2


class NumericInfo(gym.Wrapper):
    """Drops the string entries of ``info`` (condition, region...), which TorchRL's vector info reader cannot hold."""

    @staticmethod
    def _numeric(info: dict) -> dict:
        return {key: value for key, value in info.items() if not isinstance(value, str)}

    def reset(self, **kwargs):
        observation, info = self.env.reset(**kwargs)
        return observation, self._numeric(info)

    def step(self, action):
        observation, reward, terminated, truncated, info = self.env.step(action)
        return observation, reward, terminated, truncated, self._numeric(info)


def _policy(tensordict):
    """A deterministic policy (class 0 or 3 by the sign of the first two residuals' difference), one-hot as
    TorchRL encodes a Discrete action by default."""
    observation = tensordict["observation"]
    tensordict["action"] = torch.nn.functional.one_hot((observation[..., 0] > observation[..., 1]).long() * 3, 4)
    return tensordict


def _rollout(env, steps):
    env.set_seed(7)
    return env.rollout(steps, policy=_policy, break_when_any_done=False)


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.DISABLED])
def test_torchrl_gymwrapper_over_native_vector_env(mode):
    """GymWrapper accepts a gymnasium vector env whose ``autoreset_mode`` attribute is SAME_STEP or DISABLED;
    through it the native form must give exactly what it gives over gymnasium's SyncVectorEnv of single
    environments in the same mode: 4 x 100 steps across 20 resets, observations, rewards, flags and (SAME_STEP,
    where TorchRL reads ``info``) every info entry, the final observation and info of an episode included."""
    native = gym.make_vec("WheelRail/AdhesionEstimation-v0", num_envs=4, autoreset_mode=mode, info_strings=False,
                          **SHORT)
    assert native.autoreset_mode == mode and native.metadata["autoreset_mode"] == mode
    env = GymWrapper(native)
    check_env_specs(env, seed=0)
    reference = GymWrapper(gym.make_vec("WheelRail/AdhesionEstimation-v0", num_envs=4, vectorization_mode="sync",
                                        vector_kwargs={"autoreset_mode": mode}, wrappers=[NumericInfo], **SHORT))
    ours, theirs = _rollout(env, 100), _rollout(reference, 100)
    assert set(ours.keys(True, True)) == set(theirs.keys(True, True))
    for key in theirs.keys(True, True):
        torch.testing.assert_close(ours[key], theirs[key], rtol=0, atol=0, msg=f"{key}")
    assert int(ours["next", "done"].sum()) == 4 * 100 // 20
    if mode == AutoresetMode.SAME_STEP:  # the step that ends an episode reports its end, not the next start
        done = ours["next", "done"].squeeze(-1)
        assert np.allclose(ours["next", "time"][done].numpy(), SHORT["episode_seconds"])
