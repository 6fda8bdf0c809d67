"""Every learned agent solves a tiny separable task in a small budget, through its own training and deciding code
(as stable-baselines3 checks its algorithms on identity environments), and the same task is failed by the same
agent with random weights (trained at learning rate 0), so passing means that it learned.

The tasks: the torch classifier and the RL estimators (PPO, DQN) name a class that one feature of the latest
observation shows (the others are noise); the PPO wheel-slip protection sets its action to a target that one
feature shows. The RL agents train on an identity environment with their environment's features, in place of
the wheelset simulation (``make_env`` is replaced; VecFrameStack, VecNormalize, EvalCallback, the agent's
normalisation and stacking replay are the agents' own), with their default algorithm and network; only the
budget-shaped hyper-parameters (rollout length, replay warm-up, target updates, exploration) are shortened.
"""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3.common.vec_env import DummyVecEnv, VecFrameStack, VecNormalize

from agents.classifier import ClassifierConfig, TorchClassifier
from agents.data import Episodes
from agents.policies import FED_BACK_OPTIONS, DQNEstimator, PPOEstimator, PPOTraction, env_feature_names
from agents.training import single_thread

pytestmark = pytest.mark.filterwarnings("ignore:Evaluation environment is not wrapped with a ``Monitor``")

N_CLASSES = 4
#: Decisions of an identity episode.
EPISODE_STEPS = 8


@pytest.fixture(autouse=True)
def one_thread():
    """One torch thread, as train_agent runs (agents.training.single_thread): two threads on a shared 2-core
    machine made these tests ten times slower."""
    threads = torch.get_num_threads()
    single_thread()
    yield
    torch.set_num_threads(threads)


def _class_features(rng: np.random.Generator, classes: np.ndarray, n_features: int) -> np.ndarray:
    """Observations (..., n_features): feature 4 (torque_ratio) is the class plus noise of 0.1, the residuals
    are positive noise, the others noise; nothing else tells the class."""
    values = rng.normal(0.0, 1.0, classes.shape + (n_features,))
    values[..., :4] = np.abs(values[..., :4]) + 0.5
    values[..., 4] = classes + rng.normal(0.0, 0.1, classes.shape)
    return values.astype(np.float32)


# -------------------------------------------------------------------------------------------------------------
# The torch classifier
# -------------------------------------------------------------------------------------------------------------
FEATURES = env_feature_names(PPOEstimator.env_id, {})


