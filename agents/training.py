"""Training any agent kind into a run folder: what train.py runs.

A run folder holds the agent (agent.json and its model files, loadable with :func:`agents.load_agent`),
``train_config.json`` (kind, seed, budget, environment options, package versions), the training curve as
``curve.csv`` and ``curve.png`` and ``metrics.json``, the agent's figures on validation episodes: training
conditions, seeds apart from training's (agents/seeds.py: training and validation blocks per run seed, disjoint by
construction). The held-out conditions are never touched here: an environment option that would draw them (split,
heldout_conditions, any option naming a held-out set) is refused before any work (:func:`check_training_options`).

Budgets (defaults fit in a few minutes each on 2 cores, see docs/agents.md for the measured times):

* threshold, classifier, imm: ``episodes`` recorded training episodes (30 s each), ``validation_episodes``
  more (the IMM's recorded with ``imm=True``); the threshold classifier's and the IMM agent's curve is their
  validation accuracy as they are calibrated on more and more of them, the classifier's one row per epoch;
* ppo, dqn, ppo-wsp: ``timesteps`` decisions, validated and checkpointed every ``eval_every``;
* the WSP baselines are rules: their folder is written and validated, nothing is trained.

The folder is written whole or not at all (:func:`wheelrail_env._output.output_folder`): training runs in a
hidden sibling ``.NAME.tmp-<run id>`` that replaces ``out`` only once every file is written and flushed, with
``run.json`` (run id, sha256 of every file) beside the agent; a second run on the same folder fails at once,
and an unwritable destination fails before any training.
"""

from __future__ import annotations

import csv
import json
import platform
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any, Callable

import numpy as np
from tqdm import tqdm

from wheelrail_env._output import naming, output_folder
from wheelrail_env.envs.config import make_config
from wheelrail_env.envs.observation import observation_names
from wheelrail_env.envs.tasks import class_names
from wheelrail_env.estimation.filters import paper_designs

from . import AGENTS
from .base import Agent, AgentError
from .classifier import ClassifierConfig, TorchClassifier
from .data import Episodes, record_episodes
from .evaluation import estimation_metrics, run_estimator, run_traction, traction_metrics
from .heldout import check_training_options
from .imm import MOVING_CONDITIONS, IMMAgent, estimate_likelihood_scale
from .policies import FED_BACK_OPTIONS, PolicyConfig, PPOEstimator, SB3Policy
from .seeds import check_run_seed, run_block, seeds_consumed
from .seeking import SeekingWSP, vehicle_spin_factor
from .threshold import ThresholdClassifier
from .wsp import ReactiveWSP

#: Default recorded episodes of the supervised agents.
TRAIN_EPISODES = 1024
VALIDATION_EPISODES = 256
#: Episodes the traction baselines are validated on.
TRACTION_VALIDATION_EPISODES = 64
#: What a training run writes in its folder (any kind): a folder holding only these may be replaced by one.
RUN_FILES = ("agent.json", "model.pt", "policy.pt", "model.zip", "checkpoints", "train_config.json", "curve.csv",
             "curve.png", "metrics.json")


#: Episodes recorded per chunk (one native vector env each).
RECORD_CHUNK = 256


def _record(episodes: int, seed: int, workers: int, purpose: str, options: dict[str, Any]) -> Episodes:
    """``episodes`` recorded episodes from run seed ``seed``'s block of ``purpose`` (agents/seeds.py)."""
    envs = min(RECORD_CHUNK, episodes)
    first = run_block(purpose, seed, seeds_consumed(episodes, envs)).start
    with tqdm(total=episodes, desc=f"recording {purpose} episodes", unit="episode") as bar:
        return record_episodes(episodes=episodes, envs=envs, seed=first, workers=workers, progress=bar.update,
                               **options)


def _estimation_figures(agent: Agent, validation: Episodes, n_classes: int) -> dict[str, Any]:
    estimates, peaks = run_estimator(agent, validation)
    return estimation_metrics(estimates, peaks, validation, n_classes)


