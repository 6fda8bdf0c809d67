"""The tasks: what an agent is asked to do with a fleet of wheelsets, written once for the single environments and
the native vector environment alike.

A task object holds what differs between the tasks (HighwayEnv's ``AbstractEnv`` hooks are the model): its
action space, how actions are read, what one step does to the fleet and how it is rewarded, when an episode
terminates, and what the action adds to ``info``. The environments (adhesion_env.py, traction_env.py,
vector_env.py) hold only the episode bookkeeping around it, so a rule changed here changes every form.

=============  ===========================  ===================================  ==========================
task           action                       reward                               terminates
=============  ===========================  ===================================  ==========================
``adhesion``   class index, or a peak       :func:`estimation_reward` or         never
               adhesion in [-1, 1]          :func:`continuous_reward`, minus
                                            :func:`change_cost`
``traction``   multiplier of the demand     :func:`traction_reward`              a wheel slip or slide
               in [-1, 1]                                                        (:func:`slip_event`)
=============  ===========================  ===================================  ==========================
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces

from ..errors import ConfigError, InputShapeError
from .config import ADHESION_CLASS_NAMES, EnvConfig, adhesion_class
from .fleet import StepSummary, WheelsetFleet
from .observation import build_observations, observation_names, observation_space

#: The entries of ``info`` that hold text (EnvConfig.info_strings=False leaves them out).
TEXT_INFO = ("class_name", "condition", "region", "track")
#: Largest estimate of the continuous action, peak adhesion (-): the catalogue's curves peak at 0.03-0.41.
ESTIMATE_RANGE = 0.5
#: Width of one class step in the continuous reward, peak adhesion (-).
ADHESION_SCALE = 0.05


# ---------------------------------------------------------------------------------------------------------
# Pure functions of the tasks: class names, action maps, rewards, events
# ---------------------------------------------------------------------------------------------------------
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


def change_cost(estimated: np.ndarray, previous: np.ndarray, config: EnvConfig) -> np.ndarray:
    """(B,) ``change_penalty`` where the class answered differs from the previous decision's answer (``previous``,
    -1 before an episode's first answer, which costs nothing), else 0."""
    changed = (np.asarray(previous) >= 0) & (np.asarray(estimated) != np.asarray(previous))
    return config.change_penalty * changed


def estimate_from_action(action: np.ndarray) -> np.ndarray:
    """Peak adhesion (-) a continuous action in [-1, 1] stands for."""
    return ESTIMATE_RANGE * (np.clip(action, -1.0, 1.0) + 1.0) / 2.0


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


def truncated_now(fleet: WheelsetFleet) -> np.ndarray:
    """(B,) whether each wheelset's episode has reached its time limit or, braking, its lowest speed."""
    config = fleet.config
    return (fleet.last.time >= config.episode_seconds - 1e-9) | (fleet.last.speed < config.min_speed)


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


def continuous_actions(actions: Any, num_envs: int | None) -> np.ndarray:
    """(B,) float64 values of continuous actions in the space ``Box(-1, 1, (1,))``: of shape (1,) for a single
    environment (``num_envs`` None), (num_envs, 1) for a vector. Every action outside the space, whether of
    another shape, NaN, infinite or beyond [-1, 1], raises InputShapeError: none is reshaped or clipped."""
    shape = (1,) if num_envs is None else (num_envs, 1)
    try:
        values = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        values = None
    if values is None or values.shape != shape or not np.all(np.isfinite(values)) \
            or not np.all(np.abs(values.astype(np.float32)) <= 1.0):
        raise InputShapeError(f"actions must be finite numbers in [-1, 1] of shape {shape} (the action space), "
                              f"got {actions!r}" if np.size(actions) < 8 else
                              f"actions must be finite numbers in [-1, 1] of shape {shape} (the action space), "
                              f"got shape {np.shape(actions)}")
    return values.reshape(-1)


# ---------------------------------------------------------------------------------------------------------
# The task objects
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Transition:
    """What one step of a task did, per wheelset (first axis B): ``rewards`` (float64), ``terminated`` (bool),
    and ``extra``, the entries the action adds to ``info`` (e.g. ``estimated_class``)."""

    rewards: np.ndarray
    terminated: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)


