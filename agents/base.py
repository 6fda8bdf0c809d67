"""The one interface every agent shares: predict from a batch of observations, save to a folder, load from it.

An agent answers one task: ``"adhesion"`` (AdhesionEstimation: a class index per observation, and optionally
an estimate of the peak adhesion) or ``"traction"`` (TractionControl / BrakingControl: an action in [-1, 1],
the multiplier of the driver's demand being (a + 1) / 2). evaluate.py treats every agent alike through this
class, so a user's own agent plugs in by subclassing it (docs/agents.md shows one).

Observations come as a batch ``(B, n_features)`` over B independent episodes, in the environment's feature
order (``env.feature_names``). ``episode_start`` (B,) marks the rows whose episode begins with this
observation, so that agents with memory (a history, a slip-protection state) forget the previous episode,
as stable-baselines3's ``predict(..., episode_start=...)`` does. ``info`` is the environments' truth dict of
arrays (fleet.StepSummary.info); only the oracle may read it.

A saved agent is a folder holding ``agent.json`` (its kind, task, feature names, settings, and the sha256 of
each model file) and whatever model files the kind needs (:attr:`Agent.model_files`); :func:`agents.load_agent`
reads the kind and dispatches. Loading never runs code from the folder: agent.json is strict JSON, every model
file must match the hash agent.json records for it before it is read, and the model files are tensors read
with ``torch.load(weights_only=True)``, which refuses anything but tensors and plain containers. Every
failure is an :class:`AgentError` naming the file (docs/agents.md, "Loading is safe").
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any, ClassVar, Mapping

import numpy as np

from wheelrail_env.errors import InputShapeError, WheelrailError
from wheelrail_env.physics.params import MODELS

TASKS = ("adhesion", "traction")
#: File every saved agent folder holds.
AGENT_FILE = "agent.json"
#: agent.json's field of model-file hashes: {file name: sha256 hex digest}.
FILES_FIELD = "files"
#: Sub-folder of a saved :class:`Wrapper` that holds the wrapped agent.
INNER_FOLDER = "inner"


class AgentError(WheelrailError, ValueError):
    """An agent cannot be built, loaded or used as asked (a missing or foreign folder, mismatched features)."""


def as_batch(observation: Any, n_features: int) -> tuple[np.ndarray, bool]:
    """(B, n_features) float64 view of one observation (n_features,) or a batch, and whether it was a single
    one; InputShapeError on another shape or on NaN / infinite values."""
    values = np.asarray(observation, dtype=np.float64)
    single = values.ndim == 1
    values = values.reshape(1, -1) if single else values
    if values.ndim != 2 or values.shape[1] != n_features:
        raise InputShapeError(f"observations must have shape ({n_features},) or (B, {n_features}), got "
                              f"{np.shape(observation)}")
    if not np.all(np.isfinite(values)):
        raise InputShapeError("observations must be finite (no NaN or infinity)")
    return values, single


def episode_mask(episode_start: Any, batch: int) -> np.ndarray:
    """(batch,) bool of rows starting an episode; None means none of them."""
    if episode_start is None:
        return np.zeros(batch, dtype=bool)
    mask = np.asarray(episode_start, dtype=bool).reshape(-1)
    if mask.size == 1 and batch > 1:
        mask = np.full(batch, bool(mask[0]))
    if mask.shape != (batch,):
        raise InputShapeError(f"episode_start must hold one flag per observation ({batch}), got {mask.shape}")
    return mask


class Agent(ABC):
    """Maps observations to decisions; see the module docstring for the conventions."""

    kind: ClassVar[str]
    """Registry name (train.py's --agent, agent.json's "kind")."""
    task: ClassVar[str]
    """"adhesion" or "traction"."""
    needs_training: ClassVar[bool] = True
    """False for fixed rules (the WSP baselines): they are built, not trained."""
    model_files: ClassVar[tuple[str, ...]] = ()
    """Files :meth:`_save_model` writes beside agent.json; agent.json records their sha256 and loading
    checks it before reading them."""

    def __init__(self, feature_names: tuple[str, ...]) -> None:
        self.feature_names = tuple(feature_names)
        self.env_model: str | None = None
        """The wheelset model (EnvConfig.model, "paper" or "realistic") the agent was trained on, recorded in
        agent.json by train.py; its episodes must run the same model (:attr:`required_env_options`). None for
        the rules, which answer any model."""

    @property
    def n_features(self) -> int:
        return len(self.feature_names)

    @property
    def required_env_options(self) -> dict[str, Any]:
        """Environment options the episodes it answers must have (the IMM agent needs ``imm=True``, so that
        the environment runs the IMM beside the bank); evaluate.py records with every agent's. None by
        default beyond the wheelset model it was trained on (:attr:`env_model`): the observation alone
        suffices."""
        return {} if self.env_model is None else {"model": self.env_model}

    @property
    def regresses_peak(self) -> bool:
        """Whether :meth:`predict_peak` gives an estimate of the peak adhesion."""
        return False

    @abstractmethod
    def predict(self, observation: Any, *, episode_start: Any = None,
                info: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Decisions for a batch of observations: class indices (B,) int64 for "adhesion", actions (B, 1)
        float32 in [-1, 1] for "traction" (one observation gives one decision, without the batch axis)."""

    def predict_peak(self, observation: Any) -> np.ndarray:
        """Estimated peak adhesion (-) of each observation's rail, from the latest :meth:`predict` call's
        state; only agents whose :attr:`regresses_peak` is True implement it."""
        raise AgentError(f"agent {self.kind!r} does not estimate the peak adhesion")

    def describe(self) -> str:
        """A readable account of the agent (its rules, its network, its settings)."""
        return f"{self.kind} ({self.task}) on features {', '.join(self.feature_names)}"

    # -- persistence ---------------------------------------------------------------------------------------
    def settings(self) -> dict[str, Any]:
        """What agent.json records besides kind, task and features (JSON-serialisable)."""
        return {}

    def save(self, folder: str | Path) -> Path:
        """Write the agent into ``folder`` (created): its model files, then agent.json with their sha256;
        returns the folder."""
        folder = Path(folder)
        record = {"kind": self.kind, "task": self.task, "feature_names": list(self.feature_names),
                  "settings": self.settings()}
        if self.env_model is not None:
            record["env_model"] = self.env_model
        _dumps(record, folder)  # a setting JSON cannot hold fails here, before anything is written
        folder.mkdir(parents=True, exist_ok=True)
        self._save_model(folder)
        record[FILES_FIELD] = {name: file_sha256(folder / name) for name in self.model_files}
        (folder / AGENT_FILE).write_text(_dumps(record, folder))
        return folder

    def _save_model(self, folder: Path) -> None:  # noqa: B027 - a hook: most rules have no model file
        """Write the :attr:`model_files` (none by default)."""

    @classmethod
    def load(cls, folder: str | Path) -> "Agent":
        """The agent saved in ``folder`` by :meth:`save`; AgentError naming the file on any problem (a missing
        or malformed agent.json, another kind, a model file missing or not matching its recorded sha256, a file
        that is not what the kind writes, settings that do not fit)."""
        folder = Path(folder)
        record = read_record(folder)
        if record["kind"] != cls.kind:
            raise AgentError(f"{folder / AGENT_FILE} holds a {record['kind']!r} agent, not a {cls.kind!r} one")
        if record["task"] != cls.task:
            raise AgentError(f"{folder / AGENT_FILE}: a {cls.kind!r} agent answers the {cls.task!r} task, not "
                             f"{record['task']!r}")
        cls._check_folder(folder)
        files = read_model_files(folder, record, cls.model_files)
        env_model = record.get("env_model")
        if env_model is not None and env_model not in MODELS:
            raise AgentError(f"{folder / AGENT_FILE}: env_model must be one of {', '.join(MODELS)}, got {env_model!r}")
        try:
            agent = cls._from_record(folder, tuple(record["feature_names"]), record["settings"], files)
            agent._restore_env_model(env_model)
            return agent
        except AgentError as error:
            if str(folder) in str(error):
                raise
            raise AgentError(f"cannot load {folder / AGENT_FILE}: {one_line(error)}") from None
        except (TypeError, ValueError, KeyError, IndexError, AttributeError) as error:
            raise AgentError(f"cannot load {folder / AGENT_FILE}: its settings do not fit a {cls.kind!r} agent "
                             f"({type(error).__name__}: {one_line(error)})") from None

    def _restore_env_model(self, env_model: str | None) -> None:
        """Set the wheelset model a loaded agent.json records (:meth:`load`'s hook)."""
        self.env_model = env_model

    @classmethod  # noqa: B027 - a hook, empty by default
    def _check_folder(cls, folder: Path) -> None:
        """AgentError if ``folder`` holds a file the kind refuses to sit beside its agent (none by default)."""

    @classmethod
    def _from_record(cls, folder: Path, feature_names: tuple[str, ...], settings: dict[str, Any],
                     files: Mapping[str, bytes]) -> "Agent":
        """The agent of a checked record; ``files`` holds the contents of the :attr:`model_files`, already
        checked against their sha256 (read them from there, not from the folder)."""
        return cls(feature_names, **settings)

    @classmethod
    def _trust(cls, folder: Path, record: dict[str, Any]) -> None:
        """Make a folder that the user trusts loadable (:func:`agents.trust_folder`): record the sha256 of its
        model files as they are. The SB3 policies first convert a stable-baselines3 model.zip."""
        for name in cls.model_files:
            if not (folder / name).is_file():
                raise AgentError(f"{folder} lacks {name}, the model file of a {cls.kind!r} agent")
        record = dict(record)
        record[FILES_FIELD] = {name: file_sha256(folder / name) for name in cls.model_files}
        (folder / AGENT_FILE).write_text(_dumps(record, folder))

    def check_features(self, feature_names: tuple[str, ...]) -> None:
        """AgentError unless an environment's features are the ones this agent was built for."""
        if tuple(feature_names) != self.feature_names:
            raise AgentError(f"agent {self.kind!r} was built for features {list(self.feature_names)}, but the "
                             f"environment observes {list(feature_names)}; make the environment with the same "
                             "observation option")