def _train_threshold(seed: int, episodes: int, validation_episodes: int, workers: int, options: dict[str, Any]
                     ) -> tuple[Agent, list[dict[str, float]], dict[str, Any]]:
    config = make_config(**options)
    train = _record(episodes, seed, workers, "training", options)
    validation = _record(validation_episodes, seed, workers, "validation", options)
    curve = []
    sizes = sorted({max(1, train.n_episodes >> k) for k in range(6)})
    for size in tqdm(sizes, desc="calibrating", unit="subset"):
        agent = ThresholdClassifier.calibrate(train.head(size), config, class_names(config))
        figures = _estimation_figures(agent, validation, config.n_classes)
        curve.append({"training_episodes": size, "validation_accuracy": figures["accuracy"],
                      "validation_unsafe_overestimate_rate": figures["unsafe_overestimate_rate"]})
    return agent, curve, figures


def _train_imm(seed: int, episodes: int, validation_episodes: int, workers: int, options: dict[str, Any]
               ) -> tuple[Agent, list[dict[str, float]], dict[str, Any]]:
    options = {"imm": True, "imm_conditions": MOVING_CONDITIONS, **options}
    if "imm_likelihood_scale" not in options:  # kappa from training-condition episodes of their own seeds
        options["imm_likelihood_scale"] = estimate_likelihood_scale(make_config(**options), seed)
    config = make_config(**options)
    train = _record(episodes, seed, workers, "training", options)
    validation = _record(validation_episodes, seed, workers, "validation", options)
    labels = tuple(f"{d.label} ({d.curve.name}, {d.traction_ratio:.0%} of peak)" for d in paper_designs(config.filter3))
    if config.imm_conditions:  # the moving model set: one model per condition, at the adhesion in use
        labels = tuple(f"{name} (at the adhesion in use)" for name in config.imm_conditions)
    curve = []
    sizes = sorted({max(1, train.n_episodes >> k) for k in range(6)})
    for size in tqdm(sizes, desc="calibrating", unit="subset"):
        agent = IMMAgent.calibrate(train.head(size), config, class_names(config), labels)
        figures = _estimation_figures(agent, validation, config.n_classes)
        curve.append({"training_episodes": size, "validation_accuracy": figures["accuracy"],
                      "validation_unsafe_overestimate_rate": figures["unsafe_overestimate_rate"]})
    return agent, curve, figures


def _train_classifier(seed: int, episodes: int, validation_episodes: int, workers: int, options: dict[str, Any],
                      epochs: int | None, hyperparameters: dict[str, Any],
                      on_validation: Callable[[dict[str, float]], None] | None
                      ) -> tuple[Agent, list[dict[str, float]], dict[str, Any]]:
    config = make_config(**options)
    settings = replace(ClassifierConfig(), **hyperparameters)  # a bad one fails before the recording
    if epochs is not None:
        settings = replace(settings, epochs=epochs)
    train = _record(episodes, seed, workers, "training", options)
    validation = _record(validation_episodes, seed, workers, "validation", options)
    agent = TorchClassifier(train.feature_names, settings, n_classes=config.n_classes,
                            class_names=class_names(config))
    with tqdm(total=settings.epochs, desc="training classifier", unit="epoch") as bar:
        def report(row: dict[str, float]) -> None:
            bar.update(1)
            bar.set_postfix(accuracy=f"{row['validation_accuracy']:.3f}")
            if on_validation is not None:
                on_validation(dict(row))
        curve = agent.fit(train, validation, seed=seed, on_epoch=report)
    return agent, curve, _estimation_figures(agent, validation, config.n_classes)


