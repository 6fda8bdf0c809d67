"""Evaluate wheelrail's agents on held-out rail conditions that no agent saw in training.

With no arguments it loads every agent shipped in models/ (small models that `python train.py --agent all
--out models` reproduces) and builds the five WSP baselines, then:

* adhesion estimation: records --episodes held-out AdhesionEstimation episodes (30 s each, curves C_E-C_H by
  default, or those of --curves) and runs every estimation agent on the same observations: accuracy,
  macro-F1, confusion matrix, unsafe over-estimates, detection latency after a change of rail, peak MAE, and
  for the IMM agent how its stated uncertainty holds (Brier score of P(peak < 0.10), band coverage);
* traction control: drives --episodes held-out TractionControl episodes with every traction agent, the same
  seeds for all: adhesion utilisation (also as a share of the peak oracle's, the best achievable), time beyond
  the peak creepage, slip events, distance and energy; each learned protection also under the slip guard of
  agents/guard.py (the conventional cut on a runaway creepage kept below it), as NAME+guard (--no-guard: not);
* braking (when a braking agent is evaluated, e.g. ppo-wsp-braking, or with --braking): the same on held-out
  BrakingControl episodes with the braking agents and the baselines, plus the stopping test of EN 15595's form
  on every held-out curve whose peak is at most 0.05 (agents/braking.py): --stopping-episodes braking runs
  from --stopping-speed (20 m/s) to 5 m/s each, and the stopping-distance extension over the ideal (the
  rail's peak all the way).

Prints the tables and writes results.json, estimation.csv, traction.csv, confusion.png, timeline.png and
traction.png (and braking.csv, braking.png) in --out, whole or not at all: the run writes a hidden sibling
folder and swaps it in when complete (Ctrl-C or a failure leaves the previous --out as it was); results.json and
run.json carry the run id and every file's sha256; a second run on the same --out fails at once, and so does an
unwritable --out, before any episode is recorded. --curves FILE.json takes a list of curves, each tabulated
{"name": ..., "creep": [...], "adhesion": [...]} or parametric {"name": ..., "model": "polach" | "exponential" |
"exponential-peak", "params": {...}} (wheelrail_env/physics/curve_file.py); a curve's true class
follows from its peak adhesion. --heldout region runs instead on the curve generator's held-out region
(wheelrail_env/physics/curve_generator.py: 24 curves drawn once, seed 17017, from HELDOUT_DISTRIBUTION, whose
families and ranges no training distribution draws); --heldout paper (the default) on C_E-C_H. results.json's
"heldout_set" says which set ran ("paper", "region" or "file").

--runs SWEEP with a sweep folder of `train.py --seeds` (SWEEP/AGENT/seed-N) evaluates every seed's agent on the
same held-out episodes and reports each figure as its mean, interquartile mean and 95 % bootstrap interval over
the seeds (results.json's "over_seeds"; the per-seed figures are its "estimation" and "traction", one entry
per AGENT/seed-N); see docs/scale.md.

`python evaluate.py --paper` instead regenerates the seed paper's Figures 6-9 and Table 1 (the same as
`python -m wheelrail_env paper`; see docs/filters.md).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

try:
    from tqdm import tqdm

    from agents import AGENTS, Agent, load_agent
    from agents.braking import START_SPEED, STOP_SPEED, agent_mode, low_adhesion_curves, run_stopping
    from agents.data import record_episodes
    from agents.evaluation import confidence_metrics, estimation_metrics, run_estimation, run_traction, traction_metrics
    from agents.seeds import EVALUATION_SEED, RUN_BLOCKS_START, evaluation_block, seeds_consumed
    from agents.seeking import SeekingWSP
    from agents.training import build_baseline, jsonable, single_thread
    from agents.wsp import FullTorque, OracleWSP, PeakOracleWSP, ReactiveWSP
except ModuleNotFoundError as error:  # the agents extra is not installed
    if error.name not in ("torch", "stable_baselines3", "tqdm", "matplotlib"):
        raise
    sys.exit(f'error: evaluate.py needs {error.name}, from the agents extra: pip install "wheelrail[agents]"')
from wheelrail_env._output import naming, output_folder
from wheelrail_env.envs.config import adhesion_class, make_config
from wheelrail_env.envs.tasks import class_names
from wheelrail_env.errors import WheelrailError
from wheelrail_env.physics.curve_file import curve_to_json, load_curves
from wheelrail_env.physics.curve_generator import (
    HELDOUT_DISTRIBUTION,
    HELDOUT_REGION_COUNT,
    HELDOUT_REGION_SEED,
    heldout_region_curves,
)

ROOT = Path(__file__).resolve().parent
#: Where the shipped models live; `python train.py --agent all --out models` rebuilds them.
MODELS = ROOT / "models"
BASELINES = (FullTorque.kind, ReactiveWSP.kind, SeekingWSP.kind, OracleWSP.kind, PeakOracleWSP.kind)
#: Stopping runs per low-adhesion curve in the braking section's stopping test.
STOPPING_EPISODES = 16
#: What an evaluation writes in --out (a folder holding only these may be replaced by a new evaluation).
RUN_FILES = ("results.json", "estimation.csv", "traction.csv", "confusion.png", "timeline.png", "traction.png",
             "braking.csv", "braking.png")
#: Speed (m/s) at which speed-dependent curves' peaks are reported in the curve table.
REPORT_SPEED = 20.0


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=Path, nargs="+", help="agent run folders (default: every folder in models/), "
                                                              "or one sweep folder of train.py --seeds")
    parser.add_argument("--models", type=Path, default=MODELS, help="folder of shipped agents (default models/)")
    parser.add_argument("--episodes", type=int, default=256, help="held-out episodes per task (default 256)")
    parser.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per episode (default 30)")
    parser.add_argument("--speeds", type=float, nargs=2, metavar=("LOW", "HIGH"),
                        help="initial speed range of every held-out episode, m/s (default the environment's 15-30; "
                             "the stopping test keeps its own); --speeds 6 8 --demand high is a start from low speed")
    parser.add_argument("--demand", choices=("mixed", "high"), default="mixed",
                        help="the driver's demand: the environment's mix of coasting, moderate and high phases "
                             "(default), or high throughout (not the stopping test's)")
    parser.add_argument("--seed", type=int, default=EVALUATION_SEED,
                        help=f"first seed of the held-out episodes (default {EVALUATION_SEED}, fixed so that every "
                             f"evaluation sees the same episodes; below {RUN_BLOCKS_START}, where the training and "
                             "validation seeds start: agents/seeds.py)")
    parser.add_argument("--curves", type=Path, help="JSON file of held-out curves (default: C_E, C_F, C_G, C_H)")
    parser.add_argument("--heldout", choices=("paper", "region"), default="paper",
                        help="held-out set without --curves: the paper's C_E-C_H (default) or the curve generator's "
                             "held-out region")
    parser.add_argument("--stability", type=Path, nargs="+", metavar="RULES",
                        help="JSON files of rules by agent kind (benchmarks/stability.py's rules.json, "
                             "benchmarks/cautious.py's): each estimation agent with a rule in a file is also scored "
                             "held by it, as NAME+stable (dwell, posterior) or NAME+cautious (risk)")
    parser.add_argument("--no-baselines", action="store_true", help="leave out the five WSP baselines")
    parser.add_argument("--no-guard", action="store_true",
                        help="leave out the learned protections under the slip guard (agents/guard.py), scored by "
                             "default beside each as NAME+guard")
    parser.add_argument("--braking", action="store_true",
                        help="run the braking section even without a braking agent (the baselines braking)")
    parser.add_argument("--stopping-episodes", type=int, default=STOPPING_EPISODES,
                        help=f"braking runs per low-adhesion curve in the stopping test (default {STOPPING_EPISODES})")
    parser.add_argument("--stopping-speed", type=float, default=START_SPEED,
                        help=f"speed (m/s) the stopping test brakes from, to {STOP_SPEED:g} m/s "
                             f"(default {START_SPEED:g})")
    parser.add_argument("--workers", type=int, default=1, help="processes recording the estimation episodes")
    parser.add_argument("--out", type=Path, default=Path("runs/evaluate"), help="output folder")
    parser.add_argument("--paper", action="store_true",
                        help="regenerate the paper's Figs. 6-9 and Table 1 instead; then the options are those of "
                             "'python -m wheelrail_env paper --help'")
    return parser


def _paper(argv: list[str]) -> int:
    from wheelrail_env.tools.cli import add_paper_arguments, run_paper

    parser = argparse.ArgumentParser(prog="evaluate.py --paper",
                                     description="Regenerate the seed paper's Figures 6-9 and Table 1.")
    parser.add_argument("--paper", action="store_true", help="(this mode)")
    add_paper_arguments(parser)
    args = parser.parse_args(argv)
    try:
        run_paper(args)
    except (WheelrailError, ValueError, KeyError) as error:
        print(f"error: {error.args[0] if isinstance(error, KeyError) else error}", file=sys.stderr)
        return 2
    return 0


def load_agents(runs: list[Path] | None, models: Path, baselines: bool) -> dict[str, Agent]:
    """Agents by display name: the given run folders, else every saved agent in ``models``, plus baselines."""
    folders = runs if runs else sorted(p for p in models.glob("*")  # not the hidden leftovers of a killed run
                                       if not p.name.startswith(".") and (p / "agent.json").exists())
    agents: dict[str, Agent] = {}
    for folder in folders:
        agent = load_agent(folder)
        name = agent.kind if agent.kind not in agents else f"{agent.kind} ({folder.name})"
        agents[name] = agent
    if baselines:
        add_baselines(agents, set(agents))
    order = list(AGENTS)  # the registry's order: the paper's rule first, the baselines last
    return dict(sorted(agents.items(), key=lambda item: order.index(item[1].kind) if item[1].kind in order
                       else len(order)))  # a wrapper (guarded, stable) after the registry's kinds


def load_sweep(sweep: Path, baselines: bool) -> dict[str, Agent]:
    """Every complete run of a sweep folder, named "KIND/seed-N", in the registry's order then by seed, plus
    the baselines that the sweep did not train."""
    from agents.sweep import sweep_runs

    order = list(AGENTS)
    agents: dict[str, Agent] = {}
    runs = sweep_runs(sweep)
    for kind in sorted(runs, key=lambda k: order.index(k) if k in order else len(order)):
        for seed, folder in sorted(runs[kind].items()):
            agents[f"{kind}/seed-{seed}"] = load_agent(folder)
    if baselines:
        add_baselines(agents, set(runs))
    return agents


def add_baselines(agents: dict[str, Agent], present: set[str]) -> None:
    """Add to ``agents`` every baseline whose kind is not in ``present``, built for the wheelset model the loaded
    agents learned on where they name one (the seeking rule reads that vehicle's spin), else the default."""
    models = {agent.required_env_options.get("model") for agent in agents.values()} - {None}
    options = {"model": models.pop()} if len(models) == 1 else None  # several: evaluation refuses them anyway
    for kind in BASELINES:
        if kind not in present:
            agents[kind] = build_baseline(kind, options)


#: The figures the over-seeds table prints (results.json's "over_seeds" holds every numeric one).
HEADLINE = {"estimation": ("accuracy", "macro_f1", "unsafe_overestimate_rate", "peak_mae"),
            "traction": ("utilisation", "beyond_peak_share", "slip_events", "distance_m"),
            "braking": ("utilisation", "slide_events", "stopping_distance_extension", "stopped_share")}


def over_seeds(results: dict[str, Any]) -> dict[str, Any]:
    """{kind: {figure: mean, IQM, intervals, per-seed values}} of the "KIND/seed-N" entries of ``results``."""
    from agents.statistics import summarise_runs

    by_kind: dict[str, dict[int, dict[str, Any]]] = {}
    for name, figures in results.items():
        if "/seed-" in name:
            kind, seed = name.split("/seed-")
            by_kind.setdefault(kind, {})[int(seed)] = figures
    return {kind: summarise_runs(figures) for kind, figures in by_kind.items()}


def print_over_seeds(summary: dict[str, Any]) -> None:
    from agents.statistics import format_interval, table

    for task, kinds in summary.items():
        rows = [[kind, name, str(figures[name]["seeds"]), format_interval(figures[name], "mean"),
                 format_interval(figures[name], "iqm")]
                for kind, figures in kinds.items() for name in HEADLINE[task] if name in figures]
        if rows:
            print("\n" + table([f"{task} over seeds", "figure", "seeds", "mean [95 % interval]",
                                 "IQM [95 % interval]"], rows))


def curve_table(conditions: tuple, thresholds: tuple[float, ...]) -> list[dict[str, Any]]:
    """Name, peak adhesion and creepage, and true class of each held-out curve."""
    rows = []
    for curve in conditions:
        creepage, peak = curve.peak_on_grid(REPORT_SPEED)
        rows.append({"name": curve.name, "peak_adhesion": peak, "peak_creepage": creepage,
                     "class": int(adhesion_class(peak, thresholds)), "definition": curve_to_json(curve)})
    return rows


def task_config(config, agents: dict[str, Agent]):
    """``config`` with the options every agent of a task requires of its episodes: the wheelset model it was
    trained on, and the IMM agent's ``imm=True`` (which adds outputs, never changes the episodes);
    conflicting requirements are an error."""
    from agents.evaluation import required_options

    return make_config(config, **required_options(agents))


def evaluate_estimation(agents: dict[str, Agent], config, episodes: int, seed: int, workers: int, out: Path
                        ) -> dict[str, Any]:
    """Record held-out episodes once, score every estimation agent on them, plot; returns the figures."""
    from agents.plots import pick_episode, plot_confusions, plot_timeline

    with tqdm(total=episodes, desc="recording held-out estimation episodes", unit="episode") as bar:
        recorded = record_episodes(config, episodes=episodes, envs=min(256, episodes), seed=seed, workers=workers,
                                   progress=bar.update)
    results, estimates, peaks = {}, {}, {}
    for name, agent in tqdm(agents.items(), desc="estimation agents", unit="agent"):
        answers = run_estimation(agent, recorded)
        estimates[name], peaks[name] = answers.classes, answers.peaks
        results[name] = estimation_metrics(estimates[name], peaks[name], recorded, config.n_classes,
                                           probabilities=answers.probabilities, thresholds=config.thresholds)
        confidence = confidence_metrics(agent, recorded)
        if confidence is not None:
            results[name].update(confidence)
    names = class_names(config)
    with naming(out / "confusion.png") as path:
        plot_confusions(results, names, path)
    with naming(out / "timeline.png") as path:
        plot_timeline(recorded, pick_episode(recorded), estimates, peaks, names, path)
    return results


def evaluate_traction(agents: dict[str, Agent], config, episodes: int, seed: int, out: Path,
                      plot: str = "traction.png") -> dict[str, Any]:
    """Drive the same held-out episodes with every traction agent; returns the figures, with each agent's
    utilisation over the peak oracle's (``utilisation_vs_peak_oracle``) when the peak oracle is among them."""
    from agents.plots import plot_traction

    results, runs = {}, {}
    with tqdm(total=len(agents) * config.max_steps, desc="traction agents", unit="step") as bar:
        for name, agent in agents.items():
            runs[name] = run_traction(agent, episodes, seed, config, progress=bar.update)
            bar.n = (list(agents).index(name) + 1) * config.max_steps
            bar.refresh()
            results[name] = traction_metrics(runs[name], config)
    relative_to_peak_oracle(results)
    with naming(out / plot) as path:
        plot_traction(runs, results, path)
    return results


def relative_to_peak_oracle(results: dict[str, Any]) -> None:
    """Add ``utilisation_vs_peak_oracle`` (utilisation / the peak oracle's) to every agent's figures, in
    place, when the peak oracle (or one seed of it) is among them; nothing otherwise."""
    best = [r["utilisation"] for name, r in results.items() if name.split("/")[0] == PeakOracleWSP.kind]
    if best and best[0] > 0:
        for figures in results.values():
            figures["utilisation_vs_peak_oracle"] = figures["utilisation"] / best[0]


def evaluate_braking(agents: dict[str, Agent], config, episodes: int, seed: int, stopping_episodes: int,
                     out: Path, stopping_speed: float = START_SPEED) -> dict[str, Any]:
    """The braking section: every agent on the same held-out BrakingControl episodes (``config`` braking),
    their slide events under the name ``slide_events``, then the stopping test on ``config``'s held-out
    curves of peak at most 0.05 (none: ``stopping`` is None and the extension too)."""
    braking = make_config(config, mode="braking")
    results = evaluate_traction(agents, braking, episodes, seed, out, plot="braking.png")
    curves = low_adhesion_curves(braking, stopping_speed)
    for name, agent in tqdm(agents.items(), desc="stopping tests", unit="agent"):
        figures = results[name]
        figures["slide_events"] = figures["slip_events"]
        stopping = run_stopping(agent, curves, stopping_episodes, seed, braking, stopping_speed) if curves else None
        figures["stopping"] = stopping
        figures["stopping_distance_extension"] = stopping["stopping_distance_extension"] if stopping else None
        figures["stopped_share"] = stopping["stopped_share"] if stopping else None
    return results


def _format(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and value != value):
        return "-"
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)


