"""A learned protection on top of the adhesion-seeking rule: PPO corrects the command of agents/seeking.py.

ppo-wsp learns its command from scratch, and what it learns is where the training rails peak: on rails of
another shape (soft third-body layers, a peak at 3-5 % creepage) it keeps far below their grip (issue #17: 0.742
of the best possible on the generator's held-out region, the conventional rule 0.802). The seeking rule
(:class:`agents.seeking.SeekingWSP`) finds each rail's knee from what the drive measures, with nothing about the
rail in its settings. A residual policy (residual reinforcement learning: Johannink et al., "Residual
Reinforcement Learning for Robot Control", ICRA 2019; Silver et al., "Residual Policy Learning", 2018) keeps that
structure and learns only a correction:

    command = clip(share + RESIDUAL_SCALE x a, 0, 1),

where ``share`` is the seeking rule's allowed share of the demand at this decision (from the observation alone)
and ``a`` in [-1, 1] the policy's action. The policy also sees ``share`` (one input appended to each observation,
:attr:`SB3Policy.extra_inputs`). Its network starts near a = 0, so training starts from the rule, and whatever it
learns is a departure from a command that already follows the rail.

Training runs the rule inside the environment stack, below the frame stack (:class:`SeekingResidual`, a
stable-baselines3 ``VecEnvWrapper``); deployed, :meth:`ResidualPolicy.predict` runs the same rule on the same
observations, so the policy decides as it did in training (tested step for step). The rule's settings are saved
in agent.json (``"base"``) and checked on load like every other setting.

* :class:`PPOSeeking` (``ppo-wsp-seeking``): on TractionControl-v0, ppo-wsp's PPO, network, penalty and budget.
* :class:`PPOSeekingBraking` (``ppo-wsp-braking-seeking``): on BrakingControl-v0, ppo-wsp-braking's, with a slide
  penalty of 30 (stop 28).
"""

from __future__ import annotations

import copy
from dataclasses import replace
from pathlib import Path
from typing import Any, ClassVar, Mapping

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.policies import BasePolicy
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvStepReturn

from wheelrail_env.envs.config import make_config

from .base import AGENT_FILE, Agent, AgentError
from .braking import PPOBraking
from .policies import PPOTraction, env_feature_names
from .seeking import SeekingWSP, saved_settings, vehicle_spin_factor

#: Largest correction of the rule's share of the demand the policy can make, -: half the demand either way.
RESIDUAL_SCALE = 0.5


