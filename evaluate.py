"""Evaluate wheelrail on its rail conditions.

Until the decision layer lands (agents and held-out evaluation, issue #5), this is the simulation report:
for each rail condition it runs the nonlinear wheelset on a synthesised track under a traction ramp to a
fraction of the condition's peak adhesion, and reports where the wheelset operates on its creep curve and
how strongly the lateral dynamics respond, the raw material that the multiple-model filters will read.
Writes ``report.json``, ``report.csv`` and ``creep_curves.png`` in ``--out``.

``python evaluate.py --paper`` instead regenerates the seed paper's Figures 6-9 and Table 1 through the
four-filter bank (the same as ``python -m wheelrail_env paper``; see docs/filters.md).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

from tqdm import tqdm

from wheelrail_env import PAPER_CURVES, RAIL_CONDITIONS, SimulationConfig, WheelrailError, simulate
from wheelrail_env.cli import add_paper_arguments, run_paper


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                     epilog="Runs in about ten seconds with the defaults.")
    parser.add_argument("--conditions", nargs="+", default=list(PAPER_CURVES),
                        help="rail conditions to simulate (default: the paper's eight curves); 'all' for the "
                             "whole catalogue")
    parser.add_argument("--traction", type=float, default=0.9, help="torque as a fraction of the peak (0..2)")
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated time per condition, s")
    parser.add_argument("--speed", type=float, default=20.0, help="initial forward speed, m/s")
    parser.add_argument("--track", default="fra4", help="alignment spectrum (fra1..fra6, erri-low, erri-high)")
    parser.add_argument("--seed", type=int, default=0, help="seed of tracks and sensor noise")
    parser.add_argument("--out", type=Path, default=Path("runs/report"), help="output folder")
    parser.add_argument("--paper", action="store_true",
                        help="regenerate the paper's Figs. 6-9 and Table 1 instead; then the options are those of "
                             "'python -m wheelrail_env paper --help' (--out, --seed, --seconds, --repeats, "
                             "--filter3, --track, --band-limit, --no-plot)")
    return parser


def _paper(argv: list[str]) -> int:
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


def _plot(records, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    figure, axis = plt.subplots(figsize=(9, 6), constrained_layout=True)
    for index, record in enumerate(records):
        color = f"C{index % 10}"
        peak_creepage, _ = record.curve.peak(record.config.speed)
        grid = np.linspace(0.0, 0.04, 400)
        axis.plot(grid, record.curve.adhesion(grid, record.config.speed), color=color, label=record.curve.name)
        creepage = 0.5 * (record.signal("creepage_left") + record.signal("creepage_right"))
        used = record.signal("tractive_force") / (2 * record.params.normal_load)
        axis.scatter(creepage[::50], used[::50], s=1, color=color, alpha=0.4)
        axis.plot(peak_creepage, record.curve.peak_adhesion(record.config.speed), "o", color=color, ms=4)
    axis.set_xlabel("longitudinal creepage (-)")
    axis.set_ylabel("adhesion coefficient (-)")
    axis.set_title("creep curves (lines, peaks as dots) and operating points reached (specks)")
    axis.legend(fontsize=8, ncol=2)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if "--paper" in argv:
        return _paper(argv)
    args = _parser().parse_args(argv)
    names = list(RAIL_CONDITIONS) if args.conditions == ["all"] else args.conditions
    try:
        configs = [SimulationConfig(condition=name, seconds=args.seconds, speed=args.speed, traction=args.traction,
                                    track=args.track, seed=args.seed) for name in names]
        records = [simulate(config) for config in tqdm(configs, desc="simulating", unit="condition")]
    except (WheelrailError, ValueError, KeyError) as error:
        print(f"error: {error.args[0] if isinstance(error, KeyError) else error}", file=sys.stderr)
        return 2
    rows = [record.summary() for record in records]
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.json").write_text(json.dumps({"settings": vars(args) | {"out": str(args.out)},
                                                      "conditions": rows}, indent=2))
    with open(args.out / "report.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    _plot(records, args.out / "creep_curves.png")

    print(f"\ntraction {args.traction:.0%} of peak, {args.seconds:g} s from {args.speed:g} m/s, track {args.track}\n")
    print("| condition | peak mu | peak creepage | creepage reached | mu used | RMS yaw rate (rad/s) "
          "| RMS lateral accel (m/s^2) |")
    print("|---|---|---|---|---|---|---|")
    for row in rows:
        print(f"| {row['condition']} | {row['peak_adhesion']:.3f} | {row['peak_creepage']:.4f} | "
              f"{row['final_creepage']:.4f} | {row['final_adhesion_used']:.3f} | {row['yaw_rate_rms_rad_s']:.4f} | "
              f"{row['lateral_accel_rms_m_s2']:.4f} |")
    print(f"\nwrote {args.out / 'report.json'}, {args.out / 'report.csv'}, {args.out / 'creep_curves.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