def _class_episodes(seed: int, episodes: int = 64, steps: int = 20) -> Episodes:
    rng = np.random.default_rng(seed)
    classes = np.repeat(rng.integers(0, N_CLASSES, (episodes, steps // 5)), 5, axis=1)  # patches of 5 decisions
    shape = classes.shape
    return Episodes(observations=_class_features(rng, classes, len(FEATURES)), adhesion_class=classes,
                    peak_adhesion=0.05 + 0.1 * classes, region_index=np.zeros(shape, int),
                    seconds_on_patch=np.tile(np.arange(steps) % 5 * 0.1, (episodes, 1)),
                    condition=classes.astype(str).astype(object), speed=np.full(shape, 20.0),
                    time=np.tile(np.arange(steps) * 0.1, (episodes, 1)), feature_names=FEATURES,
                    decision_interval=0.1)


def _classifier_accuracy(learning_rate: float) -> float:
    settings = ClassifierConfig(history=2, hidden=(32,), epochs=20, batch_size=64, learning_rate=learning_rate)
    # measured 0.999 at the learning rate of 1e-2, 0.26 at 1e-12
    agent = TorchClassifier(FEATURES, settings)
    agent.fit(_class_episodes(0), _class_episodes(1), seed=0)
    return agent.score(_class_episodes(2))["validation_accuracy"]


def test_the_classifier_learns_a_separable_task():
    assert _classifier_accuracy(1e-2) > 0.95


def test_the_classifier_task_is_not_solved_by_random_weights():
    assert _classifier_accuracy(1e-12) < 0.6


# -------------------------------------------------------------------------------------------------------------
# The stable-baselines3 agents on identity environments
# -------------------------------------------------------------------------------------------------------------
class ClassIdentity(gym.Env):
    """Each decision shows a class (drawn anew) in feature 4; reward 1 for naming it, 0 otherwise."""

    def __init__(self, n_features: int) -> None:
        self.observation_space = spaces.Box(-np.inf, np.inf, (n_features,), np.float32)
        self.action_space = spaces.Discrete(N_CLASSES)
        self._n_features = n_features

    def _draw(self) -> np.ndarray:
        self._class = self.np_random.integers(N_CLASSES)
        return _class_features(self.np_random, np.array(self._class), self._n_features)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._steps = 0
        return self._draw(), {}

    def step(self, action):
        reward = float(int(action) == self._class)
        self._steps += 1
        return self._draw(), reward, False, self._steps >= EPISODE_STEPS, {}


class TargetIdentity(gym.Env):
    """Each decision shows a target action, -0.5 or 0.5, in feature 8 (demand_ratio); reward -|action - target|."""

    def __init__(self, n_features: int) -> None:
        self.observation_space = spaces.Box(-np.inf, np.inf, (n_features,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._n_features = n_features

    def _draw(self) -> np.ndarray:
        self._target = self.np_random.choice([-0.5, 0.5])
        values = self.np_random.normal(0.0, 1.0, self._n_features).astype(np.float32)
        values[8] = self._target
        return values

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._steps = 0
        return self._draw(), {}

    def step(self, action):
        reward = -abs(float(np.clip(action[0], -1.0, 1.0)) - self._target)
        self._steps += 1
        return self._draw(), reward, False, self._steps >= EPISODE_STEPS, {}


def _identity_env(cls, n_features):
    def make_env(config, seed, n_envs, workers=1, split="train", training=True):
        task = ClassIdentity if cls.task == "adhesion" else TargetIdentity
        env = DummyVecEnv([lambda: task(n_features) for _ in range(n_envs)])
        env.seed(seed)
        return VecNormalize(VecFrameStack(env, config.history), norm_obs=True, norm_reward=False, training=training)
    return make_env


#: Budget-shaped hyper-parameters of the identity tasks, per kind (the algorithm and network stay the defaults).
BUDGETS = {
    "ppo": ({"n_steps": 64, "batch_size": 128, "n_epochs": 5, "learning_rate": 1e-3}, 12_288),
    "dqn": ({"learning_starts": 500, "buffer_size": 10_000, "batch_size": 64, "target_update_interval": 250,
             "exploration_fraction": 0.3, "learning_rate": 1e-3}, 6_000),
    "ppo-wsp": ({"n_steps": 64, "batch_size": 256, "n_epochs": 5, "learning_rate": 1e-3}, 16_384),
}


def _identity_score(cls, monkeypatch, learning_rate_scale: float) -> float:
    """The mean reward of ``cls`` trained on its identity task (the learning rate scaled), playing 256 fresh
    decisions through its own predict."""
    # the identity tasks test that the algorithm learns; the fed-back previous answer has its own tests
    options = {k: v for k, v in cls.defaults.env_options.items() if k not in FED_BACK_OPTIONS}
    n_features = len(env_feature_names(cls.env_id, options))
    monkeypatch.setattr(cls, "make_env", classmethod(lambda _, *a, **k: _identity_env(cls, n_features)(*a, **k)))
    hyper, timesteps = BUDGETS[cls.kind]
    hyper = {**cls.defaults.hyperparameters, **hyper}
    hyper["learning_rate"] *= learning_rate_scale
    timesteps = timesteps if learning_rate_scale > 0 else 1_024  # random weights: nothing to wait for
    config = replace(cls.defaults, timesteps=timesteps, n_envs=4, eval_every=timesteps, eval_episodes=2,
                     hyperparameters=hyper, env_options=options)
    torch.manual_seed(0)
    policy, _ = cls.train(seed=0, config=config)
    env = (ClassIdentity if cls.task == "adhesion" else TargetIdentity)(n_features)
    observation, _ = env.reset(seed=123)
    rewards = []
    for step in range(256):
        action = policy.predict(observation[None], episode_start=np.array([step % EPISODE_STEPS == 0]))
        observation, reward, _, _, _ = env.step(action[0])
        rewards.append(reward)
    return float(np.mean(rewards))


#: What the trained agent must reach and what random weights do not: the share of classes named right
#: (random: about 0.25), or the mean reward -|action - target| (random: about -0.5). Measured (2-core Xeon,
#: shared): ppo 1.0 and 0.21 at random weights, dqn 0.98 and 0.24, ppo-wsp -0.07 and -0.50; 1-5 s of CPU each.
PASS = {"ppo": 0.9, "dqn": 0.9, "ppo-wsp": -0.15}


@pytest.mark.parametrize("cls", [PPOEstimator, DQNEstimator, PPOTraction], ids=lambda c: c.kind)
def test_the_rl_agent_learns_its_identity_task(cls, monkeypatch):
    assert _identity_score(cls, monkeypatch, 1.0) > PASS[cls.kind]


@pytest.mark.parametrize("cls", [PPOEstimator, DQNEstimator, PPOTraction], ids=lambda c: c.kind)
def test_the_identity_task_is_not_solved_by_random_weights(cls, monkeypatch):
    assert _identity_score(cls, monkeypatch, 0.0) < PASS[cls.kind]
