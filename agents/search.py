"""Hyper-parameter search on Ray Tune with the ASHA scheduler: what ``train.py --search FILE.yaml`` runs
(docs/scale.md, "Hyper-parameter search").

The search space is a YAML file (read with ``yaml.safe_load``; examples/search_*.yaml), for example::

    agent: ppo-wsp                 # optional: must be the --agent given
    samples: 8                     # configurations drawn from the space (times every grid_search value)
    seed: 0                        # seed of the draws: the same file draws the same configurations
    hyperparameters:               # the agent's own (the algorithm's keywords; ClassifierConfig fields)
      learning_rate: {loguniform: [1.0e-5, 1.0e-3]}
    env_options:                   # EnvConfig fields
      slip_penalty: {uniform: [0.0, 1.0]}
    budget: {timesteps: 200000}    # train_agent's budget keywords; train.py's flags override them
    scheduler: {grace_period: 1, reduction_factor: 2}

A parameter is a plain value (fixed) or a one-key mapping naming a Ray Tune distribution (DISTRIBUTIONS) with
its arguments as a list (positional) or a mapping (by name); ``choice`` and ``grid_search`` take the list of
values. :func:`parse_space` checks all of it without Ray (unknown keys, parameters the agent does not have,
distributions Tune does not know, bad arguments) and raises :class:`SearchSpaceError`.

Each drawn configuration K is trained once per seed, a Tune trial each, into ``DIR/trial-K/seed-N/`` (the run
folder train_agent writes, whole or not at all). The trials report the agent's validation figure after each
validation round (the RL agents' EvalCallback rounds: ``validation_reward``; the classifier's epochs:
``validation_accuracy``), and ASHA stops the trials whose figure is in the worst part of those that reached the
same round; a stopped trial leaves no run folder. The one-shot agents (threshold, imm, the WSP baselines)
report once, at the end, so ASHA cannot stop them early: their search is a plain random search. When the
space varies a reward weight (REWARD_OPTIONS), the RL agents' validation rounds keep the weight the run would
have had without the search, so that every trial's validation reward is measured with the same reward.

The best configuration is the one whose trials ran to the end on every seed with the highest mean of the last
reported figure; ``DIR/search.json`` holds every trial's configuration, reports, whether ASHA stopped it, its
error if it failed and its final validation figures (metrics.json), and the best configuration with its seeds.
"""

from __future__ import annotations

import itertools
import json
import math
import time
import uuid
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping

from wheelrail_env._output import check_output, write_atomic
from wheelrail_env.errors import WheelrailError

from .sweep import TOKEN, TUNE_FOLDER, SweepError, _first_line, _ray, init_ray, is_complete

#: The search's record in DIR.
SEARCH = "search.json"
#: Ray Tune's distributions: name -> (required arguments, optional arguments with their defaults); the log
#: ones without the `base` argument, which Tune deprecates (it does not change the distribution).
DISTRIBUTIONS: dict[str, tuple[tuple[str, ...], dict[str, Any]]] = {
    "uniform": (("lower", "upper"), {}),
    "quniform": (("lower", "upper", "q"), {}),
    "loguniform": (("lower", "upper"), {}),
    "qloguniform": (("lower", "upper", "q"), {}),
    "randn": ((), {"mean": 0.0, "sd": 1.0}),
    "qrandn": (("mean", "sd", "q"), {}),
    "randint": (("lower", "upper"), {}),
    "qrandint": (("lower", "upper"), {"q": 1}),
    "lograndint": (("lower", "upper"), {}),
    "qlograndint": (("lower", "upper", "q"), {}),
    "choice": (("categories",), {}),
    "grid_search": (("values",), {}),
}
#: The distributions whose lower bound must be positive.
LOG_DISTRIBUTIONS = ("loguniform", "qloguniform", "lograndint", "qlograndint")
#: Top-level keys of a search file.
KEYS = ("agent", "samples", "seed", "hyperparameters", "env_options", "budget", "scheduler")
BUDGET_KEYS = ("episodes", "validation_episodes", "timesteps", "epochs")
SCHEDULER_KEYS = ("grace_period", "reduction_factor")
#: Environment options that only weigh the reward (wheelrail_env/envs/tasks.py).
REWARD_OPTIONS = ("overestimate_penalty", "underestimate_penalty", "slip_penalty", "termination_penalty",
                  "change_penalty")
