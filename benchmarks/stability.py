"""How often the shipped estimation agents change their class on a steady rail, and what the stability rules of
agents/stability.py make of it, without and with the latency aims.

Every rule's parameters are chosen on validation episodes of the TRAINING conditions (split "train", seeds
from VALIDATION_SEED, the validation seeds of training; the posterior's likelihood is calibrated on their first
half, the parameters chosen on the second); the figures reported are on the held-out episodes
evaluate.py scores (C_E-C_H, or --curves; seed 2,000,000), which reach no choice. For each estimation agent in
--models: the raw agent, the dwell rule, the posterior rule (both chosen to meet the flicker aim of at most one
change per minute with the latency aims, median <= 0.3 s and p95 <= 1.5 s or the raw agent's where it already
misses them; where no candidate meets them all, the least flicker whose latency is admissible), and the
posterior "say so" rule (chosen for accuracy minus 10 x unsafe over-estimates with admissible latency, no
flicker aim: it answers the lowest-grip plausible class where the estimates do not tell). Prints the tables,
writes stability.json (every figure, the chosen rules, the candidates' validation figures) and rules.json
(the flicker rules, posterior by default, for `evaluate.py --stability rules.json`) in --out.

    python benchmarks/stability.py [--episodes 256] [--validation-episodes 256] [--out runs/stability]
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

from agents import Agent  # noqa: E402
from agents.data import Episodes, record_episodes  # noqa: E402
from agents.evaluation import required_options, run_estimator, steady_decisions  # noqa: E402
from agents.observability import region_figures  # noqa: E402
from agents.seeds import EVALUATION_SEED, run_block  # noqa: E402
from agents.shipped import shipped_agents  # noqa: E402
from agents.stability import (  # noqa: E402
    MAX_LATENCY_MEDIAN_S,
    PosteriorRule,
    apply_rule,
    choose_rule,
    stability_figures,
)
from agents.training import jsonable, single_thread  # noqa: E402
from wheelrail_env._output import atomic_file  # noqa: E402
from wheelrail_env.envs.config import make_config  # noqa: E402
from wheelrail_env.physics.curve_file import load_curves  # noqa: E402

HELDOUT_SEED = EVALUATION_SEED
#: First seed of run seed 0's validation block (agents/seeds.py): the training-condition episodes rules are chosen on.
VALIDATION_SEED = run_block("validation", 0, 1).start
#: Weight of the unsafe over-estimates in the "say so" rule's choice (accuracy - weight x unsafe rate).
SAY_SO_UNSAFE_WEIGHT = 10.0


def estimation_agents(models: Path) -> dict[str, Agent]:
    """Every saved estimation agent in ``models`` by folder name."""
    return {name: agent for name, agent in shipped_agents(models).items() if agent.task == "adhesion"}


def steady_run_lengths(estimates: np.ndarray, episodes: Episodes) -> np.ndarray:
    """Lengths (decisions) of the runs of one estimated class within the steady stretch of each patch."""
    steady = steady_decisions(episodes)
    lengths: list[int] = []
    for e in range(episodes.n_episodes):
        run, previous = 0, None
        for k in range(episodes.n_steps):
            if not steady[e, k] or (k and episodes.seconds_on_patch[e, k] <= episodes.seconds_on_patch[e, k - 1]):
                if run:
                    lengths.append(run)
                run, previous = (0, None) if not steady[e, k] else (1, estimates[e, k])
                continue
            if estimates[e, k] == previous:
                run += 1
            else:
                if run:
                    lengths.append(run)
                run, previous = 1, estimates[e, k]
        if run:
            lengths.append(run)
    return np.array(lengths)


def run_shares(lengths: np.ndarray) -> dict[str, float]:
    """Share of the runs by length: 1-2 decisions (what a dwell of 0.3 s removes), 3-9, 10 and more (1 s+)."""
    if not len(lengths):
        return {}
    return {"1-2": float((lengths <= 2).mean()), "3-9": float(((lengths >= 3) & (lengths <= 9)).mean()),
            "10+": float((lengths >= 10).mean())}


def describe_rule(rule: Any) -> str:
    if isinstance(rule, PosteriorRule):
        return (f"posterior: {len(rule.band_edges) + 1} bands, weight {rule.weight:g}, alpha down "
                f"{rule.alpha_down:g}, up {rule.alpha_up:g}")
    return f"dwell: up {rule.up}, down {rule.down}"


def table(columns: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def _f(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", type=Path, default=Path(__file__).resolve().parents[1] / "models")
    parser.add_argument("--episodes", type=int, default=256, help="held-out episodes (default 256)")
    parser.add_argument("--validation-episodes", type=int, default=256,
                        help="training-condition validation episodes the rules are chosen on (default 256)")
    parser.add_argument("--seconds", type=float, default=30.0, help="seconds per episode (default 30)")
    parser.add_argument("--curves", type=Path, help="held-out curves file (default C_E-C_H)")
    parser.add_argument("--quick", action="store_true", help="small rule grids (a smoke run)")
    parser.add_argument("--out", type=Path, default=Path("runs/stability"))
    args = parser.parse_args(argv)
    single_thread()
    started = time.perf_counter()
    agents = estimation_agents(args.models)
    options = required_options(agents)
    validation = record_episodes(episodes=args.validation_episodes, envs=min(256, args.validation_episodes),
                                 seed=VALIDATION_SEED, split="train", episode_seconds=args.seconds, **options)
    heldout_options: dict[str, Any] = {"split": "heldout", "episode_seconds": args.seconds, **options}
    if args.curves is not None:
        heldout_options["heldout_conditions"] = load_curves(args.curves)
    heldout = record_episodes(episodes=args.episodes, envs=min(256, args.episodes), seed=HELDOUT_SEED,
                              **heldout_options)
    n_classes = make_config().n_classes
    grids: dict[str, Any] = {"dwell": None, "posterior": None}
    if args.quick:
        grids = {"dwell": {"up": (1, 3), "down": (1, 2)},
                 "posterior": {"bands": (3,), "weight": (0.2, 1.0), "alpha_down": (0.2, 0.5), "alpha_up": (0.9,)}}
    results: dict[str, Any] = {}
    rules: dict[str, Any] = {}
    for name, agent in agents.items():
        raw_validation, _ = run_estimator(agent, validation)
        half = validation.n_episodes // 2  # the likelihood from the first half, the choice on the second
        calibration = (raw_validation[:half], validation.head(half))
        choosing = Episodes(**{**validation.__dict__, **{key: value[half:] for key, value in validation.__dict__.items()
                                                         if isinstance(value, np.ndarray)}})
        raw_heldout, _ = run_estimator(agent, heldout)
        entry: dict[str, Any] = {"raw": {"heldout": {**stability_figures(raw_heldout, heldout),
                                                     **region_figures(raw_heldout, heldout)},
                                         "validation": stability_figures(raw_validation[half:], choosing),
                                         "steady_runs_validation": run_shares(steady_run_lengths(raw_validation,
                                                                                                 validation))}}
        variants = {"dwell": ("dwell", 1.0, 1.0), "posterior": ("posterior", 1.0, 1.0),
                    "posterior say-so": ("posterior", SAY_SO_UNSAFE_WEIGHT, None)}
        for variant, (kind, weight, aim) in variants.items():
            choice = choose_rule(kind, raw_validation[half:], choosing, n_classes, unsafe_weight=weight,
                                 grid=grids[kind], flicker_aim=aim, calibration=calibration)
            held = apply_rule(choice.rule, raw_heldout, heldout)
            timely = [c for c in choice.frontier if c["latency_median_s"] <= MAX_LATENCY_MEDIAN_S + 1e-9]
            entry[variant] = {"rule": choice.rule.to_json(), "described": describe_rule(choice.rule),
                              "met_aims_on_validation": choice.met_aims, "validation": choice.validation,
                              "heldout": {**stability_figures(held, heldout), **region_figures(held, heldout)},
                              "least_flicker_validation_with_median_latency_in_aim":
                                  min((c["class_changes_per_minute_steady"] for c in timely), default=None),
                              "frontier_validation": choice.frontier}
        rules[agent.kind] = entry["posterior"]["rule"]
        results[name] = entry
    columns = ["agent", "rule", "changes/min steady", "latency median (s)", "latency p95 (s)", "detected",
               "accuracy", "unsafe over-est.", "unsafe linear", "unsafe saturation", "unsafe slip"]
    rows = []
    for name, entry in results.items():
        for variant in ("raw", "dwell", "posterior", "posterior say-so"):
            h = entry[variant]["heldout"]
            label = variant if variant == "raw" else entry[variant]["described"]
            rows.append([name, label, _f(h["class_changes_per_minute_steady"], 1), _f(h["latency_median_s"], 2),
                         _f(h["latency_p95_s"], 2), _f(h["detected_share"], 2), _f(h["accuracy"]),
                         _f(h["unsafe_overestimate_rate"]),
                         *(_f(h["unsafe_by_region"][r]) for r in ("linear", "saturation", "slip"))])
    print("\nheld-out (rules chosen on training-condition validation episodes)\n" + table(columns, rows))
    rows = [[name, variant, _f(entry[variant]["validation"]["class_changes_per_minute_steady"], 1),
             _f(entry[variant]["validation"]["latency_median_s"], 2),
             _f(entry[variant]["validation"]["latency_p95_s"], 2),
             _f(entry[variant]["validation"]["accuracy"]), str(entry[variant].get("met_aims_on_validation", "-"))]
            for name, entry in results.items() for variant in ("raw", "dwell", "posterior")]
    print("\nvalidation (training conditions), where the rules were chosen\n"
          + table(["agent", "rule", "changes/min steady", "latency median (s)", "latency p95 (s)", "accuracy",
                   "met every aim"], rows))
    rows = [[name, *(_f(entry["raw"]["steady_runs_validation"].get(k), 2) for k in ("1-2", "3-9", "10+"))]
            for name, entry in results.items()]
    print("\nruns of one estimated class on a steady rail (validation), share by length in decisions of 0.1 s\n"
          + table(["agent", "1-2", "3-9", "10+"], rows))
    report = {"settings": {"episodes": args.episodes, "validation_episodes": args.validation_episodes,
                           "seconds": args.seconds, "heldout_seed": HELDOUT_SEED, "validation_seed": VALIDATION_SEED,
                           "curves": str(args.curves) if args.curves else "C_E, C_F, C_G, C_H",
                           "quick": args.quick},
              "results": results, "seconds": time.perf_counter() - started}
    with atomic_file(args.out / "stability.json") as path:  # each file whole or not at all
        path.write_text(json.dumps(jsonable(report), indent=2) + "\n")
    with atomic_file(args.out / "rules.json") as path:
        path.write_text(json.dumps({"chosen_on": f"{args.validation_episodes} training-condition validation episodes, "
                                                 f"seeds from {VALIDATION_SEED}", "rules": rules}, indent=2) + "\n")
    print(f"\n{time.perf_counter() - started:.0f} s; wrote stability.json and rules.json in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
