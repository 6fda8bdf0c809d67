"""stable-baselines3 policies: PPO and DQN naming the adhesion class (AdhesionEstimation-v0), PPO as wheel-slip
protection (TractionControl-v0).

Training runs on wheelrail's native vector environment through
:class:`wheelrail_env.envs.sb3_vec_env.NativeVecEnv` (or, with ``workers`` > 1, on stable-baselines3's
``SubprocVecEnv`` of that many single environments), wrapped as

    VecNormalize(VecFrameStack(env, history), observations only)

so the policy sees the last ``history`` observations (zeros before an episode's first one), standardised with
running statistics of the stacked vector (this order keeps the off-policy replay buffers, which store the
unnormalised observation, consistent). The statistics are frozen after training and saved in agent.json;
:meth:`SB3Policy.predict` replays the same normalisation and stacking, so a loaded policy decides as the
trained one did. A policy trained with ``observe_previous_estimate`` (the previous answer in its observation,
for a ``change_penalty``) keeps those features out of its ``feature_names`` and appends its own last answer
itself (:attr:`SB3Policy.feedback`): it answers the recorded observations every other agent answers, and
decides as it did in the environment that supplied them.

Validation (EvalCallback, training conditions, the run seed's validation block of agents/seeds.py, apart from
its training block) runs every ``eval_every`` steps, and a checkpoint is written as often.

A saved policy is not stable-baselines3's ``model.zip``, whose ``data`` holds cloudpickled objects that
``PPO.load`` unpickles, running whatever code they carry. It is the network's weights alone, ``policy.pt``
(``torch.save`` of the policy's state dict, read back with ``torch.load(weights_only=True)``), and the
network's description in agent.json's ``settings["policy"]``: the policy class, its observation and action
spaces and its constructor's arguments, all plain JSON, classes (activation, optimiser, features extractor)
by name from fixed lists. Loading rebuilds the policy from that description, checks the spaces against the
agent's features and task and loads the weights strictly. A folder holding a ``model.zip`` is refused;
:func:`agents.trust_folder` converts one the user trusts.
"""

from __future__ import annotations

import inspect
import io
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Callable, ClassVar, Mapping, cast

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import DQN, PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList, CheckpointCallback, EvalCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.policies import ActorCriticPolicy, BasePolicy
from stable_baselines3.common.running_mean_std import RunningMeanStd
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.vec_env import SubprocVecEnv, VecEnv, VecFrameStack, VecMonitor, VecNormalize
from stable_baselines3.dqn.policies import DQNPolicy
from torch import nn

from wheelrail_env.envs.observation import PREVIOUS_PREFIX, previous_one_hot
from wheelrail_env.envs.sb3_vec_env import NativeVecEnv
from wheelrail_env.envs.vector_env import WheelRailVectorEnv

from .base import AGENT_FILE, Agent, AgentError, as_batch, check_finite, episode_mask, load_weights, one_line
from .heldout import check_training_options
from .seeds import check_run_seed, training_seed, validation_seed

#: Environment options of training that a deployed estimation policy supplies itself (its previous answer,
#: :attr:`SB3Policy.feedback`) or that only weigh the reward of that answer: the episodes it answers are recorded
#: without them.
FED_BACK_OPTIONS = ("observe_previous_estimate", "change_penalty")
#: The network's weights: torch.save of the policy's state dict.
MODEL_FILE = "policy.pt"
#: stable-baselines3's archive, which earlier versions saved; it can carry code, so it is never loaded.
SB3_ARCHIVE = "model.zip"
ALGORITHMS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "dqn": DQN, "sac": SAC}
#: The policy class of each algorithm's "MlpPolicy", by the name agent.json gives it.
POLICY_CLASSES: dict[str, dict[str, type[BasePolicy]]] = {
    "ppo": {"ActorCriticPolicy": ActorCriticPolicy}, "dqn": {"DQNPolicy": DQNPolicy}}
