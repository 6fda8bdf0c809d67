"""Choose the adhesion-seeking protection's settings (agents/seeking.py) on validation episodes of the training
conditions, traction and braking.

Every setting of the grid, and the conventional protection (reactive-wsp) as the reference, drives --episodes
episodes of run seed 0's validation block (agents/seeds.py: training conditions, never a held-out curve) in
each mode. The choice, fixed before the first run: the highest mean utilisation (traction and braking) among
the settings whose slip and slide events, summed over both modes, are no more than the conventional rule's on
the same episodes; if none qualifies, the fewest events, ties to the highest utilisation. Prints the table,
writes seeking_wsp.json (every figure, the choice) in --out.

    python benchmarks/seeking_wsp.py [--episodes 256] [--out runs/seeking-wsp]
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.evaluation import run_traction, traction_metrics  # noqa: E402
from agents.seeds import run_block  # noqa: E402
from agents.seeking import SEEK_MEMORY, SEEK_MIN_RISE, SeekingWSP  # noqa: E402
from agents.training import build_baseline, jsonable, single_thread  # noqa: E402
from wheelrail_env._output import atomic_file  # noqa: E402
from wheelrail_env.envs.config import make_config  # noqa: E402
from wheelrail_env.envs.observation import observation_names  # noqa: E402

#: The grids, searched as one (their union): the tangent's share of the rail's own that marks the knee, the step
#: back, the reach (1/s), the runaway creepage and its cut. The memory (3 s) and the least rise (0.05 %) are fixed.
#: The first grid's choice (share 0.35, back 0.9, rate 1, runaway 0.05, cut 0.25) sat at its corner, so the second
#: widens it past that corner; the rule and the episodes are the same.
GRIDS = ({"share": (0.1, 0.2, 0.35), "back": (0.8, 0.9), "rate": (0.5, 1.0), "runaway": (0.03, 0.05),
          "cut": (0.5, 0.25)},
         {"share": (0.2, 0.35, 0.5, 0.7), "back": (0.8, 0.9), "rate": (1.0, 2.0), "runaway": (0.05, 0.08),
          "cut": (0.25, 0.15)})
MODES = ("traction", "braking")


SETTINGS = ("share", "back", "rate", "runaway", "cut")


def settings_grid(grids: tuple[dict[str, tuple[float, ...]], ...] | None = None) -> list[dict[str, float]]:
    """Every combination of each grid's values (None: :data:`GRIDS`), once each, as SeekingWSP keyword
    arguments."""
    combinations: dict[tuple[float, ...], dict[str, float]] = {}
    for grid in GRIDS if grids is None else grids:
        for values in itertools.product(*(grid[name] for name in SETTINGS)):
            combinations.setdefault(values, dict(zip(SETTINGS, values)))
    return list(combinations.values())


def choose(rows: list[dict[str, Any]], reference_events: int) -> dict[str, float]:
    """The settings of the module docstring's rule. ``rows`` hold one entry per setting and mode: its
    "settings", "utilisation" and "events"; ``reference_events`` is the conventional rule's, summed over the
    modes."""
    by_setting: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        by_setting.setdefault(json.dumps(row["settings"], sort_keys=True), []).append(row)
    summary = {key: (sum(r["events"] for r in picked), float(np.mean([r["utilisation"] for r in picked])))
               for key, picked in by_setting.items()}
    safe = [key for key, (events, _) in summary.items() if events <= reference_events]
    if safe:
        best = max(safe, key=lambda key: summary[key][1])
    else:
        best = min(summary, key=lambda key: (summary[key][0], -summary[key][1]))
    return dict(json.loads(best))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=256, help="validation episodes per mode (default 256)")
    parser.add_argument("--out", type=Path, default=Path("runs/seeking-wsp"))
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    single_thread()
    started = time.perf_counter()
    first = run_block("validation", 0, args.episodes).start
    rows: list[dict[str, Any]] = []
    reference: dict[str, dict[str, Any]] = {}
    grid = settings_grid()
    for mode in MODES:
        config = make_config(mode=mode)
        names = observation_names(config, drive=True)
        figures = traction_metrics(run_traction(build_baseline("reactive-wsp", {"mode": mode}), args.episodes,
                                                first, config), config)
        reference[mode] = {"utilisation": figures["utilisation"], "events": figures["slip_events"]}
        print(f"{mode} reactive-wsp: utilisation {figures['utilisation']:.4f}, {figures['slip_events']} events",
              flush=True)
        for settings in grid:
            agent = SeekingWSP(names, **settings, memory=SEEK_MEMORY, min_rise=SEEK_MIN_RISE,
                               decision_interval=config.decision_interval)
            figures = traction_metrics(run_traction(agent, args.episodes, first, config), config)
            rows.append({"mode": mode, "settings": settings, "utilisation": figures["utilisation"],
                         "events": figures["slip_events"], "beyond_peak_share": figures["beyond_peak_share"]})
            print(f"{mode} {settings}: utilisation {figures['utilisation']:.4f}, {figures['slip_events']} events",
                  flush=True)
    reference_events = sum(r["events"] for r in reference.values())
    chosen = choose(rows, reference_events)
    lines = ["| share | back | rate | runaway | cut | traction | braking | events | mean utilisation |",
             "|---|---|---|---|---|---|---|---|---|"]
    for settings in grid:
        picked = {r["mode"]: r for r in rows if r["settings"] == settings}
        mark = " (chosen)" if settings == chosen else ""
        lines.append("| " + " | ".join(f"{settings[k]:g}" for k in SETTINGS) + " | "
                     + " | ".join(f"{picked[m]['utilisation']:.4f} / {picked[m]['events']}" for m in MODES)
                     + f" | {sum(picked[m]['events'] for m in MODES)} | "
                     f"{np.mean([picked[m]['utilisation'] for m in MODES]):.4f}{mark} |")
    lines.append("| reactive-wsp | | | | | " + " | ".join(
        f"{reference[m]['utilisation']:.4f} / {reference[m]['events']}" for m in MODES)
        + f" | {reference_events} | {np.mean([reference[m]['utilisation'] for m in MODES]):.4f} |")
    print("\nvalidation (training conditions): utilisation / slip or slide events\n" + "\n".join(lines))
    print(f"\nchosen: {chosen}")
    report = {"settings": {"episodes": args.episodes, "first_seed": first, "grids": GRIDS, "memory": SEEK_MEMORY,
                           "min_rise": SEEK_MIN_RISE},
              "reference": reference, "rows": rows, "chosen": chosen, "seconds": time.perf_counter() - started}
    with atomic_file(args.out / "seeking_wsp.json") as path:  # whole or not at all
        path.write_text(json.dumps(jsonable(report), indent=2) + "\n")
    print(f"{time.perf_counter() - started:.0f} s; wrote seeking_wsp.json in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
