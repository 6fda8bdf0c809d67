"""The first run of evaluate.py on a fresh clone against a second run: how much of it is compiling.

The numba kernels are compiled on first use and cached on disk (``wheelrail_env/*/__pycache__/*.nbi, *.nbc``).
``scripts/setup.sh`` compiles them once at set-up (``python -m wheelrail_env warmup``), so that the user's
first ``python evaluate.py`` finds the cache warm. This script, in one go on one machine:

1. deletes the numba caches under wheelrail_env/;
2. runs the set-up's warm-up and times it;
3. times ``python evaluate.py --episodes N --out TMP``: the first run after set-up;
4. times it again: a warm run;
5. with ``--without-warmup``, also deletes the caches and times evaluate.py with no warm-up before it.

Prints each time (wall clock, and the CPU time of the process: on a machine shared with other jobs the wall
clock varies more; each round prints the load average), and the ratio first run / warm run. ``--repeats``
does it all several times and prints the range. Prints figures; asserts nothing. Run:
``python benchmarks/first_run.py [--episodes 8] [--repeats 2] [--without-warmup]``.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "wheelrail_env"


def delete_caches() -> int:
    """Delete numba's cache files under wheelrail_env/ (what scripts/test.sh deletes); returns how many."""
    files = [p for pattern in ("*.nbi", "*.nbc") for p in PACKAGE.rglob(pattern)]
    for path in files:
        path.unlink()
    return len(files)


def timed(command: list[str]) -> tuple[float, float]:
    """(wall seconds, CPU seconds user + system) of running ``command`` in the repository root; exits on failure."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    result = subprocess.run(command, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if result.returncode != 0:
        sys.exit(f"{' '.join(command)} failed ({result.returncode}):\n{result.stderr[-2000:]}")
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def measure(episodes: int, without_warmup: bool) -> dict[str, tuple[float, float]]:
    """One round: {phase: (wall s, CPU s)}."""
    python = sys.executable
    with tempfile.TemporaryDirectory(prefix="first_run_") as tmp:
        evaluate = [python, "evaluate.py", "--episodes", str(episodes), "--out", str(Path(tmp) / "evaluate")]
        times = {}
        delete_caches()
        times["set-up warm-up"] = timed([python, "-m", "wheelrail_env", "warmup"])
        times["first run"] = timed(evaluate)
        times["warm run"] = timed(evaluate)
        if without_warmup:
            delete_caches()
            times["first run, no warm-up"] = timed(evaluate)
    return times


def _span(values: list[float], digits: int = 1) -> str:
    low, high = min(values), max(values)
    return f"{low:.{digits}f}" if f"{low:.{digits}f}" == f"{high:.{digits}f}" else \
        f"{low:.{digits}f}-{high:.{digits}f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], epilog=__doc__.split("\n\n", 1)[1],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=8,
                        help="held-out episodes per task of each evaluate.py run (default 8: about 20 s warm "
                             "on 2 cores)")
    parser.add_argument("--repeats", type=int, default=1, help="rounds; the table gives the range (default 1)")
    parser.add_argument("--without-warmup", action="store_true",
                        help="also time a first run with no warm-up before it (the cost the warm-up removes)")
    args = parser.parse_args(argv)
    if args.episodes < 1 or args.repeats < 1:
        parser.error("--episodes and --repeats must be at least 1")
    rounds = []
    for index in range(args.repeats):
        rounds.append(measure(args.episodes, args.without_warmup))
        first, warm = rounds[-1]["first run"][0], rounds[-1]["warm run"][0]
        print(f"round {index + 1}: " + ", ".join(f"{name} {wall:.1f} s (CPU {cpu:.1f} s)"
                                                 for name, (wall, cpu) in rounds[-1].items())
              + f"; first / warm {first / warm:.2f}; load average {os.getloadavg()[0]:.1f}", flush=True)
    machine = platform.processor() or platform.machine()
    print(f"\nevaluate.py --episodes {args.episodes}, {os.cpu_count()} cores ({machine}), Python "
          f"{platform.python_version()}, {args.repeats} round(s)\n")
    print("| phase | wall (s) | CPU (s) |\n|---|---|---|")
    for name in rounds[0]:
        print(f"| {name} | {_span([r[name][0] for r in rounds])} | {_span([r[name][1] for r in rounds])} |")
    print()
    for first in ("first run after set-up", "first run with no warm-up")[:1 + args.without_warmup]:
        key = "first run" if first == "first run after set-up" else "first run, no warm-up"
        ratios = [[r[key][i] / r["warm run"][i] for r in rounds] for i in (0, 1)]
        print(f"{first} / warm run: {_span(ratios[0], 2)} (wall), {_span(ratios[1], 2)} (CPU)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