def _table(columns: list[str], rows: list[list[str]]) -> str:
    """A markdown table."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def print_tables(curves: list[dict], estimation: dict[str, Any], traction: dict[str, Any], names: tuple,
                 braking: dict[str, Any] | None = None) -> None:
    print("\nheld-out curves: " + ", ".join(f"{c['name']} (peak {c['peak_adhesion']:.3f}, class "
                                             f"'{names[c['class']]}')" for c in curves))
    if estimation:
        columns = ["estimation agent", "accuracy", "settled", "macro-F1", "unsafe over-est.", "latency median (s)",
                   "latency p95 (s)", "detected", "peak MAE"]
        rows = [[name, _format(r["accuracy"]), _format(r["settled_accuracy"]), _format(r["macro_f1"]),
                 _format(r["unsafe_overestimate_rate"]), _format(r["latency_median_s"], 1),
                 _format(r["latency_p95_s"], 1), _format(r["detected_share"], 2), _format(r["peak_mae"])]
                for name, r in estimation.items()]
        print("\n" + _table(columns, rows))
        conditions = list(next(iter(estimation.values()))["accuracy_by_condition"])
        rows = [[name, *(_format(r["accuracy_by_condition"][c]) for c in conditions)] for name, r in estimation.items()]
        print("\n" + _table(["accuracy by curve", *conditions], rows))
        regions = list(dict.fromkeys(region for r in estimation.values() for region in r["unsafe_by_region"]))
        rows = [[name, *(f"{_format(r['accuracy_by_region'].get(g))} / {_format(r['unsafe_by_region'].get(g))}"
                         for g in regions),
                 _format(r["accuracy_by_boundary_distance"].get("beyond_10pct"))] for name, r in estimation.items()]
        print("\n" + _table(["accuracy / unsafe by region", *regions, "accuracy, rail > 10 % from a boundary"],
                             rows))
        rows = [[name, _format(r["calibration"]["brier"]), _format(r["calibration"]["brier_base_rate"]),
                 _format(r["calibration"]["ece"]), _format(r["calibration"]["top_label_ece"])]
                for name, r in estimation.items() if "calibration" in r]
        if rows:
            print("\n" + _table(["class probabilities", "Brier", "Brier of the base rate", "ECE (every probability)",
                                  "top-label ECE"], rows))
        rows = [[name, _format(r["braking_brier"]), _format(r["braking_brier_base_rate"]), _format(r["band_coverage"])]
                for name, r in estimation.items() if "band_coverage" in r]
        if rows:
            print("\n" + _table(["stated uncertainty", "Brier P(peak < 0.10)", "Brier of the base rate",
                                  "true peak in the one-sigma band"], rows))
    if traction:
        columns = ["traction agent", "utilisation", "of the peak oracle's", "beyond peak", "slip events",
                   "distance (m)", "traction work (MJ)", "creep work (kJ)", "mean command"]
        rows = [[name, _format(r["utilisation"]), _format(r.get("utilisation_vs_peak_oracle")),
                 _format(r["beyond_peak_share"]), str(r["slip_events"]), _format(r["distance_m"], 0),
                 _format(r["traction_work_MJ"], 2), _format(r["creep_work_kJ"], 1), _format(r["mean_command"], 2)]
                for name, r in traction.items()]
        print("\n" + _table(columns, rows))
    if braking:
        columns = ["braking agent", "utilisation", "of the peak oracle's", "beyond peak", "slide events",
                   "stopping-distance extension (peak <= 0.05)", "stopped", "mean command"]
        rows = [[name, _format(r["utilisation"]), _format(r.get("utilisation_vs_peak_oracle")),
                 _format(r["beyond_peak_share"]), str(r["slide_events"]), _format(r["stopping_distance_extension"]),
                 _format(r["stopped_share"], 2), _format(r["mean_command"], 2)] for name, r in braking.items()]
        print("\n" + _table(columns, rows))
        stopping = next((r["stopping"] for r in braking.values() if r["stopping"]), None)
        if stopping:
            print(f"stopping test: {stopping['episodes_per_curve']} runs per curve from {stopping['start_speed']:g} "
                  f"to {stopping['stop_speed']:g} m/s at a brake demand of {stopping['demand']:g}; ideal distance "
                  + ", ".join(f"{c} {v['ideal_distance_m']:.0f} m (peak {v['peak_adhesion']:.3f})"
                              for c, v in stopping["curves"].items()))
        else:
            print("stopping test: no held-out curve peaks at 0.05 or below")


def _write_csv(results: dict[str, Any], path: Path) -> None:
    rows = [{"agent": name, **{k: v for k, v in r.items() if not isinstance(v, (list, dict))}}
            for name, r in results.items()]
    if rows:
        with naming(path), open(path, "w", newline="") as handle:
            fields = list(dict.fromkeys(key for row in rows for key in row))  # every agent's, in first-seen order
            writer = csv.DictWriter(handle, fieldnames=fields, restval="")
            writer.writeheader()
            writer.writerows(rows)


def _heldout_text(heldout_set: str, curves: Path | None) -> str:
    """What results.json's settings say about the held-out curves."""
    if heldout_set == "file":
        return str(curves)
    if heldout_set == "region":
        return (f"{HELDOUT_REGION_COUNT} curves of {HELDOUT_DISTRIBUTION.name} (curve_generator.py), "
                f"seed {HELDOUT_REGION_SEED}")
    return "C_E, C_F, C_G, C_H"


