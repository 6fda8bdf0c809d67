"""Where the peak can be seen at all: the observability bound per operating region, beside every estimation
agent, on the same held-out decisions.

The bound is the accuracy of the best classifier of the class that sees the true, noise-free operating point:
the local creep slope d mu / d lambda at the interval's creepage and the adhesion in use |mu|
(agents/observability.py: k nearest neighbours in rank space, fitted on TRAINING episodes, k chosen on
training-condition validation episodes). It depends on the training distribution: it is what a classifier
trained on those rails can reach from the operating point, not a bound over every distribution. Beside it:
the same with the creepage |lambda| added (the whole operating point), and the held-out rails' own
observability (the classifier cross-fitted on the other half of the held-out episodes: what one that knew
their distribution could reach; a figure reported, never a choice, since it is fitted on what it describes).
Prints the
accuracy and the unsafe over-estimate rate of the bound and of every agent in --models per region (linear,
saturation, slip), and each agent's gap to the bound; writes observability.json in --out.

    python benchmarks/observability.py [--train-episodes 256] [--episodes 256] [--out runs/observability]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.data import record_episodes  # noqa: E402
from agents.evaluation import required_options, run_estimator  # noqa: E402
from agents.observability import (  # noqa: E402
    FEATURES,
    SLOPE_AND_ADHESION,
    OperatingPointClassifier,
    cross_fitted,
    region_figures,
)
from agents.seeds import run_block  # noqa: E402
from agents.training import jsonable, single_thread  # noqa: E402
from wheelrail_env.envs.config import REGIONS, make_config  # noqa: E402
from wheelrail_env.physics.curve_file import load_curves  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stability import HELDOUT_SEED, VALIDATION_SEED, estimation_agents, table  # noqa: E402

#: Seed of the training episodes the bound is fitted on: train.py's seed 0 (seed * 100,003).
TRAIN_SEED = run_block("training", 0, 1).start  # run seed 0's training block (agents/seeds.py)


def _f(value: Any) -> str:
    return "-" if value is None else f"{value:.3f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--models", type=Path, default=Path(__file__).resolve().parents[1] / "models")
    parser.add_argument("--train-episodes", type=int, default=256, help="training episodes the bound is fitted on")
    parser.add_argument("--validation-episodes", type=int, default=128, help="validation episodes choosing k")
    parser.add_argument("--episodes", type=int, default=256, help="held-out episodes (default 256)")
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--curves", type=Path, help="held-out curves file (default C_E-C_H)")
    parser.add_argument("--out", type=Path, default=Path("runs/observability"))
    args = parser.parse_args(argv)
    single_thread()
    started = time.perf_counter()
    agents = estimation_agents(args.models)
    options = required_options(agents)
    train = record_episodes(episodes=args.train_episodes, envs=min(256, args.train_episodes), seed=TRAIN_SEED,
                            split="train", episode_seconds=args.seconds)
    validation = record_episodes(episodes=args.validation_episodes, envs=min(256, args.validation_episodes),
                                 seed=VALIDATION_SEED, split="train", episode_seconds=args.seconds)
    heldout_options: dict[str, Any] = {"split": "heldout", "episode_seconds": args.seconds, **options}
    if args.curves is not None:
        heldout_options["heldout_conditions"] = load_curves(args.curves)
    heldout = record_episodes(episodes=args.episodes, envs=min(256, args.episodes), seed=HELDOUT_SEED,
                              **heldout_options)
    n_classes = make_config().n_classes
    results: dict[str, Any] = {}
    bounds = {}
    for label, features in (("slope, |mu|", SLOPE_AND_ADHESION), ("slope, |mu|, |lambda|", FEATURES)):
        bound = OperatingPointClassifier.fit(train, n_classes, validation=validation, seed=TRAIN_SEED,
                                             features=features)
        bounds[label] = bound
        results[f"bound ({label}), trained, k={bound.k}"] = {
            "heldout": region_figures(bound.predict(heldout), heldout),
            "validation": region_figures(bound.predict(validation), validation), "k": bound.k,
            "features": list(features), "fitted_on": "training episodes"}
    for label, features in (("slope, |mu|", SLOPE_AND_ADHESION), ("slope, |mu|, |lambda|", FEATURES)):
        k = bounds[label].k
        results[f"held-out rails' own ({label}), cross-fitted"] = {
            "heldout": region_figures(cross_fitted(heldout, n_classes, k, features), heldout), "k": k,
            "features": list(features), "fitted_on": "the other half of the held-out episodes (a report, no choice)"}
    for name, agent in agents.items():
        estimates, _ = run_estimator(agent, heldout)
        results[name] = {"heldout": region_figures(estimates, heldout)}
    reference = next(iter(results))  # the bound: (slope, |mu|) fitted on the training rails
    bound_names = [name for name in results if name not in agents]
    for name in agents:
        mine = results[name]["heldout"]["accuracy_by_region"]
        results[name]["gap_to_bound"] = {
            bound: {r: None if mine[r] is None or results[bound]["heldout"]["accuracy_by_region"][r] is None
                    else results[bound]["heldout"]["accuracy_by_region"][r] - mine[r] for r in REGIONS}
            for bound in bound_names}
    shares = results[reference]["heldout"]["region_share"]
    columns = ["held out", "accuracy", *(f"{r} ({shares[r]:.0%})" for r in REGIONS), "unsafe",
               *(f"unsafe {r}" for r in REGIONS)]
    rows = [[name, _f(e["heldout"]["accuracy"]),
             *(_f(e["heldout"]["accuracy_by_region"][r]) for r in REGIONS),
             _f(e["heldout"]["unsafe_overestimate_rate"]),
             *(_f(e["heldout"]["unsafe_by_region"][r]) for r in REGIONS)] for name, e in results.items()]
    print("\naccuracy and unsafe over-estimates by operating region, held out\n" + table(columns, rows))
    for name, entry in results.items():
        if "validation" in entry:
            v = entry["validation"]["accuracy_by_region"]
            print(f"{name} on training-condition validation episodes: accuracy "
                  + ", ".join(f"{r} {_f(v[r])}" for r in REGIONS))
    args.out.mkdir(parents=True, exist_ok=True)
    report = {"settings": {"train_episodes": args.train_episodes, "train_seed": TRAIN_SEED,
                           "validation_episodes": args.validation_episodes, "validation_seed": VALIDATION_SEED,
                           "episodes": args.episodes, "heldout_seed": HELDOUT_SEED, "seconds": args.seconds,
                           "curves": str(args.curves) if args.curves else "C_E, C_F, C_G, C_H"},
              "results": results, "seconds": time.perf_counter() - started}
    (args.out / "observability.json").write_text(json.dumps(jsonable(report), indent=2) + "\n")
    print(f"\n{time.perf_counter() - started:.0f} s; wrote observability.json in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
