"""Where the seeking rule loses stopping distance on low-adhesion training rails, and what the hold buys there.

On the validation stopping rails of benchmarks/seeking_wsp.py (the first STOP_RAILS draws of the training
distribution from run seed 0's validation block whose peak is at most 0.05; never a held-out curve) it runs the
stopping test (agents/braking.py: 20 to 5 m/s under a brake of 0.15, --runs runs per rail, the seeds of that
choice) with the conventional rule (reactive-wsp), the seeking rule as chosen (agents/seeking.py's defaults) and
the same rule with each --hold-rise, and prints each one's stopping-distance extension per rail. On --rail (by
default the rail where the chosen rule is furthest behind the conventional one) it also traces the runs: the axle
creepage's 10th, 50th and 90th percentiles over the braking (to the stop speed) and the force delivered as a share
of the rail's peak. This is the trace of docs/agents.md, "A hold while the wheel climbs back (stop 28; tried, not
chosen)". Writes stopping_trace.json (every figure) in --out, whole or not at all.

    python benchmarks/stopping_trace.py [--runs 2] [--hold-rise 0.0005 0.001 0.002] [--out runs/stopping-trace]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.base import Agent  # noqa: E402
from agents.braking import STOP_SPEED, run_stopping, stopping_config  # noqa: E402
from agents.seeds import run_block  # noqa: E402
from agents.training import build_baseline, jsonable, single_thread  # noqa: E402
from wheelrail_env._output import atomic_file  # noqa: E402
from wheelrail_env.envs.config import make_config  # noqa: E402
from wheelrail_env.envs.vector_env import TractionControlVectorEnv  # noqa: E402
from wheelrail_env.physics.creep import CreepCurve  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from seeking_wsp import STOP_RAILS, STOP_RUNS, stopping_rails  # noqa: E402


def rules(hold_rises: list[float]) -> dict[str, Agent]:
    """The conventional rule, the seeking rule as chosen, and the seeking rule with each hold_rise, braking."""
    chosen = build_baseline("seeking-wsp", {"mode": "braking"})
    found: dict[str, Agent] = {"reactive-wsp": build_baseline("reactive-wsp", {"mode": "braking"}),
                               "seeking-wsp": chosen}
    for rise in hold_rises:
        found[f"seeking-wsp, hold_rise {rise:g}"] = type(chosen)(chosen.feature_names,
                                                                  **{**chosen.settings(), "hold_rise": rise})
    return found


def behind_by(seeking: float | None, reactive: float | None) -> float:
    """How far the seeking rule's stopping-distance extension on a rail is behind the conventional rule's (-): a
    rail where the seeking rule stopped no run is furthest behind (inf), one where only the conventional rule
    stopped none is not behind at all (-inf)."""
    if seeking is None:
        return math.inf
    if reactive is None:
        return -math.inf
    return seeking - reactive


def trace(agent: Agent, curve: CreepCurve, runs: int, seed: int) -> dict[str, float]:
    """Over ``runs`` stopping runs on ``curve`` (seeds ``seed + i``), until each run's speed falls below the stop
    speed: the axle creepage's magnitude at its 10th, 50th and 90th percentiles (%) and the force delivered as a
    share of the rail's peak (the mean adhesion in use over the mean peak, -)."""
    config = stopping_config(curve, make_config(mode="braking"), split="train")
    env = TractionControlVectorEnv(runs, config=config)
    observation, info = env.reset(seed=seed)
    creepage, used, peak = [], [], []
    running = np.ones(runs, dtype=bool)
    for step in range(config.max_steps):
        action = agent.predict(observation, episode_start=np.full(runs, step == 0), info=info)
        observation, _, terminated, truncated, info = env.step(action)
        creepage.extend(np.abs(info["creepage"][running]) * 100.0)
        used.extend(np.abs(info["adhesion_used"][running]))
        peak.extend(info["peak_adhesion"][running])
        running &= (info["speed"] >= STOP_SPEED) & ~(terminated | truncated)
        if not running.any():
            break
    env.close()
    low, median, high = np.percentile(creepage, [10, 50, 90])
    return {"creepage_p10_percent": float(low), "creepage_median_percent": float(median),
            "creepage_p90_percent": float(high), "share_of_peak": float(np.mean(used) / np.mean(peak))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=STOP_RUNS, help=f"stopping runs per rail (default {STOP_RUNS})")
    parser.add_argument("--rails", type=int, default=STOP_RAILS,
                        help=f"the first N validation stopping rails (default {STOP_RAILS}, the choice's)")
    parser.add_argument("--hold-rise", type=float, nargs="*", default=[0.0005, 0.001, 0.002],
                        help="the hold's least rise of the rail's measured force to try (default 0.0005 0.001 0.002)")
    parser.add_argument("--rail", help="the rail to trace (default: where the chosen rule is furthest behind)")
    parser.add_argument("--out", type=Path, default=Path("runs/stopping-trace"))
    args = parser.parse_args(argv)
    if args.runs < 1 or not 1 <= args.rails <= STOP_RAILS:
        parser.error(f"--runs must be at least 1 and --rails between 1 and {STOP_RAILS}")
    if any(not 0 < rise < 1 for rise in args.hold_rise):
        parser.error("every --hold-rise must lie between 0 and 1 (0 is the chosen rule, run anyway)")
    single_thread()
    started = time.perf_counter()
    first = run_block("validation", 0, 256).start  # the seeds of benchmarks/seeking_wsp.py's stopping test
    rails = stopping_rails(first)[:args.rails]
    names = [c.name for c in rails]
    if args.rail is not None and args.rail not in names:
        parser.error(f"--rail {args.rail!r} is not one of the validation stopping rails: {', '.join(names)}")
    agents = rules(args.hold_rise)
    stopping = {name: run_stopping(agent, rails, args.runs, first, make_config(mode="braking"), split="train")
                for name, agent in agents.items()}
    extension = {name: {rail: found["curves"][rail]["stopping_distance_extension"] for rail in found["curves"]}
                 for name, found in stopping.items()}
    behind = args.rail or max(names, key=lambda rail: behind_by(extension["seeking-wsp"][rail],
                                                                extension["reactive-wsp"][rail]))
    curve = rails[names.index(behind)]
    traced = {name: trace(agents[name], curve, args.runs, first) for name in agents}
    print("stopping-distance extension over the ideal, validation stopping rails (training draws), "
          f"{args.runs} runs each from 20 to 5 m/s under 0.15")
    print("| rail | peak | " + " | ".join(agents) + " |\n|" + "---|" * (len(agents) + 2))
    for rail in rails:
        print(f"| {rail.name} | {stopping['reactive-wsp']['curves'][rail.name]['peak_adhesion']:.3f} | "
              + " | ".join(f"{extension[name][rail.name]:.3f}" if extension[name][rail.name] is not None else "-"
                           for name in agents) + " |")
    print("| all rails (stopped share) | | " + " | ".join(
        f"{found['stopping_distance_extension']:.3f} ({found['stopped_share']:.2f})" for found in stopping.values())
        + " |")
    print(f"\ntrace on {behind}: | rule | creepage p10 / median / p90 (%) | force delivered, share of the peak |")
    for name, figures in traced.items():
        print(f"| {name} | {figures['creepage_p10_percent']:.1f} / {figures['creepage_median_percent']:.1f} / "
              f"{figures['creepage_p90_percent']:.1f} | {figures['share_of_peak']:.2f} |")
    report = {"settings": {"runs": args.runs, "first_seed": first, "rails": names, "hold_rises": args.hold_rise,
                           "traced_rail": behind},
              "rules": {name: agent.settings() for name, agent in agents.items()},
              "stopping": stopping, "trace": traced, "seconds": time.perf_counter() - started}
    with atomic_file(args.out / "stopping_trace.json") as path:  # whole or not at all
        path.write_text(json.dumps(jsonable(report), indent=2) + "\n")
    print(f"\n{time.perf_counter() - started:.0f} s; wrote stopping_trace.json in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
