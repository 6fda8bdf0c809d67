"""Native vectorised environments: N wheelsets stepped in one call of the batched plant and filter bank.

``gymnasium.make_vec("WheelRail/AdhesionEstimation-v0", num_envs=256)`` builds one (the ids' vector entry
point); so does ``AdhesionEstimationVectorEnv(256, **options)``. Sub-environment i behaves exactly as a
single environment reset with seed ``seed + i`` (gymnasium's convention) and then reset without a seed at
each episode's end: same observations, rewards and infos, bit for bit (tests/test_vector_env.py). Episodes
reset automatically in gymnasium's NEXT_STEP mode: the step after a sub-environment's episode ends returns
that sub-environment's first observation of a new episode, with reward 0 and neither flag set.

``infos`` holds every key of the single environments' ``info`` as an array over sub-environments, with the
``_key`` masks of gymnasium's vector convention.
"""

from __future__ import annotations

from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..errors import InputShapeError
from .adhesion_env import (
    class_names,
    continuous_reward,
    discrete_actions,
    estimate_from_action,
    estimation_reward,
    truncated_now,
)
from .config import EnvConfig, adhesion_class, make_config
from .fleet import WheelsetFleet
from .observation import build_observations, observation_names, observation_space
from .traction_env import multiplier_from_action, slip_event, traction_reward

TASKS = ("adhesion", "traction")


class WheelRailVectorEnv(VectorEnv):
    """``num_envs`` wheelsets of one task ("adhesion" or "traction") in one fleet (see the module docstring)."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, task: str = "adhesion", config: EnvConfig | None = None,
                 render_mode: str | None = None, **options: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise InputShapeError(f"num_envs must be a positive integer, got {num_envs!r}")
        if task not in TASKS:
            raise InputShapeError(f"task must be one of {TASKS}, got {task!r}")
        if render_mode is not None:
            raise gym.error.Error("the native vector environments do not render; render a single environment")
        self.config = make_config(config, **options)
        self.num_envs = int(num_envs)
        self.task = task
        self.render_mode = None
        drive = task == "traction"
        self._drive = drive
        self.single_observation_space = observation_space(self.config, drive=drive)
        self.feature_names = observation_names(self.config, drive=drive)
        self._bounds = (self.single_observation_space.low, self.single_observation_space.high)
        if task == "adhesion" and self.config.action_type == "discrete":
            self.single_action_space = spaces.Discrete(self.config.n_classes)
        else:
            self.single_action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.class_names = class_names(self.config)
        self._fleet = WheelsetFleet(self.config, self.num_envs)
        self._rngs: list[np.random.Generator] = []
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._started = False

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict | None = None) -> tuple[np.ndarray, dict]:
        if seed is None or isinstance(seed, (int, np.integer)):
            seeds = [None if seed is None else int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise InputShapeError(f"give one seed per sub-environment ({self.num_envs}), got {len(seeds)}")
        self._rngs = [seeding.np_random(s)[0] for s in seeds]
        for i, rng in enumerate(self._rngs):
            self._fleet.start(i, rng)
        self._autoreset[:] = False
        self._started = True
        return self._observe()

    def _actions(self, actions: Any) -> np.ndarray:
        if self.task == "adhesion" and self.config.action_type == "discrete":
            return discrete_actions(actions, self.config.n_classes, (self.num_envs,))
        values = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1) if np.size(actions) == \
            self.num_envs else None
        if values is None or not np.all(np.isfinite(values)):
            raise InputShapeError(f"actions must be {self.num_envs} finite numbers in [-1, 1], got shape "
                                  f"{np.shape(actions)}")
        return values[:, 0]

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict]:
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        values = self._actions(actions)
        truth = self._fleet.last
        extra: dict[str, np.ndarray] = {}
        if self.task == "adhesion":
            if self.config.action_type == "discrete":
                estimated = values
                rewards = estimation_reward(estimated, truth.adhesion_class, self.config)
            else:
                estimate = estimate_from_action(values)
                estimated = adhesion_class(estimate, self.config.thresholds)
                rewards = continuous_reward(estimate, truth.peak_adhesion, self.config)
                extra["estimated_peak_adhesion"] = estimate
            extra["estimated_class"] = np.asarray(estimated, dtype=np.int64)
            summary = self._fleet.advance()
            terminated = np.zeros(self.num_envs, dtype=bool)
        else:
            summary = self._fleet.advance(multiplier_from_action(values))
            rewards = traction_reward(summary, self.config)
            terminated = slip_event(summary, self.config)
        truncated = truncated_now(self._fleet) & ~terminated
        restarted = self._autoreset.copy()  # these rows ended last step: they begin anew, and answered nothing
        for i in np.flatnonzero(restarted):
            self._fleet.start(int(i), self._rngs[i])
        rewards = np.where(restarted, 0.0, rewards)
        terminated = terminated & ~restarted
        truncated = truncated & ~restarted
        self._autoreset = terminated | truncated
        observations, infos = self._observe()
        answered = ~restarted
        for key, value in extra.items():
            infos[key] = value
            infos[f"_{key}"] = answered
        return observations, rewards, terminated, truncated, infos

    def start_episodes(self, rows: Sequence[int] | np.ndarray) -> tuple[np.ndarray, dict]:
        """Begin new episodes now for sub-environments ``rows`` (indices or a boolean mask), from their own
        generators, instead of at the next step: what libraries that reset in the same step need
        (stable-baselines3's VecEnv, see agents/sb3_env.py). Returns every sub-environment's observation and
        infos, as :meth:`reset` does."""
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before start_episodes()")
        indices = np.asarray(rows)
        if indices.dtype == bool:
            if indices.shape != (self.num_envs,):
                raise InputShapeError(f"a row mask must have shape ({self.num_envs},), got {indices.shape}")
            indices = np.flatnonzero(indices)
        if indices.size and (not np.issubdtype(indices.dtype, np.integer) or indices.min() < 0
                             or indices.max() >= self.num_envs):
            raise InputShapeError(f"rows must be sub-environment indices in [0, {self.num_envs}), got {rows!r}")
        for i in indices.reshape(-1):
            self._fleet.start(int(i), self._rngs[i])
            self._autoreset[i] = False
        return self._observe()

    def _observe(self) -> tuple[np.ndarray, dict]:
        observations = build_observations(self._fleet.last, self.config, self._bounds, drive=self._drive)
        infos: dict[str, Any] = {}
        for key, value in self._fleet.last.info(self.class_names, self.config.imm).items():
            infos[key] = value
            infos[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        return observations, infos


class AdhesionEstimationVectorEnv(WheelRailVectorEnv):
    """``num_envs`` AdhesionEstimation wheelsets in one fleet (the vector entry point of its ids)."""

    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None, render_mode: str | None = None,
                 **options: Any) -> None:
        super().__init__(num_envs, "adhesion", config, render_mode, **options)


class TractionControlVectorEnv(WheelRailVectorEnv):
    """``num_envs`` TractionControl wheelsets in one fleet (the vector entry point of its ids)."""

    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None, render_mode: str | None = None,
                 **options: Any) -> None:
        super().__init__(num_envs, "traction", config, render_mode, **options)