#: Keywords of a stable-baselines3 algorithm that the agent sets itself.
FIXED_KEYWORDS = ("self", "policy", "env", "seed", "verbose", "device", "tensorboard_log", "_init_setup_model",
                  "replay_buffer_class", "replay_buffer_kwargs", "rollout_buffer_class", "rollout_buffer_kwargs")


class SearchSpaceError(WheelrailError, ValueError):
    """A search file that cannot be searched: not YAML, unknown keys, a parameter the agent does not have, a
    distribution Ray Tune does not know or arguments it cannot take."""


@dataclass(frozen=True)
class Distribution:
    """A Ray Tune distribution by name, with its arguments by name (defaults filled in)."""

    name: str
    args: tuple[tuple[str, Any], ...]

    @property
    def kwargs(self) -> dict[str, Any]:
        """The arguments as keywords of the Tune function of that name."""
        return dict(self.args)


@dataclass(frozen=True)
class SearchSpace:
    """A parsed search file (see the module docstring); parameters are plain values or Distributions."""

    agent: str
    samples: int = 1
    seed: int = 0
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    env_options: dict[str, Any] = field(default_factory=dict)
    budget: dict[str, int] = field(default_factory=dict)
    grace_period: int = 1
    """ASHA: validation rounds every trial runs before it can be stopped."""
    reduction_factor: int = 2
    """ASHA: 1/reduction_factor of the trials reaching a round go on (Tune's default, 4, suits many trials)."""


def agent_hyperparameters(kind: str) -> frozenset[str]:
    """The hyper-parameters a search may set for ``kind``: the stable-baselines3 algorithm's keywords of the
    RL agents (those the agent does not fix itself), ClassifierConfig's fields but ``epochs`` (a budget) of
    the classifier, none for the others."""
    import inspect

    from . import AGENTS
    from .classifier import ClassifierConfig, TorchClassifier
    from .policies import ALGORITHMS, SB3Policy

    cls = AGENTS[kind]
    if kind == TorchClassifier.kind:
        return frozenset(f.name for f in fields(ClassifierConfig)) - {"epochs"}
    if issubclass(cls, SB3Policy):
        parameters = inspect.signature(ALGORITHMS[cls.algorithm].__init__).parameters
        return frozenset(parameters) - set(FIXED_KEYWORDS)
    return frozenset()


def env_option_names() -> frozenset[str]:
    """The EnvConfig fields, the environment options a search may set."""
    from wheelrail_env.envs.config import EnvConfig

    return frozenset(f.name for f in fields(EnvConfig))


def _number(where: str, name: str, value: Any) -> float:
    if isinstance(value, str):  # PyYAML reads 1e-5 (no dot) as a string
        try:
            return float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SearchSpaceError(f"{where}: {name} must be a number, got {value!r}")
    return value


