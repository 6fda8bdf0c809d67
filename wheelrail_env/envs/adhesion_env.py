"""AdhesionEstimation: name the rail's adhesion level from the filter bank's residuals (and, by default, what the
train measures), every decision interval, along a track whose contamination changes patch by patch.

A gymnasium environment over a fleet of one wheelset (fleet.py); :mod:`vector_env` steps many at once.

* Observation: observation.py (residuals of the paper's four filters, plus torque, wheel creepages and speed).
* Action: ``Discrete(n_classes)``, the class index (0 = least grip, see config.ADHESION_CLASS_NAMES); or,
  with ``action_type="continuous"``, ``Box(-1, 1, (1,))`` mapped to the estimated peak adhesion
  ``ESTIMATE_RANGE * (a + 1) / 2``.
* Reward: :func:`estimation_reward`, scoring the action against the truth of the observation it answers
  (the ``info`` returned with that observation).
* Episode: ``episode_seconds`` after a coasting warm-up; it truncates at the time limit, or when a braking
  train falls below ``min_speed``. It never terminates: no estimate ends the run.
* ``info``: the truth (fleet.StepSummary.info): peak adhesion, class, condition, creepage, operating region,
  raw residuals...; after a step also ``estimated_class`` (and ``estimated_peak_adhesion``).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ..errors import InputShapeError
from .config import ADHESION_CLASS_NAMES, EnvConfig, adhesion_class, make_config
from .fleet import WheelsetFleet, single_info
from .observation import build_observations, observation_names, observation_space

#: Largest estimate of the continuous action, peak adhesion (-): the catalogue's curves peak at 0.03-0.41.
ESTIMATE_RANGE = 0.5
#: Width of one class step in the continuous reward, peak adhesion (-).
ADHESION_SCALE = 0.05


def class_names(config: EnvConfig) -> tuple[str, ...]:
    """Names of the config's classes: the paper's four, or generic ones for custom thresholds."""
    if tuple(config.thresholds) == (0.05, 0.10, 0.25):
        return ADHESION_CLASS_NAMES
    edges = (0.0, *config.thresholds, np.inf)
    return tuple(f"{low:g}-{high:g}" for low, high in zip(edges, edges[1:]))


def estimation_reward(predicted: np.ndarray, true: np.ndarray, config: EnvConfig) -> np.ndarray:
    """Reward of class estimates: +1 when right; otherwise minus the number of classes off, times
    ``overestimate_penalty`` when the estimate has more grip than the rail (unsafe), else
    ``underestimate_penalty``."""
    off = np.asarray(predicted) - np.asarray(true)
    weight = np.where(off > 0, config.overestimate_penalty, config.underestimate_penalty)
    return np.where(off == 0, 1.0, -weight * np.abs(off)).astype(np.float64)


def continuous_reward(estimate: np.ndarray, true_peak: np.ndarray, config: EnvConfig) -> np.ndarray:
    """Reward of peak-adhesion estimates: 1 - weight |error| / ADHESION_SCALE, with the same weights as
    :func:`estimation_reward` (over-estimation heavier)."""
    error = np.asarray(estimate) - np.asarray(true_peak)
    weight = np.where(error > 0, config.overestimate_penalty, config.underestimate_penalty)
    return 1.0 - weight * np.abs(error) / ADHESION_SCALE


def estimate_from_action(action: np.ndarray) -> np.ndarray:
    """Peak adhesion (-) a continuous action in [-1, 1] stands for."""
    return ESTIMATE_RANGE * (np.clip(action, -1.0, 1.0) + 1.0) / 2.0


def discrete_actions(actions: Any, n_classes: int, shape: tuple[int, ...] = ()) -> np.ndarray:
    """Class indices (int64, of ``shape``) that actions name; InputShapeError unless each is a whole number in
    [0, n_classes)."""
    try:
        values = np.asarray(actions)
        valid = values.shape == shape and values.dtype != bool and np.issubdtype(values.dtype, np.number) \
            and bool(np.all(np.isfinite(values))) and bool(np.all(values == np.round(values))) \
            and bool(np.all((values >= 0) & (values < n_classes)))
    except (TypeError, ValueError):
        valid = False
    if not valid:
        raise InputShapeError(f"actions must be class indices in [0, {n_classes}) of shape {shape}, got {actions!r}")
    return values.astype(np.int64)


def truncated_now(fleet: WheelsetFleet) -> np.ndarray:
    """(B,) whether each wheelset's episode has reached its time limit or, braking, its lowest speed."""
    config = fleet.config
    return (fleet.last.time >= config.episode_seconds - 1e-9) | (fleet.last.speed < config.min_speed)