#: The classes a policy's constructor arguments may name in agent.json, by argument and name; nothing else can
#: be rebuilt from a saved agent.
NAMED_CLASSES: dict[str, dict[str, type]] = {
    "activation_fn": {cls.__name__: cls for cls in (nn.Tanh, nn.ReLU, nn.LeakyReLU, nn.ELU, nn.GELU, nn.SiLU,
                                                    nn.Sigmoid, nn.Softplus, nn.Identity)},
    "optimizer_class": {cls.__name__: cls for cls in (torch.optim.Adam, torch.optim.AdamW, torch.optim.SGD,
                                                      torch.optim.RMSprop)},
    "features_extractor_class": {"FlattenExtractor": FlattenExtractor},
}
#: Box dtypes a saved space may have.
BOX_DTYPES = ("float32", "float64")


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

    def __init__(self, on_validation: Callable[[dict[str, float]], None] | None = None) -> None:
        super().__init__()
        self.rows: list[dict[str, float]] = []
        self._on_validation = on_validation

    def _on_step(self) -> bool:
        assert isinstance(self.parent, EvalCallback)  # run as an EvalCallback's callback_after_eval
        row = {"timesteps": int(self.num_timesteps), "validation_reward": float(self.parent.last_mean_reward)}
        self.rows.append(row)
        if self._on_validation is not None:
            self._on_validation(dict(row))
        return True