def parse_distribution(where: str, spec: Any) -> Any:
    """A parameter's value: a plain value as it is, a one-key mapping naming a distribution as a
    :class:`Distribution` (its arguments checked)."""
    if not isinstance(spec, Mapping):
        return spec
    if len(spec) != 1:
        raise SearchSpaceError(f"{where}: a distribution is one key naming it ({', '.join(DISTRIBUTIONS)}), "
                               f"got {sorted(map(str, spec))}")
    (name, given), = spec.items()
    if name not in DISTRIBUTIONS:
        raise SearchSpaceError(f"{where}: {name!r} is not a Ray Tune distribution; choose from "
                               f"{', '.join(DISTRIBUTIONS)}")
    required, optional = DISTRIBUTIONS[name]
    if name in ("choice", "grid_search"):
        if not isinstance(given, list) or not given:
            raise SearchSpaceError(f"{where}: {name} takes a non-empty list of values, got {given!r}")
        return Distribution(name, ((required[0], tuple(given)),))
    names = required + tuple(optional)
    if isinstance(given, list):
        if not len(required) <= len(given) <= len(names):
            raise SearchSpaceError(f"{where}: {name} takes {len(required)} to {len(names)} arguments "
                                   f"({', '.join(names)}), got {len(given)}")
        given = dict(zip(names, given))
    if not isinstance(given, Mapping):
        raise SearchSpaceError(f"{where}: {name}'s arguments are a list or a mapping, got {given!r}")
    unknown = sorted(set(map(str, given)) - set(names))
    missing = [n for n in required if n not in given]
    if unknown or missing:
        raise SearchSpaceError(f"{where}: {name} takes {', '.join(names)}" + (f"; unknown {unknown}" if unknown else "")
                               + (f"; missing {missing}" if missing else ""))
    args = {**optional, **{n: _number(where, n, v) for n, v in given.items()}}
    if "lower" in args and not args["lower"] < args["upper"]:
        raise SearchSpaceError(f"{where}: {name} needs lower < upper, got {args['lower']} and {args['upper']}")
    if name in LOG_DISTRIBUTIONS and args["lower"] <= 0:
        raise SearchSpaceError(f"{where}: {name} needs a positive lower bound, got {args['lower']}")
    if "q" in args and args["q"] <= 0 or "sd" in args and args["sd"] <= 0:
        raise SearchSpaceError(f"{where}: {name} needs a positive q and sd, got {args}")
    if name.endswith("randint"):
        for key in ("lower", "upper", "q"):
            if key in args and float(args[key]) != int(args[key]):
                raise SearchSpaceError(f"{where}: {name} needs whole numbers, got {key} {args[key]}")
            if key in args:
                args[key] = int(args[key])
    return Distribution(name, tuple((n, args[n]) for n in names if n in args))


