"""Sweeps over training seeds as Ray Tune trials: what ``train.py --seeds`` runs (docs/scale.md).

One trial per (agent kind, seed), a function trainable run by :class:`ray.tune.Tuner` with one CPU each (or
``cpus_per_trial``); each trial calls :func:`agents.training.train_agent` into ``DIR/KIND/seed-N/``, the run
folder train.py writes for one run, written whole or not at all. Tune's own records go in ``DIR/.tune``.

* **Where it runs.** A local Ray started for the sweep (``num_cpus`` the machine's) unless ``address`` names a
  running cluster (``ray://HOST:PORT`` or ``auto``). On a cluster the trials write their run folders on the
  node they run on, so ``DIR`` must be a file system every node sees at the same path: the driver writes a
  token file in ``DIR`` and every trial checks it before training, failing with a message naming the node
  where it cannot see it.
* **Resuming.** A (kind, seed) whose run folder is complete (run.json present and every file matching its
  hash, :func:`wheelrail_env._output.verify_run`) is skipped: rerunning the command (or ``--resume``) redoes
  only the missing ones. A complete folder trained with another budget or other environment options (for a
  policy, the options it trained on: its class's defaults under those given, so a seed trained before a default
  changed is refused), or a residual policy that corrects another seeking rule than this version's, is an error,
  not silently mixed in. (The policy's own settings, its algorithm's keywords and budget defaults, are not
  compared.)
* **Failures.** A trial that raises, or whose worker dies, is reported with its error by :func:`run_sweep`
  (its folder stays as it was: absent, or the previous complete run); an interrupted sweep (Ctrl-C) reports
  the trials it did not finish. Nothing is silently missing: the summary lists the seeds it has per agent.
* **Workers.** Each trial imports the package itself (Ray workers are fresh processes) and loads the numba
  kernels from the on-disk cache (``python -m wheelrail_env warmup`` fills it); every trial reports how many
  kernels it had to compile (0 with a warm cache; benchmarks/bench_sweep.py times a worker's start).

After the trials, :func:`summarise_sweep` writes ``DIR/summary.json``: per agent, every numeric validation
figure of metrics.json over the complete seeds (mean, interquartile mean, 95 % bootstrap intervals,
per-seed values; :mod:`agents.statistics`).
"""

from __future__ import annotations

import json
import os
import socket
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from wheelrail_env._output import check_output, read_manifest, verify_run, write_atomic
from wheelrail_env.errors import WheelrailError

from .statistics import STATISTICS_NOTE, format_interval, summarise_runs, table

#: The sweep's own files in DIR.
SUMMARY = "summary.json"
TOKEN = ".sweep-token"
TUNE_FOLDER = ".tune"
#: What the extra is called, for the message when ray is missing.
RAY_MISSING = 'error: train.py --seeds needs ray, from the ray extra: pip install "wheelrail[ray]"'


class SweepError(WheelrailError):
    """A sweep that cannot run as asked (ray missing, a folder trained with other settings, DIR not shared)."""


def run_folder(out: Path, kind: str, seed: int) -> Path:
    """Where the run of ``kind`` with ``seed`` goes in a sweep folder."""
    return Path(out) / kind / f"seed-{seed}"


def is_complete(folder: Path) -> bool:
    """A run folder with a valid run.json whose files all match it, and a metrics.json."""
    return (folder / "metrics.json").is_file() and read_manifest(folder) is not None and not verify_run(folder)


def expected_budget(train: dict[str, Any]) -> dict[str, Any]:
    """The "budget" train_config.json records for a trial run with the keyword arguments ``train``."""
    from .training import TRAIN_EPISODES, VALIDATION_EPISODES

    episodes, validation = train.get("episodes"), train.get("validation_episodes")
    return {"episodes": TRAIN_EPISODES if episodes is None else episodes,
            "validation_episodes": VALIDATION_EPISODES if validation is None else validation,
            "timesteps": train.get("timesteps"), "epochs": train.get("epochs"), "workers": 1}


