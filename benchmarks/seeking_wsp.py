"""Choose the adhesion-seeking protection's settings (agents/seeking.py) on validation episodes of the training
conditions (traction, braking, and traction from a low speed) and on validation stopping runs on low-adhesion
training rails.

Every setting of the grid, and the conventional protection (reactive-wsp) as the reference, drives episodes of
run seed 0's validation block (agents/seeds.py: training conditions, never a held-out curve) in three parts
(PARTS): --episodes episodes in each mode, traction and braking, as the environment draws them (15-30 m/s); and
half as many in traction from LOW_SPEEDS (6-8 m/s) under a high demand, where a wheel runs away within one
decision (the low-speed part, added in stop 26 with the reach_speed setting). Then the stopping test
(agents/braking.py, EN 15595's form: 20 to 5 m/s under a brake of 0.15) runs on the first STOP_RAILS rails of
the training distribution's draws from the same block's first seed whose peak is at most 0.05 (training rails:
curve_generator.TRAINING_DISTRIBUTION), STOP_RUNS runs each.

The choice, fixed before the first run: among the settings whose slip and slide events, summed over the three
parts, are no more than the conventional rule's on the same episodes, in order of mean utilisation (of the three
parts), the first whose stopping runs all stop (a run that slides has not stopped); if none does, the one that
stops the most runs, ties to the highest utilisation; if no setting is within the events, the fewest events,
ties to the highest utilisation. (The stopping test runs down that order only as far as the choice.)

Prints the table, writes seeking_wsp.json (every figure, the choice) in --out. The settings run as Ray tasks,
one CPU each (--num-cpus, default the machine's), or in this process (--serial).

    python benchmarks/seeking_wsp.py [--episodes 256] [--num-cpus N | --serial] [--out runs/seeking-wsp]
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
from tqdm import tqdm

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from agents.braking import LOW_ADHESION, START_SPEED, run_stopping  # noqa: E402
from agents.evaluation import run_traction, traction_metrics  # noqa: E402
from agents.seeds import run_block  # noqa: E402
from agents.seeking import SEEK_MEMORY, SEEK_MIN_RISE, SeekingWSP, spin_factor  # noqa: E402
from agents.sweep import init_ray  # noqa: E402
from agents.training import build_baseline, jsonable, single_thread  # noqa: E402
from wheelrail_env._output import atomic_file  # noqa: E402
from wheelrail_env.envs.config import make_config  # noqa: E402
from wheelrail_env.envs.observation import observation_names  # noqa: E402
from wheelrail_env.physics.creep import CreepCurve  # noqa: E402
from wheelrail_env.physics.curve_generator import TRAINING_DISTRIBUTION  # noqa: E402

#: The grids, searched as one (their union): the tangent's share of the rail's own that marks the knee, the step
#: back, the reach (1/s), the runaway creepage and its cut, the pivot of the reach (a pivot of 1 is a fixed step;
#: below 1 the reach is in proportion to the share above the pivot), the reach speed (m/s: below it the reach is
#: in proportion to the speed; 0, stop 25's rule, reaches alike at every speed), the spin factor (s^2/m: 0, stop
#: 26's rule, cuts by ``cut`` alone; the validation wheelset's agents.seeking.spin_factor caps the cut at ``back``
#: of the rail's force measured from the wheelset's spin), the runaway test's lead (decisions: 0 tests the
#: creepage as measured) and the hold's least rise of the rail's measured force (-, per decision: 0, stop 27's
#: rule, reaches again at the next decision after a runaway cut). The memory (3 s) and the least rise (0.05 %)
#: are fixed. Stop 28's grid is centred on stop 27's choice (cut 0.5, pivot 0.7, lead 1, the spin, reach speed
#: 15 m/s) with the hold added. Stop 27's (72 settings) held cuts 0.25/0.5, pivots 0.7/1, reach speeds 15-25 m/s,
#: the spin factor 0 or the vehicle's and leads 0-1; stop 26's held shares 0.7/0.85, rates 2/3, pivots 0.5-1 and
#: reach speeds 0-30 m/s: a share of 0.85 ranked below 0.7, a rate of 3 with a pivot of 1 slipped more; stop
#: 25's held shares 0.35-0.7, backs 0.8-0.9, rates 2-4 and pivots 0.35-1: a back of 0.8 and a rate of 4 ranked
#: below.
VALIDATION_SPIN_FACTOR = round(spin_factor(make_config().plant_params), 6)
GRIDS = ({"share": (0.7,), "back": (0.9,), "rate": (2.0,), "runaway": (0.05,), "cut": (0.25, 0.5),
          "pivot": (0.4, 0.7), "reach_speed": (15.0,), "spin_factor": (VALIDATION_SPIN_FACTOR,),
          "lead": (0.5, 1.0), "hold_rise": (0.0, 0.0005, 0.001, 0.002)},)
#: The stopping test's rails and runs per rail (see the module docstring).
STOP_RAILS = 8
STOP_RUNS = 2
#: Draws of the training distribution searched for STOP_RAILS low-adhesion rails.
STOP_DRAWS = 400
#: The low-speed part's initial speeds, m/s (the environment's speed_range; its episodes are half --episodes).
LOW_SPEEDS = (6.0, 8.0)
#: The validation parts (see the module docstring), each with its environment options.
PARTS = {"traction": {"mode": "traction"}, "braking": {"mode": "braking"},
         "low-speed": {"mode": "traction", "speed_range": LOW_SPEEDS, "demand_mix": (0.0, 0.0, 1.0)}}


SETTINGS = ("share", "back", "rate", "runaway", "cut", "pivot", "reach_speed", "spin_factor", "lead", "hold_rise")


def part_config(part: str) -> Any:
    """The environment configuration of validation part ``part`` (a key of :data:`PARTS`)."""
    return make_config(**PARTS[part])


def settings_grid(grids: tuple[dict[str, tuple[float, ...]], ...] | None = None) -> list[dict[str, float]]:
    """Every combination of each grid's values (None: :data:`GRIDS`), once each, as SeekingWSP keyword
    arguments."""
    combinations: dict[tuple[float, ...], dict[str, float]] = {}
    for grid in GRIDS if grids is None else grids:
        for values in itertools.product(*(grid[name] for name in SETTINGS)):
            combinations.setdefault(values, dict(zip(SETTINGS, values)))
    return list(combinations.values())


def stopping_rails(seed: int, count: int | None = None) -> tuple[CreepCurve, ...]:
    """The first ``count`` (None: STOP_RAILS) draws of the training distribution from ``seed`` whose peak
    adhesion at the stopping test's start speed is at most LOW_ADHESION."""
    count = STOP_RAILS if count is None else count
    low = tuple(curve for curve in TRAINING_DISTRIBUTION.sample(STOP_DRAWS, seed)
                if curve.peak_on_grid(START_SPEED)[1] <= LOW_ADHESION + 1e-9)
    if len(low) < count:
        raise RuntimeError(f"only {len(low)} of {STOP_DRAWS} training draws have a peak of {LOW_ADHESION} or less")
    return low[:count]