def _is_sweep(path: Path) -> bool:
    from agents.sweep import is_sweep

    return is_sweep(path)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--paper" in argv:
        return _paper(argv)
    args = _parser().parse_args(argv)
    started = time.perf_counter()
    single_thread()
    try:
        if args.episodes < 1:
            raise WheelrailError(f"--episodes must be at least 1, got {args.episodes}")
        evaluation_block(args.seed, seeds_consumed(args.episodes, 256))  # never a training or validation seed
        options: dict[str, Any] = {"split": "heldout", "episode_seconds": args.seconds}
        if args.speeds is not None:
            least = make_config().min_speed  # an episode ends below it
            if not least < args.speeds[0] <= args.speeds[1]:
                raise WheelrailError(f"--speeds LOW HIGH needs {least:g} < LOW <= HIGH (m/s: an episode ends below "
                                     f"{least:g} m/s), got {args.speeds[0]:g} {args.speeds[1]:g}")
            options["speed_range"] = tuple(args.speeds)
        if args.demand == "high":
            options["demand_mix"] = (0.0, 0.0, 1.0)
        if args.curves is not None and args.heldout != "paper":
            raise WheelrailError("--curves FILE and --heldout region are two held-out sets: give one")
        heldout_set = "file" if args.curves is not None else args.heldout
        if args.curves is not None:
            options["heldout_conditions"] = load_curves(args.curves)
        elif args.heldout == "region":
            options["heldout_conditions"] = heldout_region_curves()
        sweep = None
        if args.runs and any(_is_sweep(path) for path in args.runs):
            if len(args.runs) != 1:
                raise WheelrailError("--runs takes run folders or one sweep folder, not both")
            sweep = args.runs[0]
        agents = (load_sweep(sweep, not args.no_baselines) if sweep is not None
                  else load_agents(args.runs, args.models, not args.no_baselines))
        if not agents:
            raise WheelrailError(f"no agent to evaluate: {args.models} holds none and no --runs were given")
        if args.stability is not None:
            from agents.stability import read_rules, with_rules

            for rules_file in args.stability:
                agents = with_rules(agents, read_rules(rules_file))
        config = make_config(**options)  # both tasks run the same held-out rails
        if not args.no_guard:
            from agents.guard import SLIP_GUARD, with_guard

            agents = with_guard(agents, replace(SLIP_GUARD, decision_interval=config.decision_interval))
        by_task = {task: {n: a for n, a in agents.items() if a.task == task} for task in ("adhesion", "traction")}
        # learned protections run in the mode they were trained in; the rules (mode None) run in both
        braking_agents = {n: a for n, a in by_task["traction"].items() if agent_mode(a) != "traction"}
        by_task["traction"] = {n: a for n, a in by_task["traction"].items() if agent_mode(a) != "braking"}
        if not (args.braking or any(agent_mode(a) == "braking" for a in braking_agents.values())):
            braking_agents = {}
        if args.stopping_episodes < 1:
            raise WheelrailError(f"--stopping-episodes must be at least 1, got {args.stopping_episodes}")
        if not args.stopping_speed > STOP_SPEED:
            raise WheelrailError(f"--stopping-speed must exceed {STOP_SPEED:g} m/s, got {args.stopping_speed}")
        with output_folder(args.out, "evaluate", known=RUN_FILES) as run:  # checked and locked before the work
            estimation = {}
            if by_task["adhesion"]:
                estimation = evaluate_estimation(by_task["adhesion"], task_config(config, by_task["adhesion"]),
                                                 args.episodes, args.seed, args.workers, run.path)
            traction = evaluate_traction(by_task["traction"], task_config(config, by_task["traction"]),
                                         args.episodes, args.seed, run.path) if by_task["traction"] else {}
            braking = evaluate_braking(braking_agents, task_config(config, braking_agents), args.episodes,
                                       args.seed, args.stopping_episodes, run.path,
                                       args.stopping_speed) if braking_agents else {}
            names = class_names(config)
            curves = curve_table(config.conditions, config.thresholds)
            print_tables(curves, estimation, traction, names, braking)
            seeds = {}
            if sweep is not None:
                seeds = {"estimation": over_seeds(estimation), "traction": over_seeds(traction),
                         "braking": over_seeds(braking)}
                print_over_seeds(seeds)
            _write_csv(estimation, run.path / "estimation.csv")
            _write_csv(traction, run.path / "traction.csv")
            _write_csv(braking, run.path / "braking.csv")
            settings = {"episodes": args.episodes, "seconds": args.seconds, "seed": args.seed,
                        "speed_range": list(config.speed_range), "demand_mix": list(config.demand_mix),
                        "curves": _heldout_text(heldout_set, args.curves), "heldout_set": heldout_set,
                        "stopping_episodes": args.stopping_episodes, "stopping_speed": args.stopping_speed,
                        "agents": {name: agent.describe() for name, agent in agents.items()}}
            if sweep is not None:
                from agents.statistics import STATISTICS_NOTE

                settings.update(sweep=str(sweep), statistics=STATISTICS_NOTE)
            results = {"run": {"id": run.run_id, "files": run.hashes()}, "settings": settings,
                       "heldout_set": heldout_set,
                       "class_names": list(names), "heldout_curves": curves, "estimation": estimation,
                       "traction": traction, "braking": braking, "seconds": time.perf_counter() - started}
            if sweep is not None:
                results["over_seeds"] = seeds
            run.write_text("results.json", json.dumps(jsonable(results), indent=2) + "\n")
            written = run.names()
    except KeyboardInterrupt:
        print(f"interrupted: {args.out} was left as it was", file=sys.stderr)
        return 130
    except (WheelrailError, OSError) as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    print(f"\n{time.perf_counter() - started:.0f} s; wrote {', '.join(written)} and run.json in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