def _check_settings(folder: Path, train: dict[str, Any]) -> None:
    """Refuse a complete run folder of a sweep whose training differs from the one asked for now: its budget,
    and the environment options it trained on. For a policy these are the options it actually used (its class's
    defaults under the options given, as agent.json records them), so a folder trained before a default changed
    is refused and one given the new default as an option is not; for the other agents, the options given."""
    from wheelrail_env.envs.config import make_config
    from wheelrail_env.errors import ConfigError

    from . import AGENTS
    from .policies import SB3Policy
    from .training import jsonable, policy_config

    record = json.loads((folder / "train_config.json").read_text())
    agent = json.loads((folder / "agent.json").read_text())
    env_options = train.get("env_options") or {}
    used = agent.get("settings", {}).get("env_options")
    cls = AGENTS.get(agent.get("kind"))
    if isinstance(used, dict) and isinstance(cls, type) and issubclass(cls, SB3Policy):
        wanted_options, found_options = jsonable(policy_config(cls, None, env_options).env_options), used
        try:
            same_options = make_config(**wanted_options) == make_config(**found_options)  # a default given or not
        except ConfigError as error:
            raise SweepError(f"{folder} records environment options this version cannot build ({error}); give "
                             "another --out") from None
    else:
        wanted_options, found_options = jsonable(env_options), record.get("env_options")
        same_options = wanted_options == found_options
    wanted = {"budget": expected_budget(train), "env_options": wanted_options}
    found = {"budget": record.get("budget"), "env_options": found_options}
    if found["budget"] != wanted["budget"] or not same_options:
        raise SweepError(f"{folder} was trained with {found}, not the {wanted} asked for now; give another --out "
                         "or the same settings")
    base = agent.get("settings", {}).get("base")
    if isinstance(base, dict):  # a residual policy: the rule it corrects must be the rule trained now
        from .residual import base_rule

        names = tuple(agent.get("feature_names", ()))
        today = base_rule(names, env_options).settings()
        if base_rule(names, env_options, base).settings() != today:  # the saved rule, as loading reads it
            raise SweepError(f"{folder} corrects the seeking rule {base}, not this version's {today}; give another "
                             "--out: a sweep would mix policies trained on two rules")


@dataclass
class SweepResult:
    """What a sweep did: the (kind, seed) pairs skipped as complete, trained now, failed (with the error) and
    not run (an interrupted sweep), the trials' start figures, and the summary."""

    skipped: list[tuple[str, int]] = field(default_factory=list)
    trained: list[tuple[str, int]] = field(default_factory=list)
    failed: dict[tuple[str, int], str] = field(default_factory=dict)
    not_run: list[tuple[str, int]] = field(default_factory=list)
    trials: dict[tuple[str, int], dict[str, Any]] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.failed and not self.not_run


def _compiled_kernels() -> int:
    """Kernels numba compiled in this process (cache misses) across the package's modules."""
    import sys

    from numba.core.registry import CPUDispatcher

    misses = 0
    for name, module in list(sys.modules.items()):
        if not name.startswith("wheelrail_env") or module is None:
            continue
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher):
                misses += sum(value.stats.cache_misses.values())
    return misses


def trial(config: dict[str, Any]) -> None:
    """The Tune function trainable: one (kind, seed) run into its folder. Imports the training code here, in
    the worker, and reports the run's validation figures, its run id and the kernels it compiled."""
    out = Path(config["out"])
    token = out / TOKEN
    if not token.is_file() or token.read_text().strip() != config["token"]:
        raise SweepError(f"the sweep folder {out} is not visible from node {socket.gethostname()}: on a cluster "
                         "--out must be a file system shared by every node, at the same path (docs/scale.md)")
    from ray import tune

    from .training import train_agent

    folder = run_folder(out, config["kind"], config["seed"])
    metrics = train_agent(config["kind"], folder, seed=config["seed"], workers=1, **config["train"])
    figures = {key: value for key, value in metrics["validation"].items()
               if isinstance(value, (int, float)) and not isinstance(value, bool)}
    tune.report({**figures, "run_id": metrics["run_id"],
                 "compiled_kernels": _compiled_kernels(), "node": socket.gethostname(), "done": True})


def _pair_trial(config: dict[str, Any]) -> None:
    """:func:`trial` with the (kind, seed) pair of the grid search (a grid over pairs, not a product)."""
    kind, seed = config["pair"]
    trial({**config, "kind": kind, "seed": int(seed)})


def _ray() -> Any:
    try:
        import ray
        from ray import tune  # noqa: F401
    except ModuleNotFoundError as error:
        if error.name is not None and error.name.split(".")[0] == "ray":
            raise SweepError(RAY_MISSING.removeprefix("error: ")) from None
        raise
    return ray