class Wrapper(Agent):
    """An agent around another (agents/stability.py's rule that holds an estimate, agents/guard.py's guard that
    limits a command), saved as a folder whose agent.json settings hold exactly the wrapper's own
    :attr:`setting` and ``"inner"``, with the wrapped agent saved whole in the ``inner`` sub-folder."""

    setting: ClassVar[str]
    """The settings key of what the wrapper adds ("rule", "guard")."""
    agent: "Agent"

    @property
    def required_env_options(self) -> dict[str, Any]:
        """The wrapped agent's: a wrapper answers the same episodes."""
        return self.agent.required_env_options

    def _restore_env_model(self, env_model: str | None) -> None:
        """The wrapped agent's wheelset model, which the wrapper's agent.json may only repeat: AgentError where
        it records another (an edited file), which would otherwise hide the model the inner agent learned on."""
        inner = self.agent.env_model
        if env_model is not None and env_model != inner:
            raise AgentError(f"it records env_model {env_model!r}, but its inner agent learned on {inner!r}")
        self.env_model = inner

    def save(self, folder: str | Path) -> Path:
        """Save the wrapped agent into ``folder/inner``, then the wrapper into ``folder/agent.json``."""
        folder = Path(folder)
        self.agent.save(folder / INNER_FOLDER)
        return super().save(folder)

    @classmethod
    def _load_inner(cls, folder: Path, settings: dict[str, Any]) -> "Agent":
        """The wrapped agent of a saved wrapper, loaded with every check of :func:`agents.load_agent`; AgentError
        when the settings are not exactly the wrapper's setting and ``"inner"``, or the inner agent is a wrapper
        of the same kind."""
        from . import load_agent  # the package's loader dispatches on kind, so it sits above this module

        if set(settings) != {cls.setting, "inner"} or settings["inner"] != INNER_FOLDER:
            raise AgentError(f"{folder / AGENT_FILE}: a {cls.kind} agent's settings are its {cls.setting} and "
                             f"\"inner\": {INNER_FOLDER!r}")
        if read_record(folder / INNER_FOLDER)["kind"] == cls.kind:  # refused before it is loaded: no deep chain
            raise AgentError(f"{folder / INNER_FOLDER}: a {cls.kind} agent does not wrap another {cls.kind} agent")
        return load_agent(folder / INNER_FOLDER)


