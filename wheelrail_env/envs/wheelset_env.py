"""The single environment: one wheelset's episodes seen through a task (tasks.py).

:class:`WheelsetEnv` holds what every single environment shares, the fleet of one, seeding, the reset-before-step
rule and rendering; the task says what an action means and what it earns. adhesion_env.py and traction_env.py
name the two tasks' environments and document them in Gymnasium's sections.
"""

from __future__ import annotations

from typing import Any, ClassVar, SupportsFloat

import gymnasium as gym
import numpy as np

from ..errors import ResetNeededError
from .config import EnvConfig, make_config
from .contract import check_render_mode, check_seed
from .fleet import WheelsetFleet, single_info
from .tasks import Task, Transition


class WheelsetEnv(gym.Env[np.ndarray, Any]):
    """One wheelset in randomised episodes of ``config``, doing the task ``task_class``."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 10}
    #: The task this environment poses (set by each subclass).
    task_class: ClassVar[type[Task]]

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None, **options: Any) -> None:
        self.config = make_config(config, **options)
        self.render_mode = check_render_mode(render_mode, self.metadata["render_modes"])
        self.task = self.task_class(self.config)
        self.observation_space = self.task.observation_space
        self.action_space = self.task.action_space
        self.feature_names = self.task.feature_names
        self.class_names = self.task.class_names
        self._fleet = WheelsetFleet(self.config, 1)
        self._started = False
        self._ended = False
        self._estimate: int | None = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=check_seed(seed))
        self._fleet.start(0, self.np_random)
        self._started = True
        self._ended = False
        self._estimate = None
        observations, info = self.task.observe(self._fleet)
        return observations[0], single_info(info)

    def step(self, action: Any) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        if not self._started:
            raise ResetNeededError("call reset() before step()")
        if self._ended:
            raise ResetNeededError("the episode has ended (terminated or truncated): call reset() before step()")
        transition: Transition = self.task.step(self._fleet, self.task.parse_actions(action))
        terminated = transition.terminated
        truncated = self.task.truncated(self._fleet, terminated)
        self._ended = bool(terminated[0] or truncated[0])
        observations, batch_info = self.task.observe(self._fleet)
        info = single_info(batch_info | transition.extra)
        if "estimated_class" in info:
            self._estimate = int(info["estimated_class"])
        return observations[0], float(transition.rewards[0]), bool(terminated[0]), bool(truncated[0]), info

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from .render import render_frame  # matplotlib only when frames are wanted

        return render_frame(self._fleet, 0, self.class_names, self._estimate)
