"""TractionControl: wheel-slip protection as a control task. The agent scales the driver's traction (or, with
``mode="braking"``, braking) demand every decision interval, seeing the filter bank's residuals, the wheel
creepages measured against the speed reference, the demand and its own last command.

* Observation: observation.py with the drive features (demand_ratio, command).
* Action: ``Box(-1, 1, (1,))``; the multiplier of the demand is ``(a + 1) / 2`` in [0, 1]: a WSP can only
  reduce what the driver asks for.
* Reward: :func:`traction_reward`: the force delivered in the demanded direction over the most the current
  rail can deliver (2 N mu_peak), minus ``slip_penalty`` per peak creepage beyond the peak (slip or slide,
  which wears wheel and rail), minus ``termination_penalty`` on a slip/slide event.
* Episode: terminates when a wheel's creepage exceeds ``slip_limit`` (a wheel slip or slide event);
  truncates at ``episode_seconds`` or, braking, below ``min_speed``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..errors import InputShapeError
from .adhesion_env import check_render_mode, class_names, rgb_frame, truncated_now
from .config import EnvConfig, make_config
from .fleet import StepSummary, WheelsetFleet, single_info
from .observation import build_observations, observation_names, observation_space


def multiplier_from_action(action: np.ndarray) -> np.ndarray:
    """Multiplier of the driver's demand (-, in [0, 1]) an action in [-1, 1] stands for."""
    return (np.clip(action, -1.0, 1.0) + 1.0) / 2.0


def slip_event(summary: StepSummary, config: EnvConfig) -> np.ndarray:
    """(B,) whether a wheel's creepage went beyond ``slip_limit`` during the latest interval."""
    return summary.max_creepage > config.slip_limit


def traction_reward(summary: StepSummary, config: EnvConfig) -> np.ndarray:
    """(B,) reward of the latest interval: delivered force / (2 N mu_peak) in the demanded direction, minus
    slip_penalty (|creepage| / peak creepage - 1)+ with the traction creepage (both wheels' mean over the
    interval), minus termination_penalty on a slip event."""
    direction = 1.0 if config.mode == "traction" else -1.0
    delivered = direction * summary.adhesion_used / summary.peak_adhesion
    beyond = np.maximum(np.abs(summary.creepage) / summary.peak_creepage - 1.0, 0.0)
    return delivered - config.slip_penalty * beyond - config.termination_penalty * slip_event(summary, config)


class TractionControlEnv(gym.Env):
    """Wheel-slip protection on randomised contamination (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None, **options: Any) -> None:
        self.config = make_config(config, **options)
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.observation_space = observation_space(self.config, drive=True)
        self.feature_names = observation_names(self.config, drive=True)
        self._bounds = (self.observation_space.low, self.observation_space.high)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.class_names = class_names(self.config)
        self._fleet = WheelsetFleet(self.config, 1)
        self._started = False

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._fleet.start(0, self.np_random)
        self._started = True
        return self._observe()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if not self._started:
            raise gym.error.ResetNeeded("call reset() before step()")
        value = np.asarray(action, dtype=np.float64).reshape(-1)
        if value.shape != (1,) or not np.isfinite(value[0]):
            raise InputShapeError(f"action must be one finite number in [-1, 1], got {action!r}")
        summary = self._fleet.advance(multiplier_from_action(value))
        reward = float(traction_reward(summary, self.config)[0])
        terminated = bool(slip_event(summary, self.config)[0])
        observation, info = self._observe()
        return observation, reward, terminated, bool(truncated_now(self._fleet)[0]) and not terminated, info

    def _observe(self) -> tuple[np.ndarray, dict]:
        observation = build_observations(self._fleet.last, self.config, self._bounds, drive=True)[0]
        return observation, single_info(self._fleet.last.info(self.class_names, self.config.imm))

    def render(self) -> np.ndarray | None:
        return rgb_frame(self.render_mode, self._fleet, self.class_names, None)