def _agent(settings: dict[str, float] | None, mode: str) -> Any:
    """The conventional rule (``settings`` None) or SeekingWSP with ``settings``, for ``mode``'s decisions."""
    if settings is None:
        return build_baseline("reactive-wsp", {"mode": mode})
    config = make_config(mode=mode)
    return SeekingWSP(observation_names(config, drive=True), **settings, memory=SEEK_MEMORY,
                      min_rise=SEEK_MIN_RISE, decision_interval=config.decision_interval)


def validation_figures(settings: dict[str, float] | None, episodes: int, first: int) -> dict[str, dict[str, Any]]:
    """Per validation part, the utilisation, slip or slide events and beyond-peak share of ``settings`` (None:
    the conventional rule) on ``episodes`` validation episodes from seed ``first`` (the low-speed part: half as
    many, at least 1)."""
    single_thread()
    figures = {}
    for part in PARTS:
        config = part_config(part)
        count = max(1, episodes // 2) if part == "low-speed" else episodes
        found = traction_metrics(run_traction(_agent(settings, config.mode), count, first, config), config)
        figures[part] = {"utilisation": found["utilisation"], "events": found["slip_events"],
                         "beyond_peak_share": found["beyond_peak_share"]}
    return figures


def stopping_figures(settings: dict[str, float] | None, rails: tuple[CreepCurve, ...], first: int) -> dict[str, Any]:
    """The stopping test of ``settings`` (None: the conventional rule) on training rails ``rails``."""
    single_thread()
    found = run_stopping(_agent(settings, "braking"), rails, STOP_RUNS, first, make_config(mode="braking"),
                         split="train")
    return {"stopped_share": found["stopped_share"], "slide_events": found["slide_events"],
            "stopping_distance_extension": found["stopping_distance_extension"],
            "per_rail": {name: {k: rail[k] for k in ("peak_adhesion", "stopped_share", "stopping_distance_extension")}
                         for name, rail in found["curves"].items()}}


def per_setting(rows: list[dict[str, Any]]) -> dict[str, tuple[int, float]]:
    """(events summed over the parts, mean utilisation) per setting, keyed by the settings' JSON. ``rows`` hold
    one entry per setting and validation part: its "settings", "utilisation" and "events"."""
    by_setting: dict[str, list[dict[str, Any]]] = {}
    for row in rows:
        by_setting.setdefault(json.dumps(row["settings"], sort_keys=True), []).append(row)
    return {key: (sum(r["events"] for r in picked), float(np.mean([r["utilisation"] for r in picked])))
            for key, picked in by_setting.items()}


def ranked(rows: list[dict[str, Any]], reference_events: int) -> list[dict[str, float]]:
    """The settings whose events summed over the parts are at most ``reference_events``, highest mean
    utilisation first (``rows``: as :func:`per_setting`)."""
    summary = per_setting(rows)
    safe = sorted((key for key, (events, _) in summary.items() if events <= reference_events),
                  key=lambda key: -summary[key][1])
    return [dict(json.loads(key)) for key in safe]


def choose(rows: list[dict[str, Any]], reference_events: int,
           stopping: Callable[[dict[str, float]], dict[str, Any]]) -> tuple[dict[str, float], dict[str, Any]]:
    """The settings of the module docstring's rule, and the stopping figures it ran (by the settings' JSON).
    ``rows``: as :func:`per_setting`; ``reference_events``: the conventional rule's validation events (every
    part); ``stopping(settings)``: a setting's stopping figures ("stopped_share": a run stopped only without a
    slide, agents/braking.py)."""
    tested: dict[str, dict[str, Any]] = {}
    for settings in ranked(rows, reference_events):  # down the order until one stops every run
        found = tested[json.dumps(settings, sort_keys=True)] = stopping(settings)
        if found["stopped_share"] >= 1.0:
            return settings, tested
    summary = per_setting(rows)
    if tested:  # within the events, none stops every run: the most stopped, then the highest utilisation
        best = max(tested, key=lambda key: (tested[key]["stopped_share"], summary[key][1]))
    else:  # none within the events: the fewest, then the highest utilisation
        best = min(summary, key=lambda key: (summary[key][0], -summary[key][1]))
    return dict(json.loads(best)), tested


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=256,
                        help="validation episodes per mode (default 256; the low-speed part: half)")
    parser.add_argument("--num-cpus", type=int, default=None, help="Ray's CPUs (default: the machine's)")
    parser.add_argument("--serial", action="store_true", help="run everything in this process, without Ray")
    parser.add_argument("--out", type=Path, default=Path("runs/seeking-wsp"))
    args = parser.parse_args(argv)
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    started = time.perf_counter()
    if args.serial:  # deferred calls, run by get
        def submit(function: Callable[..., Any], *arguments: Any) -> Any:
            return function, arguments

        def get(results: Any) -> Any:
            if not isinstance(results, list):
                return results[0](*results[1])
            return [function(*arguments) for function, arguments in tqdm(results, desc="validation", unit="setting")]
    else:
        import ray

        init_ray(num_cpus=args.num_cpus, quiet=True)
        remote = {f: ray.remote(num_cpus=1)(f) for f in (validation_figures, stopping_figures)}

        def submit(function: Callable[..., Any], *arguments: Any) -> Any:
            return remote[function].remote(*arguments)

        def get(results: Any) -> Any:
            if not isinstance(results, list):
                return ray.get(results)
            with tqdm(total=len(results), desc="validation", unit="setting") as bar:
                pending = list(results)
                while pending:
                    done, pending = ray.wait(pending, num_returns=1)
                    bar.update(len(done))
            return ray.get(results)
    first = run_block("validation", 0, args.episodes).start
    rails = stopping_rails(first)
    grid = settings_grid()
    reference_stop = submit(stopping_figures, None, rails, first)
    figures = get([submit(validation_figures, s, args.episodes, first) for s in [None, *grid]])
    reference = figures[0]
    rows = [{"part": part, "settings": settings, **found[part]} for settings, found in zip(grid, figures[1:])
            for part in PARTS]
    reference_events = sum(reference[part]["events"] for part in PARTS)
    reference["stopping"] = get(reference_stop)

    def stopping_of(settings: dict[str, float]) -> dict[str, Any]:
        found: dict[str, Any] = get(submit(stopping_figures, settings, rails, first))
        print(f"stopping {settings}: stopped {found['stopped_share']:.3f}, {found['slide_events']} slides, "
              f"extension {found['stopping_distance_extension']}", flush=True)
        return found

    chosen, stopping = choose(rows, reference_events, stopping_of)
    lines = ["| " + " | ".join(SETTINGS) + " | " + " | ".join(PARTS) + " | events | mean utilisation | stopped |",
             "|" + "---|" * (len(SETTINGS) + len(PARTS) + 3)]
    for settings in grid:
        picked = {r["part"]: r for r in rows if r["settings"] == settings}
        tested = stopping.get(json.dumps(settings, sort_keys=True))
        mark = " (chosen)" if settings == chosen else ""
        lines.append("| " + " | ".join(f"{settings[k]:g}" for k in SETTINGS) + " | "
                     + " | ".join(f"{picked[m]['utilisation']:.4f} / {picked[m]['events']}" for m in PARTS)
                     + f" | {sum(picked[m]['events'] for m in PARTS)} | "
                     f"{np.mean([picked[m]['utilisation'] for m in PARTS]):.4f}{mark} | "
                     + (f"{tested['stopped_share']:.3f}" if tested else "") + " |")
    lines.append("| reactive-wsp " + "| " * len(SETTINGS) + " | ".join(
        f"{reference[m]['utilisation']:.4f} / {reference[m]['events']}" for m in PARTS)
        + f" | {reference_events} | {np.mean([reference[m]['utilisation'] for m in PARTS]):.4f} | "
        f"{reference['stopping']['stopped_share']:.3f} |")
    print("\nvalidation (training conditions): utilisation / slip or slide events; stopped share of the stopping "
          "runs on low-adhesion training rails\n" + "\n".join(lines))
    print(f"\nchosen: {chosen}")
    report = {"settings": {"episodes": args.episodes, "first_seed": first, "grids": GRIDS, "memory": SEEK_MEMORY,
                           "min_rise": SEEK_MIN_RISE, "low_speeds": LOW_SPEEDS,
                           "stopping_rails": [c.name for c in rails],
                           "stopping_runs": STOP_RUNS},
              "reference": reference, "rows": rows, "stopping": stopping, "chosen": chosen,
              "seconds": time.perf_counter() - started}
    with atomic_file(args.out / "seeking_wsp.json") as path:  # whole or not at all
        path.write_text(json.dumps(jsonable(report), indent=2) + "\n")
    print(f"{time.perf_counter() - started:.0f} s; wrote seeking_wsp.json in {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