def policy_config(cls: type[SB3Policy], timesteps: int | None = None, options: dict[str, Any] | None = None,
                  hyperparameters: dict[str, Any] | None = None) -> PolicyConfig:
    """The PolicyConfig train_agent trains ``cls`` with: its defaults with ``options`` over its environment
    options, ``hyperparameters`` over its algorithm's keywords and, with ``timesteps``, that budget and a
    validation at least every half of it."""
    config = cls.defaults
    config = replace(config, env_options={**config.env_options, **(options or {})},
                     hyperparameters={**config.hyperparameters, **(hyperparameters or {})},
                     timesteps=timesteps if timesteps is not None else config.timesteps)
    if timesteps is not None:
        config = replace(config, eval_every=min(config.eval_every, max(timesteps // 2, 1)))
    return config


def _train_policy(cls: type[SB3Policy], seed: int, out: Path, workers: int, timesteps: int | None,
                  options: dict[str, Any], hyperparameters: dict[str, Any],
                  on_validation: Callable[[dict[str, float]], None] | None,
                  validation_options: dict[str, Any] | None
                  ) -> tuple[Agent, list[dict[str, float]], dict[str, Any]]:
    config = policy_config(cls, timesteps, options, hyperparameters)
    with tqdm(total=config.timesteps, desc=f"training {cls.kind}", unit="step") as bar:
        agent, curve = cls.train(seed=seed, out=out, config=config, workers=workers, progress=bar.update,
                                 on_validation=on_validation, validation_options=validation_options)
    return agent, curve, _validate(agent, seed, options)


def _validate(agent: Agent, seed: int, options: dict[str, Any]) -> dict[str, Any]:
    """The agent's figures on validation episodes of the training conditions."""
    if agent.task == "adhesion":
        # a policy trained on its previous answer feeds its own back (agents/policies.py): it reads the
        # observation every agent reads, so the validation episodes are recorded without that feature
        options = {key: value for key, value in {**agent.required_env_options, **options}.items()
                   if key not in FED_BACK_OPTIONS}
        config = make_config(**options)
        validation = _record(VALIDATION_EPISODES, seed, 1, "validation", options)
        return _estimation_figures(agent, validation, config.n_classes)
    config = make_config(**{**getattr(agent, "env_options", {}), **options})
    first = run_block("validation", seed, TRACTION_VALIDATION_EPISODES).start
    run = run_traction(agent, TRACTION_VALIDATION_EPISODES, first, config)
    return traction_metrics(run, config)


def build_baseline(kind: str, options: dict[str, Any] | None = None) -> Agent:
    """A WSP baseline for TractionControl with ``options`` (its features; the reactive rule's decision rate; the
    seeking rule's spin factor, of the options' wheelset, which it then records as its :attr:`Agent.env_model`)."""
    config = make_config(**(options or {}))
    names = observation_names(config, drive=True)
    if kind == ReactiveWSP.kind:
        return ReactiveWSP(names, config.slip_threshold, config.slip_cut, config.slip_recovery,
                           config.decision_interval)
    if kind == SeekingWSP.kind:
        seeking = SeekingWSP(names, spin_factor=vehicle_spin_factor(config.plant_params),
                             decision_interval=config.decision_interval)
        if seeking.spin_factor > 0:  # it reads this vehicle's spin: its episodes must run this wheelset model
            seeking.env_model = config.model
        return seeking
    return AGENTS[kind](names)


def check_fed_back_options(kind: str, options: dict[str, Any]) -> None:
    """AgentError unless ``options`` ask for the previous answer in the observation only of an RL estimator
    naming a class (ppo, dqn), which feeds its own answer back when deployed (agents/policies.py): a supervised
    agent would learn from a recording's idle answers, and a continuous estimate has no class to feed back."""
    if not options.get("observe_previous_estimate"):
        return
    if not issubclass(AGENTS[kind], PPOEstimator):
        raise AgentError(f"observe_previous_estimate is for the RL estimators (ppo, dqn), which feed their own "
                         f"previous answer back; {kind} would learn from a recording's idle answers")
    if options.get("action_type", "discrete") != "discrete":
        raise AgentError("observe_previous_estimate needs action_type='discrete': the policy feeds back a class")


def train_agent(kind: str, out: str | Path, seed: int = 0, workers: int = 1, episodes: int | None = None,
                validation_episodes: int | None = None, timesteps: int | None = None, epochs: int | None = None,
                env_options: dict[str, Any] | None = None, hyperparameters: dict[str, Any] | None = None,
                on_validation: Callable[[dict[str, float]], None] | None = None,
                validation_options: dict[str, Any] | None = None) -> dict[str, Any]:
    """Train (or, for a baseline, build) an agent of ``kind`` into the run folder ``out``; returns its
    validation figures (also in ``out/metrics.json``, with the run's id). The folder is replaced whole once
    the run is done, or left as it was if it fails (an OutputError where the folder cannot be written: locked
    by another run, not writable, no space; raised before any training).

    ``hyperparameters`` override the agent's own (the stable-baselines3 algorithm's keywords of the RL
    agents, :class:`ClassifierConfig` fields of the classifier; the other kinds have none);
    ``on_validation`` receives each training-curve row as it is made (the RL agents' validation rounds, the
    classifier's epochs); ``validation_options`` override environment options of the RL agents' validation
    rounds only. A hyper-parameter search (agents/search.py) uses the three; train.py's runs leave them out."""
    if kind not in AGENTS:
        raise AgentError(f"unknown agent kind {kind!r}; choose one of {', '.join(AGENTS)}")
    hyperparameters = dict(hyperparameters or {})
    if hyperparameters and not (kind == TorchClassifier.kind or issubclass(AGENTS[kind], SB3Policy)):
        raise AgentError(f"{kind} has no hyper-parameters, got {sorted(hyperparameters)}")
    single_thread()
    options = dict(env_options or {})
    check_run_seed(seed)
    check_training_options(options)
    check_training_options(dict(validation_options or {}), "validation")
    make_config(**options)  # a bad option fails here, before any work
    check_fed_back_options(kind, options)
    make_config(**{**options, **(validation_options or {})})
    episodes = TRAIN_EPISODES if episodes is None else episodes
    validation_episodes = VALIDATION_EPISODES if validation_episodes is None else validation_episodes
    for purpose, count in (("training", episodes), ("validation", validation_episodes),
                           ("validation", VALIDATION_EPISODES)):  # an overflowing block fails before any work
        run_block(purpose, seed, seeds_consumed(count, RECORD_CHUNK))
    with output_folder(out, "train", known=RUN_FILES) as run:
        metrics = _train_into(run.path, kind, seed, workers, episodes, validation_episodes, timesteps, epochs,
                              options, run.run_id, hyperparameters, on_validation, validation_options)
    return metrics


def _train_into(out: Path, kind: str, seed: int, workers: int, episodes: int, validation_episodes: int,
                timesteps: int | None, epochs: int | None, options: dict[str, Any], run_id: str,
                hyperparameters: dict[str, Any], on_validation: Callable[[dict[str, float]], None] | None,
                validation_options: dict[str, Any] | None) -> dict[str, Any]:
    started = time.perf_counter()
    cls = AGENTS[kind]
    if kind == ThresholdClassifier.kind:
        agent, curve, figures = _train_threshold(seed, episodes, validation_episodes, workers, options)
    elif kind == IMMAgent.kind:
        agent, curve, figures = _train_imm(seed, episodes, validation_episodes, workers, options)
    elif kind == TorchClassifier.kind:
        agent, curve, figures = _train_classifier(seed, episodes, validation_episodes, workers, options, epochs,
                                                  hyperparameters, on_validation)
    elif issubclass(cls, SB3Policy):
        agent, curve, figures = _train_policy(cls, seed, out, workers, timesteps, options, hyperparameters,
                                              on_validation, validation_options)
    else:
        agent, curve = build_baseline(kind, options), []
        figures = _validate(agent, seed, options)
    seconds = time.perf_counter() - started
    if agent.needs_training:
        agent.env_model = make_config(**options).model  # its episodes must run the model it learned on
    agent.save(out)
    budget = {"episodes": episodes, "validation_episodes": validation_episodes, "timesteps": timesteps,
              "epochs": epochs, "workers": workers}
    record = {"kind": kind, "task": agent.task, "seed": seed, "budget": budget, "env_options": jsonable(options),
              "training_seconds": seconds, "machine": platform.processor() or platform.machine(),
              "python": platform.python_version()}
    if hyperparameters:
        record["hyperparameters"] = jsonable(hyperparameters)
    if validation_options:
        record["validation_options"] = jsonable(validation_options)
    if isinstance(agent, SB3Policy):
        record["policy"] = jsonable(asdict(type(agent).defaults))  # "hyperparameters" above: what was changed
    with naming(out / "train_config.json") as path:
        path.write_text(json.dumps(record, indent=2) + "\n")
    write_curve(curve, out)
    metrics = {"kind": kind, "run_id": run_id, "training_seconds": seconds, "validation": figures}
    with naming(out / "metrics.json") as path:
        path.write_text(json.dumps(jsonable(metrics), indent=2) + "\n")
    return metrics


def single_thread() -> None:
    """One torch thread: these networks are small, so a second thread saves little, while two processes each
    running two threads on a 2-core machine crawl (observed: a classifier run that takes about a minute alone
    had not finished after twelve beside a PPO run)."""
    import torch

    torch.set_num_threads(1)


def write_curve(curve: list[dict[str, float]], out: Path) -> None:
    """curve.csv and curve.png of a training curve (nothing for an empty one)."""
    if not curve:
        return
    with naming(out / "curve.csv") as path, open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(curve[0]))
        writer.writeheader()
        writer.writerows(curve)
    from .plots import plot_curve

    with naming(out / "curve.png") as path:
        plot_curve(curve, path)


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars, tuples and NaN made JSON-safe (NaN becomes null)."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None
    if isinstance(value, (str, int, float, bool)) or value is None:
        return value
    return str(value)