def init_ray(address: str | None = None, num_cpus: int | None = None, quiet: bool = False) -> None:
    """Connect to the cluster at ``address`` or start a local Ray with ``num_cpus`` (default the machine's);
    no dashboard, a small object store (the trials pass no data through it)."""
    ray = _ray()
    if ray.is_initialized():
        return
    # the workers' environment: no progress bars into the driver's log (tqdm reads it at import), one BLAS thread
    runtime_env = {"env_vars": {"TQDM_DISABLE": "1", "OPENBLAS_NUM_THREADS": "1"}}
    if address:
        ray.init(address=address, log_to_driver=not quiet, runtime_env=runtime_env)
    else:
        ray.init(num_cpus=num_cpus or os.cpu_count() or 1, include_dashboard=False, log_to_driver=not quiet,
                 object_store_memory=100 * 2**20, runtime_env=runtime_env)


def run_sweep(kinds: list[str] | tuple[str, ...], seeds: list[int], out: str | Path, *,
              train: dict[str, Any] | None = None, address: str | None = None, num_cpus: int | None = None,
              cpus_per_trial: float = 1.0, max_concurrent: int | None = None, quiet: bool = False,
              resume_only: bool = False) -> SweepResult:
    """Train every (kind, seed) whose run folder in ``out`` is not complete yet, one Tune trial each, then
    write ``out/summary.json``; returns what was skipped, trained, failed and left unrun. ``train`` holds
    :func:`agents.training.train_agent`'s budget keywords (episodes, validation_episodes, timesteps, epochs,
    env_options). Starts (or joins, with ``address``) Ray when there is a trial to run and leaves it running
    for the caller to shut down."""
    started = time.perf_counter()
    out = Path(out).resolve()
    train = dict(train or {})
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"seeds repeat: {seeds}")
    if resume_only and not (out / TOKEN).is_file():
        raise SweepError(f"--resume: {out} holds no sweep to resume")
    from wheelrail_env.envs.config import make_config

    from . import AGENTS
    from .heldout import check_training_options
    from .seeds import check_run_seed
    from .training import RUN_FILES, check_fed_back_options

    unknown = [kind for kind in kinds if kind not in AGENTS]
    if unknown:
        raise SweepError(f"unknown agent kind(s) {unknown}; choose from {', '.join(AGENTS)}")
    options = dict(train.get("env_options") or {})
    make_config(**options)  # a bad option fails here, before Ray starts
    check_training_options(options, "a sweep")  # as do held-out options
    for kind in kinds:  # and the previous answer asked of an agent that cannot feed it back
        check_fed_back_options(kind, options)
    for seed in seeds:  # and seeds outside agents/seeds.py's range
        check_run_seed(seed)
    result = SweepResult()
    pending = []
    for kind in kinds:
        for seed in seeds:
            folder = run_folder(out, kind, seed)
            if is_complete(folder):
                _check_settings(folder, train)
                result.skipped.append((kind, seed))
            else:
                check_output(folder, "train", RUN_FILES)  # writable, space, nothing foreign: before any trial
                pending.append((kind, seed))
    if pending:
        _tune(pending, out, train, address, num_cpus, cpus_per_trial, max_concurrent, quiet, result)
    result.summary = summarise_sweep(out, kinds, seeds)
    result.seconds = time.perf_counter() - started
    return result


