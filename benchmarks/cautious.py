"""What saying so buys: the cautious rule of agents/cautious.py (answer the highest class whose stated probability
of over-stating the grip is at most a risk) for every estimation agent that states class probabilities, against
the raw agent, on the held-out sets.

The risk is chosen per agent on validation episodes of the TRAINING conditions (split "train", seeds from run
seed 0's validation block, as benchmarks/stability.py): the largest of agents.cautious.RISK_GRID whose
over-estimates stay within --aim (default 1 %, issue #17) in every operating region. The figures reported are on
held-out episodes that reach no choice: C_E-C_H ("paper") and the curve generator's held-out region ("region"),
256 episodes each from seed 2,000,000, the decisions evaluate.py scores. ``--runs`` adds trained run folders
(train.py's DIR/KIND/seed-N, e.g. five seeds of the classifier): each is chosen and scored alone, and the table
gives the mean over them with its 95 % bootstrap interval (agents/statistics.py).

Prints the tables and writes cautious.json (every figure, the chosen risks, each candidate's validation figures)
and rules.json (one risk rule per agent kind of --models, for `evaluate.py --stability rules.json`) in --out.

    python benchmarks/cautious.py [--runs runs/sweep/classifier/seed-*] [--out runs/cautious]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents import Agent, load_agent  # noqa: E402
from agents.cautious import MAX_UNSAFE_RATE, RiskRule, choose_risk, worst_region_unsafe  # noqa: E402
from agents.data import Episodes, record_episodes  # noqa: E402
from agents.evaluation import required_options, run_estimation  # noqa: E402
from agents.observability import region_figures  # noqa: E402
from agents.seeds import EVALUATION_SEED, run_block  # noqa: E402
from agents.shipped import shipped_agents  # noqa: E402
from agents.stability import stability_figures  # noqa: E402
from agents.statistics import format_interval, summarise, table  # noqa: E402
from agents.training import jsonable, single_thread  # noqa: E402
from wheelrail_env._output import atomic_file  # noqa: E402
from wheelrail_env.envs.config import REGIONS  # noqa: E402
from wheelrail_env.physics.curve_generator import heldout_region_curves  # noqa: E402

#: First seed of run seed 0's validation block: the training-condition episodes the risk is chosen on.
VALIDATION_SEED = run_block("validation", 0, 1).start
HELDOUT_SETS = ("paper", "region")
#: The figures given over the --runs as mean and interval.
SUMMARISED = ("accuracy", "unsafe_overestimate_rate", "worst_region_unsafe", "class_changes_per_minute_steady")


def stating_agents(models: Path | None, runs: list[Path]) -> dict[str, Agent]:
    """Every estimation agent that states class probabilities: those saved in ``models`` by folder name, then
    each of ``runs`` as "KIND/seed-N" (its two last path parts)."""
    candidates = {} if models is None else shipped_agents(models)
    candidates.update({f"{run.parent.name}/{run.name}": load_agent(run) for run in runs})
    return {name: agent for name, agent in candidates.items()
            if agent.task == "adhesion" and callable(getattr(agent, "class_probabilities", None))}


def heldout_episodes(which: str, episodes: int, seconds: float, options: dict[str, Any]) -> Episodes:
    """The held-out episodes of set ``which`` ("paper": C_E-C_H; "region": the generator's held-out region)."""
    extra = {"heldout_conditions": heldout_region_curves()} if which == "region" else {}
    return record_episodes(episodes=episodes, envs=min(256, episodes), seed=EVALUATION_SEED, split="heldout",
                           episode_seconds=seconds, **options, **extra)


def figures(classes: np.ndarray, episodes: Episodes) -> dict[str, Any]:
    """Accuracy and over-estimates overall and by region, the worst region's, flicker and detection latency."""
    out = {**region_figures(classes, episodes), **stability_figures(classes, episodes)}
    out["worst_region_unsafe"] = worst_region_unsafe(out)
    return out


def _f(value: Any, digits: int = 3) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", type=Path, default=Path(__file__).resolve().parents[1] / "models",
                        help="folder of saved agents (default: the shipped models/)")
    parser.add_argument("--no-models", action="store_true", help="score only --runs")
    parser.add_argument("--runs", type=Path, nargs="*", default=[], help="trained run folders (DIR/KIND/seed-N)")
    parser.add_argument("--episodes", type=int, default=256, help="held-out episodes per set (default 256)")
    parser.add_argument("--validation-episodes", type=int, default=256,
                        help="training-condition validation episodes the risk is chosen on (default 256)")
    parser.add_argument("--seconds", type=float, default=30.0, help="seconds per episode (default 30)")
    parser.add_argument("--sets", nargs="+", choices=HELDOUT_SETS, default=list(HELDOUT_SETS),
                        help="held-out sets (default both)")
    parser.add_argument("--aim", type=float, default=MAX_UNSAFE_RATE,
                        help=f"over-estimate rate allowed in every region on validation (default {MAX_UNSAFE_RATE})")
    parser.add_argument("--out", type=Path, default=Path("runs/cautious"))
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.validation_episodes < 2 or not args.seconds > 0 or not 0 < args.aim < 1:
        parser.error("--episodes >= 1, --validation-episodes >= 2, --seconds > 0 and 0 < --aim < 1")
    single_thread()
    started = time.perf_counter()
    agents = stating_agents(None if args.no_models else args.models, args.runs)
    if not agents:
        parser.error("no estimation agent that states class probabilities in --models or --runs")
    options = required_options(agents)
    validation = record_episodes(episodes=args.validation_episodes, envs=min(256, args.validation_episodes),
                                 seed=VALIDATION_SEED, split="train", episode_seconds=args.seconds, **options)
    heldout = {which: heldout_episodes(which, args.episodes, args.seconds, options) for which in args.sets}
    results: dict[str, Any] = {}
    for name, agent in agents.items():
        on_validation = run_estimation(agent, validation)
        assert on_validation.probabilities is not None  # stating_agents keeps only agents that state them
        choice = choose_risk(on_validation.probabilities, on_validation.classes, validation, args.aim)
        entry: dict[str, Any] = {"kind": agent.kind, "rule": choice.rule.to_json(), "met_aim_on_validation":
                                 choice.met_aim, "validation": {"cautious": choice.validation},
                                 "candidates_validation": choice.candidates}
        entry["validation"]["raw"] = figures(on_validation.classes, validation)
        for which, episodes in heldout.items():
            run = run_estimation(agent, episodes)
            assert run.probabilities is not None
            cautious = choice.rule.decide(run.probabilities, run.classes)
            entry[which] = {"raw": figures(run.classes, episodes), "cautious": figures(cautious, episodes),
                            "lowered_share": float((cautious < run.classes).mean()),
                            # every candidate risk held out: the trade-off, reported and never used for a choice
                            "frontier": [{"risk": c["risk"],
                                          **figures(RiskRule(c["risk"]).decide(run.probabilities, run.classes),
                                                    episodes)}
                                         for c in choice.candidates]}
        results[name] = entry
    rows = []
    for name, entry in results.items():
        for which in args.sets:
            for variant in ("raw", "cautious"):
                f = entry[which][variant]
                rows.append([name, which, variant if variant == "raw" else f"risk {entry['rule']['risk']:g}",
                             _f(f["accuracy"]), _f(f["unsafe_overestimate_rate"]),
                             " / ".join(_f(f["accuracy_by_region"][r], 2) for r in REGIONS),
                             " / ".join(_f(f["unsafe_by_region"][r]) for r in REGIONS),
                             _f(f["class_changes_per_minute_steady"], 1),
                             f"{_f(f['latency_median_s'], 2)} / {_f(f['latency_p95_s'], 2)}"])
    print(f"\nheld out (risk chosen on {args.validation_episodes} training-condition validation episodes: the largest "
          f"with over-estimates <= {args.aim:g} in every region)\n"
          + table(["agent", "set", "rule", "accuracy", "unsafe over-est.", "accuracy " + " / ".join(REGIONS),
                   "unsafe " + " / ".join(REGIONS), "changes/min steady", "latency median / p95 (s)"], rows))
    rows = [[name, f"{point['risk']:g}", *(f"{_f(entry[which]['frontier'][i]['accuracy'])} / "
                                           f"{_f(entry[which]['frontier'][i]['worst_region_unsafe'])}"
                                           for which in args.sets),
             f"{_f(c['accuracy'])} / {_f(c['worst_region_unsafe'])}"]
            for name, entry in results.items() if "/" not in name
            for i, (point, c) in enumerate(zip(entry[args.sets[0]]["frontier"], entry["candidates_validation"]))]
    print("\nthe trade-off: accuracy / worst region's over-estimates at every candidate risk (held out: reported, "
          "never used to choose)\n" + table(["agent", "risk", *(f"held out, {which}" for which in args.sets),
                                             "validation (where the risk is chosen)"], rows))
    over_runs: dict[str, Any] = {}
    kinds = sorted({entry["kind"] for name, entry in results.items() if "/" in name})
    for kind in kinds:
        members = {name: entry for name, entry in results.items() if "/" in name and entry["kind"] == kind}
        over_runs[kind] = {which: {variant: {figure: summarise({i: members[n][which][variant][figure]
                                                                for i, n in enumerate(members)})
                                             for figure in SUMMARISED}
                                   for variant in ("raw", "cautious")} for which in args.sets}
        over_runs[kind]["runs"] = list(members)
    if over_runs:
        rows = [[kind, which, variant, *(format_interval(summary[which][variant][figure],
                                                         digits=1 if figure.startswith("class") else 3)
                                         for figure in SUMMARISED)]
                for kind, summary in over_runs.items() for which in args.sets for variant in ("raw", "cautious")]
        print("\nover the --runs, mean [95 % bootstrap interval]\n"
              + table(["kind", "set", "rule", "accuracy", "unsafe over-est.", "worst region's unsafe",
                       "changes/min steady"], rows))
    report = {"settings": {"episodes": args.episodes, "validation_episodes": args.validation_episodes,
                           "seconds": args.seconds, "heldout_seed": EVALUATION_SEED, "validation_seed": VALIDATION_SEED,
                           "sets": args.sets, "aim": args.aim},
              "results": results, "over_runs": over_runs, "seconds": time.perf_counter() - started}
    shipped = [entry for name, entry in results.items() if "/" not in name]
    rules = {entry["kind"]: entry["rule"] for entry in shipped}
    with atomic_file(args.out / "cautious.json") as path:
        path.write_text(json.dumps(jsonable(report), indent=2) + "\n")
    written = "cautious.json"
    if len(rules) < len(shipped):  # a rules file holds one rule per kind: which agent's would be a guess
        print("two --models agents share a kind: no rules.json (score them with their own rules files)")
    elif rules:
        with atomic_file(args.out / "rules.json") as path:
            path.write_text(json.dumps({"chosen_on": f"{args.validation_episodes} training-condition validation "
                                                     f"episodes, seeds from {VALIDATION_SEED}", "rules": rules},
                                       indent=2) + "\n")
        written += " and rules.json"
    print(f"\n{time.perf_counter() - started:.0f} s; wrote {written} in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