def read_record(folder: str | Path) -> dict[str, Any]:
    """agent.json of a saved agent folder; AgentError if it is missing or malformed (strict JSON: NaN and
    infinity are refused)."""
    path = Path(folder) / AGENT_FILE
    try:
        record = json.loads(path.read_text(), parse_constant=_refuse_constant)
    except FileNotFoundError:
        raise AgentError(f"{folder} is not a saved agent: {path} does not exist") from None
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as error:
        raise AgentError(f"cannot read {path}: {error}") from None
    if not isinstance(record, dict) or not {"kind", "task", "feature_names"} <= set(record):
        raise AgentError(f"{path} must hold an object with kind, task and feature_names")
    if not isinstance(record["kind"], str) or not isinstance(record["task"], str):
        raise AgentError(f"{path}: kind and task must be strings")
    features = record["feature_names"]
    if not isinstance(features, list) or not all(isinstance(name, str) for name in features):
        raise AgentError(f"{path}: feature_names must be a list of strings")
    record.setdefault("settings", {})
    if not isinstance(record["settings"], dict):
        raise AgentError(f"{path}: settings must be an object")
    return record


def file_sha256(path: Path) -> str:
    """sha256 hex digest of a file."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def read_model_files(folder: Path, record: Mapping[str, Any], expected: tuple[str, ...]) -> dict[str, bytes]:
    """Contents of the model files ``expected`` of a saved agent, each checked against the sha256 agent.json
    records for it; AgentError naming the file if one is missing, or if agent.json records no hashes (a folder
    saved before they were written: :func:`agents.trust_folder` records them for a folder one trusts) or other
    files than the kind writes."""
    path = folder / AGENT_FILE
    hashes = record.get(FILES_FIELD)
    if hashes is None:
        raise AgentError(f"{path} records no sha256 of the agent's model files (\"{FILES_FIELD}\"), so they "
                         f"cannot be checked; if you trust {folder} (saved by an older wheelrail), "
                         f"agents.trust_folder({str(folder)!r}) records them")
    if not isinstance(hashes, dict) or not all(isinstance(v, str) for v in hashes.values()):
        raise AgentError(f"{path}: \"{FILES_FIELD}\" must map file names to sha256 hex digests")
    if set(hashes) != set(expected):
        raise AgentError(f"{path} records the files {sorted(hashes)}, but a {record['kind']!r} agent is saved "
                         f"with {sorted(expected)}")
    contents = {}
    for name in expected:
        try:
            content = (folder / name).read_bytes()
        except OSError as error:
            raise AgentError(f"cannot read {folder / name}: {error.strerror or error}") from None
        if hashlib.sha256(content).hexdigest() != hashes[name].lower():
            raise AgentError(f"{folder / name} does not match the sha256 that {path} records for it: the file "
                             "was changed or replaced after the agent was saved; it is not loaded")
        contents[name] = content
    return contents


def finite_number(value: Any) -> bool:
    """Whether ``value`` is what a numeric setting read from JSON must be: an int or a float (not a bool) that
    is finite as a float (an integer too large for one, which JSON can hold, is not)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def check_finite(name: str, values: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """``values`` as a float64 array; AgentError unless all finite and, when given, of ``shape``."""
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise AgentError(f"{name} must be numbers") from None
    if shape is not None and array.shape != shape:
        raise AgentError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise AgentError(f"{name} must be finite (no NaN or infinity)")
    return array


def read_state_dict(path: Path, content: bytes) -> dict[str, Any]:
    """The tensors of a model file written by ``torch.save(module.state_dict())``, read with torch's
    weights-only reader (which refuses any pickled object but tensors and plain containers, so reading runs
    no code from the file); AgentError naming ``path`` if it is anything else."""
    import io
    import warnings

    import torch

    try:
        with warnings.catch_warnings():  # a foreign file's (pickle protocol...) would break the one-line error
            warnings.simplefilter("ignore")
            state = torch.load(io.BytesIO(content), map_location="cpu", weights_only=True)
    except Exception as error:  # noqa: BLE001 - whatever the reader makes of a foreign file, it is refused
        # torch's message is a page of advice (to load with weights_only=False: not here); keep its reason
        reason = re.search(r"WeightsUnpickler error:\s*(.*?)(?: Please use|\n\n|$)", str(error), re.S)
        raise AgentError(f"cannot load {path}: it is not a plain state dict of tensors; torch's weights-only "
                         f"reader refused it ({type(error).__name__}: "
                         f"{one_line(reason.group(1) if reason else error, 160)})") from None
    if not isinstance(state, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor)
                                              for k, v in state.items()):
        raise AgentError(f"cannot load {path}: it must hold a state dict (tensors by parameter name)")
    for name, tensor in state.items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise AgentError(f"cannot load {path}: its tensor {name!r} holds NaN or infinity")
    return state