class Task(ABC):
    """One task over a fleet: spaces, action parsing, the step, termination and info (module docstring)."""

    #: The task's name, as ``WheelRailVectorEnv(task=...)`` takes it.
    name: ClassVar[str]
    #: Whether the observation carries the drive features (demand_ratio, command).
    drive: ClassVar[bool] = False

    def __init__(self, config: EnvConfig) -> None:
        self.config = config
        self.class_names = class_names(config)
        self.observation_space = observation_space(config, drive=self.drive)
        self.feature_names = observation_names(config, drive=self.drive)
        self._bounds = (self.observation_space.low, self.observation_space.high)
        self.action_space = self._action_space()

    @abstractmethod
    def _action_space(self) -> spaces.Space:
        """The action space of one wheelset."""

    @abstractmethod
    def parse_actions(self, actions: Any, num_envs: int | None = None) -> np.ndarray:
        """(B,) action values: of one environment (``num_envs`` None) or of ``num_envs`` sub-environments;
        InputShapeError for actions the space does not hold."""

    @abstractmethod
    def step(self, fleet: WheelsetFleet, values: np.ndarray) -> Transition:
        """Answer the fleet's latest observation with ``values`` (parse_actions), advance the fleet by one
        decision interval, and say what that earned."""

    def observe(self, fleet: WheelsetFleet) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """(B, n_features) observations and the batch ``info`` (arrays over wheelsets) of the fleet's latest
        summary."""
        observations = build_observations(fleet.last, self.config, self._bounds, drive=self.drive)
        info = fleet.last.info(self.class_names, self.config.imm)
        if not self.config.info_strings:
            info = {key: value for key, value in info.items() if key not in TEXT_INFO}
        return observations, info

    def truncated(self, fleet: WheelsetFleet, terminated: np.ndarray) -> np.ndarray:
        """(B,) episodes that reached their time limit (or lowest speed) without terminating."""
        return truncated_now(fleet) & ~terminated


class AdhesionTask(Task):
    """Name the rail's adhesion class (or, continuous, its peak adhesion) from the latest observation; the
    drive runs its own slip protection."""

    name = "adhesion"

    def _action_space(self) -> spaces.Space:
        if self.config.action_type == "discrete":
            return spaces.Discrete(self.config.n_classes)
        return spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def parse_actions(self, actions: Any, num_envs: int | None = None) -> np.ndarray:
        if self.config.action_type == "discrete":
            shape = () if num_envs is None else (num_envs,)
            return discrete_actions(actions, self.config.n_classes, shape).reshape(-1)
        return continuous_actions(actions, num_envs)

    def step(self, fleet: WheelsetFleet, values: np.ndarray) -> Transition:
        truth = fleet.last  # the reward judges the answer against the observation it answers
        extra: dict[str, np.ndarray] = {}
        if self.config.action_type == "discrete":
            estimated = values
            rewards = estimation_reward(estimated, truth.adhesion_class, self.config)
        else:
            estimate = estimate_from_action(values)
            estimated = adhesion_class(estimate, self.config.thresholds)
            rewards = continuous_reward(estimate, truth.peak_adhesion, self.config)
            extra["estimated_peak_adhesion"] = estimate
        estimated = np.asarray(estimated, dtype=np.int64)
        rewards = rewards - change_cost(estimated, truth.previous_estimate, self.config)
        extra["estimated_class"] = estimated
        fleet.advance()
        fleet.last.previous_estimate[:] = estimated  # what the next observation's previous_class_* says
        return Transition(rewards, np.zeros(fleet.batch_size, dtype=bool), extra)


class TractionTask(Task):
    """Scale the driver's traction (or braking) demand: wheel-slip (or wheel-slide) protection."""

    name = "traction"
    drive = True

    def __init__(self, config: EnvConfig) -> None:
        if config.observe_previous_estimate or config.change_penalty:
            raise ConfigError("observe_previous_estimate and change_penalty are AdhesionEstimation options; "
                              "TractionControl observes its last command already")
        super().__init__(config)

    def _action_space(self) -> spaces.Space:
        return spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def parse_actions(self, actions: Any, num_envs: int | None = None) -> np.ndarray:
        return continuous_actions(actions, num_envs)

    def step(self, fleet: WheelsetFleet, values: np.ndarray) -> Transition:
        summary = fleet.advance(multiplier_from_action(values))
        return Transition(traction_reward(summary, self.config), slip_event(summary, self.config))


#: Task classes by name.
TASKS: dict[str, type[Task]] = {task.name: task for task in (AdhesionTask, TractionTask)}


def make_task(name: str, config: EnvConfig) -> Task:
    """The task called ``name`` for ``config``; InputShapeError for an unknown name."""
    if name not in TASKS:
        raise InputShapeError(f"task must be one of {tuple(TASKS)}, got {name!r}")
    return TASKS[name](config)