def _positive_int(where: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise SearchSpaceError(f"{where} must be a whole number of at least 1, got {value!r}")
    return value


def _section(source: str, data: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    value = data.get(key) or {}
    if not isinstance(value, Mapping):
        raise SearchSpaceError(f"{source}: {key} must be a mapping, got {value!r}")
    return value


def parse_space(text: str, kind: str, source: str = "the search file") -> SearchSpace:
    """The search space of the YAML ``text`` for agent ``kind``, checked (see the module docstring); raises
    SearchSpaceError naming ``source`` and the key at fault. Needs no Ray."""
    import yaml

    from . import AGENTS

    if kind not in AGENTS:
        raise SearchSpaceError(f"unknown agent kind {kind!r}; choose one of {', '.join(AGENTS)}")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise SearchSpaceError(f"{source} is not valid YAML: {' '.join(str(error).split())}") from None
    if not isinstance(data, Mapping):
        raise SearchSpaceError(f"{source}: a search file is a mapping of {', '.join(KEYS)}, got {data!r}")
    unknown = sorted(set(map(str, data)) - set(KEYS))
    if unknown:
        raise SearchSpaceError(f"{source}: unknown key(s) {unknown}; a search file has {', '.join(KEYS)}")
    if data.get("agent") not in (None, kind):
        raise SearchSpaceError(f"{source} is a search for {data['agent']!r}, not for --agent {kind}")
    hyper, options = _section(source, data, "hyperparameters"), _section(source, data, "env_options")
    allowed = agent_hyperparameters(kind)
    foreign = sorted(set(map(str, hyper)) - allowed)
    if foreign:
        have = f"its hyper-parameters are {', '.join(sorted(allowed))}" if allowed else "it has none"
        raise SearchSpaceError(f"{source}: {kind} has no hyper-parameter(s) {foreign}; {have}")
    foreign = sorted(set(map(str, options)) - env_option_names())
    if foreign:
        raise SearchSpaceError(f"{source}: {foreign} are not environment options (EnvConfig fields)")
    if not hyper and not options:
        raise SearchSpaceError(f"{source}: nothing to search: give hyperparameters or env_options")
    budget, scheduler = _section(source, data, "budget"), _section(source, data, "scheduler")
    for name, section, allowed_keys in (("budget", budget, BUDGET_KEYS), ("scheduler", scheduler, SCHEDULER_KEYS)):
        foreign = sorted(set(map(str, section)) - set(allowed_keys))
        if foreign:
            raise SearchSpaceError(f"{source}: unknown {name} key(s) {foreign}; choose from {', '.join(allowed_keys)}")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SearchSpaceError(f"{source}: seed must be a whole number of at least 0, got {seed!r}")
    return SearchSpace(
        agent=kind, samples=_positive_int(f"{source}: samples", data.get("samples", 1)), seed=seed,
        hyperparameters={k: parse_distribution(f"{source}: hyperparameters.{k}", v) for k, v in hyper.items()},
        env_options={k: parse_distribution(f"{source}: env_options.{k}", v) for k, v in options.items()},
        budget={k: _positive_int(f"{source}: budget.{k}", v) for k, v in budget.items()},
        grace_period=_positive_int(f"{source}: scheduler.grace_period", scheduler.get("grace_period", 1)),
        reduction_factor=_positive_int(f"{source}: scheduler.reduction_factor",
                                       scheduler.get("reduction_factor", 2)))


def read_space(path: str | Path, kind: str) -> SearchSpace:
    """:func:`parse_space` of the file ``path``."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as error:
        raise SearchSpaceError(f"cannot read the search file {path}: {error}") from None
    return parse_space(text, kind, str(path))


def _plain(value: Any) -> Any:
    return value.item() if hasattr(value, "item") and not isinstance(value, (list, tuple, dict)) else value


def sample_configs(space: SearchSpace) -> list[dict[str, dict[str, Any]]]:
    """The configurations the search trains, {"hyperparameters": ..., "env_options": ...} each: for every
    combination of the grid_search values, ``samples`` draws of the other distributions by Ray Tune's own
    samplers (imported, Ray not started), with a generator seeded by the space's seed."""
    import numpy as np
    from ray import tune

    rng = np.random.default_rng(space.seed)
    params = [("hyperparameters", k, v) for k, v in space.hyperparameters.items()] + \
             [("env_options", k, v) for k, v in space.env_options.items()]
    grids = [(section, k, v.kwargs["values"]) for section, k, v in params
             if isinstance(v, Distribution) and v.name == "grid_search"]
    configs = []
    for _ in range(space.samples):
        for combination in itertools.product(*(values for _, _, values in grids)):
            chosen = {(section, k): value for (section, k, _), value in zip(grids, combination)}
            config: dict[str, dict[str, Any]] = {"hyperparameters": {}, "env_options": {}}
            for section, k, v in params:
                if (section, k) in chosen:
                    value = chosen[(section, k)]
                elif isinstance(v, Distribution):
                    value = getattr(tune, v.name)(**v.kwargs).sample(random_state=rng)
                else:
                    value = v
                config[section][k] = _plain(value)
            configs.append(config)
    return configs


def metric_name(kind: str) -> str:
    """The figure the trials of ``kind`` report and ASHA compares (higher is better)."""
    from . import AGENTS
    from .policies import SB3Policy

    if issubclass(AGENTS[kind], SB3Policy):
        return "validation_reward"
    return "validation_accuracy" if AGENTS[kind].task == "adhesion" else "validation_utilisation"


def validation_rounds(kind: str, budget: Mapping[str, Any], options: Mapping[str, Any],
                      hyperparameters: Mapping[str, Any] | None = None) -> int:
    """How many times a trial of ``kind`` reports: the RL agents' EvalCallback rounds in their budget (PPO
    collects whole rollouts of n_steps decisions in each of n_envs episodes, so training runs to the next
    whole rollout; DQN in steps of train_freq), the classifier's epochs, 1 for the one-shot agents."""
    from . import AGENTS
    from .classifier import ClassifierConfig, TorchClassifier
    from .policies import SB3Policy
    from .training import policy_config

    cls = AGENTS[kind]
    if kind == TorchClassifier.kind:
        return int(budget.get("epochs") or ClassifierConfig().epochs)
    if issubclass(cls, SB3Policy):
        config = policy_config(cls, budget.get("timesteps"), dict(options), dict(hyperparameters or {}))
        every = max(config.eval_every // config.n_envs, 1)  # callback calls between validations (policies.py)
        steps = -(-config.timesteps // config.n_envs)  # callback calls to reach the budget
        if cls.algorithm == "ppo":
            rollout = int(config.hyperparameters.get("n_steps", 2048))
            steps = -(-steps // rollout) * rollout
        elif isinstance(config.hyperparameters.get("train_freq", 4), int):
            frequency = int(config.hyperparameters.get("train_freq", 4))
            steps = -(-steps // frequency) * frequency
        return max(1, steps // every)
    return 1


def trial_folder(out: Path, index: int, seed: int) -> Path:
    """Where trial ``index``'s run with ``seed`` goes."""
    return Path(out) / f"trial-{index}" / f"seed-{seed}"


def _search_trial(config: dict[str, Any], trials: list[dict[str, Any]]) -> None:
    """The Tune function trainable: one (configuration, seed) run into its folder, reporting the validation
    figure after each validation round (once at the end for the one-shot agents)."""
    import socket

    spec = trials[config["trial"]]
    out = Path(spec["out"])
    token = out / TOKEN
    if not token.is_file() or token.read_text().strip() != spec["token"]:
        raise SweepError(f"the search folder {out} is not visible from node {socket.gethostname()}: on a cluster "
                         "--out must be a file system shared by every node, at the same path (docs/scale.md)")
    from ray import tune

    from .training import train_agent

    metric, key = spec["metric"], spec["curve_key"]
    held: list[dict[str, float]] = []
    seen = [0]

    def send(row: dict[str, float]) -> None:
        tune.report({metric: float(row[key]), **{k: float(v) for k, v in row.items() if k != key}})

    def report(row: dict[str, float]) -> None:
        # the last round waits until the run folder is written: ASHA has a rung at max_t too, and a trial it
        # stopped there would have trained its whole budget for no folder
        seen[0] += 1
        if seen[0] >= spec["rounds"]:
            held.append(row)
        else:
            send(row)

    metrics = train_agent(spec["kind"], trial_folder(out, spec["index"], spec["seed"]), seed=spec["seed"],
                          workers=1, hyperparameters=spec["hyperparameters"], env_options=spec["env_options"],
                          validation_options=spec["validation_options"],
                          on_validation=report if spec["iterative"] else None, **spec["budget"])
    for row in held:
        send(row)
    if not spec["iterative"]:
        tune.report({metric: float(metrics["validation"][spec["final_key"]])})


@dataclass
class SearchResult:
    """What a search did: every trial's record (as in search.json), the configurations ranked, the best."""

    record: dict[str, Any]
    seconds: float = 0.0

    @property
    def best(self) -> dict[str, Any] | None:
        """The best configuration's record (None when no configuration ran to the end on every seed)."""
        return self.record["best"]

    @property
    def failed(self) -> list[dict[str, Any]]:
        """The trials that failed or never ran."""
        return [t for t in self.record["trials"] if t["error"]]


#: Columns Tune adds to every report (left out of search.json's reports).
TUNE_COLUMNS = ("timestamp", "checkpoint_dir_name", "done", "trial_id", "date", "time_this_iter_s", "pid",
                "hostname", "node_ip", "time_since_restore", "iterations_since_restore", "should_checkpoint")


def prepare_search(kind: str, space: SearchSpace, out: str | Path, seeds: list[int], train: dict[str, Any]
                   ) -> list[dict[str, Any]]:
    """Every trial's spec, checked before Ray starts: the configurations drawn, each environment
    configuration and classifier configuration built once, every run folder writable."""
    from dataclasses import replace

    from wheelrail_env.envs.config import EnvConfig, make_config

    from . import AGENTS
    from .classifier import ClassifierConfig, TorchClassifier
    from .heldout import check_training_options
    from .policies import SB3Policy
    from .seeds import check_run_seed
    from .training import RUN_FILES, check_fed_back_options

    out = Path(out).resolve()
    for seed in seeds:
        check_run_seed(seed)
    if len(set(seeds)) != len(seeds):
        raise SearchSpaceError(f"seeds repeat: {seeds}")
    budget = {**space.budget, **{k: v for k, v in train.items() if k in BUDGET_KEYS and v is not None}}
    base = dict(train.get("env_options") or {})
    cls = AGENTS[kind]
    policy = issubclass(cls, SB3Policy)
    defaults = {**(cls.defaults.env_options if policy else {}), **base}  # type: ignore[attr-defined]
    metric = metric_name(kind)
    iterative = policy or kind == TorchClassifier.kind
    trials = []
    for index, config in enumerate(sample_configs(space)):
        options = {**base, **config["env_options"]}
        where = f"configuration {index} ({config})"
        try:
            check_training_options(options, where)
            make_config(**options)
            check_fed_back_options(kind, options)
            if kind == TorchClassifier.kind:
                replace(ClassifierConfig(), **config["hyperparameters"])
        except (WheelrailError, TypeError, ValueError) as error:
            raise SearchSpaceError(f"{where}: {error}") from None
        searched_rewards = [k for k in config["env_options"] if k in REWARD_OPTIONS]
        validation = {k: defaults.get(k, getattr(EnvConfig(), k)) for k in searched_rewards} if policy else {}
        for seed in seeds:
            check_output(trial_folder(out, index, seed), "train", RUN_FILES)
            trials.append({"index": index, "seed": seed, "kind": kind, "out": str(out), "budget": budget,
                           "hyperparameters": config["hyperparameters"], "env_options": options,
                           "searched": config, "validation_options": validation, "metric": metric,
                           "curve_key": "validation_reward" if policy else "validation_accuracy",
                           "final_key": "accuracy" if cls.task == "adhesion" else "utilisation",
                           "iterative": iterative,
                           "rounds": validation_rounds(kind, budget, options, config["hyperparameters"])})
    return trials


def run_search(kind: str, space: SearchSpace, out: str | Path, seeds: list[int] | None = None, *,
               train: dict[str, Any] | None = None, address: str | None = None, num_cpus: int | None = None,
               cpus_per_trial: float = 1.0, quiet: bool = False) -> SearchResult:
    """Train every drawn configuration of ``space`` on every seed (default [0]) as Tune trials under ASHA, write
    ``out/search.json`` and return its record. ``train`` holds budget keywords (they override the file's) and
    the base environment options (the file's searched ones override them). Starts (or joins) Ray and leaves
    it running for the caller to shut down."""
    started = time.perf_counter()
    seeds = list(seeds if seeds is not None else [0])
    out = Path(out).resolve()
    trials = prepare_search(kind, space, out, seeds, dict(train or {}))
    _ray()
    from ray import tune
    from ray.tune.schedulers import ASHAScheduler

    metric = trials[0]["metric"]
    max_t = max(spec["rounds"] for spec in trials)
    out.mkdir(parents=True, exist_ok=True)
    token = (out / TOKEN).read_text().strip() if (out / TOKEN).is_file() else uuid.uuid4().hex
    write_atomic(out / TOKEN, token + "\n")
    for spec in trials:
        spec["token"] = token
    init_ray(address, num_cpus, quiet)
    scheduler = ASHAScheduler(metric=metric, mode="max", max_t=max_t, grace_period=min(space.grace_period, max_t),
                              reduction_factor=space.reduction_factor, stop_last_trials=False)
    name = time.strftime("search-%Y%m%d-%H%M%S-") + uuid.uuid4().hex[:6]
    tuner = tune.Tuner(
        tune.with_resources(tune.with_parameters(_search_trial, trials=trials), {"cpu": cpus_per_trial}),
        param_space={"trial": tune.grid_search(list(range(len(trials))))},
        tune_config=tune.TuneConfig(scheduler=scheduler, reuse_actors=False,
                                    trial_dirname_creator=lambda t: "trial-{index}-seed-{seed}".format(
                                        **trials[t.config["trial"]])),
        run_config=tune.RunConfig(name=name, storage_path=str(out / TUNE_FOLDER), verbose=0 if quiet else 1,
                                  failure_config=tune.FailureConfig(max_failures=0)),
    )
    grid = tuner.fit()
    records: dict[int, dict[str, Any]] = {}
    for position in range(len(grid)):
        result = grid[position]
        config = result.config or {}
        if "trial" not in config:  # a trial that never started: recorded as not run below
            continue
        spec = trials[config["trial"]]
        frame = result.metrics_dataframe
        reports = [] if frame is None else [
            {k: _plain(v) for k, v in row.items() if k not in TUNE_COLUMNS and not str(k).startswith("config/")}
            for row in frame.to_dict("records")]
        folder = trial_folder(out, spec["index"], spec["seed"])
        complete = is_complete(folder)
        error = None if result.error is None or complete else _first_line(result.error)
        records[config["trial"]] = {
            "trial": spec["index"], "seed": spec["seed"], "config": spec["searched"],
            "env_options": spec["env_options"], "validation_options": spec["validation_options"],
            "reports": reports, "rounds": len(reports),
            "stopped": bool(not complete and error is None and reports),
            "error": error, "final": reports[-1][metric] if complete and reports else None,
            "folder": str(folder.relative_to(out)) if complete else None,
            "validation": json.loads((folder / "metrics.json").read_text())["validation"] if complete else None}
    for position, spec in enumerate(trials):  # trials Tune never started (an interrupted search)
        records.setdefault(position, {"trial": spec["index"], "seed": spec["seed"], "config": spec["searched"],
                                      "env_options": spec["env_options"],
                                      "validation_options": spec["validation_options"], "reports": [],
                                      "rounds": 0, "stopped": False, "error": "not run", "final": None,
                                      "folder": None, "validation": None})
    record = _rank(kind, metric, max_t, space, seeds, [records[k] for k in sorted(records)])
    write_atomic(out / SEARCH, json.dumps(_jsonable(record), indent=2) + "\n")
    return SearchResult(record, time.perf_counter() - started)


def _rank(kind: str, metric: str, max_t: int, space: SearchSpace, seeds: list[int],
          trials: list[dict[str, Any]]) -> dict[str, Any]:
    """search.json: the trials, every configuration's score (mean over seeds of the last reported figure,
    only where every seed ran to the end) and the best configuration."""
    configs = []
    for index in sorted({t["trial"] for t in trials}):
        runs = [t for t in trials if t["trial"] == index]
        finished = all(t["final"] is not None for t in runs)
        configs.append({"trial": index, "config": runs[0]["config"], "seeds": [t["seed"] for t in runs],
                        "per_seed": {str(t["seed"]): t["final"] for t in runs},
                        "score": sum(t["final"] for t in runs) / len(runs) if finished else None,
                        "stopped_seeds": [t["seed"] for t in runs if t["stopped"]]})
    ranked = sorted((c for c in configs if c["score"] is not None), key=lambda c: -c["score"])
    best = dict(ranked[0], folders=[f"trial-{ranked[0]['trial']}/seed-{s}" for s in seeds]) if ranked else None
    return {"agent": kind, "metric": metric, "mode": "max", "seeds": seeds,
            "scheduler": {"name": "ASHA", "max_t": max_t, "time_attr": "training_iteration",
                          "grace_period": min(space.grace_period, max_t), "reduction_factor": space.reduction_factor,
                          "can_stop_early": max_t > 1},
            "trials": trials, "configurations": configs, "best": best}


def _jsonable(value: Any) -> Any:
    from .training import jsonable

    return jsonable(value)


def search_table(record: dict[str, Any]) -> str:
    """The printed table: every configuration, its searched values, score and stopped seeds."""
    from .statistics import table

    rows = []
    for config in record["configurations"]:
        values = ", ".join(f"{k}={_short(v)}" for section in ("hyperparameters", "env_options")
                           for k, v in config["config"][section].items())
        score = "stopped/failed" if config["score"] is None else f"{config['score']:.4g}"
        rows.append([f"trial-{config['trial']}", values, score, str(config["stopped_seeds"] or "")])
    return table(["configuration", "searched values", f"{record['metric']} (mean over seeds)", "stopped by ASHA"],
                 rows)


def _short(value: Any) -> str:
    return f"{value:.4g}" if isinstance(value, float) else str(value)