def check_render_mode(render_mode: str | None, modes: list[str]) -> str | None:
    """``render_mode`` if it is None or one of ``modes``; gymnasium's Error otherwise."""
    if render_mode is not None and render_mode not in modes:
        raise gym.error.Error(f"render_mode must be one of {modes} or None, got {render_mode!r}")
    return render_mode


def rgb_frame(render_mode: str | None, fleet: WheelsetFleet, names: tuple[str, ...], estimate: int | None
              ) -> np.ndarray | None:
    """The frame of a single environment's fleet (render.py) in "rgb_array" mode, else None."""
    if render_mode != "rgb_array":
        return None
    from .render import render_frame  # matplotlib only when frames are wanted

    return render_frame(fleet, 0, names, estimate)


class AdhesionEstimationEnv(gym.Env):
    """Estimate the adhesion class of the rail under a randomised wheelset (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None, **options: Any) -> None:
        self.config = make_config(config, **options)
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.observation_space = observation_space(self.config)
        self.feature_names = observation_names(self.config)
        self._bounds = (self.observation_space.low, self.observation_space.high)
        if self.config.action_type == "discrete":
            self.action_space = spaces.Discrete(self.config.n_classes)
        else:
            self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.class_names = class_names(self.config)
        self._fleet = WheelsetFleet(self.config, 1)
        self._info: dict[str, Any] = {}
        self._estimate: int | None = None

    def reset(self, *, seed: int | None = None, options: dict | None = None) -> tuple[np.ndarray, dict]:
        super().reset(seed=seed)
        self._fleet.start(0, self.np_random)
        self._estimate = None
        return self._observe()

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict]:
        if not self._info:
            raise gym.error.ResetNeeded("call reset() before step()")
        estimated, extra = self._read_action(action)
        if self.config.action_type == "discrete":
            reward = float(estimation_reward(estimated, self._info["adhesion_class"], self.config))
        else:
            reward = float(continuous_reward(extra["estimated_peak_adhesion"], self._info["peak_adhesion"],
                                             self.config))
        self._estimate = int(estimated)
        self._fleet.advance()
        observation, info = self._observe()
        info.update(extra, estimated_class=int(estimated))
        return observation, reward, False, bool(truncated_now(self._fleet)[0]), info

    def _read_action(self, action: Any) -> tuple[int, dict]:
        if self.config.action_type == "discrete":
            return int(discrete_actions(action, self.config.n_classes)), {}
        value = np.asarray(action, dtype=np.float64).reshape(-1)
        if value.shape != (1,) or not np.isfinite(value[0]):
            raise InputShapeError(f"action must be one finite number in [-1, 1], got {action!r}")
        estimate = float(estimate_from_action(value)[0])
        return int(adhesion_class(estimate, self.config.thresholds)), {"estimated_peak_adhesion": estimate}

    def _observe(self) -> tuple[np.ndarray, dict]:
        observation = build_observations(self._fleet.last, self.config, self._bounds)[0]
        self._info = single_info(self._fleet.last.info(self.class_names, self.config.imm))
        return observation, dict(self._info)

    def render(self) -> np.ndarray | None:
        return rgb_frame(self.render_mode, self._fleet, self.class_names, self._estimate)
