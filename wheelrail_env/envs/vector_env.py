"""Native vectorised environments: N wheelsets stepped in one call of the batched plant and filter bank.

``gymnasium.make_vec("WheelRail/AdhesionEstimation-v0", num_envs=256)`` builds one (the ids' vector entry
point); so does ``AdhesionEstimationVectorEnv(256, **options)``. Sub-environment i behaves exactly as a
single environment reset with seed ``seed + i`` (gymnasium's convention) and then reset without a seed at
each episode's end: same observations, rewards and infos, bit for bit (tests/envs/test_vector_env.py). The task
logic (spaces, actions, rewards, termination) is the single environments' own task object (tasks.py).

Episodes reset in any of gymnasium's autoreset modes (``autoreset_mode=``, https://farama.org/Vector-Autoreset-Mode):

* ``NEXT_STEP`` (default): the step after a sub-environment's episode ends returns that sub-environment's
  first observation of a new episode, with reward 0 and neither flag set;
* ``SAME_STEP``: the step that ends an episode returns the new episode's first observation, its reward and
  flags, and the ended episode's last observation and info in ``infos["final_obs"]`` (an object array) and
  ``infos["final_info"]``, masked by ``_final_obs`` and ``_final_info``;
* ``DISABLED``: nothing restarts by itself: ``reset(options={"reset_mask": mask})`` restarts the masked
  sub-environments, and stepping one whose episode has ended raises ``gymnasium.error.ResetNeeded``.

``infos`` holds every key of the single environments' ``info`` as an array over sub-environments, with the
``_key`` masks of gymnasium's vector convention.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..errors import InputShapeError, RenderModeError, ResetNeededError
from .config import EnvConfig, make_config
from .contract import check_seed
from .fleet import WheelsetFleet, check_fleet_memory
from .tasks import TASKS, make_task


def _autoreset_mode(mode: Any) -> AutoresetMode:
    """``mode`` as an AutoresetMode (from the enum or its string value); InputShapeError otherwise."""
    try:
        return mode if isinstance(mode, AutoresetMode) else AutoresetMode(mode)
    except ValueError:
        valid = [m.value for m in AutoresetMode]
        raise InputShapeError(f"autoreset_mode must be one of {valid}, got {mode!r}") from None


def _row_mask(rows: Sequence[int] | np.ndarray, num_envs: int) -> np.ndarray:
    """(num_envs,) boolean mask of ``rows`` (indices or a boolean mask); InputShapeError otherwise."""
    indices = np.asarray(rows)
    if indices.dtype == bool:
        if indices.shape != (num_envs,):
            raise InputShapeError(f"a row mask must have shape ({num_envs},), got {indices.shape}")
        return indices.copy()
    if indices.size and (not np.issubdtype(indices.dtype, np.integer) or indices.min() < 0
                         or indices.max() >= num_envs):
        raise InputShapeError(f"rows must be sub-environment indices in [0, {num_envs}), got {rows!r}")
    mask = np.zeros(num_envs, dtype=bool)
    mask[indices.reshape(-1)] = True
    return mask


class WheelRailVectorEnv(VectorEnv):
    """``num_envs`` wheelsets of one task ("adhesion" or "traction") in one fleet (see the module docstring)."""

    metadata: dict[str, Any] = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, task: str = "adhesion", config: EnvConfig | None = None,
                 render_mode: str | None = None, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 **options: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise InputShapeError(f"num_envs must be a positive integer, got {num_envs!r}")
        if task not in TASKS:
            raise InputShapeError(f"task must be one of {tuple(TASKS)}, got {task!r}")
        if render_mode is not None:
            raise RenderModeError("the native vector environments do not render; render a single environment")
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        self.metadata = {**type(self).metadata, "autoreset_mode": self.autoreset_mode}
        self.config = make_config(config, **options)
        check_fleet_memory(self.config, int(num_envs))
        self.num_envs = int(num_envs)
        self.task = task
        self.render_mode = None
        self._task = make_task(task, self.config)
        self.single_observation_space = self._task.observation_space
        self.single_action_space = self._task.action_space
        self.feature_names = self._task.feature_names
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.class_names = self._task.class_names
        self._fleet = WheelsetFleet(self.config, self.num_envs)
        self._rngs: list[np.random.Generator] = []
        self._ended = np.zeros(self.num_envs, dtype=bool)  # episodes that ended at the last step
        self._started = False

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Begin new episodes: of every sub-environment, or with ``options={"reset_mask": mask}`` (a boolean
        array of shape (num_envs,)) of the masked ones only, as gymnasium's vector environments do."""
        if seed is None or isinstance(seed, (int, np.integer)):
            first = check_seed(seed)
            seeds = [None if first is None else first + i for i in range(self.num_envs)]
        else:
            try:
                seeds = [check_seed(s) for s in seed]
            except TypeError:
                raise InputShapeError(f"seed must be an integer, a sequence of integers or None, got {seed!r}") \
                    from None
            if len(seeds) != self.num_envs:
                raise InputShapeError(f"give one seed per sub-environment ({self.num_envs}), got {len(seeds)}")
        mask = np.ones(self.num_envs, dtype=bool)
        if options and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,) or not mask.any():
                raise InputShapeError(f"options['reset_mask'] must be a boolean array of shape ({self.num_envs},) "
                                      f"with at least one True, got {options['reset_mask']!r}")
            if not self._started and not mask.all():
                raise ResetNeededError("the first reset() must reset every sub-environment")
        if not self._started:
            self._rngs = [seeding.np_random(s)[0] for s in seeds]
        else:  # a sub-environment reset without a seed keeps its generator, as a single environment does
            for i in np.flatnonzero(mask):
                if seeds[i] is not None:
                    self._rngs[i] = seeding.np_random(seeds[i])[0]
        self._restart(mask)
        self._ended[mask] = False
        self._started = True
        observations, infos = self._observe()
        if not mask.all():
            infos = {key: mask.copy() if key.startswith("_") else value for key, value in infos.items()}
        return observations, infos

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise ResetNeededError("call reset() before step()")
        mode = self.autoreset_mode
        if mode == AutoresetMode.DISABLED and self._ended.any():
            raise ResetNeededError(f"sub-environments {np.flatnonzero(self._ended).tolist()} have ended: "
                                        "reset them with reset(options={'reset_mask': mask}) before step()")
        values = self._task.parse_actions(actions, self.num_envs)
        transition = self._task.step(self._fleet, values)
        terminated = transition.terminated
        truncated = self._task.truncated(self._fleet, terminated)
        rewards = transition.rewards
        final: dict[str, Any] = {}
        if mode == AutoresetMode.NEXT_STEP:
            restarted = self._ended.copy()  # these rows ended last step: they begin anew, and answered nothing
            self._restart(restarted)
            rewards = np.where(restarted, 0.0, rewards)
            terminated = terminated & ~restarted
            truncated = truncated & ~restarted
            answered = ~restarted
        else:
            answered = np.ones(self.num_envs, dtype=bool)
            ended = terminated | truncated
            if mode == AutoresetMode.SAME_STEP and ended.any():
                final = self._final(ended, transition.extra)
                self._restart(ended)
        self._ended = terminated | truncated
        observations, infos = self._observe()
        for key, value in transition.extra.items():
            infos[key] = value
            infos[f"_{key}"] = answered
        return observations, rewards, terminated, truncated, infos | final

    def _restart(self, rows: np.ndarray) -> None:
        for i in np.flatnonzero(rows):
            self._fleet.start(int(i), self._rngs[i])

    def _final(self, ended: np.ndarray, extra: dict[str, np.ndarray]) -> dict[str, Any]:
        """SAME_STEP's ``final_obs`` and ``final_info`` of the rows in ``ended``, before they restart."""
        observations, infos = self._observe()
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in np.flatnonzero(ended):
            final_obs[i] = observations[i]
        final_info = {key: value for key, value in (infos | extra).items() if not key.startswith("_")}
        final_info |= {f"_{key}": ended.copy() for key in list(final_info)}
        return {"final_obs": final_obs, "_final_obs": ended.copy(), "final_info": final_info,
                "_final_info": ended.copy()}

    def start_episodes(self, rows: Sequence[int] | np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
        """Begin new episodes now for sub-environments ``rows`` (indices or a boolean mask), from their own
        generators, instead of at the next step: what libraries that reset in the same step need
        (stable-baselines3's VecEnv, see agents/sb3_env.py). Returns every sub-environment's observation and
        infos, as :meth:`reset` does."""
        if not self._started:
            raise ResetNeededError("call reset() before start_episodes()")
        mask = _row_mask(rows, self.num_envs)
        self._restart(mask)
        self._ended[mask] = False
        return self._observe()

    def _observe(self) -> tuple[np.ndarray, dict[str, Any]]:
        observations, batch_info = self._task.observe(self._fleet)
        infos: dict[str, Any] = {}
        for key, value in batch_info.items():
            infos[key] = value
            infos[f"_{key}"] = np.ones(self.num_envs, dtype=bool)
        return observations, infos


class AdhesionEstimationVectorEnv(WheelRailVectorEnv):
    """``num_envs`` AdhesionEstimation wheelsets in one fleet (the vector entry point of its ids)."""

    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None, render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **options: Any) -> None:
        super().__init__(num_envs, "adhesion", config, render_mode, autoreset_mode, **options)


class TractionControlVectorEnv(WheelRailVectorEnv):
    """``num_envs`` TractionControl wheelsets in one fleet (the vector entry point of its ids)."""

    def __init__(self, num_envs: int = 1, config: EnvConfig | None = None, render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP, **options: Any) -> None:
        super().__init__(num_envs, "traction", config, render_mode, autoreset_mode, **options)