def residual_command(share: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """The demand multiplier in [0, 1] (B,) of the rule's ``share`` (B,) corrected by ``actions`` (B or B x 1, in
    [-1, 1], clipped there): ``clip(share + RESIDUAL_SCALE x a, 0, 1)``."""
    correction = RESIDUAL_SCALE * np.clip(np.asarray(actions, dtype=np.float64).reshape(-1), -1.0, 1.0)
    return np.clip(np.asarray(share, dtype=np.float64) + correction, 0.0, 1.0)


def rule_share(rule: SeekingWSP, observations: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The rule's allowed share of the demand (B,) after ``observations`` (B, F), restarting where ``start``."""
    return (np.asarray(rule.predict(observations, episode_start=start), dtype=np.float64).reshape(-1) + 1.0) / 2.0


def base_rule(feature_names: tuple[str, ...], env_options: Mapping[str, Any],
              settings: Mapping[str, Any] | None = None) -> SeekingWSP:
    """The seeking rule a residual policy corrects: ``settings`` (None: agents/seeking.py's chosen ones, with the
    spin factor of ``env_options``' wheelset; saved settings as :func:`agents.seeking.saved_settings` reads them:
    without a pivot refused, without a reach_speed reaching alike at every speed, without a spin_factor or a lead
    cutting by the cut alone on the creepage as measured) at the decision interval of ``env_options``."""
    config = make_config(**env_options)
    settings = ({"spin_factor": vehicle_spin_factor(config.plant_params)} if settings is None
                else saved_settings(settings, "the base rule's settings"))
    settings.setdefault("decision_interval", config.decision_interval)
    return SeekingWSP(feature_names, **settings)


class SeekingResidual(VecEnvWrapper):
    """A TractionControl vector env whose action corrects the seeking rule's command, and whose observation
    ends with the rule's share (the training side of :class:`ResidualPolicy`)."""

    def __init__(self, venv: VecEnv, rule: SeekingWSP) -> None:
        space = venv.observation_space
        assert isinstance(space, spaces.Box) and space.shape is not None
        low = np.append(space.low, np.float32(0.0)).astype(np.float32)
        high = np.append(space.high, np.float32(1.0)).astype(np.float32)
        super().__init__(venv, observation_space=spaces.Box(low, high, dtype=np.float32))
        self.rule = rule
        self._share = np.ones(venv.num_envs)

    def _with_share(self, observations: np.ndarray) -> np.ndarray:
        return np.concatenate([observations, self._share[:, None]], axis=1).astype(np.float32)

    def reset(self) -> np.ndarray:
        observations = np.asarray(self.venv.reset())
        self._share = rule_share(self.rule, observations, np.ones(self.num_envs, dtype=bool))
        return self._with_share(observations)

    def step_async(self, actions: np.ndarray) -> None:
        command = residual_command(self._share, actions)
        self.venv.step_async((2.0 * command - 1.0).astype(np.float32).reshape(-1, 1))

    def step_wait(self) -> VecEnvStepReturn:
        observations, rewards, dones, infos = self.venv.step_wait()
        observations = np.asarray(observations)
        ended = [row for row in np.flatnonzero(dones) if infos[row].get("terminal_observation") is not None]
        if ended:  # the frame stack reads the last observation of an ended episode: give it that decision's share
            last = observations.copy()
            for row in ended:
                last[row] = infos[row]["terminal_observation"]
            shares = rule_share(copy.deepcopy(self.rule), last, np.zeros(self.num_envs, dtype=bool))
            for row in ended:
                infos[row]["terminal_observation"] = np.append(last[row], shares[row]).astype(np.float32)
        self._share = rule_share(self.rule, observations, np.asarray(dones, dtype=bool))
        return self._with_share(observations), rewards, dones, infos


class ResidualPolicy(PPOTraction):
    """A traction policy whose action corrects the seeking rule's command (see the module docstring)."""

    extra_inputs: ClassVar[int] = 1

    def __init__(self, feature_names: tuple[str, ...], model: BaseAlgorithm | BasePolicy, history: int,
                 obs_mean: np.ndarray, obs_var: np.ndarray, clip: float = 10.0, epsilon: float = 1e-8,
                 env_options: dict[str, Any] | None = None, feedback: int = 0,
                 base: dict[str, Any] | None = None) -> None:
        super().__init__(feature_names, model, history, obs_mean, obs_var, clip, epsilon, env_options, feedback)
        if base is not None and not isinstance(base, dict):
            raise AgentError(f"{self.kind}: its base rule's settings must be an object, got {base!r}")
        self.rule = base_rule(self.feature_names, self.env_options, base)
        interval = make_config(**self.env_options).decision_interval
        if self.rule.decision_interval != interval:
            raise AgentError(f"{self.kind}: its base rule decides every {self.rule.decision_interval} s, but it was "
                             f"trained deciding every {interval} s")
        self._share = np.ones(0)

    @property
    def required_env_options(self) -> dict[str, Any]:
        """The wheelset model it learned on, and the decision interval its rule's rates assume."""
        return {**super().required_env_options, **self.rule.required_env_options}

    @classmethod
    def _from_record(cls, folder: Path, feature_names: tuple[str, ...], settings: dict[str, Any],
                     files: Mapping[str, bytes]) -> "Agent":
        if not isinstance(settings.get("base"), dict):  # saved always: a missing rule is not today's default
            raise AgentError(f"{folder / AGENT_FILE}: a {cls.kind} agent's settings must hold its base rule's "
                             "settings (\"base\")")
        return super()._from_record(folder, feature_names, settings, files)

    @classmethod
    def wrap_env(cls, env: VecEnv, env_options: dict[str, Any]) -> VecEnv:
        return SeekingResidual(env, base_rule(env_feature_names(cls.env_id, env_options), env_options))

    def _with_extra_inputs(self, inputs: np.ndarray, observation: np.ndarray, start: np.ndarray) -> np.ndarray:
        self._share = rule_share(self.rule, observation, start)
        return np.concatenate([inputs, self._share[:, None]], axis=1)

    def _format(self, actions: np.ndarray) -> np.ndarray:
        command = residual_command(self._share, actions)
        return (2.0 * command - 1.0).astype(np.float32).reshape(-1, 1)

    def describe(self) -> str:
        return f"{super().describe()}; a correction of up to {RESIDUAL_SCALE:g} on {self.rule.kind}'s share"

    def settings(self) -> dict[str, Any]:
        return {**super().settings(), "base": self.rule.settings()}


class PPOSeeking(ResidualPolicy):
    """PPO correcting the seeking rule in traction (ppo-wsp's settings and budget)."""

    kind = "ppo-wsp-seeking"
    defaults = PPOTraction.defaults


#: The reward subtracted when a braking episode of the correction ends in a slide (the environment's default is
#: 10): the penalty of the stop-28 sweep that passed the shipping rule on validation (30 passed with 2 slides in
#: 320 episodes, 100 failed with 3, stop 27's 10 with 4); held out it changed neither the slides nor the stop
#: measurably (docs/agents.md, "The braking correction with a heavier slide penalty").
BRAKING_SLIDE_PENALTY = 30.0


class PPOSeekingBraking(ResidualPolicy):
    """PPO correcting the seeking rule in braking (ppo-wsp-braking's settings, budget and speeds), with a slide
    penalty of :data:`BRAKING_SLIDE_PENALTY`."""

    kind = "ppo-wsp-braking-seeking"
    env_id = PPOBraking.env_id
    defaults = replace(PPOBraking.defaults, env_options={**PPOBraking.defaults.env_options,
                                                         "termination_penalty": BRAKING_SLIDE_PENALTY})
