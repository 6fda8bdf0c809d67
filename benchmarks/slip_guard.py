"""Choose the slip guard of agents/guard.py on validation episodes of the training conditions, over the seeds of
the learned protections.

For every learned protection in --runs (sweep folders of `train.py --agent ppo-wsp --seeds ...` and
`--agent ppo-wsp-braking --seeds ...`; each seed's folder KIND/seed-N), every threshold of the grid, and the
protection without a guard: --episodes episodes of the run seed's own validation block (agents/seeds.py,
training conditions, never a held-out curve) in the mode it was trained in, their utilisation and slip or slide
events. The choice, one guard for traction and braking: the fewest slip and slide events summed over every
seed of every protection, ties to the highest mean utilisation (the guard that costs least where it is not
needed). Prints the table, writes slip_guard.json (every figure, the choice) in --out.

    python benchmarks/slip_guard.py --runs runs/sweep-wsp runs/sweep-brake [--episodes 256] [--out runs/slip-guard]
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

from agents import load_agent  # noqa: E402
from agents.braking import agent_mode  # noqa: E402
from agents.evaluation import run_traction, traction_metrics  # noqa: E402
from agents.guard import GUARD_THRESHOLDS, SlipGuard, guarded  # noqa: E402
from agents.seeds import run_block  # noqa: E402
from agents.sweep import sweep_runs  # noqa: E402
from agents.training import jsonable, single_thread  # noqa: E402
from wheelrail_env._output import atomic_file  # noqa: E402
from wheelrail_env.envs.config import make_config  # noqa: E402
from wheelrail_env.errors import WheelrailError  # noqa: E402


def choose(rows: list[dict[str, Any]]) -> float | None:
    """The threshold (None: no guard) with the fewest events summed over the rows, ties to the highest mean
    utilisation."""
    by_threshold: dict[float | None, list[dict[str, Any]]] = {}
    for row in rows:
        by_threshold.setdefault(row["threshold"], []).append(row)
    return min(by_threshold, key=lambda t: (sum(r["events"] for r in by_threshold[t]),
                                            -float(np.mean([r["utilisation"] for r in by_threshold[t]]))))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=Path, nargs="+", required=True, help="sweep folders of learned protections")
    parser.add_argument("--episodes", type=int, default=256, help="validation episodes per seed (default 256)")
    parser.add_argument("--thresholds", type=float, nargs="+", default=list(GUARD_THRESHOLDS),
                        help="measured wheel creepages the guard may cut above, - (default: agents.guard's grid)")
    parser.add_argument("--out", type=Path, default=Path("runs/slip-guard"))
    args = parser.parse_args(argv)
    single_thread()
    started = time.perf_counter()
    rows: list[dict[str, Any]] = []
    for sweep in args.runs:
        runs = sweep_runs(sweep)
        if not runs:
            raise WheelrailError(f"{sweep} holds no complete KIND/seed-N run")
        for kind, seeds in runs.items():
            for seed, folder in sorted(seeds.items()):
                agent = load_agent(folder)
                if agent.task != "traction" or not agent.needs_training:
                    continue
                # the wheelset it learned on, its mode and reward
                config = make_config(**{**agent.required_env_options, **agent.env_options})  # type: ignore[attr-defined]
                first = run_block("validation", seed, args.episodes).start
                for threshold in [None, *args.thresholds]:
                    guard = None if threshold is None else SlipGuard(threshold,
                                                                     decision_interval=config.decision_interval)
                    run = run_traction(guarded(agent, guard), args.episodes, first, config)
                    figures = traction_metrics(run, config)
                    rows.append({"kind": kind, "mode": agent_mode(agent), "seed": seed, "threshold": threshold,
                                 "utilisation": figures["utilisation"], "events": figures["slip_events"],
                                 "beyond_peak_share": figures["beyond_peak_share"]})
                    print(f"{kind} seed {seed} guard {threshold}: utilisation {figures['utilisation']:.4f}, "
                          f"{figures['slip_events']} events", flush=True)
    chosen = choose(rows)
    thresholds = [None, *args.thresholds]
    lines = ["| protection | " + " | ".join("no guard" if t is None else f"guard {t:.0%}" for t in thresholds) + " |",
             "|---|" + "---|" * len(thresholds)]
    for kind in dict.fromkeys(r["kind"] for r in rows):
        cells = []
        for t in thresholds:
            picked = [r for r in rows if r["kind"] == kind and r["threshold"] == t]
            cells.append(f"{np.mean([r['utilisation'] for r in picked]):.4f} / {sum(r['events'] for r in picked)}")
        lines.append(f"| {kind} ({len(picked)} seeds) | " + " | ".join(cells) + " |")
    print("\nvalidation (training conditions): mean utilisation / slip or slide events summed over the seeds\n"
          + "\n".join(lines))
    print(f"\nchosen: {'no guard' if chosen is None else f'a guard at {chosen:.0%} measured wheel creepage'} "
          "(fewest events, ties to the highest utilisation)")
    report = {"settings": {"episodes": args.episodes, "runs": [str(p) for p in args.runs],
                           "thresholds": args.thresholds},
              "rows": rows, "chosen_threshold": chosen, "seconds": time.perf_counter() - started}
    with atomic_file(args.out / "slip_guard.json") as path:  # whole or not at all
        path.write_text(json.dumps(jsonable(report), indent=2) + "\n")
    print(f"{time.perf_counter() - started:.0f} s; wrote slip_guard.json in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