def load_weights(module: Any, path: Path, content: bytes) -> None:
    """Load a model file's state dict (:func:`read_state_dict`) into ``module``, every parameter and buffer
    present with its shape; AgentError naming ``path`` otherwise (a file of another network)."""
    state = read_state_dict(path, content)
    expected = module.state_dict()
    missing, unexpected = sorted(set(expected) - set(state)), sorted(set(state) - set(expected))
    if missing or unexpected:
        raise AgentError(f"cannot load {path}: it holds another network's weights (missing {missing[:4]}"
                         f"{'...' if len(missing) > 4 else ''}, unexpected {unexpected[:4]}"
                         f"{'...' if len(unexpected) > 4 else ''})")
    shapes = [f"{k} {tuple(state[k].shape)} instead of {tuple(v.shape)}" for k, v in expected.items()
              if state[k].shape != v.shape or state[k].dtype != v.dtype]
    if shapes:
        raise AgentError(f"cannot load {path}: weights of the wrong shape or type ({'; '.join(shapes[:3])})")
    module.load_state_dict(state, strict=True)


def one_line(error: Any, limit: int = 300) -> str:
    """A message on one line (a foreign exception's may span several), at most ``limit`` characters."""
    text = " ".join(str(error).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _refuse_constant(name: str) -> float:
    raise AgentError(f"{name} is not JSON (numbers must be finite)")


def _dumps(record: Mapping[str, Any], folder: Path) -> str:
    try:
        return json.dumps(record, indent=2, allow_nan=False) + "\n"
    except (TypeError, ValueError) as error:
        raise AgentError(f"cannot save the agent to {folder / AGENT_FILE}: {error}") from None