def _tune(pending: list[tuple[str, int]], out: Path, train: dict[str, Any], address: str | None,
          num_cpus: int | None, cpus_per_trial: float, max_concurrent: int | None, quiet: bool,
          result: SweepResult) -> None:
    _ray()
    from ray import tune

    out.mkdir(parents=True, exist_ok=True)
    token = (out / TOKEN).read_text().strip() if (out / TOKEN).is_file() else uuid.uuid4().hex
    write_atomic(out / TOKEN, token + "\n")
    init_ray(address, num_cpus, quiet)
    space = {"pair": tune.grid_search([list(p) for p in pending]), "out": str(out), "token": token, "train": train}

    name = time.strftime("sweep-%Y%m%d-%H%M%S-") + uuid.uuid4().hex[:6]
    tuner = tune.Tuner(
        tune.with_resources(_pair_trial, {"cpu": cpus_per_trial}),
        param_space=space,
        tune_config=tune.TuneConfig(max_concurrent_trials=max_concurrent, reuse_actors=False,
                                    trial_dirname_creator=lambda t: "{}-seed-{}".format(*t.config["pair"])),
        run_config=tune.RunConfig(name=name, storage_path=str(out / TUNE_FOLDER), verbose=0 if quiet else 1,
                                  failure_config=tune.FailureConfig(max_failures=0)),
    )
    grid = tuner.fit()
    seen = set()
    for index in range(len(grid)):
        trial_result = grid[index]
        config = trial_result.config or {}
        if "pair" not in config:  # a trial that never started (an interrupted sweep): counted as not run below
            continue
        kind, seed = config["pair"]
        pair = (kind, int(seed))
        seen.add(pair)
        metrics = trial_result.metrics or {}
        if is_complete(run_folder(out, *pair)):  # the folder is the record, whether or not Tune got the report
            result.trained.append(pair)
            if metrics.get("done"):
                result.trials[pair] = {k: metrics.get(k) for k in ("compiled_kernels", "node", "time_total_s")}
        elif trial_result.error is not None:
            result.failed[pair] = _first_line(trial_result.error)
        else:
            result.not_run.append(pair)
    for pair in pending:
        if pair not in seen:
            (result.trained if is_complete(run_folder(out, *pair)) else result.not_run).append(pair)


def _first_line(error: BaseException) -> str:
    cause: Any = error
    while getattr(cause, "cause", None) is not None:  # RayTaskError wraps the trainable's exception
        cause = cause.cause
    text = f"{type(cause).__name__}: {cause}"
    lines = [line for line in text.splitlines() if line.strip()]
    return lines[-1][:500] if len(lines) > 1 and "Traceback" in lines[0] else lines[0][:500]


def summarise_sweep(out: str | Path, kinds: list[str] | tuple[str, ...] | None = None,
                    seeds: list[int] | None = None) -> dict[str, Any]:
    """Write ``out/summary.json`` from the complete run folders in ``out`` (only ``kinds`` and ``seeds`` where
    given) and return it: {"agents": {kind: {"seeds": [...], "missing": [...], "figures": {figure:
    summarise record}}}, "statistics": how they were computed}."""
    out = Path(out)
    found = sweep_runs(out)
    kinds = list(kinds) if kinds is not None else sorted(found)
    agents: dict[str, Any] = {}
    for kind in kinds:
        folders = found.get(kind, {})
        wanted = seeds if seeds is not None else sorted(folders)
        complete = {s: folders[s] for s in wanted if s in folders}
        figures = {s: json.loads((f / "metrics.json").read_text())["validation"] for s, f in complete.items()}
        agents[kind] = {"seeds": sorted(complete), "missing": [s for s in wanted if s not in complete],
                        "run_ids": {str(s): read_manifest(f)["run_id"] for s, f in complete.items()},  # type: ignore[index]
                        "figures": summarise_runs(figures)}
    summary = {"agents": agents, "statistics": STATISTICS_NOTE}
    write_atomic(out / SUMMARY, json.dumps(summary, indent=2) + "\n")
    return summary


def sweep_runs(out: str | Path) -> dict[str, dict[int, Path]]:
    """{kind: {seed: folder}} of the complete run folders ``out/KIND/seed-N``."""
    found: dict[str, dict[int, Path]] = {}
    for folder in sorted(Path(out).glob("*/seed-*")):
        if folder.parent.name.startswith(".") or not folder.name.removeprefix("seed-").lstrip("-").isdigit():
            continue
        if is_complete(folder):
            found.setdefault(folder.parent.name, {})[int(folder.name.removeprefix("seed-"))] = folder
    return found


def is_sweep(folder: str | Path) -> bool:
    """A sweep folder: a directory with no agent of its own holding at least one ``KIND/seed-N`` run."""
    folder = Path(folder)
    return folder.is_dir() and not (folder / "agent.json").exists() and bool(sweep_runs(folder))


def summary_table(summary: dict[str, Any]) -> str:
    """The printed table: per agent and figure, the seeds, mean [95 % interval] and IQM [95 % interval]."""
    rows = []
    for kind, record in summary["agents"].items():
        for name, figure in record["figures"].items():
            if "." in name:  # the by-curve breakdown stays in summary.json
                continue
            rows.append([kind, name, str(figure["seeds"]), format_interval(figure, "mean"),
                         format_interval(figure, "iqm")])
    return table(["agent", "validation figure", "seeds", "mean [95 % interval]", "IQM [95 % interval]"], rows)