class SB3Policy(Agent):
    """A trained stable-baselines3 model behind the agent interface; subclasses fix algorithm and task."""

    algorithm: ClassVar[str]
    env_id: ClassVar[str]
    defaults: ClassVar[PolicyConfig]

    model_files = (MODEL_FILE,)
    #: Inputs the policy appends to each observation itself after the fed-back answer (agents/residual.py: the
    #: base rule's command); the environment's own observation is the same as every agent's.
    extra_inputs: ClassVar[int] = 0

    def __init__(self, feature_names: tuple[str, ...], model: BaseAlgorithm | BasePolicy, history: int,
                 obs_mean: np.ndarray, obs_var: np.ndarray, clip: float = 10.0, epsilon: float = 1e-8,
                 env_options: dict[str, Any] | None = None, feedback: int = 0) -> None:
        super().__init__(feature_names)
        self.policy: BasePolicy = model.policy if isinstance(model, BaseAlgorithm) else model
        """The network (a trained algorithm's policy; a loaded agent has no algorithm)."""
        if int(history) < 1:
            raise AgentError(f"{self.kind}: the history must hold at least one observation, got {history!r}")
        self.history = int(history)
        classes = getattr(self.policy.action_space, "n", None) if self.task == "adhesion" else None
        if isinstance(feedback, bool) or not isinstance(feedback, int) or feedback not in (0, classes):
            raise AgentError(f"{self.kind}: feedback must be 0 or, for an adhesion policy, its number of classes "
                             f"({classes}), got {feedback!r}")
        self.feedback = feedback
        """Classes of the one-hot previous answer the policy appends to each observation itself (0: none); a
        policy trained with ``observe_previous_estimate`` (the environment's previous_class_* features) feeds
        its own last answer back, so it answers the same observations as every other agent."""
        shape = (self.history * self.n_inputs,)
        for name, values in (("obs_mean", obs_mean), ("obs_var", obs_var)):
            if np.shape(values) != shape:
                raise AgentError(f"{self.kind}: normalisation statistics ({name}) of shape {np.shape(values)} do "
                                 f"not fit {self.history} stacked inputs of {self.n_inputs} features")
        self.obs_mean = check_finite(f"{self.kind}: obs_mean", obs_mean, shape)
        self.obs_var = check_finite(f"{self.kind}: obs_var", obs_var, shape)
        self.clip = float(clip)
        self.epsilon = float(epsilon)
        if np.any(self.obs_var < 0) or not (self.clip > 0 and self.epsilon > 0):
            raise AgentError(f"{self.kind}: obs_var must be at least 0, clip and epsilon positive")
        self.env_options = dict(env_options or {})
        self._stack = np.zeros((0, self.history * self.n_inputs), dtype=np.float32)
        self._previous = np.zeros(0, dtype=np.int64)  # each row's last answer (feedback); -1: none yet

    @property
    def n_inputs(self) -> int:
        """Features of one input to the network: the observation's, the fed-back previous answer's and the
        policy's own :attr:`extra_inputs`."""
        return self.n_features + self.feedback + self.extra_inputs

    # -- training ------------------------------------------------------------------------------------------
    @classmethod
    def make_env(cls, config: PolicyConfig, seed: int, n_envs: int, workers: int = 1, split: str = "train",
                 training: bool = True) -> VecNormalize:
        """The wrapped vector env of training (or, ``training=False``, of validation)."""
        options = dict(config.env_options, split=split)
        env: VecEnv
        if workers > 1:
            env = make_vec_env(f"wheelrail_env:{cls.env_id}", n_envs=workers, seed=seed, env_kwargs=options,
                               vec_env_cls=SubprocVecEnv, vec_env_kwargs={"start_method": "spawn"})
        else:
            env = VecMonitor(NativeVecEnv(_native(cls.env_id, n_envs, options), seed=seed))
        env = cls.wrap_env(env, config.env_options)
        return VecNormalize(VecFrameStack(env, config.history), norm_obs=True, norm_reward=False, training=training)

    @classmethod
    def wrap_env(cls, env: VecEnv, env_options: dict[str, Any]) -> VecEnv:
        """The training environment below the frame stack (a hook: agents/residual.py puts its base rule
        there); ``env`` itself by default."""
        return env

    @classmethod
    def train(cls, seed: int = 0, out: Path | None = None, config: PolicyConfig | None = None, workers: int = 1,
              progress: Callable[[int], None] | None = None,
              on_validation: Callable[[dict[str, float]], None] | None = None,
              validation_options: dict[str, Any] | None = None) -> tuple["SB3Policy", list[dict[str, float]]]:
        """Train from scratch; returns the policy and the validation curve (one row per validation).
        Checkpoints and validation logs go to ``out`` when given. ``on_validation`` receives each curve row as
        it is made (a hyper-parameter search reports it to Ray Tune); ``validation_options`` override
        environment options of the validation episodes only (a search varying a reward weight validates
        every trial with the same reward, so that their validation rewards compare)."""
        config = config or cls.defaults
        seed = check_run_seed(seed)
        check_training_options(config.env_options, f"{cls.kind} training")
        check_training_options(validation_options or {}, f"{cls.kind} validation")
        # the sub-environments' first seeds: the run seed's training and validation blocks (agents/seeds.py)
        env = cls.make_env(config, training_seed(seed, max(config.n_envs, workers)), config.n_envs, workers)
        validating = replace(config, env_options={**config.env_options, **(validation_options or {})})
        validation = cls.make_env(validating, validation_seed(seed, config.eval_episodes), config.eval_episodes,
                                  split="train", training=False)
        model = ALGORITHMS[cls.algorithm]("MlpPolicy", env, seed=seed, verbose=0, device="cpu",
                                          **config.hyperparameters)
        every = max(config.eval_every // env.num_envs, 1)
        recorder = _Recorder(on_validation)
        evaluation = EvalCallback(validation, n_eval_episodes=config.eval_episodes, eval_freq=every,
                                  deterministic=True, verbose=0, callback_after_eval=recorder,
                                  log_path=None if out is None else str(out / "checkpoints"))
        callbacks: list[BaseCallback] = [evaluation]
        if out is not None:
            callbacks.append(CheckpointCallback(every, str(out / "checkpoints"), name_prefix=cls.kind))
        if progress is not None:
            callbacks.append(_Progress(progress))
        model.learn(total_timesteps=config.timesteps, callback=CallbackList(callbacks))
        # stable-baselines3 declares obs_rms as the dict of a Dict observation space; a Box space's is one
        # RunningMeanStd (its own assignment carries a type: ignore)
        statistics = cast(RunningMeanStd, env.obs_rms)
        names = env_feature_names(cls.env_id, config.env_options)
        observed = tuple(name for name in names if not name.startswith(PREVIOUS_PREFIX))  # the rest are fed back
        policy = cls(observed, model, config.history, statistics.mean, statistics.var, env.clip_obs, env.epsilon,
                     config.env_options, feedback=len(names) - len(observed))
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
            self._stack = np.zeros((len(values), self.history * self.n_inputs), dtype=np.float32)
            self._previous = np.full(len(values), -1, dtype=np.int64)
        self._stack[start] = 0.0  # as VecFrameStack after a reset
        inputs = values
        if self.feedback:  # the environment's previous_class_* features, from this policy's own answers
            self._previous[start] = -1
            inputs = np.concatenate([inputs, previous_one_hot(self._previous, self.feedback)], axis=1)
        inputs = self._with_extra_inputs(inputs, values, start)
        self._stack = np.roll(self._stack, -self.n_inputs, axis=1)
        self._stack[:, -self.n_inputs:] = inputs
        actions, _ = self.policy.predict(self._normalise(self._stack), deterministic=True)
        actions = self._format(np.asarray(actions))
        if self.feedback:
            self._previous = actions.astype(np.int64).reshape(-1)  # astype copies
        return actions[0] if single else actions

    def _with_extra_inputs(self, inputs: np.ndarray, observation: np.ndarray, start: np.ndarray) -> np.ndarray:
        """``inputs`` (B, features + feedback) with the :attr:`extra_inputs` appended, from the observation and
        the episode starts (a hook: none by default)."""
        return inputs

    def _format(self, actions: np.ndarray) -> np.ndarray:
        return actions

    def describe(self) -> str:
        size = sum(p.numel() for p in self.policy.parameters())
        return (f"{self.kind}: stable-baselines3 {self.algorithm.upper()} on {self.env_id}, history {self.history}, "
                f"{size} weights")

    # -- persistence ---------------------------------------------------------------------------------------
    def settings(self) -> dict[str, Any]:
        return {"history": self.history, "obs_mean": self.obs_mean.tolist(), "obs_var": self.obs_var.tolist(),
                "clip": self.clip, "epsilon": self.epsilon, "env_options": self.env_options,
                "feedback": self.feedback, "policy": policy_to_json(self.policy, self.algorithm)}

    def _save_model(self, folder: Path) -> None:
        buffer = io.BytesIO()
        torch.save(self.policy.state_dict(), buffer)
        (folder / MODEL_FILE).write_bytes(buffer.getvalue())
        # the archive an earlier version saved here would make the folder refused
        (folder / SB3_ARCHIVE).unlink(missing_ok=True)

    @classmethod
    def _check_folder(cls, folder: Path) -> None:
        if (folder / SB3_ARCHIVE).exists():
            raise AgentError(f"{folder / SB3_ARCHIVE} is a stable-baselines3 archive, which can carry code that "
                             "loading it would run; wheelrail does not load it (a saved policy is policy.pt and "
                             f"agent.json). If you trust {folder}, agents.trust_folder({str(folder)!r}) converts it")

    @classmethod
    def _from_record(cls, folder: Path, feature_names: tuple[str, ...], settings: dict[str, Any],
                     files: Mapping[str, bytes]) -> "Agent":
        settings = dict(settings)
        if "policy" not in settings:
            raise AgentError(f"{folder / AGENT_FILE} has no description of the network (settings['policy'])")
        policy = policy_from_json(settings.pop("policy"), cls.algorithm, folder / AGENT_FILE)
        history, feedback = settings.get("history"), settings.get("feedback", 0)
        n_inputs = history * (len(feature_names) + feedback + cls.extra_inputs) \
            if isinstance(history, int) and isinstance(feedback, int) else None
        _check_spaces(cls, policy, n_inputs, folder / AGENT_FILE)
        load_weights(policy, folder / MODEL_FILE, files[MODEL_FILE])
        policy.set_training_mode(False)
        return cls(feature_names, policy, **settings)

    @classmethod
    def _trust(cls, folder: Path, record: dict[str, Any]) -> None:
        """Convert a stable-baselines3 ``model.zip`` (what earlier versions saved) into ``policy.pt`` and the
        network's description. This runs stable-baselines3's loader, which executes code the archive carries:
        only :func:`agents.trust_folder` calls it, for a folder the user trusts. The converted policy must
        decide exactly as the archive's on a fixed batch of observations, or the folder is left as it was."""
        archive = folder / SB3_ARCHIVE
        if not archive.is_file():
            super()._trust(folder, record)
            return
        if (folder / MODEL_FILE).exists():
            raise AgentError(f"{folder} holds both {SB3_ARCHIVE} and {MODEL_FILE}: remove the stale one")
        settings = dict(record.get("settings", {}))
        settings.pop("policy", None)
        try:
            model = ALGORITHMS[cls.algorithm].load(archive, device="cpu")
        except (OSError, ValueError, KeyError) as error:
            raise AgentError(f"cannot load {archive}: {one_line(error)}") from None
        trusted = cls(tuple(record["feature_names"]), model, **settings)
        converted = folder / ".converted"
        trusted.save(converted)
        try:
            rebuilt = cast(SB3Policy, cls.load(converted))
            observation_shape = trusted.policy.observation_space.shape
            assert observation_shape is not None  # a Box: the policies here observe vectors
            batch = np.random.default_rng(0).normal(0.0, 2.0, (256, observation_shape[0]))
            batch = batch.astype(np.float32)
            before, after = trusted.policy.state_dict(), rebuilt.policy.state_dict()
            if list(before) != list(after) or not all(torch.equal(before[k], after[k]) for k in before) or \
                    not np.array_equal(trusted.policy.predict(batch, deterministic=True)[0],
                                       rebuilt.policy.predict(batch, deterministic=True)[0]):
                raise AgentError(f"{archive}: the converted policy does not decide as the archive's; the folder "
                                 "is left as it was")
            (converted / MODEL_FILE).replace(folder / MODEL_FILE)
            (converted / AGENT_FILE).replace(folder / AGENT_FILE)
            archive.unlink()
        finally:
            for leftover in converted.glob("*"):
                leftover.unlink()
            converted.rmdir()


def policy_to_json(policy: BasePolicy, algorithm: str) -> dict[str, Any]:
    """Plain-JSON description of a policy network, which :func:`policy_from_json` rebuilds: its class, spaces
    and constructor arguments (classes by name from :data:`NAMED_CLASSES`); AgentError for a policy that
    cannot be described so (another class, a custom activation...)."""
    name, known = type(policy).__name__, POLICY_CLASSES.get(algorithm, {})
    if known.get(name) is not type(policy):
        raise AgentError(f"cannot save a {algorithm} policy of class {name}: agent.json describes only {list(known)}")
    arguments = dict(policy._get_constructor_parameters())
    if hasattr(policy, "share_features_extractor"):  # not among SB3's own constructor parameters
        arguments["share_features_extractor"] = bool(policy.share_features_extractor)
    observation_space, action_space = arguments.pop("observation_space"), arguments.pop("action_space")
    arguments.pop("lr_schedule", None)  # only shapes the optimiser of training
    kwargs = {}
    for key, value in arguments.items():
        if key in NAMED_CLASSES:
            names = {cls: cls_name for cls_name, cls in NAMED_CLASSES[key].items()}
            if value not in names:
                raise AgentError(f"cannot save a policy with {key}={value!r}: agent.json names only "
                                 f"{sorted(NAMED_CLASSES[key])}")
            kwargs[key] = names[value]
        else:
            kwargs[key] = _plain(key, value)
    return {"class": name, "observation_space": space_to_json(observation_space),
            "action_space": space_to_json(action_space), "kwargs": kwargs}


def policy_from_json(spec: Any, algorithm: str, source: Path) -> BasePolicy:
    """The policy network :func:`policy_to_json` described, with fresh weights; AgentError naming ``source``
    for a class or argument outside the fixed lists."""
    if not isinstance(spec, dict) or set(spec) != {"class", "observation_space", "action_space", "kwargs"}:
        raise AgentError(f"{source}: settings['policy'] must hold class, observation_space, action_space and "
                         "kwargs")
    classes = POLICY_CLASSES[algorithm]
    if spec["class"] not in classes:
        raise AgentError(f"{source}: a {algorithm} agent's policy is a {' or '.join(classes)}, not "
                         f"{spec['class']!r} (the file of another algorithm?)")
    policy_class = classes[spec["class"]]
    if not isinstance(spec["kwargs"], dict):
        raise AgentError(f"{source}: settings['policy']['kwargs'] must be an object")
    accepted = set(inspect.signature(policy_class.__init__).parameters) - {
        "self", "observation_space", "action_space", "lr_schedule"}
    kwargs: dict[str, Any] = {}
    for key, value in spec["kwargs"].items():
        if key not in accepted:
            raise AgentError(f"{source}: {policy_class.__name__} takes no argument {key!r}")
        if key in NAMED_CLASSES:
            if not isinstance(value, str) or value not in NAMED_CLASSES[key]:
                raise AgentError(f"{source}: {key} must be one of {sorted(NAMED_CLASSES[key])}, got {value!r}")
            kwargs[key] = NAMED_CLASSES[key][value]
        else:
            kwargs[key] = value
    observation_space = space_from_json(spec["observation_space"], source)
    action_space = space_from_json(spec["action_space"], source)
    try:
        return policy_class(observation_space, action_space, _no_learning, **kwargs)
    except (TypeError, ValueError, KeyError, IndexError, AttributeError, AssertionError, RuntimeError) as error:
        raise AgentError(f"{source}: cannot build the {policy_class.__name__} it describes "
                         f"({type(error).__name__}: {one_line(error)})") from None


def _no_learning(_progress: float) -> float:
    return 0.0  # the learning rate of the optimiser a policy builds; a loaded policy does not learn


def _check_spaces(cls: type[SB3Policy], policy: BasePolicy, n_inputs: int | None, source: Path) -> None:
    observation, action = policy.observation_space, policy.action_space
    if n_inputs is not None and (not isinstance(observation, spaces.Box) or observation.shape != (n_inputs,)):
        raise AgentError(f"{source}: the policy observes {observation}, not {n_inputs} stacked features")
    if cls.task == "adhesion" and not isinstance(action, spaces.Discrete):
        raise AgentError(f"{source}: an adhesion policy names a class (a Discrete action), not {action}")
    if cls.task == "traction" and not (isinstance(action, spaces.Box) and action.shape == (1,)):
        raise AgentError(f"{source}: a traction policy gives one continuous action, not {action}")


def space_to_json(space: spaces.Space) -> dict[str, Any]:
    """A Discrete or Box space as plain JSON (infinite bounds as "inf" / "-inf")."""
    if isinstance(space, spaces.Discrete):
        return {"type": "Discrete", "n": int(space.n), "start": int(space.start)}
    if isinstance(space, spaces.Box) and str(space.dtype) in BOX_DTYPES:
        def bounds(values: np.ndarray) -> list[Any]:
            return [float(v) if np.isfinite(v) else ("inf" if v > 0 else "-inf") for v in values.ravel()]
        return {"type": "Box", "shape": list(space.shape), "low": bounds(space.low), "high": bounds(space.high),
                "dtype": str(space.dtype)}
    raise AgentError(f"cannot save a policy over the space {space}: only Discrete and float Box spaces")


def space_from_json(spec: Any, source: Path) -> spaces.Space:
    """The space :func:`space_to_json` described; AgentError naming ``source`` otherwise."""
    kind = spec.get("type") if isinstance(spec, dict) else None
    if kind == "Discrete" and set(spec) == {"type", "n", "start"} and _integer(spec["n"]) and spec["n"] >= 1 \
            and _integer(spec["start"]):
        return spaces.Discrete(spec["n"], start=spec["start"])
    if kind == "Box" and set(spec) == {"type", "shape", "low", "high", "dtype"} and spec["dtype"] in BOX_DTYPES \
            and isinstance(spec["shape"], list) and all(_integer(n) and n >= 0 for n in spec["shape"]):
        shape = tuple(spec["shape"])
        try:
            low, high = (np.array([_bound(v) for v in spec[key]], dtype=spec["dtype"]).reshape(shape)
                         for key in ("low", "high"))
        except (TypeError, ValueError):
            raise AgentError(f"{source}: the bounds of a Box space must be {int(np.prod(shape))} numbers, "
                             '"inf" or "-inf" each') from None
        if np.any(low > high):
            raise AgentError(f"{source}: a Box space's low bound exceeds its high bound")
        return spaces.Box(low, high, shape=shape, dtype=spec["dtype"])
    raise AgentError(f"{source}: {one_line(spec, 120)} is not a saved Discrete or Box space")


def _integer(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _bound(value: Any) -> float:
    if value in ("inf", "-inf"):
        return float(value)
    if isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value):
        return float(value)
    raise AgentError(f"{value!r} is not a bound")


def _plain(key: str, value: Any) -> Any:
    """``value`` as plain JSON (tuples as lists); AgentError if it holds anything else (a class, a function)."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, (int, float, np.integer, np.floating)):
        number = value.item() if isinstance(value, np.generic) else value
        if isinstance(number, float) and not np.isfinite(number):
            raise AgentError(f"cannot save a policy with {key}={value!r}: not a finite number")
        return number
    if isinstance(value, (list, tuple)):
        return [_plain(key, v) for v in value]
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        return {k: _plain(key, v) for k, v in value.items()}
    raise AgentError(f"cannot save a policy with {key}={value!r}: agent.json holds only plain values and the "
                     f"classes of {sorted(NAMED_CLASSES)} by name")


def _native(env_id: str, n_envs: int, options: dict[str, Any]) -> WheelRailVectorEnv:
    import gymnasium as gym

    env = gym.make_vec(env_id, num_envs=n_envs, **options).unwrapped
    assert isinstance(env, WheelRailVectorEnv), f"{env_id} is not one of wheelrail's vector environments"
    return env


def env_feature_names(env_id: str, options: dict[str, Any]) -> tuple[str, ...]:
    return _native(env_id, 1, options).feature_names


def change_cost_options(penalty: float) -> dict[str, Any]:
    """Environment options of a learned cost on class changes (issue #17's flicker): the previous answer in the
    observation (fed back by the deployed policy, :attr:`SB3Policy.feedback`) and ``penalty`` off the reward
    on each change of answer."""
    return {"observe_previous_estimate": True, "change_penalty": float(penalty)}


#: The estimators' change penalties, chosen on training-condition validation (5 seeds of each of 1, 2 and 4): the
#: largest whose accuracy stays within 0.03 of the same algorithm's without a change cost. PPO 1: 0.668 against
#: 0.690, changes on a steady rail 7.1 a minute against 31.8. DQN 2: 0.736 against 0.725, 3.7 a minute against
#: 37.8 (docs/agents.md, "A learned cost on changes"). ``--option change_penalty=0 --option
#: observe_previous_estimate=false`` trains without it.
CHANGE_PENALTIES: dict[str, float] = {"ppo": 1.0, "dqn": 2.0}


class PPOEstimator(SB3Policy):
    """PPO naming the adhesion class."""

    kind = "ppo"
    task = "adhesion"
    algorithm = "ppo"
    env_id = "WheelRail/AdhesionEstimation-v0"
    # an estimate does not change what comes next, so a short horizon (gamma 0.5) only lowers the variance
    defaults = PolicyConfig(timesteps=300_000, env_options=change_cost_options(CHANGE_PENALTIES["ppo"]),
                            hyperparameters={
        "n_steps": 128, "batch_size": 512, "n_epochs": 5, "learning_rate": 3e-4, "gamma": 0.5, "gae_lambda": 0.9,
        "ent_coef": 0.01, "policy_kwargs": {"net_arch": [128, 128]}})

    def _format(self, actions: np.ndarray) -> np.ndarray:
        return actions.astype(np.int64).reshape(-1)


class DQNEstimator(PPOEstimator):
    """DQN naming the adhesion class."""

    kind = "dqn"
    algorithm = "dqn"
    defaults = PolicyConfig(timesteps=150_000, env_options=change_cost_options(CHANGE_PENALTIES["dqn"]),
                            hyperparameters={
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
    changes: dict[str, Any] = {k: v for k, v in (("timesteps", timesteps), ("n_envs", n_envs)) if v is not None}
    return replace(config, **changes)


__all__ = ["CHANGE_PENALTIES", "FED_BACK_OPTIONS", "SB3Policy", "PPOEstimator", "DQNEstimator", "PPOTraction",
           "PolicyConfig", "change_cost_options", "with_budget"]
