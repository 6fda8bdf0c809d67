"""stable-baselines3 policies: PPO and DQN naming the adhesion class (AdhesionEstimation-v0), PPO as wheel-slip
protection (TractionControl-v0).

Training runs on wheelrail's native vector environment through
:class:`wheelrail_env.envs.sb3_vec_env.NativeVecEnv` (or, with ``workers`` > 1, on stable-baselines3's
``SubprocVecEnv`` of that many single environments), wrapped as

    VecNormalize(VecFrameStack(env, history), observations only)

so the policy sees the last ``history`` observations (zeros before an episode's first one), standardised with
running statistics of the stacked vector (this order keeps the off-policy replay buffers, which store the
unnormalised observation, consistent). The statistics are frozen after training and saved in agent.json,
the network as stable-baselines3's ``model.zip``; :meth:`SB3Policy.predict` replays the same normalisation
and stacking, so a loaded policy decides as the trained one did. Validation
(EvalCallback, training conditions, seeds apart from training's) runs every ``eval_every`` steps, and a
checkpoint is written as often.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, ClassVar, Mapping

import numpy as np
from stable_baselines3 import DQN, PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnv, VecFrameStack, VecMonitor, VecNormalize

from wheelrail_env.envs.sb3_vec_env import NativeVecEnv
from wheelrail_env.envs.vector_env import WheelRailVectorEnv

from .base import Agent, AgentError, as_batch, episode_mask

MODEL_FILE = "model.zip"
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "dqn": DQN, "sac": SAC}
#: Seed offset of the validation episodes, apart from any training seed.
VALIDATION_SEED = 1_000_000


@dataclass(frozen=True)
class PolicyConfig:
    """What a policy trains on and how long."""

    timesteps: int
    """Environment steps (decisions) of training."""
    n_envs: int = 16
    """Episodes run side by side."""
    history: int = 4
    """Observations stacked into the policy's input."""
    eval_every: int = 20_000
    """Steps between validations and checkpoints."""
    eval_episodes: int = 16
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments of the stable-baselines3 algorithm."""
    env_options: dict[str, Any] = field(default_factory=dict)
    """Environment options (EnvConfig fields) of training and evaluation."""


class _Progress(BaseCallback):
    """Reports the number of steps taken to ``update(n)`` (a tqdm bar's) after every rollout step."""

    def __init__(self, update: Callable[[int], None]) -> None:
        super().__init__()
        self._update = update

    def _on_step(self) -> bool:
        self._update(self.training_env.num_envs)
        return True


class _Recorder(BaseCallback):
    """After each validation of its parent EvalCallback, keeps (timesteps, mean episode reward)."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: list[dict[str, float]] = []

    def _on_step(self) -> bool:
        self.rows.append({"timesteps": int(self.num_timesteps),
                          "validation_reward": float(self.parent.last_mean_reward)})
        return True


class SB3Policy(Agent):
    """A trained stable-baselines3 model behind the agent interface; subclasses fix algorithm and task."""

    algorithm: ClassVar[str]
    env_id: ClassVar[str]
    defaults: ClassVar[PolicyConfig]

    def __init__(self, feature_names: tuple[str, ...], model: BaseAlgorithm, history: int, obs_mean: np.ndarray,
                 obs_var: np.ndarray, clip: float = 10.0, epsilon: float = 1e-8,
                 env_options: dict[str, Any] | None = None) -> None:
        super().__init__(feature_names)
        self.model = model
        self.history = int(history)
        self.obs_mean = np.asarray(obs_mean, dtype=np.float64)
        self.obs_var = np.asarray(obs_var, dtype=np.float64)
        self.clip = float(clip)
        self.epsilon = float(epsilon)
        self.env_options = dict(env_options or {})
        if self.obs_mean.shape != (self.history * self.n_features,) or self.obs_var.shape != self.obs_mean.shape:
            raise AgentError(f"{self.kind}: normalisation statistics of shape {self.obs_mean.shape} do not fit "
                             f"{self.history} stacked observations of {self.n_features} features")
        self._stack = np.zeros((0, self.history * self.n_features), dtype=np.float32)

    # -- training ------------------------------------------------------------------------------------------
    @classmethod
    def make_env(cls, config: PolicyConfig, seed: int, n_envs: int, workers: int = 1, split: str = "train",
                 training: bool = True) -> VecEnv:
        """The wrapped vector env of training (or, ``training=False``, of validation)."""
        options = dict(config.env_options, split=split)
        if workers > 1:
            env = make_vec_env(f"wheelrail_env:{cls.env_id}", n_envs=workers, seed=seed, env_kwargs=options,
                               vec_env_cls=SubprocVecEnv, vec_env_kwargs={"start_method": "spawn"})
        else:
            env = VecMonitor(NativeVecEnv(_native(cls.env_id, n_envs, options), seed=seed))
        return VecNormalize(VecFrameStack(env, config.history), norm_obs=True, norm_reward=False, training=training)

    @classmethod
    def train(cls, seed: int = 0, out: Path | None = None, config: PolicyConfig | None = None, workers: int = 1,
              progress: Callable[[int], None] | None = None) -> tuple["SB3Policy", list[dict[str, float]]]:
        """Train from scratch; returns the policy and the validation curve (one row per validation).
        Checkpoints and validation logs go to ``out`` when given."""
        config = config or cls.defaults
        env = cls.make_env(config, seed, config.n_envs, workers)
        validation = cls.make_env(config, VALIDATION_SEED + seed, config.eval_episodes, split="train",
                                  training=False)
        model = ALGORITHMS[cls.algorithm]("MlpPolicy", env, seed=seed, verbose=0, device="cpu",
                                          **config.hyperparameters)
        every = max(config.eval_every // env.num_envs, 1)
        recorder = _Recorder()
        evaluation = EvalCallback(validation, n_eval_episodes=config.eval_episodes, eval_freq=every,
                                  deterministic=True, verbose=0, callback_after_eval=recorder,
                                  log_path=None if out is None else str(out / "checkpoints"))
        callbacks: list[BaseCallback] = [evaluation]
        if out is not None:
            callbacks.append(CheckpointCallback(every, str(out / "checkpoints"), name_prefix=cls.kind))
        if progress is not None:
            callbacks.append(_Progress(progress))
        model.learn(total_timesteps=config.timesteps, callback=CallbackList(callbacks))
        normaliser = env
        policy = cls(_feature_names(cls.env_id, config.env_options), model, config.history,
                     normaliser.obs_rms.mean, normaliser.obs_rms.var, normaliser.clip_obs, normaliser.epsilon,
                     config.env_options)
        curve = recorder.rows
        env.close()
        validation.close()
        return policy, curve

    # -- deciding ------------------------------------------------------------------------------------------
    def _normalise(self, values: np.ndarray) -> np.ndarray:
        scaled = (values - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon)
        return np.clip(scaled, -self.clip, self.clip).astype(np.float32)

    def predict(self, observation: Any, *, episode_start: Any = None,
                info: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        values, single = as_batch(observation, self.n_features)
        start = episode_mask(episode_start, len(values))
        if self._stack.shape[0] != len(values):
            self._stack = np.zeros((len(values), self.history * self.n_features), dtype=np.float32)
        self._stack[start] = 0.0  # as VecFrameStack after a reset
        self._stack = np.roll(self._stack, -self.n_features, axis=1)
        self._stack[:, -self.n_features:] = values
        actions, _ = self.model.predict(self._normalise(self._stack), deterministic=True)
        actions = self._format(np.asarray(actions))
        return actions[0] if single else actions

    def _format(self, actions: np.ndarray) -> np.ndarray:
        return actions

    def describe(self) -> str:
        size = sum(p.numel() for p in self.model.policy.parameters())
        return (f"{self.kind}: stable-baselines3 {self.algorithm.upper()} on {self.env_id}, history {self.history}, "
                f"{size} weights")

    # -- persistence ---------------------------------------------------------------------------------------
    def settings(self) -> dict[str, Any]:
        return {"history": self.history, "obs_mean": self.obs_mean.tolist(), "obs_var": self.obs_var.tolist(),
                "clip": self.clip, "epsilon": self.epsilon, "env_options": self.env_options}

    def _save_model(self, folder: Path) -> None:
        self.model.save(folder / MODEL_FILE)

    @classmethod
    def _from_record(cls, folder: Path, feature_names: tuple[str, ...], settings: dict[str, Any]) -> "Agent":
        try:
            model = ALGORITHMS[cls.algorithm].load(folder / MODEL_FILE, device="cpu")
        except (OSError, ValueError) as error:
            raise AgentError(f"cannot load {folder / MODEL_FILE}: {error}") from None
        return cls(feature_names, model, **settings)


def _native(env_id: str, n_envs: int, options: dict[str, Any]) -> WheelRailVectorEnv:
    import gymnasium as gym

    return gym.make_vec(env_id, num_envs=n_envs, **options).unwrapped


def _feature_names(env_id: str, options: dict[str, Any]) -> tuple[str, ...]:
    return _native(env_id, 1, options).feature_names


class PPOEstimator(SB3Policy):
    """PPO naming the adhesion class."""

    kind = "ppo"
    task = "adhesion"
    algorithm = "ppo"
    env_id = "WheelRail/AdhesionEstimation-v0"
    # an estimate does not change what comes next, so a short horizon (gamma 0.5) only lowers the variance
    defaults = PolicyConfig(timesteps=300_000, hyperparameters={
        "n_steps": 128, "batch_size": 512, "n_epochs": 5, "learning_rate": 3e-4, "gamma": 0.5, "gae_lambda": 0.9,
        "ent_coef": 0.01, "policy_kwargs": {"net_arch": [128, 128]}})

    def _format(self, actions: np.ndarray) -> np.ndarray:
        return actions.astype(np.int64).reshape(-1)


class DQNEstimator(PPOEstimator):
    """DQN naming the adhesion class."""

    kind = "dqn"
    algorithm = "dqn"
    defaults = PolicyConfig(timesteps=150_000, hyperparameters={
        "learning_rate": 5e-4, "buffer_size": 100_000, "learning_starts": 5_000, "batch_size": 256,
        "train_freq": 4, "gradient_steps": 1, "target_update_interval": 2_000, "gamma": 0.5,
        "exploration_fraction": 0.2, "exploration_final_eps": 0.02, "policy_kwargs": {"net_arch": [128, 128]}})


class PPOTraction(SB3Policy):
    """PPO as wheel-slip protection: scales the driver's traction demand."""

    kind = "ppo-wsp"
    task = "traction"
    algorithm = "ppo"
    env_id = "WheelRail/TractionControl-v0"
    # trained with a lighter penalty on creepage beyond the peak than the environment's default (1): with it,
    # PPO kept clear of the peak (5 % of the time beyond it) and delivered 0.78 of the best possible against the
    # reactive rule's 0.82 (measured on validation episodes); the penalty only shapes the reward, not the physics
    defaults = PolicyConfig(timesteps=1_000_000, n_envs=32, eval_every=100_000, env_options={"slip_penalty": 0.25},
                            hyperparameters={
        "n_steps": 128, "batch_size": 1024, "n_epochs": 5, "learning_rate": 5e-4, "gamma": 0.9, "gae_lambda": 0.9,
        "policy_kwargs": {"net_arch": [64, 64], "log_std_init": -1.5}})

    def _format(self, actions: np.ndarray) -> np.ndarray:
        return np.clip(actions, -1.0, 1.0).astype(np.float32).reshape(-1, 1)


def with_budget(config: PolicyConfig, timesteps: int | None = None, n_envs: int | None = None) -> PolicyConfig:
    """``config`` with another training length or number of episodes side by side."""
    changes = {k: v for k, v in (("timesteps", timesteps), ("n_envs", n_envs)) if v is not None}
    return replace(config, **changes)


__all__ = ["SB3Policy", "PPOEstimator", "DQNEstimator", "PPOTraction", "PolicyConfig", "with_budget"]
